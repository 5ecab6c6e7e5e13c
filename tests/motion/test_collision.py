"""Tests of `tamp.motion.collision` (tamp/motion/collision.py)."""

from __future__ import annotations

import numpy as np

from tamp.motion.collision import CollisionScene
from tamp.motion.panda import READY, RobotBase, tool_pose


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

