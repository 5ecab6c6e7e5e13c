"""Tests of `tamp.skills.push` (skills/push.py)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import cuboid
from support.motion import block_geometry
from support.skills import table_world
from tamp.motion.panda import RobotBase
from tamp.motion.reach import MotionContext, Reachability
from tamp.perception.observation import Geometry
from tamp.skills import get_skill


def test_push_moves_object_along_direction():
    w = table_world([cuboid("block_0", (0.6, 0.0, 0.63), (0.06, 0.06, 0.06))])
    try:
        i = w.index("block_0")
        before = w.poses()[i, :3]
        out = get_skill("push").execute(w, i, np.array([0.5, 0.0, np.pi / 2, 0.15]))
        assert out.ok
        w.settle()
        moved = w.poses()[i, :3] - before
        assert moved[1] > 0.1 and abs(moved[0]) < 0.03  # pushed towards +y by about the length
    finally:
        w.close()


def test_push_reports_blocked_start():
    w = table_world([cuboid("block_0", (0.6, 0.0, 0.63), (0.06, 0.06, 0.06)), cuboid("block_1", (0.6, -0.06, 0.63), (0.04, 0.04, 0.06))])
    try:
        out = get_skill("push").execute(w, 1, np.array([0.5, 0.0, np.pi / 2, 0.1]))  # paddle would start inside block_1
        assert not out.ok and out.reason == "start_in_collision" and "block_1" in out.info["hits"]
    finally:
        w.close()


def test_a_push_falls_back_to_the_same_stroke_started_further_back():
    from tamp.skills.push import HAND_STEP_BACK
    from tamp.skills.registry import get_skill

    push = get_skill("push")
    ctx = MotionContext("front", front=(-1.0, 0.0), front_plane=(0.5, 0.0))  # the open side faces -x: the hand points +x
    geo = block_geometry(0.65, 0.0, size=(0.12, 0.05, 0.08))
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
    geo = block_geometry(0.65, 0.0, size=(0.12, 0.05, 0.08))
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
    geo = block_geometry(0.65, 0.0)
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
    geo = block_geometry(0.65, 0.0, size=(0.05, 0.12, 0.06))  # x 0.625-0.675, y -0.06-0.06, top at 0.46 m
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
        q = dict((s["to"], s["path"][-1]) for s in v.moves)["push_start"]
        assert abs(reach.scene.kin.fk(np.asarray(q))[2, 1]) > 0.5  # carried out with the fingers one above the other
    finally:
        reach.close()



def test_through_drives_pushes_aimed_at_another_object_past_it_and_moves_that_object():
    """``push.through``: a push aimed at another object goes on 3-12 cm past first touching it, so the other object is
    knocked along (the knock-ons the data lack); ``through=0`` draws exactly what the default draws."""
    w = table_world([cuboid("block_0", (0.55, 0.0, 0.63), (0.06, 0.06, 0.06)),
                     cuboid("block_1", (0.55, 0.16, 0.63), (0.06, 0.06, 0.06))])
    try:
        push, i, j = get_skill("push"), w.index("block_0"), w.index("block_1")
        assert push.sample_options.keys() == {"through"}
        a, b = np.random.default_rng(3), np.random.default_rng(3)
        assert all(np.array_equal(push.sample(w, i, a), push.sample(w, i, b, through=0.0)) for _ in range(8))
        gap = 0.16 - 0.06
        def past(through):  # of the draws aimed at block_1 (along +y), the share that go on 6 cm or more past it
            rng = np.random.default_rng(4)
            d = np.array([push.sample(w, i, rng, through=through) for _ in range(60)])
            aimed = d[np.abs(wrap(d[:, 2] - np.pi / 2)) < 0.5]
            return len(aimed), float(np.mean(aimed[:, 3] > gap + 0.06))

        (n0, share0), (n1, share1) = past(0.0), past(1.0)
        assert n0 > 10 and n1 > 10  # the other modes (away from the centre, anywhere) point there too, sometimes
        assert share0 < 0.1 and share1 > 0.4
        before = w.poses()[j, :3]
        theta = np.array([0.5, 0.0, np.pi / 2, gap + 0.08])
        assert push.execute(w, i, theta).ok
        w.settle()
        assert w.poses()[j, 1] - before[1] > 0.03  # the other block was pushed along
    finally:
        w.close()


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi
