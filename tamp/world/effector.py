"""A floating end effector moved kinematically; physics acts on the objects it touches.

The effector is a small box driven by a stiff fixed constraint to the world
frame whose target advances along straight-line waypoints at a set speed, one
simulation step at a time. It may carry an object through a second fixed
constraint (a rigid grasp); objects resting on the carried one ride along by
friction. The Panda arm replaces this in the robot executor.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from tamp.world.sim import TIME_STEP, World

MAX_FORCE = 2000.0  # N


def _slerp(q0: np.ndarray, q1: np.ndarray, t: float) -> np.ndarray:
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + t * (q1 - q0)
        return q / np.linalg.norm(q)
    a = np.arccos(d)
    return (np.sin((1 - t) * a) * q0 + np.sin(t * a) * q1) / np.sin(a)


class FloatingEffector:
    """Kinematically driven box of ``half_extents`` (m); ``collides=False`` makes it a ghost."""

    def __init__(
        self,
        world: World,
        position: np.ndarray,
        orientation: np.ndarray,
        half_extents: tuple[float, float, float] = (0.01, 0.025, 0.015),
        collides: bool = True,
    ) -> None:
        self.world = world
        c = world.client
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half_extents, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half_extents, rgbaColor=[0.9, 0.9, 0.1, 1], physicsClientId=c)
        self.body = p.createMultiBody(1.0, col, vis, basePosition=list(position), baseOrientation=list(orientation), physicsClientId=c)
        if not collides:  # keep the shape for its inertia (so the constraint can turn it), drop its contacts
            p.setCollisionFilterGroupMask(self.body, -1, 0, 0, physicsClientId=c)
        self.collides = collides
        self.cid = p.createConstraint(
            self.body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], list(position),
            childFrameOrientation=list(orientation), physicsClientId=c,
        )
        p.changeConstraint(self.cid, maxForce=MAX_FORCE, physicsClientId=c)
        self.position = np.asarray(position, float)
        self.orientation = np.asarray(orientation, float)
        self.grasp_cid: int | None = None
        self.held: int | None = None

    def in_collision(self, margin: float = 0.0) -> list[str]:
        """Names of segments (and 'floor') the effector overlaps right now."""
        hits: list[str] = []
        if not self.collides:
            return hits
        for s in self.world.segments + [None]:
            bid = self.world.floor if s is None else s.body_id
            if bid == self.held:
                continue
            if p.getClosestPoints(self.body, bid, margin, physicsClientId=self.world.client):
                hits.append("floor" if s is None else s.name)
        return hits

    def grasp(self, body: int) -> None:
        """Rigidly attach ``body`` at its current pose relative to the effector."""
        c = self.world.client
        ep, eo = p.getBasePositionAndOrientation(self.body, physicsClientId=c)
        bp, bo = p.getBasePositionAndOrientation(body, physicsClientId=c)
        inv_p, inv_o = p.invertTransform(ep, eo)
        rel_p, rel_o = p.multiplyTransforms(inv_p, inv_o, bp, bo)
        p.setCollisionFilterPair(self.body, body, -1, -1, 0, physicsClientId=c)
        self.grasp_cid = p.createConstraint(
            self.body, -1, body, -1, p.JOINT_FIXED, [0, 0, 0], rel_p, [0, 0, 0],
            parentFrameOrientation=rel_o, physicsClientId=c,
        )
        p.changeConstraint(self.grasp_cid, maxForce=MAX_FORCE, physicsClientId=c)
        self.held = body

    def release(self) -> None:
        if self.grasp_cid is not None:
            p.removeConstraint(self.grasp_cid, physicsClientId=self.world.client)
        self.grasp_cid, self.held = None, None

    def move_to(
        self,
        position: np.ndarray,
        orientation: np.ndarray | None = None,
        speed: float = 0.3,
        stop_on_contact: set[int] | None = None,
    ) -> bool:
        """Move in a straight line at ``speed`` (m/s), turning to ``orientation`` on the way.

        With ``stop_on_contact``, stops early (returns True) when the held body
        touches a body not in that set.
        """
        c = self.world.client
        start_p, start_o = self.position.copy(), self.orientation.copy()
        goal_o = start_o if orientation is None else np.asarray(orientation, float)
        dist = float(np.linalg.norm(np.asarray(position) - start_p))
        n = max(1, int(np.ceil(dist / (speed * TIME_STEP))))
        ts = np.arange(1, n + 1) / n
        path = start_p + ts[:, None] * (np.asarray(position, float) - start_p)  # (n, 3) waypoints, one per step
        turning = not np.array_equal(goal_o, start_o)
        fixed_o = _slerp(start_o, goal_o, 1.0)  # without a turn every step's orientation is this one
        for k in range(n):
            self.position = path[k]
            self.orientation = _slerp(start_o, goal_o, float(ts[k])) if turning else fixed_o
            p.changeConstraint(
                self.cid, path[k].tolist(), jointChildFrameOrientation=self.orientation.tolist(),
                maxForce=MAX_FORCE, physicsClientId=c,
            )
            p.stepSimulation(physicsClientId=c)
            if stop_on_contact is not None and self.held is not None:
                for pt in p.getContactPoints(bodyA=self.held, physicsClientId=c):
                    if pt[2] not in stop_on_contact and pt[2] != self.body:
                        return True
        return False

    def hold(self, steps: int = 10) -> None:
        self.world.step(steps)

    def remove(self) -> None:
        self.release()
        c = self.world.client
        p.removeConstraint(self.cid, physicsClientId=c)
        p.removeBody(self.body, physicsClientId=c)
