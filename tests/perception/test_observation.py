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

