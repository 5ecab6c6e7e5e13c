"""Tests of `tamp.motion.panda` (tamp/motion/panda.py)."""

from __future__ import annotations

import numpy as np
import pytest

from support.motion import elbow_position
from tamp.motion.collision import CollisionScene
from tamp.motion.panda import READY, PandaKinematics, RobotBase, tool_pose


def test_ik_recovers_known_poses():
    kin = PandaKinematics(RobotBase((0.1, -0.2, 0.3), 0.7))
    rng = np.random.default_rng(1)
    solved = 0
    for _ in range(30):
        q = rng.uniform(kin.lower, kin.upper)
        target = kin.fk(q)
        r = kin.ik(target, rng=rng)
        if r.ok:
            solved += 1
            got = kin.fk(r.q)
            assert np.linalg.norm(got[:3, 3] - target[:3, 3]) < 2e-3
            assert np.abs(got[:3, :3] - target[:3, :3]).max() < 2e-2
            assert kin.within_limits(r.q)
    assert solved >= 28
    # the ready pose puts the tool straight down in front of the base
    t = PandaKinematics().fk(READY)
    assert t[2, 2] == pytest.approx(-1.0, abs=1e-3) and 0.2 < t[0, 3] < 0.4 and abs(t[1, 3]) < 1e-3


def test_posture_seeds_reach_the_way_the_target_does():
    """IK seeds from the posture library: for a horizontal reach they are horizontal reaches nearby, whatever the base."""
    base = RobotBase((0.3, -0.2, 0.1), 2.5)
    kin = PandaKinematics(base)
    fwd = np.array([np.cos(base.yaw), np.sin(base.yaw), 0.0])
    side = np.array([-fwd[1], fwd[0], 0.0])
    for target in (tool_pose(np.asarray(base.position) + 0.55 * fwd + [0, 0, 0.2], fwd, side),
                   tool_pose(np.asarray(base.position) + 0.5 * fwd + 0.2 * side + [0, 0, 0.05], [0, 0, -1], fwd)):
        seeds = kin.posture_seeds(target, k=3)
        assert len(seeds) == 3
        for q in seeds:
            assert float(kin.fk(q)[:3, 2] @ target[:3, 2]) > np.cos(np.deg2rad(35))  # the tool points the same way
        assert np.linalg.norm(kin.fk(seeds[0])[:3, 3] - target[:3, 3]) < 0.2  # the nearest is near
        assert kin.ik(target, seeds=seeds, max_iter=300).ok


def test_the_self_motion_holds_the_tool_still_and_swings_the_elbow():
    scene = CollisionScene(RobotBase())
    try:
        pose = tool_pose([0.6, 0.0, 0.1], [0, 0, -1], [0, 1, 0])
        q = scene.kin.ik(pose, seeds=[READY]).q
        walk = list(scene.kin.self_motion(q, pose, step=0.15, steps=10))
        assert len(walk) >= 10  # both sides, until a joint limit
        for x in walk:
            t = scene.kin.fk(x)
            assert np.linalg.norm(t[:3, 3] - pose[:3, 3]) < 2e-3 and np.abs(t[:3, :3] - pose[:3, :3]).max() < 2e-2
            assert scene.kin.within_limits(x)
        swing = max(float(np.linalg.norm(elbow_position(scene, x) - elbow_position(scene, q))) for x in walk)
        assert swing > 0.05  # m
    finally:
        scene.close()


def test_ik_swings_the_elbow_clear_when_every_solution_found_collides(monkeypatch):
    """A box over the elbow of the solution IK converges to, from every seed: the pose is reached with the elbow swung."""
    from tamp.motion import collision

    scene = CollisionScene(RobotBase())
    try:
        pose = tool_pose([0.6, 0.0, 0.1], [0, 0, -1], [0, 1, 0])
        q = scene.kin.ik(pose, seeds=[READY]).q
        c = elbow_position(scene, q) + [0.0, 0.0, 0.06]
        scene.set_boxes(np.array([c - 0.03]), np.array([c + 0.03]), [0])
        assert not scene.valid(q)
        monkeypatch.setattr(collision, "SWING_STARTS", 0)
        none, why = scene.solve(pose, [q], np.random.default_rng(0), restarts=0)
        assert none is None and why == "collision: segment 0"
        monkeypatch.setattr(collision, "SWING_STARTS", 3)
        got, why = scene.solve(pose, [q], np.random.default_rng(0), restarts=0)
        assert got is not None and why == "" and scene.valid(got)
        assert np.linalg.norm(scene.kin.fk(got)[:3, 3] - pose[:3, 3]) < 2e-3
    finally:
        scene.close()


def test_ik_fails_out_of_reach():
    kin = PandaKinematics()
    r = kin.ik(tool_pose([1.6, 0.0, 0.3], [0, 0, -1], [0, 1, 0]), rng=np.random.default_rng(0))
    assert not r.ok and r.position_error > 0.5

