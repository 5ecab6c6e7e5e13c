"""Tests of `tamp.skills.pick_place` (skills/pick_place.py)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import cuboid
from support.motion import block_geometry
from support.skills import table_world
from tamp.geometry import heading
from tamp.motion.panda import RobotBase
from tamp.motion.reach import MotionContext, Reachability
from tamp.perception.observation import Geometry
from tamp.skills import get_skill
from tamp.world.sampling import sample_scene
from tamp.world.sim import World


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


def test_pick_place_moves_stack_together():
    w = table_world([
        cuboid("block_0", (0.5, 0.0, 0.63), (0.07, 0.07, 0.06)),
        cuboid("block_1", (0.5, 0.0, 0.69), (0.05, 0.05, 0.06)),  # resting on block_0
    ])
    try:
        pp = get_skill("pick_place")
        out = pp.execute(w, 1, np.array([0.7, 0.2, 0.635, 0.5]))
        assert out.ok and out.info["carried"] == [1, 2]
        w.settle()
        poses = w.poses()
        assert np.linalg.norm(poses[1, :2] - [0.7, 0.2]) < 0.02
        assert np.linalg.norm(poses[2, :2] - [0.7, 0.2]) < 0.03  # the rider came along
        assert poses[2, 2] > poses[1, 2] + 0.04
        assert abs(((heading(poses[1, 3:]) - 0.5 + np.pi) % (2 * np.pi)) - np.pi) < 0.05
    finally:
        w.close()


def test_sampling_onto_the_tops_of_stacks():
    """``stack=1, stack_tops=1``: every draw goes onto an object, and onto the top of a stack when there is one."""
    w = table_world([
        cuboid("base", (0.5, 0.0, 0.63), (0.07, 0.07, 0.06)),
        cuboid("top", (0.5, 0.0, 0.69), (0.05, 0.05, 0.06)),  # resting on base
        cuboid("free", (0.75, 0.2, 0.63), (0.05, 0.05, 0.06)),
        cuboid("other", (0.4, -0.2, 0.63), (0.05, 0.05, 0.06)),
    ])
    try:
        w.settle()
        pp, poses = get_skill("pick_place"), w.poses()
        top, free, other = w.index("top"), w.index("free"), w.index("other")
        rng = np.random.default_rng(0)
        for _ in range(10):
            theta = pp.sample(w, free, rng, stack=1.0, stack_tops=1.0)
            assert np.linalg.norm(theta[:2] - poses[top, :2]) < 0.05 and theta[2] > poses[top, 2] + 0.05
        near = [np.linalg.norm(pp.sample(w, free, rng, stack=1.0)[:2] - poses[other, :2]) < 0.05 for _ in range(30)]
        assert any(near)  # without stack_tops any object may be the one stacked on
        assert pp.sample_options.keys() == {"stack", "stack_tops", "perceived"}
    finally:
        w.close()


def test_sampling_as_the_planner_does_lands_on_the_top_of_something_the_camera_saw():
    """``perceived=1``: placements come from the skill's proposal and repair on the observed geometry, so each rests on the
    top of a segment as seen; ``perceived=0`` draws exactly what the default draws (earlier seeds' data unchanged)."""
    from tamp.perception.observation import perceive
    from tamp.skills._sampling import RELEASE_GAP

    w = table_world([
        cuboid("base", (0.5, 0.0, 0.63), (0.07, 0.07, 0.06)),
        cuboid("free", (0.75, 0.2, 0.63), (0.05, 0.05, 0.06)),
    ])
    try:
        w.settle()
        pp, free = get_skill("pick_place"), w.index("free")
        a, b = np.random.default_rng(4), np.random.default_rng(4)
        assert all(np.array_equal(pp.sample(w, free, a, stack=0.5), pp.sample(w, free, b, stack=0.5, perceived=0.0)) for _ in range(5))
        geo = perceive(w).geometry()
        half_h = 0.5 * (geo.hi[free, 2] - geo.lo[free, 2])
        tops = np.delete(geo.hi[:, 2], free)
        rng = np.random.default_rng(5)
        for _ in range(10):
            theta = pp.sample(w, free, rng, perceived=1.0)
            assert np.min(np.abs(theta[2] - half_h - RELEASE_GAP - tops)) < 1e-6
    finally:
        w.close()


def test_pick_place_between_shelf_boards():
    spec = sample_scene("shelf", np.random.default_rng(2))
    with World(spec) as w:
        w.settle()
        tops = spec.meta["board_tops"]
        i = next(k for k, s in enumerate(w.segments) if s.movable)
        poses = w.poses()
        on_lower = poses[i, 2] < tops[1]
        goal_board = w.index("shelf_board_1" if on_lower else "shelf_board_0")
        gxy = poses[goal_board, :2]
        half_h = w.segments[i].half_extents[2]
        gz = tops[1 if on_lower else 0] + half_h + 0.005
        out = get_skill("pick_place").execute(w, i, np.array([gxy[0], gxy[1], gz, 0.0]))
        assert out.ok
        w.settle()
        p = w.poses()[i]
        assert np.linalg.norm(p[:2] - gxy) < 0.03 and abs(p[2] - (gz - 0.005)) < 0.02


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
        square = block_geometry(0.5, 0.0, size=(0.074, 0.074, 0.05))
        v = reach.check(get_skill("pick_place"), square, 1, np.array([0.5, 0.1, 0.431, 0.0]), paths=False)
        assert not v.ok and "exceeds" in v.reason
    finally:
        reach.close()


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


def test_pick_place_repair_snaps_placements_onto_surfaces():
    from tamp.perception.observation import Geometry
    from tamp.skills.pick_place import PickPlace

    # a shelf: frame (fixture) around two boards (tops 0.15 and 0.50), a block on the lower board, the target elsewhere
    geo = Geometry(["frame", "board_0", "board_1", "box", "target"],
                   np.array([[0.6, -0.4, 0.0], [0.6, -0.38, 0.13], [0.6, -0.38, 0.48], [0.7, 0.0, 0.15], [0.65, 0.3, 0.15]]),
                   np.array([[0.95, 0.4, 0.5], [0.93, 0.38, 0.15], [0.93, 0.38, 0.50], [0.76, 0.06, 0.21], [0.69, 0.34, 0.23]]),
                   movable=np.array([False, False, False, True, True]))
    sk = PickPlace()
    half = 0.04
    theta = np.array([[0.8, -0.2, 0.22, 0.5],   # just above the lower board -> on the lower board
                      [0.8, -0.2, 0.60, 0.0],   # above the top board -> on the top board
                      [0.73, 0.03, 0.19, 0.0],  # over the block near the lower board -> on the block
                      [0.8, -0.9, 1.20, 0.0]])  # outside everything, high -> into the nearest box, on its top
    out = sk.repair(geo, 4, theta)
    assert out[0, 2] == pytest.approx(0.15 + half + 0.005) and out[0, :2] == pytest.approx([0.8, -0.2])
    assert out[1, 2] == pytest.approx(0.50 + half + 0.005)
    assert out[2, 2] == pytest.approx(0.21 + half + 0.005)
    assert out[3, 1] >= -0.4 and out[3, 2] == pytest.approx(0.50 + half + 0.005)
    assert out[0, 3] == 0.5


def test_placements_stay_on_a_rotated_top_not_its_bounding_box():
    from tamp.geometry import convex_hull_2d, inside_depth
    from tamp.perception.observation import Geometry
    from tamp.skills.pick_place import EDGE_MARGIN, PickPlace

    rng = np.random.default_rng(0)
    # a square top of side 0.6 turned by 45 degrees around (0.7, 0): its box reaches corners it does not cover
    u = rng.uniform(-0.3, 0.3, size=(400, 2))
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    top = u @ np.array([[c, s], [-s, c]]) + [0.7, 0.0]
    hull = convex_hull_2d(top)
    assert len(hull) >= 4 and inside_depth(np.array([[0.7, 0.0]]), hull)[0] > 0.25
    lo = np.array([[top[:, 0].min(), top[:, 1].min(), 0.0], [0.0, 0.0, 0.8]])
    hi = np.array([[top[:, 0].max(), top[:, 1].max(), 0.5], [0.04, 0.04, 0.86]])
    target_hull = np.array([[0.0, 0.0], [0.04, 0.0], [0.04, 0.04], [0.0, 0.04]])
    geo = Geometry(["table", "target"], lo, hi, tops=[hull, target_hull])
    corner = np.array([[lo[0, 0] + 0.02, lo[0, 1] + 0.02, 0.6, 0.0]])  # inside the box, off the turned top
    out = PickPlace().repair(geo, 1, corner)
    assert inside_depth(out[:, :2], hull)[0] >= EDGE_MARGIN - 1e-9
    assert out[0, 2] == pytest.approx(0.5 + 0.03 + 0.005)



def test_a_placement_beside_a_block_moves_clear_of_it_and_one_over_it_stacks():
    from tamp.geometry import inside_depth
    from tamp.perception.observation import Geometry
    from tamp.skills._landing import CLEARANCE
    from tamp.skills.pick_place import PickPlace

    # a board (top 0.15) with a 6 cm block on it; the 5 cm target elsewhere
    geo = Geometry(["board", "block", "target"], np.array([[0.5, -0.4, 0.13], [0.7, 0.0, 0.15], [0.6, 0.3, 0.15]]),
                   np.array([[0.9, 0.4, 0.15], [0.76, 0.06, 0.21], [0.65, 0.35, 0.20]]), movable=np.array([False, True, True]))
    theta = np.array([[0.73, 0.075, 0.18, 0.0],   # its centre 1.5 cm off the block's side: the footprint would touch it
                      [0.73, 0.04, 0.30, 0.0],    # its centre over the block: stacked
                      [0.73, -0.15, 0.18, 0.0]])  # well clear: as it was
    out = PickPlace().repair(geo, 2, theta)
    radius = 0.5 * np.hypot(0.05, 0.05)
    block = geo.top_outline(1)
    assert inside_depth(out[:1, :2], block)[0] == pytest.approx(-(radius + CLEARANCE)) and out[0, 0] == pytest.approx(0.73)
    assert out[0, 2] == pytest.approx(0.15 + 0.025 + 0.005)  # still on the board
    assert out[1, 2] == pytest.approx(0.21 + 0.025 + 0.005)
    assert out[2] == pytest.approx([0.73, -0.15, 0.18, 0.0])


def test_a_placement_pulled_back_onto_a_board_where_a_block_stands_lands_on_the_block():
    from tamp.perception.observation import Geometry
    from tamp.skills.pick_place import PickPlace

    # a block near the board's front edge; a sample past the edge (nearer the board's outline than the block's) is
    # pulled back towards the board's centre, onto the spot the block stands on
    geo = Geometry(["board", "block", "target"], np.array([[0.5, -0.4, 0.13], [0.84, 0.08, 0.15], [0.6, 0.3, 0.15]]),
                   np.array([[0.9, 0.4, 0.15], [0.89, 0.14, 0.21], [0.65, 0.35, 0.20]]), movable=np.array([False, True, True]))
    out = PickPlace().repair(geo, 2, np.array([[0.95, 0.15, 0.18, 0.0]]))
    assert out[0, 2] == pytest.approx(0.21 + 0.025 + 0.005)  # on the block, not at the board's height inside it
    assert 0.84 <= out[0, 0] <= 0.89 and 0.08 <= out[0, 1] <= 0.14


def test_a_placement_released_high_is_lowered_until_it_touches_down():
    """The guarded descent: a release height 2.5 cm over the block it lands on ends in contact, not in a drop."""
    w = table_world([cuboid("base", (0.5, 0.0, 0.63), (0.06, 0.06, 0.06)), cuboid("block", (0.7, 0.2, 0.63), (0.05, 0.05, 0.05))])
    try:
        pp, base, block = get_skill("pick_place"), w.index("base"), w.index("block")
        top = w.poses()[base, 2] + 0.03
        out = pp.execute(w, block, np.array([0.5, 0.0, top + 0.025 + 0.025, 0.0]))
        w.settle()
        assert out.ok and out.info["touched_down"]
        assert abs(w.poses()[block, 2] - (top + 0.025)) < 0.005 and np.linalg.norm(w.poses()[base, :2] - [0.5, 0.0]) < 0.005
    finally:
        w.close()


def test_an_imagined_placement_rests_on_its_surface_not_at_its_release_height():
    geo = Geometry(["table", "block"], np.array([[0.2, -0.4, 0.0], [0.5, 0.0, 0.6]]), np.array([[1.0, 0.4, 0.6], [0.55, 0.05, 0.65]]),
                   movable=np.array([False, True]))
    pp = get_skill("pick_place")
    theta = pp.repair(geo, 1, np.array([[0.7, 0.1, 0.9, 0.0]]))[0]
    assert theta[2] > 0.625  # released over the table
    assert abs(pp.imagine(geo, 1, theta).lo[1, 2] - 0.6) < 1e-6  # and imagined on it: a stack imagined so grows no gaps


def test_a_front_pick_lifts_the_object_over_what_stands_in_front_of_it():
    """A block set in front of another on a shelf board stays there when the one behind it is taken out."""
    from tamp.families import make
    from tamp.scenefile import spec_from_document

    with World(spec_from_document(make("swap", "shelf", 3, 70002).scene)) as w:
        w.settle()
        pp, front, back = get_skill("pick_place"), w.index("block_0"), w.index("block_2")
        poses = w.poses()
        ahead = poses[back, :3] + [0.08 * w.spec.front[0], 0.08 * w.spec.front[1], 0.0]  # 8 cm toward the opening
        assert pp.execute(w, front, np.array([*ahead[:2], ahead[2] + 0.005, 0.0])).ok
        w.settle()
        lower = w.poses()[w.index("shelf_board_0")]
        assert pp.execute(w, back, np.array([lower[0] - 0.05, 0.2, poses[w.index("block_1"), 2] + 0.005, 0.0])).ok
        w.settle()
        after = w.poses()
        assert np.linalg.norm(after[front, :2] - ahead[:2]) < 0.01 and abs(after[front, 2] - ahead[2]) < 0.01  # still on its board
        assert after[back, 2] < lower[2] + 0.1  # the other went down to the lower board



def test_a_placement_pulled_back_over_a_block_after_moving_clear_lands_on_it():
    """A shelf board seen by the camera (the sort family's scene, seed 70006), two blocks set on the upper board as a
    plan set them: a sample moved clear of one block and pulled back onto the board can end with its centre over
    the other. It then lands on that block, as the executor's descent would, so a repaired placement repairs to the
    same height (before the fix: 15 of 4,000 stood at board height inside a block, and CEM found them)."""
    from tamp.families import make
    from tamp.perception.observation import perceive
    from tamp.scenefile import spec_from_document
    from tamp.skills.pick_place import PickPlace

    world = World(spec_from_document(make("sort", "shelf", 3, 70006).scene))
    try:
        world.settle()
        geo = perceive(world).geometry()
    finally:
        world.close()
    names = list(geo.names)
    sk = PickPlace()
    geo = sk.imagine(geo, names.index("block_0"), np.array([0.684, -0.101, 0.537, -1.324]))
    geo = sk.imagine(geo, names.index("block_1"), np.array([0.665, -0.026, 0.534, 1.994]))
    target = names.index("block_2")
    once = sk.repair(geo, target, sk.propose(geo, target, np.random.default_rng(0), 4000))
    assert np.array_equal(sk.repair(geo, target, once)[:, 2], once[:, 2])
    upper = once[:, 2] > 0.4  # set on the upper board (top 0.50) or on a block there
    for k in (names.index("block_0"), names.index("block_1")):
        over = upper & np.all((once[:, :2] >= geo.lo[k, :2]) & (once[:, :2] <= geo.hi[k, :2]), axis=1)
        assert over.any() and (once[over, 2] > geo.hi[k, 2]).all()  # centred over the block: set on it, not into it


def test_a_placement_in_a_gap_too_narrow_for_it_lands_on_a_block_and_one_in_a_wide_gap_on_the_board():
    from tamp.perception.observation import Geometry
    from tamp.skills.pick_place import PickPlace

    # a board (top 0.50) with blocks b and c 6 cm apart across, where the 5 cm target needs 9 cm (the boxes of a
    # replayed swap of 8 blocks), and blocks d and e 9 cm apart. Moved clear of c, the first placement still reaches
    # 1.4 cm over b: it comes down on b (the swap's plan believed it on the board at 0.99)
    lo = [[0.575, -0.357, 0.482], [0.648, -0.046, 0.502], [0.716, -0.024, 0.502], [0.710, -0.142, 0.502], [0.60, -0.3, 0.502],
          [0.74, -0.3, 0.502], [0.6, 0.3, 0.502]]
    hi = [[0.901, 0.353, 0.502], [0.696, 0.002, 0.551], [0.7625, 0.022, 0.550], [0.769, -0.083, 0.561], [0.65, -0.25, 0.552],
          [0.79, -0.25, 0.552], [0.65, 0.35, 0.552]]
    geo = Geometry(["board", "a", "b", "c", "d", "e", "target"], np.array(lo), np.array(hi), movable=np.array([False] + [True] * 6))
    out = PickPlace().repair(geo, 6, np.array([[0.7282, -0.0606, 0.5324, -2.8844], [0.695, -0.275, 0.532, 0.0]]))
    assert out[0, 2] == pytest.approx(0.550 + 0.025 + 0.005)  # on b, not on the board beside it
    assert out[1, 2] == pytest.approx(0.502 + 0.025 + 0.005)  # 9 cm: room for it, on the board between d and e
    assert np.allclose(PickPlace().repair(geo, 6, out), out)  # a repaired placement repairs to itself
