"""Tests of `tamp.motion.execute` (tamp/motion/execute.py)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import REPO_ROOT
from support.motion import world_with_arm


def _three_blocks_with_arm():
    """The table's three blocks with the arm: world, arm, reachability, block_1's index, the perceived geometry, its centre."""
    from tamp.perception.observation import perceive
    from tamp.scenefile import load_scene

    world, arm, reach = world_with_arm(load_scene(REPO_ROOT / "domains" / "table" / "scenes" / "three_blocks.yaml"))
    k = world.index("block_1")
    geometry = perceive(world).geometry()
    geometry.movable = world.movable
    return world, arm, reach, k, geometry, world.poses()[k, :3].copy()


def test_the_arm_carries_a_grasped_object_where_the_motion_plan_puts_it(monkeypatch):
    """The grasp constraint keeps the object where it was in the hand: at the pre-place pose the object hangs
    10 cm above its planned release point, and after release it rests where the plan put it."""
    from tamp.skills.registry import get_skill

    world, arm, reach, k, geometry, start = _three_blocks_with_arm()
    try:
        theta = np.array([start[0] - 0.05, start[1] - 0.12, start[2] + 0.005, 0.0])
        verdict = reach.check(get_skill("pick_place"), geometry, k, theta, paths=True)
        assert verdict.ok, verdict
        body = world.segments[k].body_id
        seen, follow = {}, arm.follow

        def tracked(path, **kw):
            err = follow(path, **kw)
            seen[len(seen)] = world.poses()[k, :3].copy()
            return err

        monkeypatch.setattr(arm, "follow", tracked)
        assert arm.run(verdict, body)["ok"]
        names = [sg["to"] for sg in verdict.moves]
        hanging = seen[names.index("pre_place")]
        perceived_c = 0.5 * (geometry.lo[k] + geometry.hi[k])
        planned = theta[:3] + (start - perceived_c)  # the true centre goes where the perceived one is planned to go
        assert np.abs(hanging[:2] - planned[:2]).max() < 0.01
        assert hanging[2] == pytest.approx(planned[2] + 0.10, abs=0.01)
        world.settle()
        assert np.abs(world.poses()[k, :2] - planned[:2]).max() < 0.015
        assert world.poses()[k, 2] == pytest.approx(start[2], abs=0.01)  # back on the table top, upright
    finally:
        reach.close()
        world.close()


def test_a_finger_that_comes_down_on_the_object_holds_nothing_and_the_arm_backs_out(monkeypatch):
    """A grasp planned 3.5 cm off the block along both axes (a bad view): a finger comes down on its top. The way in
    stops there, the grasp fails, and the arm backs out the way it came, leaving the block upright where it stood
    (the retries moved along the closing axis are turned off: they find a way in, and a grasp that fails to squeeze)."""
    import tamp.motion.execute as execute
    from tamp.skills.registry import get_skill

    monkeypatch.setattr(execute, "TOUCH_RETRIES", 0)

    world, arm, reach, k, geometry, start = _three_blocks_with_arm()
    try:
        geometry.shift(k, np.array([0.035, 0.035, 0.0]))
        c = 0.5 * (geometry.lo[k] + geometry.hi[k])
        verdict = reach.check(get_skill("pick_place"), geometry, k, np.array([c[0] - 0.05, c[1] - 0.12, c[2] + 0.005, 0.0]), paths=True)
        assert verdict.ok, verdict
        run = arm.run(verdict, world.segments[k].body_id)
        assert not run["ok"] and run["reason"] == "grasp_failed" and run["blocked"]
        assert np.abs(arm.q() - arm.home).max() < 0.05
        world.settle()
        assert np.linalg.norm(world.poses()[k, :2] - start[:2]) < 0.03
        assert world.poses()[k, 2] == pytest.approx(start[2], abs=0.01)
    finally:
        reach.close()
        world.close()


def test_the_retries_of_a_blocked_grasp_halve_their_step_when_the_other_finger_touches(monkeypatch):
    """A way in stopped each time (forced here): the hand moves 1 cm towards the touching finger while the same finger
    touches, and each time the touching side changes the step halves; after the last retry the grasp is blocked."""
    import tamp.motion.execute as execute
    from tamp.skills.registry import get_skill

    world, arm, reach, k, geometry, start = _three_blocks_with_arm()
    try:
        c = 0.5 * (geometry.lo[k] + geometry.hi[k])
        verdict = reach.check(get_skill("pick_place"), geometry, k, np.array([c[0] - 0.05, c[1] - 0.12, c[2] + 0.005, 0.0]), paths=True)
        assert verdict.ok, verdict
        sides = iter([1.0, 1.0, -1.0, 1.0, 1.0, -1.0])
        shifts = []

        def stopped(path, speed=None, stop=None):
            arm.stopped = stop is not None  # every guarded way in meets the object
            return 0.0

        monkeypatch.setattr(arm, "follow", stopped)
        monkeypatch.setattr(arm, "_touch_side", lambda body: next(sides))
        monkeypatch.setattr(arm, "_shifted", lambda path, d: (shifts.append(d), path)[1])
        run = arm.run(verdict, world.segments[k].body_id)
        assert not run["ok"] and run["blocked"]
        assert len(shifts) == execute.TOUCH_RETRIES == 6
        axis = arm._closing_axis()
        signed = [float(np.dot(d, axis)) for d in shifts]
        assert signed == pytest.approx([0.01, 0.01, -0.005, 0.0025, 0.0025, -0.00125], abs=1e-4)
    finally:
        reach.close()
        world.close()


def test_a_finger_on_the_objects_edge_moves_the_hand_over_and_the_grasp_holds(monkeypatch):
    """Planned 1.6 cm off the block along both axes, the near finger comes down on the block's edge: the hand backs up,
    moves 1 cm to that finger's side, comes in again and holds the block, which ends near its planned release."""
    from tamp.skills.registry import get_skill

    world, arm, reach, k, geometry, start = _three_blocks_with_arm()
    try:
        geometry.shift(k, np.array([0.016, 0.016, 0.0]))
        c = 0.5 * (geometry.lo[k] + geometry.hi[k])
        theta = np.array([c[0] - 0.05, c[1] - 0.12, c[2] + 0.005, 0.0])
        verdict = reach.check(get_skill("pick_place"), geometry, k, theta, paths=True)
        assert verdict.ok, verdict
        moves, shift = [], arm._shifted

        def counted(path, d):
            out = shift(path, d)
            moves.append(out is not None)
            return out

        monkeypatch.setattr(arm, "_shifted", counted)
        run = arm.run(verdict, world.segments[k].body_id)
        assert run["ok"] and any(moves)
        world.settle()
        assert np.linalg.norm(world.poses()[k, :2] - (start[:2] + [-0.05, -0.12])) < 0.03
    finally:
        reach.close()
        world.close()

