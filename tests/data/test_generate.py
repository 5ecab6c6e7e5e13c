"""Tests of `tamp.data.generate` (tamp/data/generate.py)."""

import json

import numpy as np
import pytest

from tamp.data.dataset import check_dataset, iter_episodes
from tamp.data.episode import GenerationConfig
from tamp.data.generate import DatasetError, generate
from tamp.relations import RELATIONS


def _arrays(root):
    out = {}
    for ep in iter_episodes(root):
        out[ep.index] = (ep.points_cam, ep.points_world, ep.relations, ep.poses, ep.action_params, tuple(ep.action_skill), ep.attempt)
    return out


def _same(a, b):
    assert a and a.keys() == b.keys()  # episodes to compare, the same ones
    for k in a:
        for x, y in zip(a[k], b[k]):
            if isinstance(x, np.ndarray):
                assert np.array_equal(x, y, equal_nan=True), f"episode {k} differs"
            else:
                assert x == y


def test_generated_dataset_is_complete_and_sound(table_set):
    out, manifest = table_set
    assert manifest["complete"] and manifest["totals"]["shards_done"] == 3
    assert sorted(p.name for p in out.glob("*.h5")) == ["shard_00000.h5", "shard_00001.h5", "shard_00002.h5"]
    problems, n = check_dataset(out)
    assert problems == [] and n == 3
    m = json.loads((out / "manifest.json").read_text())
    assert m["seed"] == 11 and m["config"]["domain"] == "table" and m["relations"] == list(RELATIONS)
    assert "push" in m["skills"] and m["code_version"]


def test_workers_do_not_change_content(table_set, tmp_path):
    out, _ = table_set
    cfg = GenerationConfig(domain="table", steps=2)
    generate(cfg, tmp_path / "p", episodes=6, seed=11, workers=2, shard_size=2)
    _same(_arrays(out), _arrays(tmp_path / "p"))


def test_resume_regenerates_missing_and_bad_shards(table_set, tmp_path):
    out, _ = table_set
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    (copy / "shard_00001.h5").unlink()
    data = (copy / "shard_00002.h5").read_bytes()
    (copy / "shard_00002.h5").write_bytes(data[: len(data) // 2])  # truncated
    (copy / "shard_00000.h5.tmp").write_bytes(b"half-written")
    problems, _ = check_dataset(copy)
    assert any("shard_00001.h5: listed in manifest.json but missing" in p for p in problems)
    assert any("shard_00002.h5" in p and "truncated" in p for p in problems)
    cfg = GenerationConfig(domain="table", steps=2)
    generate(cfg, copy, episodes=6, seed=11, workers=1, shard_size=2, resume=True)
    assert check_dataset(copy)[0] == []
    assert not list(copy.glob("*.tmp"))
    _same(_arrays(out), _arrays(copy))
    # the kept shard's counts are read back from its attributes as written (failed episodes a list of indices)
    kept, fresh = (json.loads((d / "manifest.json").read_text()) for d in (copy, out))
    assert kept["totals"] == fresh["totals"]
    assert [s["failed_episodes"] for s in kept["shards"]] == [s["failed_episodes"] for s in fresh["shards"]]


def test_refuses_to_overwrite_or_resume_with_other_settings(table_set):
    out, _ = table_set
    cfg = GenerationConfig(domain="table", steps=2)
    with pytest.raises(DatasetError, match="already holds a dataset"):
        generate(cfg, out, episodes=6, seed=11)
    with pytest.raises(DatasetError, match=r"seed: 11 -> 12"):
        generate(cfg, out, episodes=6, seed=12, shard_size=2, resume=True)
    with pytest.raises(DatasetError, match=r"\(config: steps: 2 -> 3\)"):
        generate(GenerationConfig(domain="table", steps=3), out, episodes=6, seed=11, shard_size=2, resume=True)

