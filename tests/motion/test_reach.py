"""Tests of `tamp.motion.reach` (tamp/motion/reach.py)."""

from __future__ import annotations

import numpy as np
import pytest

from support.motion import block_geometry
from tamp.motion.panda import RobotBase
from tamp.motion.paths import segment_valid
from tamp.motion.reach import MotionContext, Reachability
from tamp.perception.observation import Geometry


def test_the_wide_prefilter_measures_to_the_hand_flange_behind_the_reach_points():
    """Through a shelf's open side the flange stands 10.5 cm out from the fingertips: a reach point 5 cm beyond the
    sphere passes the wide test and not the narrow one; one 15 cm beyond passes neither. The wide test lets through
    everything the narrow one does."""
    from tamp.motion.panda import REACH, TOOL_OFFSET
    from tamp.motion.reach import REACH_MARGIN

    base = RobotBase((0.0, 0.0, 0.0))
    reach = Reachability(base, MotionContext("front", front=(-1.0, 0.0), front_plane=(0.4, 0.0)))
    try:
        r = REACH - REACH_MARGIN
        sh = base.shoulder()
        pts = np.stack([sh + [r + 0.05, 0.0, 0.0], sh + [r + 0.15, 0.0, 0.0], sh + [0.3, 0.0, -0.2]])  # (3, 3)
        assert reach.reach_distance(pts)[:2] == pytest.approx([r + 0.05, r + 0.15])
        assert reach.reach_distance(pts, wide=True)[:2] == pytest.approx([r + 0.05 - TOOL_OFFSET, r + 0.15 - TOOL_OFFSET])
        assert np.all(reach.reach_distance(pts, wide=True) <= reach.reach_distance(pts))
        near, far, low = (np.concatenate([p, [0.0]])[None] for p in pts)  # a pick's (x, y, z, yaw) goals there
        from tamp.skills.registry import get_skill

        pp = get_skill("pick_place")
        g = block_geometry(0.45, 0.0, size=(0.05, 0.05, 0.05))
        narrow = [bool(reach.prefilter(pp, g, 1, th)[0]) for th in (near, far, low)]
        wide = [bool(reach.prefilter(pp, g, 1, th, wide=True)[0]) for th in (near, far, low)]
        assert narrow == [False, False, True] and wide == [True, False, True]
        v = reach.explain_prefilter(pp, g, 1, far[0], wide=True)
        assert v.failed_pose == "goal" and "hand flange" in v.reason
    finally:
        reach.close()


def test_reachability_accepts_a_near_candidate_and_rejects_a_far_one():
    from tamp.skills.registry import get_skill

    pp = get_skill("pick_place")
    reach = Reachability(RobotBase((0.0, 0.0, 0.3)), MotionContext("top"))
    try:
        g = block_geometry(0.5, 0.0)
        near = np.array([0.45, 0.2, 0.431, 0.0])
        v = reach.check(pp, g, 1, near, paths=True)
        assert v.ok and v.stage == "ok", v
        assert [s["to"] for s in v.moves] == ["pre_grasp", "grasp", "lift", "pre_place", "place", "retreat", "home"]
        assert v.reached == v.poses == 6  # every key pose passed
        # the way home avoids the block where the release left it (it used to ignore the object just put down)
        placed = reach.scene.box_pose[1][:3, 3]
        assert placed[:2] == pytest.approx(near[:2], abs=0.01) and placed[2] == pytest.approx(near[2], abs=0.01)
        home = [seg for seg in v.moves if seg["to"] == "home"][0]["path"]
        assert all(segment_valid(reach.scene, a, b, reach.scene.valid) for a, b in zip(home[:-1], home[1:]))
        far = np.array([1.45, 0.0, 0.431, 0.0])  # 1.4 m from the shoulder
        v = reach.check(pp, g, 1, far, paths=False)
        assert not v.ok and v.stage == "ik" and v.failed_pose in ("pre_place", "place")
        assert v.reached == ["pre_grasp", "grasp", "lift", "pre_place", "place", "retreat"].index(v.failed_pose) and v.poses == 6
        assert v.position is not None and v.position[0] > 1.3
        assert not reach.prefilter(pp, g, 1, far[None])[0] and reach.prefilter(pp, g, 1, near[None])[0]
        # too wide for the fingers: said before any IK
        wide = block_geometry(0.5, 0.0, size=(0.09, 0.09, 0.05))
        v = reach.check(pp, wide, 1, near, paths=False)
        assert not v.ok and "exceeds" in v.reason
        # ... and already in the prefilter, so CEM spends no elites on it, with the same reason when explained
        assert not reach.prefilter(pp, wide, 1, near[None])[0]
        v = reach.explain_prefilter(pp, wide, 1, near)
        assert v.stage == "prefilter" and v.failed_pose == "grasp" and "exceeds" in v.reason
    finally:
        reach.close()


def test_alternatives_whose_hand_meets_the_scene_no_further_than_the_best_failure_get_no_ik(monkeypatch):
    """A block boxed in by four neighbours: every way to hold it puts a finger into one of them at the grasp. After the
    first alternative has failed there, the others (whose hands meet the neighbours at the same pose) are not solved,
    and the verdict is the one checking them all gives."""
    from tamp.skills.registry import get_skill

    pp = get_skill("pick_place")
    s = 0.05
    lo = [[0.2, -0.4, 0.37], [0.475, -0.025, 0.4]]
    hi = [[0.8, 0.4, 0.4], [0.525, 0.025, 0.46]]
    for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):  # 3 cm blocks 1.5 cm from each face, 2 cm taller than the block
        c = np.array([0.5, 0.0]) + (s / 2 + 0.015 + 0.015) * np.array([dx, dy])
        half = np.where(np.array([dx, dy]) != 0, 0.015, 0.06)
        lo.append([*(c - half), 0.4])
        hi.append([*(c + half), 0.48])
    g = Geometry(["table", "block", "n1", "n2", "n3", "n4"], np.array(lo), np.array(hi), movable=np.array([False] + [True] * 5))
    theta = np.array([0.45, 0.25, 0.431, 0.0])

    def run(skip):
        reach = Reachability(RobotBase((0.0, 0.0, 0.3)), MotionContext("top"), seed=0)
        calls = []
        solve = reach.scene.solve
        monkeypatch.setattr(reach.scene, "solve", lambda pose, *a, **k: calls.append(1) or solve(pose, *a, **k))
        if not skip:
            monkeypatch.setattr(reach, "_hand_stop", lambda *a: None)
        try:
            return reach.check(pp, g, 1, theta, paths=False), len(calls), len(pp.key_poses(g, 1, theta, reach.context))
        finally:
            reach.close()

    v_all, n_all, alts = run(skip=False)
    v, n = run(skip=True)[:2]
    assert alts >= 2 and not v_all.ok and v_all.failed_pose == "grasp" and v_all.blocking
    assert (v.ok, v.stage, v.failed_pose, v.reason, v.reached) == (v_all.ok, v_all.stage, v_all.failed_pose, v_all.reason, v_all.reached)
    assert n_all == 2 * alts and n == 2  # pre-grasp and grasp of each alternative, against the first one's only


def test_the_motion_context_knows_the_shelfs_boards_from_the_scene():
    """Each board of a scene's shelf, at its underside, its outline over every object on the shelf; a table scene has none."""
    from tamp.geometry import inside_depth
    from tamp.world.sampling import BOARD_THICKNESS, sample_shelf_scene, sample_table_scene

    spec = sample_shelf_scene(np.random.default_rng(3))
    ctx = MotionContext.from_spec(spec)
    tops = spec.meta["board_tops"]
    assert [z for _, z in ctx.boards] == pytest.approx([t - BOARD_THICKNESS for t in tops])
    for b in (b for b in spec.bodies if b.movable):
        assert all(inside_depth(np.array([b.position[:2]]), np.array(outline))[0] > 0.0 for outline, _ in ctx.boards)
    assert MotionContext.from_spec(sample_table_scene(np.random.default_rng(3))).boards == ()

