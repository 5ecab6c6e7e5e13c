"""Dataset generation: content, determinism across workers, resume, integrity checks."""

import json

import h5py
import numpy as np
import pytest

from tamp.data.dataset import check_dataset, dataset_info, iter_episodes
from tamp.data.episode import GenerationConfig, run_episode
from tamp.data.generate import DatasetError, generate
from tamp.relations import RELATIONS


def _arrays(root):
    out = {}
    for ep in iter_episodes(root):
        out[ep.index] = (ep.points_cam, ep.points_world, ep.relations, ep.poses, ep.action_params, tuple(ep.action_skill), ep.attempt)
    return out


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        for x, y in zip(a[k], b[k]):
            if isinstance(x, np.ndarray):
                assert np.array_equal(x, y, equal_nan=True), f"episode {k} differs"
            else:
                assert x == y


@pytest.fixture(scope="module")
def table_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("d") / "table"
    cfg = GenerationConfig(domain="table", steps=2)
    manifest = generate(cfg, out, episodes=6, seed=11, workers=1, shard_size=2)
    return out, manifest


def test_generated_dataset_is_complete_and_sound(table_set):
    out, manifest = table_set
    assert manifest["complete"] and manifest["totals"]["shards_done"] == 3
    assert sorted(p.name for p in out.glob("*.h5")) == ["shard_00000.h5", "shard_00001.h5", "shard_00002.h5"]
    problems, n = check_dataset(out)
    assert problems == [] and n == 3
    m = json.loads((out / "manifest.json").read_text())
    assert m["seed"] == 11 and m["config"]["domain"] == "table" and m["relations"] == list(RELATIONS)
    assert "push" in m["skills"] and m["code_version"]


def test_episode_content(table_set):
    out, _ = table_set
    eps = list(iter_episodes(out))
    assert [e.index for e in eps] == list(range(6))
    for e in eps:
        n, t = len(e.names), e.n_steps
        assert t == 2 and e.names[0] == "table" and not e.movable[0] and e.movable[1:].all()
        assert e.points_cam.shape == (t + 1, n, 128, 3) and e.relations.shape == (t + 1, n, n, 8)
        assert np.all(e.movable[e.action_target])
        assert set(e.action_skill) <= {"push", "pick_place"}
        # point sets lie near their segment's box
        for s in range(t + 1):
            lo, hi = e.boxes[s, :, 0], e.boxes[s, :, 1]
            pts_view = e.points_world[s] @ e.view_rotation.T  # (N, K, 3)
            ok = e.point_flags[s] == 0
            gap = np.maximum(np.maximum(lo[:, None] - pts_view, pts_view - hi[:, None]), 0).max(axis=(1, 2))
            assert np.all(gap[ok] < 0.02)


def test_info_counts(table_set):
    out, manifest = table_set
    info = dataset_info(out)
    assert info["transitions"] == manifest["totals"]["transitions"] == 12
    assert set(info["relations"]) == set(RELATIONS)
    assert sum(info["skills"].values()) == 12 and sum(info["objects"].values()) == 12
    pairs = sum(len(e.names) * (len(e.names) - 1) * (e.n_steps + 1) for e in iter_episodes(out))
    for c in info["relations"].values():
        assert c["true"] + c["false"] == pairs
    assert info["relations"]["above"]["true"] > 0 and info["relations"]["contact"]["true"] > 0
    assert all(0 <= v <= 12 for v in info["changed"].values())
    assert 0 < info["transitions_with_change"] <= 12  # the samplers are biased towards changes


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


def test_check_names_corrupt_content(table_set, tmp_path):
    out, _ = table_set
    import shutil

    copy = tmp_path / "c"
    shutil.copytree(out, copy)
    with h5py.File(copy / "shard_00000.h5", "r+") as f:
        g = f["episode_000000"]
        rel = g["relations"][()]
        rel[0, 1, 1, 0] = 1  # a segment related to itself
        del g["relations"]
        g["relations"] = rel
    problems, _ = check_dataset(copy)
    assert any("shard_00000.h5: episode_000000: relations hold a segment related to itself" in p for p in problems)


def test_rejections_are_counted(monkeypatch):
    import tamp.data.episode as ep

    calls = {"n": 0}
    real = ep.reset_world

    def flaky(cfg, rng, gui=False):
        calls["n"] += 1
        if calls["n"] <= 2:
            raise ep.EpisodeRejected("interpenetration_at_reset")
        return real(cfg, rng, gui)

    monkeypatch.setattr(ep, "reset_world", flaky)
    res = run_episode(GenerationConfig(domain="table", steps=1), seed=3, index=0)
    assert res.record is not None and res.record.attempt == 2
    assert res.rejected == {"interpenetration_at_reset": 2}


def test_shelf_smoke_has_both_classes_of_every_relation(tmp_path):
    cfg = GenerationConfig(domain="shelf", steps=2)
    generate(cfg, tmp_path / "s", episodes=8, seed=1, workers=1, shard_size=4)
    info = dataset_info(tmp_path / "s")
    for name, c in info["relations"].items():
        assert c["true"] > 0 and c["false"] > 0, name


def test_config_validation_messages():
    with pytest.raises(ValueError, match="domain 'kitchen'"):
        GenerationConfig(domain="kitchen").validate()
    with pytest.raises(KeyError, match="unknown skill 'fly'"):
        GenerationConfig(domain="table", skills=("fly",)).validate()
    with pytest.raises(ValueError, match="table shapes"):
        GenerationConfig(domain="table", table_shapes=("star",)).validate()


def test_arm_actions_keep_only_steps_the_panda_can_carry_out(tmp_path, monkeypatch):
    """With ``arm_actions`` each drawn action goes through the Panda's IK + OMPL check and only accepted ones are
    recorded (some draws are turned down); the manifest records the option, and a config without it reads as before."""
    import tamp.motion.action_filter as trials
    from tamp.data.generate import load_manifest

    verdicts = []
    real = trials.ArmActionFilter.__call__

    def spy(self, world, skill, target, theta):
        ok = real(self, world, skill, target, theta)
        verdicts.append((skill.name, int(target), np.asarray(theta, float).copy(), ok))
        return ok

    monkeypatch.setattr(trials.ArmActionFilter, "__call__", spy)
    cfg = GenerationConfig(domain="shelf", steps=2, arm_actions=True)
    generate(cfg, tmp_path / "arm", episodes=3, seed=5, workers=1, shard_size=3)
    assert load_manifest(tmp_path / "arm")["config"]["arm_actions"] is True
    assert "arm_actions" not in GenerationConfig(domain="shelf").to_dict()
    accepted = [v[:3] for v in verdicts if v[3]]
    assert any(not v[3] for v in verdicts)  # the filter did turn draws down
    eps = list(iter_episodes(tmp_path / "arm"))
    assert len(eps) == 3
    for ep in eps:
        for k, name in enumerate(ep.action_skill):
            theta = ep.action_params[k][~np.isnan(ep.action_params[k])]
            assert any(a == name and t == int(ep.action_target[k]) and np.allclose(th, theta, atol=1e-5) for a, t, th in accepted)
