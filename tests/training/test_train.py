"""Tests of `tamp.training.train` (tamp/training/train.py)."""

import csv
import json
import os
import subprocess
import sys

import pytest
import torch

from conftest import SMALL_ERDT
from support.training import cfg
from tamp.training.checkpoint import load_checkpoint
from tamp.training.data import load_sequences
from tamp.training.train import TrainingError, evaluate, train


def test_train_then_eval_end_to_end(tiny_table, tmp_path):
    out = tmp_path / "run"
    metrics = train(cfg(tiny_table, epochs=3), out)
    for f in ("train_config.json", "metrics.csv", "curves.png", "last/model.safetensors", "last/config.json", "best/config.json"):
        assert (out / f).exists(), f
    rows = (out / "metrics.csv").read_text().splitlines()
    assert len(rows) == 4 and rows[0].startswith("epoch,loss")
    losses = [float(r.split(",")[1]) for r in rows[1:]]
    assert losses[-1] < losses[0]
    assert 0.0 <= metrics["prediction_f1"] <= 1.0 and set(metrics["per_relation"]) >= {"left", "boundary"}
    model, meta = load_checkpoint(out / "last")
    assert meta["data"][0]["seed"] == 21 and meta["model"]["model"] == "erdt" and meta["epoch"] == 3
    data = load_sequences([tiny_table])
    again = evaluate(model, data)
    assert set(again) >= {"prediction_f1", "detection_f1", "env_f1", "per_relation", "detection_f1_observed"}
    seen = (data.points.abs().sum((-1, -2)) > 0) | ~data.mask[:, None]  # (S, T+1, N)
    if bool(seen.all()):  # every segment observed: both detection scores agree
        assert again["observed_pair_fraction"] == 1.0 and again["detection_f1_observed"] == pytest.approx(again["detection_f1"])
    # a segment the camera saw nothing of in one observation drops out of the observed score
    n = int(data.mask[0].sum())
    data.points[0, 0, 1] = 0.0
    blind = evaluate(model, data)
    total = sum(int(data.mask[s].sum()) * (int(data.mask[s].sum()) - 1) * data.points.shape[1] for s in range(len(data)))
    missing = int((~((data.points.abs().sum((-1, -2)) > 0) | ~data.mask[:, None])).sum())
    assert missing >= 1 and blind["observed_pair_fraction"] < 1.0
    assert blind["observed_pair_fraction"] <= 1.0 - 2 * (n - 1) / total + 1e-9  # both ordered pairs of that segment left out


def test_training_is_deterministic_and_resumes(tiny_table, tmp_path):
    train(cfg(tiny_table, epochs=2), tmp_path / "a")
    train(cfg(tiny_table, epochs=1), tmp_path / "b")
    train(cfg(tiny_table, epochs=2), tmp_path / "b", resume=True)
    wa = load_checkpoint(tmp_path / "a" / "last")[0].state_dict()
    wb = load_checkpoint(tmp_path / "b" / "last")[0].state_dict()
    assert all(torch.allclose(wa[k], wb[k], atol=1e-6) for k in wa)
    with pytest.raises(TrainingError, match="already holds a run"):
        train(cfg(tiny_table, epochs=2), tmp_path / "a")
    with pytest.raises(TrainingError, match="other settings"):
        train(cfg(tiny_table, epochs=3, lr=5e-4), tmp_path / "a", resume=True)


def test_nan_loss_stops_and_keeps_last_checkpoint(tiny_table, tmp_path, monkeypatch):
    import tamp.training.losses as tr

    out = tmp_path / "nan"
    train(cfg(tiny_table, epochs=1), out)
    before = (out / "last" / "model.safetensors").read_bytes()
    real = tr.compute_losses

    def poisoned(*a, **k):
        parts = real(*a, **k)
        parts["total"] = parts["total"] * float("nan")
        return parts

    monkeypatch.setattr(tr, "compute_losses", poisoned)
    with pytest.raises(TrainingError, match=r"non-finite loss .* epoch 2.*last good checkpoint is .*last"):
        train(cfg(tiny_table, epochs=2), out, resume=True)
    assert (out / "last" / "model.safetensors").read_bytes() == before


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="torchrun with gloo tested on Linux")
def test_ddp_two_processes_gloo(tiny_table, tmp_path):
    out = tmp_path / "ddp"
    code = (
        "import sys; from tamp.training.train import TrainConfig, train; "
        f"train(TrainConfig(data=[{str(tiny_table)!r}], epochs=1, batch_size=2, val_fraction=0.34, device='cpu', "
        f"model_overrides={SMALL_ERDT!r}), {str(out)!r})"
    )
    script = tmp_path / "ddp_main.py"
    script.write_text(code + "\n")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2", str(script)],
                       capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    meta = json.loads((out / "last" / "config.json").read_text())
    assert meta["world_size"] == 2 and meta["epoch"] == 1


def test_cosine_learning_rate_schedule():
    from tamp.training.train import TrainConfig, epoch_lr

    cfg = TrainConfig(data=["x"], epochs=11, lr=1e-3, lr_schedule="cosine", lr_min_fraction=0.1)
    lrs = [epoch_lr(cfg, e) for e in range(1, 12)]
    assert lrs[0] == pytest.approx(1e-3) and lrs[-1] == pytest.approx(1e-4) and lrs[5] == pytest.approx(5.5e-4)
    assert all(a > b for a, b in zip(lrs, lrs[1:]))
    const = TrainConfig(data=["x"], epochs=5, lr=2e-3, lr_schedule="constant")
    assert {epoch_lr(const, e) for e in range(1, 6)} == {2e-3}
    with pytest.raises(ValueError, match="lr_schedule 'step'"):
        TrainConfig(data=["x"], lr_schedule="step").validate()


def test_fine_tuning_may_add_the_outline_and_pose_heads_to_a_checkpoint_built_without_them(tiny_table, tmp_path):
    train(cfg(tiny_table, epochs=1), tmp_path / "base")
    base = load_checkpoint(tmp_path / "base" / "last")[0].state_dict()
    outline = dict(SMALL_ERDT, outline=True)
    with pytest.raises(ValueError, match="--pose-loss"):
        cfg(tiny_table, model_overrides=outline).validate()
    train(cfg(tiny_table, epochs=1, lr=1e-12, lr_schedule="constant", pose_loss=True, model_overrides=outline,
              init=str(tmp_path / "base" / "last")), tmp_path / "ft")
    model, meta = load_checkpoint(tmp_path / "ft" / "last")
    assert model.config.outline and model.config.pose_head
    assert sorted(meta["init"]["added_heads"]) == ["outline", "pose_head"]
    ft = model.state_dict()
    assert all(torch.allclose(base[k], ft[k], atol=1e-6) for k in base)  # the shared weights are the checkpoint's
    assert any(k.startswith("outline_head.") for k in ft) and not any(k.startswith("outline_head.") for k in base)
    # the other way round (a head the checkpoint has, dropped) is still a different model
    with pytest.raises(TrainingError, match="outline"):
        train(cfg(tiny_table, epochs=1, init=str(tmp_path / "ft" / "last")), tmp_path / "bad")


def test_fine_tuning_starts_from_the_given_weights_and_the_card_says_so(tiny_table, tmp_path):
    from tamp.training.ship import ship

    train(cfg(tiny_table, epochs=2), tmp_path / "base")
    base = load_checkpoint(tmp_path / "base" / "last")[0].state_dict()
    # a learning rate too small to move anything: the weights after one epoch are the initial ones
    train(cfg(tiny_table, epochs=1, lr=1e-12, lr_schedule="constant", init=str(tmp_path / "base" / "last")), tmp_path / "ft")
    ft = load_checkpoint(tmp_path / "ft" / "last")[0].state_dict()
    assert all(torch.allclose(base[k], ft[k], atol=1e-6) for k in base)
    train(cfg(tiny_table, epochs=1, lr=1e-12, lr_schedule="constant"), tmp_path / "scratch")
    scratch = load_checkpoint(tmp_path / "scratch" / "last")[0].state_dict()
    assert not all(torch.allclose(base[k], scratch[k], atol=1e-6) for k in base)
    # a model these flags would build differently is turned down, naming the field
    wider = dict(SMALL_ERDT, ffn=2 * SMALL_ERDT.get("ffn", 64))
    with pytest.raises(TrainingError, match="ffn"):
        train(cfg(tiny_table, epochs=1, model_overrides=wider, init=str(tmp_path / "base" / "last")), tmp_path / "bad")
    with pytest.raises(TrainingError, match="--init"):
        train(cfg(tiny_table, epochs=1, init=str(tmp_path / "nothing")), tmp_path / "bad2")
    # the card lists where the weights came from and how to make them
    ship(tmp_path / "ft", "erdt-ft", [str(tiny_table)], dest_root=tmp_path / "checkpoints")
    card = (tmp_path / "checkpoints" / "erdt-ft" / "MODEL_CARD.md").read_text()
    assert f"fine-tuned from `{tmp_path / 'base' / 'last'}`" in card
    reproduce = card.split("## Reproduce")[1]
    assert reproduce.count("tamp train --data") == 2 and "--init runs/erdt-ft-init/best" in reproduce
    assert reproduce.count("tamp generate --domain table --episodes 6 --steps 2 --seed 21") == 2  # the data, then the test set



def test_the_ground_truth_boxes_are_in_the_points_frame_and_a_box_rules_head_learns_them(tiny_table, tmp_path):
    data = load_sequences([tiny_table])
    seen = data.mask[:, None] & (data.points.abs().sum((-1, -2)) > 0)  # (S, T+1, N)
    pts, box = data.points[seen], data.boxes[seen]  # (M, K, 3), (M, 2, 3)
    assert ((pts >= box[:, None, 0] - 0.01) & (pts <= box[:, None, 1] + 0.01)).all()  # every seen point in its box
    train(cfg(tiny_table, epochs=1), tmp_path / "base")
    boxes = dict(SMALL_ERDT, box_rules=True)
    train(cfg(tiny_table, epochs=4, lr=3e-3, model_overrides=boxes, init=str(tmp_path / "base" / "last")), tmp_path / "ft")
    model, meta = load_checkpoint(tmp_path / "ft" / "last")
    assert model.config.box_rules and meta["init"]["added_heads"] == ["box_rules"]
    rows = list(csv.DictReader((tmp_path / "ft" / "metrics.csv").open()))
    assert float(rows[-1]["pose"]) < 0.8 * float(rows[0]["pose"])  # the box loss is the pose term here: it falls
