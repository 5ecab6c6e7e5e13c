"""Tests of `tamp.cli.models` (tamp/cli/models.py)."""

import json

import pytest

from conftest import tamp


def test_train_eval_ship_commands(tiny_table, tmp_path):
    small = ["--set", "point_feature=32", "--set", "id_dim=32", "--set", "ffn=64", "--set", "decoder_hidden=64"]
    run = tmp_path / "run"
    r = tamp("train", "--data", str(tiny_table), "--model", "erdt", "--epochs", "1", "--batch-size", "4",
             "--val-fraction", "0.34", "--out", str(run), *small)
    assert r.returncode == 0, r.stderr
    assert "validation: prediction F1" in r.stdout
    out = tmp_path / "f1.json"
    r = tamp("eval", "--checkpoint", str(run / "last"), str(run / "best"), "--data", str(tiny_table), "--json", str(out))
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    assert [m["checkpoint"] for m in res["models"]] == [str(run / "last"), str(run / "best")]
    assert set(res["models"][0]) >= {"prediction_f1", "detection_f1", "env_f1", "per_relation"}
    assert "prediction F1" in r.stdout
    r = tamp("ship", str(run), "--name", "erdt-tiny", "--test", str(tiny_table), "--dest", str(tmp_path / "ck"))
    assert r.returncode == 0 and (tmp_path / "ck" / "erdt-tiny" / "MODEL_CARD.md").exists(), r.stderr


@pytest.mark.parametrize(
    "args, needle",
    [
        (["train", "--data", "nowhere", "--epochs", "1", "--out", "r", "--model", "bert"], "unknown model 'bert'"),
        (["train", "--data", "nowhere", "--epochs", "1", "--out", "r"], "no manifest.json"),
        (["eval", "--checkpoint", "no-such-ckpt", "--data", "nowhere"], "neither a folder nor a shipped name"),
        (["train", "--data", "x", "--epochs", "1", "--out", "r", "--set", "oops"], "--set expects KEY=VALUE"),
    ],
)
def test_model_commands_bad_input(tmp_path, args, needle):
    r = tamp(*args, cwd=tmp_path)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 1 and len(lines) == 1 and needle in lines[0], r.stderr

