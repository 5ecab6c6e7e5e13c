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

