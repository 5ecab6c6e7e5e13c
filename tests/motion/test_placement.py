"""Tests of `tamp.motion.placement` (tamp/motion/placement.py)."""

from __future__ import annotations

import numpy as np

from tamp.motion.panda import RobotBase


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

