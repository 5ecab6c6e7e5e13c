"""Tests of `tamp.data.episode` (tamp/data/episode.py)."""

import numpy as np
import pytest

from tamp.data.dataset import dataset_info, iter_episodes
from tamp.data.episode import GenerationConfig, episode_rng, reset_world, run_episode
from tamp.data.generate import generate
from tamp.world.sampling import sample_scene


def test_same_seed_same_scene_and_relations():
    cfg = GenerationConfig(domain="table")
    worlds = [reset_world(cfg, episode_rng(7, 0, 0)) for _ in range(2)]
    try:
        assert worlds[0].spec.to_dict() == worlds[1].spec.to_dict()
        assert np.array_equal(worlds[0].poses(), worlds[1].poses())
        assert np.array_equal(worlds[0].relations(), worlds[1].relations())
    finally:
        for w in worlds:
            w.close()
    other = sample_scene("table", episode_rng(8, 0, 0))
    assert other.to_dict() != worlds[0].spec.to_dict()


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
    with pytest.raises(ValueError, match=r"sample option pick_place.stack_tops=2: expected a number in \[0.0, 1.0\]"):
        GenerationConfig(domain="table", sample_options={"pick_place": {"stack_tops": 2}}).validate()
    with pytest.raises(ValueError, match="skill 'push' has no sample option 'stack'"):
        GenerationConfig(domain="table", sample_options={"push": {"stack": 0.5}}).validate()
    with pytest.raises(ValueError, match="not among the skills"):
        GenerationConfig(domain="table", skills=("push",), sample_options={"pick_place": {"stack": 0.5}}).validate()


def test_sample_options_are_kept_in_the_manifest_config_and_absent_by_default():
    plain = GenerationConfig(domain="table")
    assert "sample_options" not in plain.to_dict()  # manifests written before the option read the same
    tall = GenerationConfig(domain="table", sample_options={"pick_place": {"stack": 0.8, "stack_tops": 1.0}})
    assert GenerationConfig.from_dict(tall.to_dict()) == tall
    with pytest.raises(ValueError, match="sample_options must map"):
        GenerationConfig.from_dict({"domain": "table", "sample_options": {"pick_place": 1}})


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

