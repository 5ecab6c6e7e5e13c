"""The arm: Pinocchio IK, pybullet collisions, OMPL paths, skill reachability and closed-loop execution."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import tamp_exe
from tamp.motion.collision import CollisionScene
from tamp.motion.panda import READY, PandaKinematics, RobotBase, tool_pose
from tamp.motion.paths import plan_free, plan_linear, segment_valid
from tamp.motion.reach import MotionContext, Reachability
from tamp.perception.observation import Geometry

ROOT = Path(__file__).resolve().parent.parent
SHELF = ROOT / "domains" / "shelf"


def tamp(*args, **kw):
    return subprocess.run(tamp_exe() + [str(a) for a in args], capture_output=True, text=True, timeout=600, **kw)


@pytest.fixture(scope="module")
def wall():
    """An arm at the origin and a 2 cm wall standing between two tool poses just in front of it."""
    scene = CollisionScene(RobotBase())
    scene.set_boxes(np.array([[0.3, -0.05, 0.0]]), np.array([[0.8, 0.02, 0.45]]), [0])
    rng = np.random.default_rng(0)
    a, why_a = scene.solve(tool_pose([0.55, -0.2, 0.15], [0, 0, -1], [1, 0, 0]), [READY], rng)
    b, why_b = scene.solve(tool_pose([0.55, 0.2, 0.15], [0, 0, -1], [1, 0, 0]), [READY], rng)
    assert a is not None and b is not None, (why_a, why_b)
    yield scene, a, b
    scene.close()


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


def _elbow(scene: CollisionScene, q: np.ndarray) -> np.ndarray:
    """World position of link4's frame (the elbow) at ``q``."""
    import pybullet as pb

    scene.set_q(q)
    return np.array(pb.getLinkState(scene.robot, 3, physicsClientId=scene.client)[0])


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
        swing = max(float(np.linalg.norm(_elbow(scene, x) - _elbow(scene, q))) for x in walk)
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
        c = _elbow(scene, q) + [0.0, 0.0, 0.06]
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
        limit = min(float(_elbow(scene, x)[1]) for x in free.path) - 0.005  # the elbow's world y
        monkeypatch.setattr(scene, "valid", lambda q, *a, **k: float(_elbow(scene, q)[1]) < limit)
        monkeypatch.setattr(paths, "SWING_STEPS", 0)
        assert not plan_linear(scene, q0, goal).ok
        monkeypatch.setattr(paths, "SWING_STEPS", 6)
        r = plan_linear(scene, q0, goal)
        assert r.ok
        assert all(float(_elbow(scene, x)[1]) < limit for x in r.path[1:])
        assert max(float(np.abs(b - a).max()) for a, b in zip(r.path[:-1], r.path[1:])) <= paths.MAX_JUMP
        pts = np.array([scene.kin.fk(x)[:3, 3] for x in r.path])
        assert np.abs(pts[:, 1:] - [0.0, 0.1]).max() < 3e-3 and pts[-1, 0] == pytest.approx(0.6, abs=2e-3)
    finally:
        scene.close()


def test_ik_fails_out_of_reach():
    kin = PandaKinematics()
    r = kin.ik(tool_pose([1.6, 0.0, 0.3], [0, 0, -1], [0, 1, 0]), rng=np.random.default_rng(0))
    assert not r.ok and r.position_error > 0.5


def test_collision_scene_sees_self_collision_and_obstacles(wall):
    scene, a, b = wall
    assert scene.valid(READY)
    folded = np.array([0.0, 1.8, 0.0, -3.0, 0.0, 0.5, 0.0])
    assert not scene.valid(folded) and "self" in scene.collisions(folded)
    mid = 0.5 * (a + b)
    assert not scene.valid(mid) and "segment 0" in scene.collisions(mid)
    assert scene.valid(mid, ignore={0}) or "self" in scene.collisions(mid)


def test_only_the_fingers_may_touch_the_target_before_it_moves():
    """A grasp or a push start may put the fingers against the target, never the hand or the wrist inside it."""
    scene = CollisionScene(RobotBase())
    try:
        scene.set_boxes(np.array([[0.45, -0.03, 0.0]]), np.array([[0.55, 0.03, 0.10]]), [0])  # a 10 x 6 x 10 cm block
        rng = np.random.default_rng(0)
        fingers_in, why = scene.solve(tool_pose([0.5, 0.0, 0.08], [0, 0, -1], [0, 1, 0]), [READY], rng, ignore={0}, fingers_only=True)
        assert fingers_in is not None, why  # fingertips 2 cm into the block's top, the hand above it
        hand_in = tool_pose([0.5, 0.0, 0.03], [0, 0, -1], [0, 1, 0])  # the hand itself 2 cm into the block
        q, why = scene.solve(hand_in, [READY], rng, ignore={0})
        assert q is not None, why  # the old rule: anything may touch an ignored box
        assert not scene.valid(q, ignore={0}, fingers_only=True)
        q2, why2 = scene.solve(hand_in, [READY], rng, ignore={0}, fingers_only=True)
        assert q2 is None and why2.startswith("collision")
    finally:
        scene.close()


def test_the_hand_probe_finds_what_the_arms_hand_touches(wall):
    """``hand_hits`` (a pose's hand checked without IK) names exactly what the hand links of any arm configuration
    reaching that pose touch, and turns such a pose down before IK."""
    import pybullet as p

    from tamp.motion.collision import CLEARANCE

    scene, _, _ = wall
    rng = np.random.default_rng(3)
    hits = 0
    for _ in range(400):
        q = rng.uniform(scene.kin.lower, scene.kin.upper)
        scene.set_q(q)
        p.performCollisionDetection(physicsClientId=scene.client)
        arm = {"segment 0" if pt[2] == scene.boxes[0] else "floor" if pt[2] == scene.floor else "fixture"
               for pt in p.getContactPoints(bodyA=scene.robot, physicsClientId=scene.client)
               if pt[3] in scene.hand_links and pt[8] < CLEARANCE and pt[2] != scene.robot}
        assert set(scene.hand_hits(scene.kin.fk(q))) == arm, q
        hits += bool(arm)
    assert hits >= 20  # the draw puts the hand into the wall or the floor often enough to test something
    inside = tool_pose([0.55, 0.0, 0.2], [0, 0, -1], [1, 0, 0])  # the hand inside the wall
    assert scene.hand_hits(inside) == ["segment 0"] and scene.hand_hits(inside, ignore={0}) == []
    q, why = scene.solve(inside, [READY], rng)
    assert q is None and why == "collision: segment 0"
    assert scene.valid(READY)  # the probe is parked again, out of the arm's checks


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


def _block_geometry(x: float, y: float, size=(0.05, 0.05, 0.06)) -> Geometry:
    """A table top (0.6 x 0.8 m, top at 0.4 m) and one block on it, as perceived boxes."""
    s = np.asarray(size)
    lo = np.array([[0.2, -0.4, 0.37], [x - s[0] / 2, y - s[1] / 2, 0.4]])
    hi = np.array([[0.8, 0.4, 0.4], [x + s[0] / 2, y + s[1] / 2, 0.4 + s[2]]])
    return Geometry(["table", "block"], lo, hi, movable=np.array([False, True]))


def test_a_push_falls_back_to_the_same_stroke_started_further_back():
    from tamp.skills.push import HAND_STEP_BACK
    from tamp.skills.registry import get_skill

    push = get_skill("push")
    ctx = MotionContext("front", front=(-1.0, 0.0), front_plane=(0.5, 0.0))  # the open side faces -x: the hand points +x
    geo = _block_geometry(0.65, 0.0, size=(0.12, 0.05, 0.08))
    for direction in (np.pi / 2, 0.0):  # across the shelf, straight in
        alts = push.key_poses(geo, 1, np.array([0.5, 0.0, direction, 0.1]), ctx)
        alts = [a for a in alts if abs(dict((w.name, w.pose) for w in a)["push_start"][2, 1]) < 1e-9]  # the flat hand
        # per way of pointing the flat hand: the model's stroke, then the same started further back; each either way up
        assert len(alts) % 4 == 0
        start = [dict((w.name, w.pose[:3, 3]) for w in alt)["push_start"] for alt in alts]
        end = [dict((w.name, w.pose[:3, 3]) for w in alt)["push_end"] for alt in alts]
        u = np.array([np.cos(direction), np.sin(direction), 0.0])
        assert start[2] == pytest.approx(start[0] - HAND_STEP_BACK * u) and end[2] == pytest.approx(end[0])
        assert start[0][2] == pytest.approx(0.4 + 0.05)  # in a shelf the contact is at least 5 cm above the bottom


def test_a_sideways_push_in_a_shelf_leads_with_the_fingertips():
    """Pointing straight in, a sideways push would put half the 20 cm hand inside the target; the hand turns towards the push."""
    from tamp.skills.push import FRONT_POKE_MAX
    from tamp.skills.registry import get_skill

    push = get_skill("push")
    ctx = MotionContext("front", front=(-1.0, 0.0), front_plane=(0.5, 0.0))  # straight in is +x
    geo = _block_geometry(0.65, 0.0, size=(0.12, 0.05, 0.08))
    alts = push.key_poses(geo, 1, np.array([0.5, 0.0, np.pi / 2, 0.1]), ctx)  # push towards +y
    aims = [dict((w.name, w.pose) for w in alt)["push_start"][:3, 2] for alt in alts]
    heads = sorted({round(float(np.degrees(np.arctan2(a[1], a[0]))), 1) for a in aims}, reverse=True)
    assert heads == pytest.approx([np.degrees(FRONT_POKE_MAX), np.degrees(FRONT_POKE_MAX) / 2, 0.0])  # the first turned the most
    level = [abs(dict((w.name, w.pose) for w in alt)["push_start"][2, 1]) < 1e-9 for alt in alts]  # fingers side by side
    flat = [alt for alt, a, lv in zip(alts, aims, level) if abs(a[2]) < 1e-9 and lv]  # the hand flat and horizontal
    assert all(abs(a[2]) < 1e-9 and lv for a, lv in zip(aims[: len(flat)], level))  # first; tilted, then upright, follow
    alts = flat
    # the hand's far edge (10 cm from the fingertips across the approach, the hand's body from 4.5 cm behind them)
    # crosses the target's face (y = -0.025) pointing straight in, and stays behind it turned towards the push
    def edge_y(alt):
        t = dict((w.name, w.pose) for w in alt)["push_start"]
        return max(float((t[:3, 3] + s * 0.10 * t[:3, 1] - 0.045 * t[:3, 2])[1]) for s in (1.0, -1.0))

    assert edge_y(alts[0]) < -0.025 < edge_y(alts[-1])


def test_a_shelf_push_may_leave_diagonally_but_not_straight_out():
    """The prefilter's rule turns down a push within 37 deg of straight out of the shelf (the fingers would have to
    get behind the object through it) and keeps a diagonal one, which the arm reaches as often as a sideways push."""
    from tamp.skills.registry import get_skill

    push = get_skill("push")
    ctx = MotionContext("front", front=(-1.0, 0.0), front_plane=(0.5, 0.0))  # out of the shelf is -x
    geo = _block_geometry(0.65, 0.0)
    out = np.pi  # straight out
    dirs = np.array([out, out + np.deg2rad(30), out + np.deg2rad(50), np.pi / 2, 0.0])
    theta = np.stack([np.full(5, 0.5), np.zeros(5), dirs, np.full(5, 0.1)], axis=1)
    assert push.feasible(geo, 1, theta, ctx).tolist() == [False, False, True, True, True]
    assert push.feasible(geo, 1, theta, MotionContext("top")).all()  # on a table any direction


def test_a_push_whose_way_in_would_cross_the_target_comes_down_onto_its_start_from_above():
    """A diagonal push outwards starts behind the block: straight in from the front plane, the fingers would plough
    through it (as carried out, they pushed a block 4 cm deeper instead of out). No way in passes through the block
    (grown by the fingers' 1 cm): those that would come down onto the start from above instead."""
    from tamp.skills.push import FROM_ABOVE
    from tamp.skills.registry import get_skill

    push = get_skill("push")
    ctx = MotionContext("front", front=(-1.0, 0.0), front_plane=(0.5, 0.0))  # out of the shelf is -x
    geo = _block_geometry(0.65, 0.0, size=(0.05, 0.12, 0.06))  # x 0.625-0.675, y -0.06-0.06, top at 0.46 m
    lo, hi = geo.lo[1] - 0.01, geo.hi[1] + 0.01

    def through(a, b):  # the tool point's straight way from a to b enters the grown block
        pts = a + np.linspace(0.0, 1.0, 200)[:, None] * (b - a)
        return bool(np.all((pts > lo) & (pts < hi), axis=1).any())

    for direction, from_above in ((np.deg2rad(140.0), True), (0.0, False)):  # diagonally out; straight in
        above = 0
        for alt in push.key_poses(geo, 1, np.array([0.5, 0.0, direction, 0.1]), ctx):
            p = dict((w.name, w.pose[:3, 3]) for w in alt)
            assert not through(p["pre_push"], p["push_start"])
            if p["pre_push"][0] > 0.5:  # not from outside the front plane: straight above the start
                assert p["pre_push"][:2] == pytest.approx(p["push_start"][:2]) and p["pre_push"][2] == pytest.approx(0.46 + FROM_ABOVE)
                above += 1
        assert (above > 0) == from_above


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
        g = _block_geometry(0.45, 0.0, size=(0.05, 0.05, 0.05))
        narrow = [bool(reach.prefilter(pp, g, 1, th)[0]) for th in (near, far, low)]
        wide = [bool(reach.prefilter(pp, g, 1, th, wide=True)[0]) for th in (near, far, low)]
        assert narrow == [False, False, True] and wide == [True, False, True]
        v = reach.explain_prefilter(pp, g, 1, far[0], wide=True)
        assert v.failed_pose == "goal" and "hand flange" in v.reason
    finally:
        reach.close()


def test_a_push_of_a_low_object_in_a_shelf_tilts_the_hand_over_the_board():
    """A flat hand pushing a 3 cm block puts the wrist into the board the block stands on; tilted down, it clears it."""
    from tamp.skills._shelf import FRONT_PITCH
    from tamp.skills.registry import get_skill

    push = get_skill("push")
    ctx = MotionContext("front", front=(-1.0, 0.0), front_plane=(0.5, 0.0))  # straight in is +x
    geo = Geometry(["board", "block"], np.array([[0.5, -0.3, 0.38], [0.60, -0.03, 0.40]]),
                   np.array([[0.9, 0.3, 0.40], [0.66, 0.03, 0.43]]), movable=np.array([False, True]))
    theta = np.array([0.5, 0.0, 0.0, 0.1])  # straight in, 10 cm
    alts = push.key_poses(geo, 1, theta, ctx)
    starts = [dict((w.name, w.pose) for w in alt)["push_start"] for alt in alts]
    starts = [t for t in starts if abs(t[2, 1]) < 1e-9]  # the hand flat (the upright hand follows: see below)
    tilt = [float(np.arcsin(-t[2, 2])) for t in starts]  # how far the approach points down
    assert tilt[0] == pytest.approx(0.0) and tilt[-1] == pytest.approx(FRONT_PITCH)  # flat first, tilted as the fallback
    reach = Reachability(RobotBase(), ctx)
    try:
        reach.scene.set_geometry(geo)
        flat_hits = [reach.scene.hand_hits(t, ignore={1}, fingers_only=True) for t, a in zip(starts, tilt) if a == 0.0]
        tilted_hits = [reach.scene.hand_hits(t, ignore={1}, fingers_only=True) for t, a in zip(starts, tilt) if a > 0.0]
        assert ["segment 0"] in flat_hits and not any(tilted_hits)  # the board, under the flat hand's wrist
        v = reach.check(push, geo, 1, theta, paths=True)
        assert v.ok, v
    finally:
        reach.close()


def test_a_sideways_push_beside_a_panel_under_a_board_is_reached_with_the_hand_upright():
    """9 cm between a block and a side panel, a board 28 cm above: the flat hand (20 cm across) meets the panel at the
    push's start however it points; upright (6 cm across), the hand fits, and the whole motion is found."""
    from tamp.skills.push import UPRIGHT_TILTS
    from tamp.skills.registry import get_skill

    push = get_skill("push")
    ctx = MotionContext("front", front=(-1.0, 0.0), front_plane=(0.5, 0.0))  # straight in is +x
    lo = np.array([[0.5, -0.4, 0.38], [0.5, -0.4, 0.68], [0.5, -0.17, 0.40], [0.62, -0.06, 0.40]])
    hi = np.array([[0.9, 0.3, 0.40], [0.9, 0.3, 0.70], [0.9, -0.15, 0.68], [0.68, 0.0, 0.48]])
    geo = Geometry(["board", "board_above", "panel", "block"], lo, hi, movable=np.array([False, False, False, True]))
    theta = np.array([0.5, 0.0, np.pi / 2, 0.08])  # 8 cm towards +y, away from the panel
    alts = push.key_poses(geo, 3, theta, ctx)
    starts = [dict((w.name, w.pose) for w in alt)["push_start"] for alt in alts]
    upright = [abs(t[2, 1]) > 1e-6 for t in starts]  # the closing axis out of the horizontal
    # each level pointing (two strokes, two ways round, flat and tilted 25 deg: 8 each) once upright at each tilt
    assert sum(upright) == len(UPRIGHT_TILTS) * (len(alts) - sum(upright)) // 8
    assert not any(upright[: upright.index(True)]) and all(upright[upright.index(True):])  # after every flat one
    reach = Reachability(RobotBase(), ctx)
    try:
        reach.scene.set_geometry(geo)
        hits = [bool(reach.scene.hand_hits(t, ignore={3}, fingers_only=True)) for t in starts]
        assert all(h for h, u in zip(hits, upright) if not u) and not all(h for h, u in zip(hits, upright) if u)
        v = reach.check(push, geo, 3, theta, paths=True)
        assert v.ok, v
        q = dict((s["to"], s["path"][-1]) for s in v.segments)["push_start"]
        assert abs(reach.scene.kin.fk(np.asarray(q))[2, 1]) > 0.5  # carried out with the fingers one above the other
    finally:
        reach.close()


def test_reachability_accepts_a_near_candidate_and_rejects_a_far_one():
    from tamp.skills.registry import get_skill

    pp = get_skill("pick_place")
    reach = Reachability(RobotBase((0.0, 0.0, 0.3)), MotionContext("top"))
    try:
        g = _block_geometry(0.5, 0.0)
        near = np.array([0.45, 0.2, 0.431, 0.0])
        v = reach.check(pp, g, 1, near, paths=True)
        assert v.ok and v.stage == "ok", v
        assert [s["to"] for s in v.segments] == ["pre_grasp", "grasp", "lift", "pre_place", "place", "retreat", "home"]
        assert v.reached == v.poses == 6  # every key pose passed
        # the way home avoids the block where the release left it (it used to ignore the object just put down)
        placed = reach.scene.box_pose[1][:3, 3]
        assert placed[:2] == pytest.approx(near[:2], abs=0.01) and placed[2] == pytest.approx(near[2], abs=0.01)
        home = [seg for seg in v.segments if seg["to"] == "home"][0]["path"]
        assert all(segment_valid(reach.scene, a, b, reach.scene.valid) for a, b in zip(home[:-1], home[1:]))
        far = np.array([1.45, 0.0, 0.431, 0.0])  # 1.4 m from the shoulder
        v = reach.check(pp, g, 1, far, paths=False)
        assert not v.ok and v.stage == "ik" and v.failed_pose in ("pre_place", "place")
        assert v.reached == ["pre_grasp", "grasp", "lift", "pre_place", "place", "retreat"].index(v.failed_pose) and v.poses == 6
        assert v.position is not None and v.position[0] > 1.3
        assert not reach.prefilter(pp, g, 1, far[None])[0] and reach.prefilter(pp, g, 1, near[None])[0]
        # too wide for the fingers: said before any IK
        wide = _block_geometry(0.5, 0.0, size=(0.09, 0.09, 0.05))
        v = reach.check(pp, wide, 1, near, paths=False)
        assert not v.ok and "exceeds" in v.reason
        # ... and already in the prefilter, so CEM spends no elites on it, with the same reason when explained
        assert not reach.prefilter(pp, wide, 1, near[None])[0]
        v = reach.explain_prefilter(pp, wide, 1, near)
        assert v.stage == "prefilter" and v.failed_pose == "grasp" and "exceeds" in v.reason
    finally:
        reach.close()


def test_the_widest_graspable_side_leaves_room_between_the_open_finger_pads():
    """MAX_GRASP_WIDTH against the URDF: the open fingers' collision shapes stand more than 5 mm wider apart, so a
    side the camera reads a few millimetres short still passes between them; a 7.4 cm block is not grasped."""
    import pybullet as p

    from tamp.motion.panda import FINGER_JOINTS, FINGER_OPEN, MAX_GRASP_WIDTH, urdf_path
    from tamp.skills.registry import get_skill

    c = p.connect(p.DIRECT)
    try:
        robot = p.loadURDF(urdf_path(), useFixedBase=True, physicsClientId=c)
        idx = {p.getJointInfo(robot, j, physicsClientId=c)[1].decode(): j for j in range(p.getNumJoints(robot, physicsClientId=c))}
        for n in FINGER_JOINTS:
            p.resetJointState(robot, idx[n], FINGER_OPEN, physicsClientId=c)
        a, b = (idx[n] for n in FINGER_JOINTS)
        gap = min(pt[8] for pt in p.getClosestPoints(robot, robot, 0.2, linkIndexA=a, linkIndexB=b, physicsClientId=c))
    finally:
        p.disconnect(c)
    assert 0.07 < gap < 0.09 and gap - MAX_GRASP_WIDTH > 0.005
    reach = Reachability(RobotBase((0.0, 0.0, 0.3)), MotionContext("top"))
    try:
        square = _block_geometry(0.5, 0.0, size=(0.074, 0.074, 0.05))
        v = reach.check(get_skill("pick_place"), square, 1, np.array([0.5, 0.1, 0.431, 0.0]), paths=False)
        assert not v.ok and "exceeds" in v.reason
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


def test_cem_rejects_unreachable_candidates():
    """With a model that rewards moving the block far away, CEM with reachability returns only reachable steps."""
    from tamp.motion.reach import Verdict
    from tamp.search.cem import ReachConfig, _reachable_first, Candidate

    class FakeChecker:
        def check(self, skill, geometry, target, theta, paths=True, **_):
            return Verdict(theta[0] < 1.0, "ok" if theta[0] < 1.0 else "ik", "place", "ik", [float(theta[0]), 0.0, 0.0])

        def prefilter(self, skill, geometry, target, thetas, wide=False):
            return thetas[:, 0] < 1.0

    class Op:
        class skill:
            name = "pick_place"

    pool = [Candidate("pick_place", 1, np.array([x, 0.0, 0.4, 0.0]), x * 0.1, np.array([0.9])) for x in (1.4, 1.2, 0.6, 0.3)]
    cfg = ReachConfig(FakeChecker())
    out = _reachable_first(pool, [(Op, 1)], None, cfg)
    assert len(out) == 1 and out[0].theta[0] == pytest.approx(0.6) and out[0].reach.ok
    cfg = ReachConfig(FakeChecker())
    out = _reachable_first(pool[:2], [(Op, 1)], None, cfg)
    assert out == [] and cfg.failures and cfg.failures[0].theta[0] == pytest.approx(1.4)  # the best-scored one


def test_the_reach_walk_skips_near_copies_of_a_candidate_that_failed_ik():
    """CEM's converged elites are near-copies: after one fails IK the walk spends its checks on the others."""
    from tamp.motion.reach import Verdict
    from tamp.search.cem import Candidate, ReachConfig, _reachable_first
    from tamp.skills.registry import get_skill

    push = get_skill("push")
    checked = []

    class Checker:
        def check(self, skill, geometry, target, theta, paths=True, **_):
            checked.append(float(theta[2]))
            ok = theta[2] < 0.0
            return Verdict(ok, "ok" if ok else "ik", "" if ok else "push_start", "" if ok else "collision: fixture", [0.0, 0.0, 0.0])

    class Op:
        skill = push

    # five near-copies pushing at +2.0 rad (0.5 to 2 degrees apart), then a different push at -1.0 rad
    pool = [Candidate("push", 1, np.array([0.5, 0.0, 2.0 + 0.01 * k, 0.1]), -0.01 * k, np.array([0.9])) for k in range(5)]
    pool.append(Candidate("push", 1, np.array([0.5, 0.0, -1.0, 0.1]), -1.0, np.array([0.9])))
    out = _reachable_first(pool, [(Op, 1)], None, ReachConfig(Checker(), max_ik=2))
    assert len(out) == 1 and out[0].theta[2] == pytest.approx(-1.0)  # found with two IK checks
    assert checked[0] == pytest.approx(2.0) and checked.count(2.0) == 1 and len([x for x in checked if x > 0]) == 1
    checked.clear()
    assert _reachable_first(pool, [(Op, 1)], None, ReachConfig(Checker(), max_ik=2, near=0.0)) == []  # without it: spent on copies
    assert len(checked) == 2 and all(x > 0 for x in checked)


def test_closed_loop_plan_with_the_arm(tmp_path):
    """The shipped shelf checkpoint plans, the Panda executes, the step is verified and the goal holds."""
    out = tmp_path / "plan.json"
    rec = tmp_path / "rec"
    r = tamp("plan", SHELF / "problems" / "to_top_board.pddl", "--robot", "--json", out, "--record", rec, "--samples", "100", "--path-budget", "5")
    res = json.loads(out.read_text())
    assert r.returncode == 0, r.stdout + r.stderr
    assert res["status"] == "solved" and res["success"] is True and res["reachability_checked"] is True
    assert res["executed_steps"] >= 1 and res["replans"] >= 0
    assert all(st["reachability"]["ok"] for st in res["plan"])
    ex = res["execution"][-1]  # the step that finished the goal (an earlier one may have been replanned)
    assert ex["executed"] and ex["verified"] and ex["motion"]["ok"]
    assert len(res["execution"]) == res["executed_steps"] + sum(1 for e in res["execution"] if not e["executed"])
    assert set(ex["learned"]) == set(res["goal"]) and ex["reachability"]["ok"]
    assert (rec / "before.png").read_bytes()[:4] == b"\x89PNG" and (rec / "execution.gif").read_bytes()[:3] == b"GIF"
    assert "leaked" not in r.stdout + r.stderr


def test_a_step_is_verified_on_several_encodings_of_the_observation():
    """The closed loop's verification averages the classifier over resampled, jittered copies of the observed points."""
    from tamp.data.episode import GenerationConfig, episode_rng, reset_world
    from tamp.perception.observation import perceive
    from tamp.execution import observed_probabilities
    from tamp.planner import Planner
    from tamp.predicates import GroundAtom
    from tamp.predicates.grounding import Grounding
    from tamp.training.checkpoint import load_checkpoint

    world = reset_world(GenerationConfig(domain="shelf", carry_out_of_view=False), episode_rng(9100, 1, 0))
    try:
        per = perceive(world)
        planner = Planner(load_checkpoint("erdt-shelf")[0])
        grounding = Grounding(planner.model, world.names)
        movable = [n for n, m in zip(world.names, world.movable) if m]
        atoms = [GroundAtom(r, (a, b)) for r in ("left", "behind", "contact") for a in movable[:2] for b in movable[:3] if a != b]
        compiled = grounding.compile(atoms)
        one = observed_probabilities(planner, grounding, per, compiled, samples=1)
        assert one == pytest.approx(grounding.probabilities(planner.encode(per), compiled)[0].numpy())
        eight = observed_probabilities(planner, grounding, per, compiled, samples=8, seed=3)
        assert eight == pytest.approx(observed_probabilities(planner, grounding, per, compiled, samples=8, seed=3))  # seeded
        assert np.all((eight >= 0) & (eight <= 1)) and not np.allclose(eight, one)  # the copies differ from the observation
        assert np.abs(eight - one).max() < 0.5  # ... by sampling noise, not by seeing another scene
    finally:
        world.close()


def test_a_front_pick_leaves_the_release_along_the_fingers():
    """Out of a shelf the hand backs off along its own (level) approach at the release, turned with the object, so the
    fingers slide off the object instead of dragging it sideways; in at the grasp level too, tilted or not."""
    from tamp.skills.registry import get_skill

    pick = get_skill("pick_place")
    ctx = MotionContext("front", front=(-1.0, 0.0), front_plane=(0.5, 0.0))  # straight in is +x
    geo = Geometry(["board", "block"], np.array([[0.5, -0.3, 0.38], [0.62, -0.03, 0.40]]),
                   np.array([[0.9, 0.3, 0.40], [0.68, 0.03, 0.46]]), movable=np.array([False, True]))
    theta = np.array([0.65, 0.1, 0.431, 0.6])  # turned 0.6 rad at the release
    alts = pick.key_poses(geo, 1, theta, ctx)
    tilted = 0
    backs = []
    for alt in alts:
        w = {x.name: x.pose for x in alt}
        if "withdraw" not in w:
            continue  # a grasp from above
        for at, off in (("grasp", "pre_grasp"), ("place", "retreat")):
            a = w[at][:3, 2]
            level = np.array([a[0], a[1], 0.0]) / np.hypot(a[0], a[1])
            step = w[at][:3, 3] - w[off][:3, 3]
            back = float(step @ level)
            assert step == pytest.approx(back * level, abs=1e-9), (at, a)
            assert back == pytest.approx(0.08) or (at == "grasp" and back == pytest.approx(0.03)), (at, back)
            if at == "grasp":
                backs.append(back)
        tilted += w["grasp"][2, 2] < -0.1
    assert tilted > 0  # the tilted grasps are among them
    # the short pre-grasp back-off (for a slanted grasp whose long one meets a side panel) comes after every long one
    assert 0.03 in np.round(backs, 3) and backs == sorted(backs, reverse=True)


def _world_with_arm(spec):
    """The scene in simulation with the Panda where ``robot_base`` puts it, settled, and a reachability checker for it."""
    from tamp.motion.execute import PandaArm
    from tamp.motion.placement import robot_base
    from tamp.world.sim import World

    world = World(spec)
    base = robot_base(spec)
    arm = PandaArm(world, base)
    world.settle()
    return world, arm, Reachability(base, MotionContext.from_spec(spec), [b for b in spec.bodies if not b.movable], path_budget_s=30.0)


def _three_blocks_with_arm():
    """The table's three blocks with the arm: world, arm, reachability, block_1's index, the perceived geometry, its centre."""
    from tamp.perception.observation import perceive
    from tamp.scenefile import load_scene

    world, arm, reach = _world_with_arm(load_scene(ROOT / "domains" / "table" / "scenes" / "three_blocks.yaml"))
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
        names = [sg["to"] for sg in verdict.segments]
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


def _planned_to_top_board():
    """The shelf's to_top_board problem planned with the shipped checkpoint and the arm's reachability:
    (problem, planner, config, outcome, world, arm, reach); the caller closes ``reach`` and ``world``."""
    from tamp.perception.observation import perceive
    from tamp.planner import PlanConfig, Planner
    from tamp.pddl import read_problem
    from tamp.scenefile import load_scene
    from tamp.search.cem import CEMConfig
    from tamp.training.checkpoint import load_checkpoint, resolve_checkpoint

    problem = read_problem(SHELF / "problems" / "to_top_board.pddl")
    model, _ = load_checkpoint(resolve_checkpoint("erdt-shelf"))
    world, arm, reach = _world_with_arm(load_scene(problem.scene))
    try:
        planner = Planner(model)
        cfg = PlanConfig(cem=CEMConfig(samples=100))
        out = planner.plan(problem, perceive(world), cfg, reach)
        assert out.result.solved
    except BaseException:
        reach.close()
        world.close()
        raise
    return problem, planner, cfg, out, world, arm, reach


def test_closed_loop_replans_after_a_failed_step(monkeypatch):
    """A grasp that slips (forced here) is caught by verification and the planner replans from the new observation."""
    from tamp.execution import execute_with_robot

    problem, planner, cfg, out, world, arm, reach = _planned_to_top_board()
    try:
        real_run, calls = arm.run, []

        def flaky(verdict, body):
            calls.append(body)
            if len(calls) == 1:
                return {"ok": False, "reason": "grasp_failed", "tracking_error": 0.0}
            return real_run(verdict, body)

        monkeypatch.setattr(arm, "run", flaky)
        res = execute_with_robot(world, planner, problem, out, cfg, reach, arm, max_replans=2)
        assert res["replans"] >= 1 and res["replan_log"][0]["reason"].startswith("step 1")
        assert res["execution"][0]["verified"] is False and res["executed_steps"] >= 2
        assert res["success"] is True
    finally:
        reach.close()
        world.close()


def test_the_closed_loops_rule_after_a_step():
    from tamp.execution.closed_loop import after_step
    from tamp.predicates.thresholds import Thresholds

    t = Thresholds(holds=0.5, hold=0.8)
    p = np.array
    assert after_step(p([0.9, 0.85]), False, False, "grasp failed", 2, 1, t).action == "done"  # observed: nothing else matters
    d = after_step(p([0.9, 0.3]), False, True, "", 2, 1, t)
    assert (d.action, d.reason) == ("replan", "step 1 subgoal not verified")
    d = after_step(p([0.9, 0.3]), True, False, "grasp failed", 0, 3, t)
    assert (d.action, d.reason) == ("replan", "step 3 grasp failed")
    assert after_step(p([0.9, 0.3]), True, True, "", 1, 1, t).action == "continue"
    d = after_step(p([0.9, 0.7]), True, True, "", 0, 2, t)  # carried out, likely: stop rather than gamble it
    assert d.action == "stop" and "not all above 0.8" in d.reason
    d = after_step(p([0.9, 0.5]), True, True, "", 0, 2, t)  # a literal at the planning threshold: replan
    assert (d.action, d.reason) == ("replan", "plan carried out, goal not verified (a literal at or below 0.5)")
    assert after_step(p([0.7, 0.7]), True, True, "", 0, 1, Thresholds(holds=0.5, hold=0.6)).action == "done"


def test_after_a_carried_out_plan_the_loop_replans_only_when_a_goal_literal_is_observed_unlikely(monkeypatch):
    """The plan is carried out. With every goal literal observed above the planning threshold 0.5 but one below the
    hold threshold 0.8 (at 0.7), the goal is likely and the robot stops: no replan. With that literal at 0.3 it
    replans from the observation and runs the new step; the next observation (0.95) verifies the goal."""
    import dataclasses

    import tamp.execution.closed_loop as tp
    from tamp.execution import execute_with_robot

    problem, planner, cfg, out, world, arm, reach = _planned_to_top_board()
    try:
        assert len(out.result.steps) == 1

        def with_probs(probs):  # the outcome with its one step predicting these literal probabilities
            step = dataclasses.replace(out.result.steps[0], probs=np.asarray(probs, float))
            return dataclasses.replace(out, result=dataclasses.replace(out.result, steps=[step]))

        planned = with_probs([0.4] + [0.95] * (len(out.goal) - 1))  # the first literal not one the step expects to hold
        monkeypatch.setattr(arm, "run", lambda verdict, body: {"ok": True, "reason": "", "tracking_error": 0.0})
        monkeypatch.setattr(planner, "plan", lambda *a, **k: with_probs([0.95] * len(out.goal)))
        for first, ran in ((0.7, 1), (0.3, 2)):  # what the predicates observe after the first step; then 0.95
            seen = []
            monkeypatch.setattr(tp, "observed_probabilities", lambda *a, **k: (
                seen.append(1), np.r_[first, np.full(len(out.goal) - 1, 0.95)] if len(seen) == 1 else np.full(len(out.goal), 0.95))[1])
            res = execute_with_robot(world, planner, problem, planned, cfg, reach, arm, max_replans=2)
            assert res["executed_steps"] == ran and len(seen) == ran, (first, res["replan_log"])
            assert res["replans"] == ran - 1
            if ran == 2:
                assert "goal not verified" in res["replan_log"][0]["reason"]
    finally:
        reach.close()
        world.close()


def test_unreachable_goal_exits_2_naming_skill_and_pose(tmp_path):
    scene = tmp_path / "far.yaml"
    src = (SHELF / "scenes" / "two_boards.yaml").read_text()
    scene.write_text(src + "robot: {position: [-0.2, 0.0, 0.2], yaw: 0.0}\n")  # 0.95 m off: out of reach, within the slack
    out = tmp_path / "plan.json"
    r = tamp("plan", SHELF / "problems" / "to_top_board.pddl", "--scene", scene, "--json", out, "--samples", "60", "--max-depth", "1")
    assert r.returncode == 2, r.stdout + r.stderr
    res = json.loads(out.read_text())
    assert res["status"] == "unreachable"
    u = res["unreachable"]
    assert u["skill"] in ("pick_place", "push") and u["failed_pose"] and len(u["position"]) == 3
    assert "unreachable:" in r.stdout and u["failed_pose"] in r.stdout


def test_scene_file_robot_key(tmp_path):
    from tamp.scenefile import SceneFileError, load_scene

    p = tmp_path / "s.yaml"
    src = (SHELF / "scenes" / "two_boards.yaml").read_text()
    p.write_text(src + "robot: {position: [0.1, 0.2, 0.3], yaw: 0.5}\n")
    assert load_scene(p).robot == (0.1, 0.2, 0.3, 0.5)
    p.write_text(src + "robot: {position: [0.1, 0.2], yaw: 0.5}\n")
    with pytest.raises(SceneFileError, match="robot"):
        load_scene(p)


def test_bad_motion_flags_fail_with_one_line():
    for flags, word in ((["--path-budget", "0"], "--path-budget"), (["--robot", "--max-replans", "-1"], "--max-replans"),
                        (["--record", "x"], "--record"), (["--path-checks", "0"], "--path-checks"),
                        (["--hold-threshold", "1.5"], "--hold-threshold")):
        r = tamp("plan", SHELF / "problems" / "left.pddl", *flags)
        assert r.returncode == 1 and word in r.stderr, (flags, r.stdout, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1


def test_shelf_base_keeps_the_stowed_arm_out_of_the_cameras_way():
    """arm_occlusion sees an arm put on the line of sight to an object; robot_base picks a place that hides none."""
    from tamp.motion.panda import STOW
    from tamp.motion.placement import HIDDEN_FRACTION, arm_occlusion, robot_base
    from tamp.world.sampling import sample_scene

    spec = sample_scene("shelf", np.random.default_rng(11))
    k = next(i for i, b in enumerate(spec.bodies) if b.movable)
    obj = np.asarray(spec.bodies[k].position, float)
    eye = np.asarray(spec.camera.eye, float)
    on_line = obj + 0.5 * (eye - obj)  # halfway to the camera: the arm stands in the way
    z = on_line[2] - 0.4  # the links above the base cross the line of sight
    blocking = RobotBase((float(on_line[0]), float(on_line[1]), float(z)), 0.0)
    aside = RobotBase((float(obj[0]), float(obj[1]) + 5.0, float(z)), 0.0)
    hidden = arm_occlusion(spec, [blocking, aside], [STOW])
    assert hidden.shape == (2, len(spec.bodies))
    assert hidden[0, k] >= HIDDEN_FRACTION
    assert np.all(hidden[1] == 0.0)
    base = robot_base(spec)
    chosen = arm_occlusion(spec, [base], [np.asarray(base.home, float)])[0]
    movable = np.array([b.movable for b in spec.bodies])
    assert np.all(chosen[movable] < HIDDEN_FRACTION)


def test_a_pick_under_a_board_needs_a_grasp_through_the_open_side():
    """Under a shelf's board a pick cannot come from above: the rule turns down what only a top grasp could do."""
    from tamp.geometry import min_area_rect
    from tamp.skills.registry import get_skill

    pick = get_skill("pick_place")
    ctx = MotionContext("front", front=(-1.0, 0.0), front_plane=(0.5, 0.0))  # straight in is +x

    def shelf(size, board_above: bool) -> Geometry:
        s = np.asarray(size)
        lo = [[0.5, -0.3, 0.38], [0.65 - s[0] / 2, -s[1] / 2, 0.40]]
        hi = [[0.9, 0.3, 0.40], [0.65 + s[0] / 2, s[1] / 2, 0.40 + s[2]]]
        if board_above:  # 14 cm above the block's top
            lo.append([0.5, -0.3, 0.60])
            hi.append([0.9, 0.3, 0.62])
        names = ["board_0", "block", "board_1"][: len(lo)]
        return Geometry(names, np.array(lo), np.array(hi), movable=np.array([False, True, False][: len(lo)]))

    stay = np.array([[0.65, 0.0, 0.43, 0.0]])
    # 9 cm across the opening: the fingers cannot close across it from the front, only from above
    assert pick.feasible(shelf((0.05, 0.09, 0.06), board_above=False), 1, stay, ctx).all()
    under = shelf((0.05, 0.09, 0.06), board_above=True)
    assert not pick.feasible(under, 1, stay, ctx).any()
    assert "under a board" in pick.key_poses(under, 1, stay[0], ctx)
    # 6 cm across: a front grasp, which must still point into the shelf at the release
    narrow = shelf((0.05, 0.06, 0.06), board_above=True)
    h0 = min_area_rect(narrow.top_outline(1))[0]
    turned = np.array([[0.65, 0.0, 0.43, h0], [0.65, 0.0, 0.43, h0 + np.pi / 2]])
    assert pick.feasible(narrow, 1, turned, ctx).tolist() == [True, False]
    alts = pick.key_poses(narrow, 1, turned[0], ctx)
    assert alts and all(dict((w.name, w.pose) for w in alt)["grasp"][:3, 2] @ [1.0, 0.0, 0.0] > 0.6 for alt in alts)


def _lower_compartment(gap: float, board_seen: bool = True):
    """A block 5 cm deep and 9.3 cm across the opening (no front grasp: too wide) on a board, a board ``gap`` over its top
    (in the geometry, or known only to the context), the arm's base 13 cm above the block's centre, 45 cm from the opening."""
    top = 0.37
    above = ([0.45, -0.4, top + gap], [0.85, 0.4, top + gap + 0.02])
    lo = [[0.45, -0.4, 0.25], [0.605, -0.0465, 0.27]] + ([above[0]] if board_seen else [])
    hi = [[0.85, 0.4, 0.27], [0.655, 0.0465, top]] + ([above[1]] if board_seen else [])
    geo = Geometry(["board", "block", "above"][: len(lo)], np.array(lo), np.array(hi), movable=np.array([False, True, False][: len(lo)]))
    corners = ((0.45, -0.4), (0.85, -0.4), (0.85, 0.4), (0.45, 0.4))
    ctx = MotionContext("front", front=(-1.0, 0.0), front_plane=(0.45, 0.0), boards=((corners, top + gap),))
    return geo, ctx, RobotBase((0.0, 0.0, 0.45), 0.0)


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


def test_a_grasp_from_above_under_a_board_needs_room_for_the_hand_and_stays_low(monkeypatch):
    """Pointing down, the hand and wrist need about 30 cm over the block's top: less, the rule turns the pick down,
    whether the camera saw the board above or only the arm knows it; with 36 cm, the grasp is reached with the hand's
    way in, lift and release 4 cm above the block (10 cm above, the arm cannot get there)."""
    import tamp.skills.pick_place as pick_place
    from tamp.skills.registry import get_skill

    pick = get_skill("pick_place")
    stay = np.array([0.63, 0.0, 0.33, 0.0])
    for seen in (True, False):
        geo, ctx, _ = _lower_compartment(0.26, board_seen=seen)
        assert not pick.feasible(geo, 1, stay[None], ctx).any()
        assert "under a board" in pick.key_poses(geo, 1, stay, ctx)
    geo, ctx, base = _lower_compartment(0.36)
    assert pick.feasible(geo, 1, stay[None], ctx).all()
    alts = pick.key_poses(geo, 1, stay, ctx)
    for alt in alts:
        d = {w.name: w.pose[:3, 3] for w in alt}
        for a, b in (("pre_grasp", "grasp"), ("lift", "grasp"), ("pre_place", "place"), ("retreat", "place")):
            assert d[a] - d[b] == pytest.approx([0.0, 0.0, pick_place.TOP_RISE[1]])
    reach = Reachability(base, ctx, seed=0)
    try:
        v = reach.check(pick, geo, 1, stay, paths=True)
        assert v.ok, v
        monkeypatch.setattr(pick_place, "TOP_RISE", (0.10, 0.10))
        reach.cache.clear()
        v = reach.check(pick, geo, 1, stay, paths=True)
        assert not v.ok and v.failed_pose in ("pre_grasp", "lift"), v  # the hand 10 cm above the block
    finally:
        reach.close()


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
