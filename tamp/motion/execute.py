"""The Panda in the simulated world: joint trajectories, a parallel grasp, and closed-loop execution.

``PandaArm`` loads the same URDF into a ``World``'s pybullet client on a
pedestal at the scene's robot base. It tracks joint paths with position
control at a bounded joint speed (the physics acts on whatever the arm
touches), closes the fingers and attaches a grasped object with a fixed
constraint (when both fingers press on it along the closing axis; a finger
that came down on the object presses on its top and holds nothing), and opens them to
release it. The way into a grasp stops where the hand meets the object head
on; when a finger met its top, the hand backs up, moves 1 cm to that finger's
side and comes in again (twice at most), as a hand that feels the object's
edge would. After a failed grasp it backs out along the paths it came by.
Between steps it rests in the stow pose, out of the camera's way.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import pybullet as p

from tamp.motion.panda import ARM_JOINTS, FINGER_JOINTS, FINGER_OPEN, PandaKinematics, RobotBase, load_panda
from tamp.world.sim import TIME_STEP, World

JOINT_SPEED = 1.2  # rad/s, largest joint speed along a trajectory
FORCES = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]) * 3.0  # N m: position-control torque limits
GRIP_FORCE = 40.0  # N per finger
# a way into a grasp stopped by a finger on the object's top is tried again this often, moved TOUCH_STEP (m) along the
# closing axis towards the finger that touched, the step halved each time the touching finger changes sides (the
# object then lies between the last two tries). A box read from a partial view can lie 4 cm off, and such an object
# may be nearly as wide as the opening: with 2 retries of 1 cm and no halving, a shelf grasp (trial 19 of the 3-step
# arm goals of --seed 71000) stayed blocked; this way it went in on the 6th retry, in a window under 1 cm wide
TOUCH_RETRIES = 6
TOUCH_STEP = 0.01
HEAD_ON_COS = 0.7  # a contact pushing back within 45 deg of the way into a grasp stops it
HEAD_ON_FORCE = 2.0  # N: a touch lighter than this does not stop the way in
SQUEEZE_COS = 0.5  # a finger's contact holds the object when its normal lies within 60 deg of the closing axis


class PandaArm:
    def __init__(self, world: World, base: RobotBase, on_step: Callable[[], None] | None = None) -> None:
        self.world = world
        self.base = base
        c = world.client
        self.client = c
        self.kin = PandaKinematics(base)
        self.body, idx = load_panda(c, base, self.kin)
        self.arm = [idx[n] for n in ARM_JOINTS]
        self.fingers = [idx[n] for n in FINGER_JOINTS]
        self.hand = idx["panda_hand_joint"]
        self.pedestal = None
        if base.position[2] > 0.01:  # a fixed column under the base
            h = base.position[2]
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=0.09, height=h, physicsClientId=c)
            vis = p.createVisualShape(p.GEOM_CYLINDER, radius=0.09, length=h, rgbaColor=[0.3, 0.3, 0.35, 1], physicsClientId=c)
            self.pedestal = p.createMultiBody(0.0, col, vis, [base.position[0], base.position[1], h / 2], physicsClientId=c)
        for j in self.fingers:
            p.changeDynamics(self.body, j, lateralFriction=1.5, physicsClientId=c)
        self.on_step = on_step
        self.grasp_cid: int | None = None
        self.stopped = False  # the last follow() ended early at its stop test
        self.held: int | None = None
        self.last_grasp: dict = {}
        self.home = np.asarray(base.home, float)
        self.reset(self.home)

    def reset(self, q: np.ndarray) -> None:
        for j, v in zip(self.arm, q):
            p.resetJointState(self.body, j, float(v), physicsClientId=self.client)
        for j in self.fingers:
            p.resetJointState(self.body, j, FINGER_OPEN, physicsClientId=self.client)
        self._command(np.asarray(q, float), FINGER_OPEN)

    def q(self) -> np.ndarray:
        return np.array([p.getJointState(self.body, j, physicsClientId=self.client)[0] for j in self.arm])

    def _command(self, q: np.ndarray, finger: float | None = None) -> None:
        c = self.client
        p.setJointMotorControlArray(self.body, self.arm, p.POSITION_CONTROL, targetPositions=q.tolist(),
                                    forces=FORCES.tolist(), positionGains=[0.3] * 7, physicsClientId=c)
        if finger is not None:
            p.setJointMotorControlArray(self.body, self.fingers, p.POSITION_CONTROL, targetPositions=[finger] * 2,
                                        forces=[GRIP_FORCE] * 2, physicsClientId=c)

    def _step(self) -> None:
        p.stepSimulation(physicsClientId=self.client)
        if self.on_step is not None:
            self.on_step()

    def follow(self, path: list[np.ndarray], speed: float = JOINT_SPEED, stop: Callable[[], bool] | None = None) -> float:
        """Track the joint path (waypoints, 7 each) at ``speed``; returns the final tracking error (rad).

        ``stop``: checked after every simulation step; when it says so the arm
        holds where it is and the error is measured to that configuration.
        """
        q = np.asarray(path[0], float)
        for nxt in path[1:]:
            nxt = np.asarray(nxt, float)
            n = max(1, int(np.ceil(np.abs(nxt - q).max() / (speed * TIME_STEP))))
            for k in range(1, n + 1):
                self._command(q + (nxt - q) * (k / n))
                self._step()
                if stop is not None and stop():
                    q = self.q()
                    self._command(q)
                    self.stopped = True
                    return 0.0
            q = nxt
        for _ in range(60):  # let the controller catch up
            if np.abs(self.q() - q).max() < 0.01:
                break
            self._step()
        return float(np.abs(self.q() - q).max())

    def close(self, grasp: int | None = None) -> bool:
        """Close the fingers; with ``grasp`` (a body id) attach it if both fingers touch it."""
        c = self.client
        q = self.q()
        for _ in range(90):
            self._command(q, 0.0)
            self._step()
        if grasp is None:
            return True
        # a finger holds where it presses along the closing axis; one that came down on the object presses on its top
        axis = self._closing_axis()
        contacts = p.getContactPoints(bodyA=self.body, bodyB=grasp, physicsClientId=c)
        touching = {pt[3] for pt in contacts}
        squeezing = {pt[3] for pt in contacts if abs(float(np.dot(pt[7], axis))) > SQUEEZE_COS}
        self.last_grasp = {"fingers_touching": int(len(set(self.fingers) & touching)),
                           "fingers_squeezing": int(len(set(self.fingers) & squeezing)),
                           "opening": float(sum(p.getJointState(self.body, j, physicsClientId=c)[0] for j in self.fingers))}
        if not set(self.fingers) <= squeezing:
            return False
        hs = p.getLinkState(self.body, self.hand, physicsClientId=c)
        hp, ho = hs[0], hs[1]  # the hand's centre-of-mass frame: a constraint's parent frame is relative to it, not to the URDF link frame
        bp, bo = p.getBasePositionAndOrientation(grasp, physicsClientId=c)
        ip, io = p.invertTransform(hp, ho)
        rp, ro = p.multiplyTransforms(ip, io, bp, bo)
        self.grasp_cid = p.createConstraint(self.body, self.hand, grasp, -1, p.JOINT_FIXED, [0, 0, 0], rp, [0, 0, 0],
                                            parentFrameOrientation=ro, physicsClientId=c)
        p.changeConstraint(self.grasp_cid, maxForce=500.0, physicsClientId=c)
        self.held = grasp
        return True

    def _closing_axis(self) -> np.ndarray:
        """(3,) the fingers' closing axis in the world: the hand's y axis."""
        orn = p.getLinkState(self.body, self.hand, physicsClientId=self.client)[1]
        return np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3)[:, 1]

    def _head_on(self, body: int, path: list[np.ndarray]) -> Callable[[], bool]:
        """A stop test for the way into a grasp: the hand meets ``body`` head on.

        True once a contact of the hand or a finger with the body pushes back
        along the tool's motion (its normal within ``HEAD_ON_COS`` of the way
        in) harder than ``HEAD_ON_FORCE``: the fingers came down on its top or
        the hand ran into its face, where a grasp would have had the object
        pass between the fingers. The Panda's own collision reflex stops it
        the same way.
        """
        way = self.kin.fk(np.asarray(path[-1], float))[:3, 3] - self.kin.fk(np.asarray(path[0], float))[:3, 3]
        n = float(np.linalg.norm(way))
        if n < 1e-6:
            return lambda: False
        way = way / n
        c = self.client

        def hit() -> bool:
            for pt in p.getContactPoints(bodyA=self.body, bodyB=body, physicsClientId=c):
                if pt[9] > HEAD_ON_FORCE and abs(float(np.dot(pt[7], way))) > HEAD_ON_COS:
                    return True
            return False

        return hit

    def _touch_side(self, body: int) -> float | None:
        """+1 or -1: the side, along the closing axis from the fingers' middle, of the finger touching ``body``; None
        when no finger touches it."""
        c = self.client
        touches = [pt for pt in p.getContactPoints(bodyA=self.body, bodyB=body, physicsClientId=c) if pt[3] in self.fingers]
        if not touches:
            return None
        mid = 0.5 * sum(np.asarray(p.getLinkState(self.body, j, physicsClientId=c)[0]) for j in self.fingers)
        return 1.0 if float(np.dot(np.asarray(touches[0][5]) - mid, self._closing_axis())) >= 0 else -1.0

    def _shifted(self, path: list[np.ndarray], shift: np.ndarray) -> list[np.ndarray] | None:
        """The joint path with its tool poses moved by ``shift`` (3,): each configuration the IK solution of its
        shifted tool pose, seeded by the original; None when IK fails."""
        out = []
        for q in path:
            t = self.kin.fk(np.asarray(q, float))
            t[:3, 3] += shift
            r = self.kin.ik(t, seeds=[np.asarray(q, float)])
            if r.q is None:
                return None
            out.append(r.q)
        return out

    def open(self) -> None:
        c = self.client
        if self.grasp_cid is not None:
            p.removeConstraint(self.grasp_cid, physicsClientId=c)
        self.grasp_cid, self.held = None, None
        q = self.q()
        for _ in range(60):
            self._command(q, FINGER_OPEN)
            self._step()

    def run(self, verdict, target_body: int) -> dict:
        """Carry out a reachable candidate's motion plan (``Verdict.moves``); returns what happened."""
        grasped = None
        err = 0.0
        done: list[list[np.ndarray]] = []  # the paths followed so far
        for seg in verdict.moves:
            path = [self.q(), *seg["path"][1:]] if len(seg["path"]) > 1 else [self.q(), *seg["path"]]
            self.stopped = False
            guard = self._head_on(target_body, path) if seg["gripper"] == "close" else None
            err = max(err, self.follow(path, stop=guard))
            step, before = TOUCH_STEP, 0.0
            for _ in range(TOUCH_RETRIES if guard is not None else 0):
                # a finger came down on the object's top: it lies on the object's edge, so back up, move the hand
                # towards that finger's side along the closing axis, and come in again. Once the other finger
                # touches instead, the object lies between the last two tries: the step halves (a bisection)
                side = self._touch_side(target_body) if self.stopped else None
                if side is None:
                    break
                if before and side != before:
                    step /= 2
                before = side
                shifted = self._shifted(path, side * step * self._closing_axis())
                if shifted is None:
                    break
                self.follow([self.q(), path[0]])
                self.stopped = False
                path = shifted
                err = max(err, self.follow(path, stop=self._head_on(target_body, path)))
            done.append(path)
            if self.stopped:  # the way in ran into the object: let go of nothing, back out
                self.last_grasp = {"blocked": True}
            if seg["gripper"] == "close":
                grasped = not self.stopped and self.close(target_body)
                if not grasped:
                    self.open()
                    # back out the way it came: those paths were checked against the scene, a straight line home was not
                    for back in reversed(done):
                        self.follow([self.q(), *back[::-1][1:]])
                    return {"ok": False, "reason": "grasp_failed", "tracking_error": err, **self.last_grasp}
            elif seg["gripper"] == "shut":
                self.close(None)
            elif seg["gripper"] == "open":
                self.open()
        self.open()
        return {"ok": True, "reason": "", "tracking_error": err, "grasped": grasped}
