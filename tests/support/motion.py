"""The shelf domain's folder, scenes with the arm standing in them and perceived boxes, for the motion, skill and execution tests."""

from __future__ import annotations

import numpy as np

from conftest import REPO_ROOT
from tamp.motion.collision import CollisionScene
from tamp.motion.reach import MotionContext, Reachability
from tamp.perception.observation import Geometry

SHELF = REPO_ROOT / "domains" / "shelf"


def elbow_position(scene: CollisionScene, q: np.ndarray) -> np.ndarray:
    """World position of link4's frame (the elbow) at ``q``."""
    import pybullet as pb

    scene.set_q(q)
    return np.array(pb.getLinkState(scene.robot, 3, physicsClientId=scene.client)[0])


def block_geometry(x: float, y: float, size=(0.05, 0.05, 0.06)) -> Geometry:
    """A table top (0.6 x 0.8 m, top at 0.4 m) and one block on it, as perceived boxes."""
    s = np.asarray(size)
    lo = np.array([[0.2, -0.4, 0.37], [x - s[0] / 2, y - s[1] / 2, 0.4]])
    hi = np.array([[0.8, 0.4, 0.4], [x + s[0] / 2, y + s[1] / 2, 0.4 + s[2]]])
    return Geometry(["table", "block"], lo, hi, movable=np.array([False, True]))


def world_with_arm(spec):
    """The scene in simulation with the Panda where ``robot_base`` puts it, settled, and a reachability checker for it."""
    from tamp.motion.execute import PandaArm
    from tamp.motion.placement import robot_base
    from tamp.world.sim import World

    world = World(spec)
    base = robot_base(spec)
    arm = PandaArm(world, base)
    world.settle()
    return world, arm, Reachability(base, MotionContext.from_spec(spec), [b for b in spec.bodies if not b.movable], path_budget_s=30.0)

