"""Tests of `tamp.perception.observation` (tamp/perception/observation.py)."""

import numpy as np
import pytest

from support.perception import heading_error


def test_the_perceived_footprint_of_a_turned_box_seen_from_below_its_top():
    from conftest import cuboid, make_world
    from tamp.perception.observation import perceive

    yaw = 0.61
    bodies = [cuboid("table", (0.6, 0.0, 0.2), (0.8, 0.8, 0.4), movable=False),
              cuboid("block", (0.6, -0.05, 0.45), (0.081, 0.068, 0.10), yaw=yaw)]
    world = make_world(bodies, eye=(-0.2, 0.3, 0.47), target=(0.6, -0.05, 0.45))  # the camera 3 cm below the block's top
    try:
        world.settle()
        g = perceive(world).geometry()
        k = world.index("block")
        angle, su, sw, centre = g.footprint(k)
        assert heading_error(angle, yaw) < np.deg2rad(5)
        assert sorted([su, sw]) == pytest.approx([0.068, 0.081], abs=0.008)  # the min-area rectangle: 4.7 x 9.9 cm, turned 50 deg off
        assert np.linalg.norm(centre - world.poses()[k, :2]) < 0.006
        moved = g.copy()
        moved.shift(k, np.array([0.1, 0.0, 0.0]))
        assert moved.footprint(k)[3] == pytest.approx(centre + [0.1, 0.0]) and g.footprint(k)[3] == pytest.approx(centre)
    finally:
        world.close()



def test_a_block_seen_only_face_on_gets_the_least_depth_a_block_has_behind_its_face():
    from conftest import cuboid, make_world
    from tamp.perception.observation import FACE_ON_DEPTH, perceive

    bodies = [cuboid("table", (0.6, 0.0, 0.2), (0.8, 0.8, 0.4), movable=False),
              cuboid("block", (0.6, 0.0, 0.45), (0.07, 0.06, 0.10))]
    # the camera level with the block's top, straight in front of it along -x: it sees the front face and nothing else
    world = make_world(bodies, eye=(-0.2, 0.0, 0.5), target=(0.6, 0.0, 0.5))
    try:
        world.settle()
        obs = perceive(world)
        k = world.index("block")
        face = obs.points_world[k]
        assert np.ptp(face[:, 0]) < 0.01  # what the camera saw of it lies on one vertical plane
        g = obs.geometry()
        _, su, sw, centre = g.footprint(k)
        assert sorted([su, sw]) == pytest.approx([FACE_ON_DEPTH, 0.06], abs=0.008)
        front = face[:, 0].min()
        assert centre[0] == pytest.approx(front + 0.5 * FACE_ON_DEPTH, abs=0.005)  # behind the face, away from the camera
        assert g.hi[k, 0] == pytest.approx(front + FACE_ON_DEPTH, abs=0.005) and len(g.top_outline(k)) == 4
    finally:
        world.close()


def test_face_on_completion_leaves_alone_what_is_not_an_object_seen_face_on():
    from tamp.perception.observation import FACE_ON_DEPTH, face_on_rect

    away = np.array([1.0, 0.0])
    thin_across_view = (0.0, 0.005, 0.06, np.zeros(2))  # thin along x, the viewing direction: completed
    assert face_on_rect(thin_across_view, 0.05, away)[1] == FACE_ON_DEPTH
    assert face_on_rect((0.0, 0.06, 0.005, np.zeros(2)), 0.05, away) is None  # thin across the view: a sliver beside something
    assert face_on_rect((0.0, 0.03, 0.06, np.zeros(2)), 0.05, away) is None  # seen in depth already
    assert face_on_rect((0.0, 0.005, 0.6, np.zeros(2)), 0.05, away) is None  # a board's edge, not an object
    assert face_on_rect((0.0, 0.005, 0.06, np.zeros(2)), 0.01, away) is None  # too low to be a block's face
    behind = face_on_rect(thin_across_view, 0.05, -away)  # the camera on the other side: the depth goes the other way
    assert behind[3][0] == pytest.approx(-0.5 * (FACE_ON_DEPTH - 0.005))
