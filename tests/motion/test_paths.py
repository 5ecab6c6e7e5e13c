"""Tests of `tamp.motion.paths` (tamp/motion/paths.py)."""

from __future__ import annotations

import numpy as np
import pytest

from support.motion import elbow_position
from tamp.motion.collision import CollisionScene
from tamp.motion.panda import READY, RobotBase, tool_pose
from tamp.motion.paths import plan_free, plan_linear, segment_valid


def test_a_line_whose_elbow_is_barred_on_one_side_is_tracked_with_the_elbow_swung(monkeypatch):
    """Every configuration whose elbow lies less than 5 mm to the side of everywhere straight tracking puts it is
    refused: the line is still carried out, the elbow swung aside, the tool on the line, no joint jumping."""
    from tamp.motion import paths

    scene = CollisionScene(RobotBase())
    try:
        goal = tool_pose([0.6, 0.0, 0.1], [0, 0, -1], [0, 1, 0])
        start = tool_pose([0.7, 0.0, 0.1], [0, 0, -1], [0, 1, 0])
        q0 = scene.kin.ik(start, seeds=[READY]).q
        free = plan_linear(scene, q0, goal)
        assert free.ok
        limit = min(float(elbow_position(scene, x)[1]) for x in free.path) - 0.005  # the elbow's world y
        monkeypatch.setattr(scene, "valid", lambda q, *a, **k: float(elbow_position(scene, q)[1]) < limit)
        monkeypatch.setattr(paths, "SWING_STEPS", 0)
        assert not plan_linear(scene, q0, goal).ok
        monkeypatch.setattr(paths, "SWING_STEPS", 6)
        r = plan_linear(scene, q0, goal)
        assert r.ok
        assert all(float(elbow_position(scene, x)[1]) < limit for x in r.path[1:])
        assert max(float(np.abs(b - a).max()) for a, b in zip(r.path[:-1], r.path[1:])) <= paths.MAX_JUMP
        pts = np.array([scene.kin.fk(x)[:3, 3] for x in r.path])
        assert np.abs(pts[:, 1:] - [0.0, 0.1]).max() < 3e-3 and pts[-1, 0] == pytest.approx(0.6, abs=2e-3)
    finally:
        scene.close()


def test_rrtconnect_finds_a_path_around_an_obstacle(wall):
    scene, a, b = wall
    check = scene.valid
    assert not segment_valid(scene, a, b, check)  # the straight joint line crosses the wall
    r = plan_free(scene, a, b, budget_s=5.0, seed=0)
    assert r.status == "ok" and r.ok
    assert np.allclose(r.path[0], a) and np.allclose(r.path[-1], b)
    for q0, q1 in zip(r.path[:-1], r.path[1:]):
        assert segment_valid(scene, q0, q1, check)


def test_motion_planning_timeout_is_reported(wall):
    scene, a, b = wall
    r = plan_free(scene, a, b, budget_s=1e-4, seed=0)
    assert not r.ok and r.status == "timeout"


def test_rrtconnect_check_budget_is_deterministic_and_bounded(wall):
    scene, a, b = wall
    one = plan_free(scene, a, b, budget_s=30.0, seed=3, max_checks=20000)
    two = plan_free(scene, a, b, budget_s=30.0, seed=3, max_checks=20000)
    assert one.ok and two.ok and one.checks == two.checks  # the same seed, the same search, whatever the clock says
    assert len(one.path) == len(two.path) and all(np.allclose(x, y) for x, y in zip(one.path, two.path))
    short = plan_free(scene, a, b, budget_s=30.0, seed=3, max_checks=40)
    assert not short.ok and short.status == "no_path"  # the check budget, not the clock, ended it
    assert short.checks < 40 + 200  # an RRT step may overrun the budget by one extension's checks


def test_linear_move_tracks_a_straight_line(wall):
    scene, a, _ = wall
    goal = tool_pose([0.55, -0.2, 0.05], [0, 0, -1], [1, 0, 0])
    r = plan_linear(scene, a, goal)
    assert r.ok
    pts = np.array([scene.kin.fk(q)[:3, 3] for q in r.path])
    assert np.abs(pts[:, :2] - [0.55, -0.2]).max() < 3e-3  # straight down
    assert pts[-1, 2] == pytest.approx(0.05, abs=2e-3)

