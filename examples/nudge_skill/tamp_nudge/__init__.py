"""A skill from another package: slide the target a short way along the floor plane.

Registered through the entry point ``tamp.skills: nudge = "tamp_nudge:Nudge"``;
after ``pip install``, ``tamp generate --skills push,nudge`` records it, a model
trained on that data has a dynamics head for it, and ``tamp plan`` plans with it
once a domain declares ``(:action nudge :parameters (?o - movable))``.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from tamp.skills import Param, Skill, SkillOutcome


class Nudge(Skill):
    name = "nudge"
    params = (
        Param("direction", "rad", -np.pi, np.pi, "heading of the shift, world yaw", angle=True, frame="yaw"),
        Param("distance", "m", 0.0, 0.12, "how far the object moves"),
    )

    def sample(self, world, target, rng):
        return self.uniform(rng)

    def displacement(self, geometry, target, theta):
        """(n, 3) where the nudge moves the target: the planner keeps what it does not touch as it was
        (``tamp.search.frame``)."""
        theta = np.asarray(theta, dtype=np.float64)
        return theta[:, 1:2] * np.stack([np.cos(theta[:, 0]), np.sin(theta[:, 0]), np.zeros(len(theta))], axis=1)

    def execute(self, world, target, theta):
        self.check_target(world, target)
        direction, distance = self.validate(theta)
        body = world.segments[target].body_id
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=world.client)
        new = np.asarray(pos) + distance * np.array([np.cos(direction), np.sin(direction), 0.0]) + [0.0, 0.0, 0.002]
        p.resetBasePositionAndOrientation(body, new.tolist(), orn, physicsClientId=world.client)
        return SkillOutcome(True, info={"moved_to": new.tolist()})
