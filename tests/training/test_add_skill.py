"""Tests of `tamp.training.add_skill` (tamp/training/add_skill.py): a skill added to a trained model leaves the rest as it was."""

import pytest
import torch

from conftest import SMALL_ERDT
from tamp.training.checkpoint import load_checkpoint
from tamp.training.data import load_sequences
from tamp.training.evaluation import evaluate
from tamp.training.train import TrainConfig, TrainingError, train


@pytest.fixture(scope="module")
def push_only(tmp_path_factory):
    """A push-only dataset and a small model trained on it: the checkpoint a skill is added to."""
    from tamp.data.episode import GenerationConfig
    from tamp.data.generate import generate

    root = tmp_path_factory.mktemp("addskill")
    data = root / "push"
    generate(GenerationConfig(domain="table", steps=2, skills=("push",)), data, episodes=4, seed=31, workers=1, shard_size=4)
    train(TrainConfig(data=[str(data)], model="erdt", epochs=1, batch_size=4, val_fraction=0.0, model_overrides=dict(SMALL_ERDT)), root / "run")
    return data, root / "run" / "last"


def test_the_added_skill_learns_and_nothing_else_moves(push_only, tiny_table, tmp_path):
    data, base = push_only
    run = tmp_path / "added"
    train(TrainConfig(data=[str(tiny_table)], model="erdt", epochs=2, batch_size=4, val_fraction=0.0, init=str(base),
                      add_skill="pick_place"), run)
    old, _ = load_checkpoint(base)
    new, meta = load_checkpoint(run / "last")
    assert set(new.config.skills) == {"push", "pick_place"} and meta["init"]["added_skill"] == "pick_place"
    before, after = old.state_dict(), new.state_dict()
    moved = [k for k in after if k in before and not torch.equal(before[k], after[k])]
    assert moved == []  # the encoder, the decoders and push's dynamics: bit for bit
    fresh = [k for k in after if k not in before]
    assert fresh and all(".pick_place." in k for k in fresh)
    # the old skill's F1 on its own data is the same to the last digit
    seq_old = load_sequences([str(data)], skills=old.config.skills, max_segments=old.config.max_segments)
    seq_new = load_sequences([str(data)], skills=new.config.skills, max_segments=new.config.max_segments)
    a, b = evaluate(old, seq_old), evaluate(new, seq_new)
    assert (a["prediction_f1"], a["detection_f1"]) == (b["prediction_f1"], b["detection_f1"])


@pytest.mark.parametrize("kw, needle", [
    (dict(add_skill="pick_place"), "needs --init CHECKPOINT"),
    (dict(add_skill="push", init="BASE"), "already has it"),
    (dict(add_skill="nudge", init="BASE"), "the data hold no steps of it"),
])
def test_bad_add_skill_requests_are_named(push_only, tiny_table, tmp_path, kw, needle):
    _, base = push_only
    kw = {k: (str(base) if v == "BASE" else v) for k, v in kw.items()}
    with pytest.raises((ValueError, TrainingError), match=needle):
        train(TrainConfig(data=[str(tiny_table)], model="erdt", epochs=1, batch_size=4, val_fraction=0.0, **kw), tmp_path / "x")
