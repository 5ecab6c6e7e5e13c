"""Fixtures of the tests of tamp.motion."""

from __future__ import annotations

import numpy as np
import pytest

from tamp.motion.collision import CollisionScene
from tamp.motion.panda import READY, RobotBase, tool_pose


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
