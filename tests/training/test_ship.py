"""Tests of `tamp.training.ship` (tamp/training/ship.py)."""

import pytest

from support.training import cfg
from tamp.training.checkpoint import load_checkpoint
from tamp.training.train import train


def test_ship_writes_checkpoint_and_card(tiny_table, tmp_path):
    from tamp.training.ship import ship

    run = tmp_path / "run"
    train(cfg(tiny_table, epochs=1), run)
    m = ship(run, "erdt-tiny", [str(tiny_table)], dest_root=tmp_path / "checkpoints")
    dest = tmp_path / "checkpoints" / "erdt-tiny"
    assert {p.name for p in dest.iterdir()} == {"model.safetensors", "config.json", "MODEL_CARD.md"}
    card = (dest / "MODEL_CARD.md").read_text()
    assert f"{m['prediction_f1']:.3f}" in card and "tamp generate --domain table --episodes 6 --steps 2 --seed 21" in card
    assert "tamp train --data" in card and "--set point_feature=32" in card
    model, meta = load_checkpoint(dest)
    assert meta["test_metrics"]["prediction_f1"] == m["prediction_f1"]
    with pytest.raises(ValueError, match="pass --force"):  # never replaced silently
        ship(run, "erdt-tiny", [str(tiny_table)], dest_root=tmp_path / "checkpoints")
    with pytest.raises(Exception):  # a failure while replacing (no such test data) leaves the old checkpoint whole
        ship(run, "erdt-tiny", [str(tmp_path / "no-data")], dest_root=tmp_path / "checkpoints", force=True)
    assert (dest / "MODEL_CARD.md").read_text() == card
    ship(run, "erdt-tiny", [str(tiny_table)], dest_root=tmp_path / "checkpoints", force=True, notes="second")
    assert "second" in (dest / "MODEL_CARD.md").read_text()
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == ["erdt-tiny"]  # no temporary folders left



def test_the_cards_generate_command_recreates_the_datasets_config():
    """Every option a manifest's config records is in the command line the model card prints: parsed by the CLI, it
    gives back the same configuration."""
    import shlex

    from tamp.cli import build_parser
    from tamp.cli.data import generation_config
    from tamp.data.episode import GenerationConfig
    from tamp.training.ship import generate_command

    plain = GenerationConfig(domain="table")
    odd = GenerationConfig(domain="shelf", steps=6, skills=("pick_place",), viewpoint="novel", shapes="mixed", n_boards=4,
                           varied_boards=True, objects=(3, 5), image_width=160, image_height=120, points_per_segment=64,
                           min_points=10, carry_out_of_view=False, arm_actions=True,
                           sample_options={"pick_place": {"stack": 0.8, "stack_tops": 1.0}})
    for cfg in (plain, odd):
        manifest = {"config": cfg.to_dict(), "episodes": 10, "seed": 3, "shard_size": 5}
        line = generate_command(manifest, "data/x")
        args = build_parser().parse_args(shlex.split(line)[1:])
        assert generation_config(args) == cfg, line
        assert (args.episodes, args.seed, args.shard_size) == (10, 3, 5)


def test_a_card_shows_recorded_paths_without_the_machine_they_were_made_on(tmp_path, monkeypatch):
    from tamp.training.ship import shown_path

    disk = tmp_path / "disk"
    (disk / "table-train").mkdir(parents=True)
    work = tmp_path / "work"
    work.mkdir()
    (work / "data").symlink_to(disk)
    monkeypatch.chdir(work)
    assert shown_path(str(disk / "table-train")) == "data/table-train"  # reached through the data link
    assert shown_path(str(disk / "gone")) == "data/gone"  # a dataset no longer there
    assert shown_path(str(work / "checkpoints" / "erdt-table")) == "checkpoints/erdt-table"
    assert shown_path("/elsewhere/runs/x") == "/elsewhere/runs/x" and shown_path("data/x") == "data/x"
