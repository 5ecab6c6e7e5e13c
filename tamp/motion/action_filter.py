"""Actions the Franka Panda can carry out: the data generator's filter for arm-achievable goals (``--arm-actions``)."""

from __future__ import annotations

import numpy as np


class ArmActionFilter:
    """``run_episode``'s action filter for goals the Panda can achieve.

    A drawn action passes when the arm, standing where ``robot_base`` puts it,
    can carry out that exact candidate: IK for every key pose and OMPL paths
    between them, against what the camera sees (``Reachability.check``). Close
    it when done.
    """

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed
        self._world = None
        self._reach = None
        self._seen = None  # (poses bytes, geometry): redraws within a step see the same scene; render it once

    def __call__(self, world, skill, target: int, theta: np.ndarray) -> bool:
        from tamp.motion.placement import robot_base
        from tamp.motion.reach import MotionContext, Reachability
        from tamp.perception.observation import perceive

        if world is not self._world:
            self.close()
            spec = world.spec
            self._reach = Reachability(robot_base(spec), MotionContext.from_spec(spec),
                                       [b for b in spec.bodies if not b.movable], seed=self.seed)
            self._world = world
        poses = world.poses().tobytes()
        if self._seen is None or self._seen[0] != poses:
            geometry = perceive(world).geometry()
            geometry.movable = world.movable
            self._seen = (poses, geometry)
        geometry = self._seen[1]
        return self._reach.check(skill, geometry, target, np.asarray(theta, float), paths=True).ok

    def close(self) -> None:
        if self._reach is not None:
            self._reach.close()
        self._world = self._reach = self._seen = None
