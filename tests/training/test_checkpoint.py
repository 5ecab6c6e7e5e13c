"""Tests of `tamp.training.checkpoint` (tamp/training/checkpoint.py)."""

import json

import pytest

from support.training import cfg
from tamp.training.checkpoint import CheckpointError, load_checkpoint, resolve_checkpoint
from tamp.training.train import train


def test_checkpoint_errors(tiny_table, tmp_path):
    out = tmp_path / "c"
    train(cfg(tiny_table, epochs=1, val_fraction=0.0), out)
    ck = out / "last"
    with pytest.raises(CheckpointError, match="holds model 'erdt', not 'ergnn'"):
        load_checkpoint(ck, "ergnn")
    bad = tmp_path / "vocab"
    import shutil

    shutil.copytree(ck, bad)
    meta = json.loads((bad / "config.json").read_text())
    meta["model"]["relations"] = ["left", "right"]
    (bad / "config.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="relation vocabulary"):
        load_checkpoint(bad)
    meta["model"]["relations"] = json.loads((ck / "config.json").read_text())["model"]["relations"]
    meta["model"]["skills"]["teleport"] = 3
    (bad / "config.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="needs skill 'teleport'"):
        load_checkpoint(bad)
    trunc = tmp_path / "trunc"
    shutil.copytree(ck, trunc)
    w = trunc / "model.safetensors"
    w.write_bytes(w.read_bytes()[:5000])
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        load_checkpoint(trunc)
    with pytest.raises(CheckpointError, match="neither a folder nor a shipped name"):
        resolve_checkpoint("no-such-checkpoint")

