"""The Franka Panda: one URDF for Pinocchio (kinematics, IK) and pybullet (collisions, execution).

The URDF is pybullet_data's ``franka_panda/panda.urdf``. Pinocchio reads it
with the two finger joints locked (open), leaving the 7 arm joints whose names
and limits pybullet reads from the same file (``check_joint_tables`` compares
them). The tool frame is ``panda_grasptarget``: 10.5 cm beyond the hand flange,
between the fingertips; its z axis is the approach direction and its y axis
the direction the fingers close along.

A ``RobotBase`` places the arm in the world: position (m) of ``panda_link0``
and yaw (rad) about world z.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass

import numpy as np

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
TOOL_FRAME = "panda_grasptarget"
FINGER_OPEN = 0.04  # m per finger (8 cm opening)
MAX_GRASP_WIDTH = 0.072  # m: widest seen object side the fingers close on: they open 7.8 cm between their pads, 3 mm each side for what the camera misses
# Joint configurations (rad): 'ready' above the base, tool pointing down; 'stow' folded low to the side, out of the camera's way.
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
STOW = np.array([1.57, 0.3, 0.0, -2.6, 0.0, 2.9, 0.785])  # folded down to the base's left; placement mirrors it away from the camera
REACH = 0.855  # m: the Panda's reach from the shoulder (joint 2 axis) to the hand flange
TOOL_OFFSET = 0.105  # m from the hand flange to the tool frame (panda_grasptarget), along the approach
SHOULDER_HEIGHT = 0.333  # m above the base


def urdf_path() -> str:
    import pybullet_data

    return os.path.join(pybullet_data.getDataPath(), "franka_panda", "panda.urdf")


@dataclass(frozen=True)
class RobotBase:
    """Where the arm stands: ``position`` (3,) of its base link in the world (m), ``yaw`` (rad)."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    home: tuple[float, ...] = tuple(STOW)  # joint angles the arm rests in between skills (and when the camera looks)

    def matrix(self) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        t = np.eye(4)
        t[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        t[:3, 3] = self.position
        return t

    def shoulder(self) -> np.ndarray:
        return np.asarray(self.position, float) + [0.0, 0.0, SHOULDER_HEIGHT]

    def to_dict(self) -> dict:
        return {"position": [float(v) for v in self.position], "yaw": float(self.yaw), "home": [float(v) for v in self.home]}


@dataclass
class IKResult:
    q: np.ndarray | None  # (7,) or None
    position_error: float  # m
    rotation_error: float  # rad
    iterations: int

    @property
    def ok(self) -> bool:
        return self.q is not None


@functools.lru_cache(maxsize=1)
def _pin_model():
    import pinocchio as pin

    full = pin.buildModelFromUrdf(urdf_path())
    lock = [full.getJointId(n) for n in FINGER_JOINTS]
    q_ref = pin.neutral(full)
    for jid in lock:
        q_ref[full.joints[jid].idx_q] = FINGER_OPEN
    model = pin.buildReducedModel(full, lock, q_ref)
    return model


class PandaKinematics:
    """Forward kinematics and damped least-squares IK of the tool frame, in the world frame."""

    def __init__(self, base: RobotBase = RobotBase()) -> None:
        import pinocchio as pin

        self.pin = pin
        self.model = _pin_model()
        self.data = self.model.createData()
        self.tool = self.model.getFrameId(TOOL_FRAME)
        names = [self.model.names[j] for j in range(1, self.model.njoints)]
        if tuple(names) != ARM_JOINTS:
            raise RuntimeError(f"{urdf_path()}: expected arm joints {ARM_JOINTS}, Pinocchio reads {names}")
        self.lower = np.array(self.model.lowerPositionLimit, float)
        self.upper = np.array(self.model.upperPositionLimit, float)
        self.set_base(base)

    def set_base(self, base: RobotBase) -> None:
        self.base = base
        self.T_world_base = base.matrix()
        self.T_base_world = np.linalg.inv(self.T_world_base)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """(4, 4) world pose of the tool frame at joint angles ``q`` (7,)."""
        pin = self.pin
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        m = self.data.oMf[self.tool]
        t = np.eye(4)
        t[:3, :3], t[:3, 3] = m.rotation, m.translation
        return self.T_world_base @ t

    def within_limits(self, q: np.ndarray, margin: float = 0.0) -> bool:
        return bool((q >= self.lower + margin).all() and (q <= self.upper - margin).all())  # ndarray.all: half np.all's cost

    def ik(
        self,
        target: np.ndarray,
        seeds: list[np.ndarray] | None = None,
        rng: np.random.Generator | None = None,
        restarts: int = 4,
        max_iter: int = 120,
        pos_tol: float = 1e-3,
        rot_tol: float = 1e-2,
        damping: float = 0.05,
        stall: int = 25,
    ) -> IKResult:
        """Joint angles putting the tool frame at ``target`` (4, 4, world), within the joint limits.

        Tries each seed (default: the ready pose), then ``restarts`` uniform
        draws from ``rng``; returns the first converged solution, or
        ``IKResult(None, ...)`` with the smallest error reached. A start whose
        error (m + 0.1 m/rad) has not fallen by 2% in ``stall`` iterations is
        given up (pinned at a joint limit or at a singularity): on the shelf's
        key poses, 0.3% of the starts that converge ever stall that long, and
        most of those that fail stall within their first 20 iterations.
        """
        pin = self.pin
        goal_b = self.T_base_world @ np.asarray(target, float)
        goal = pin.SE3(goal_b[:3, :3].copy(), goal_b[:3, 3].copy())
        starts = [np.asarray(s, float) for s in (seeds if seeds else [READY])]
        if rng is not None:
            starts += [rng.uniform(self.lower, self.upper) for _ in range(restarts)]
        best = (np.inf, np.inf, 0)
        total = 0
        damp = damping**2 * np.eye(6)
        model, data, tool, lower, upper = self.model, self.data, self.tool, self.lower, self.upper
        local, sqrt = pin.LOCAL, math.sqrt
        for q0 in starts:
            q = np.minimum(np.maximum(q0, lower), upper)
            low, since = np.inf, 0  # the start's lowest error so far, and iterations since it last fell by 2%
            for it in range(max_iter):
                # one pass gives the joint placements and Jacobians; the tool frame's placement follows from them
                pin.computeJointJacobians(model, data, q)
                pin.updateFramePlacements(model, data)
                err = pin.log6(data.oMf[tool].actInv(goal)).vector  # tool-frame twist to the goal
                ev, ew = err[:3], err[3:]
                ep, er = sqrt(float(ev @ ev)), sqrt(float(ew @ ew))
                if ep < pos_tol and er < rot_tol:
                    return IKResult(q, ep, er, total + it)
                e = ep + 0.1 * er
                low, since = (e, 0) if e < 0.98 * low else (low, since + 1)
                if since >= stall:
                    break
                jac = pin.getFrameJacobian(model, data, tool, local)
                dq = jac.T @ np.linalg.solve(jac @ jac.T + damp, err)
                step = min(1.0, 0.5 / max(1e-9, float(np.abs(dq).max())))  # at most 0.5 rad per joint per iteration
                q = np.minimum(np.maximum(q + step * dq, lower), upper)
            total += it + 1
            if ep + 0.1 * er < best[0] + 0.1 * best[1]:
                best = (ep, er, total)
        return IKResult(None, best[0], best[1], total)

    def self_motion(self, q: np.ndarray, target: np.ndarray, step: float = 0.15, steps: int = 10):
        """Configurations along the arm's self-motion through ``q`` (7,), which keeps the tool at ``target`` (4, 4, world).

        The Panda has one joint more than a tool pose fixes: the elbow can
        swing about the line from shoulder to wrist with the tool held still.
        From ``q``, steps of ``step`` rad along the null space of the tool's
        Jacobian, each put back on the pose by a few DLS iterations, are
        yielded alternately on either side, ``steps`` each way at most (a side
        ends at a joint limit or where the pose is lost).
        """
        pin = self.pin

        def walk(sign):
            qc, prev = np.asarray(q, float).copy(), None
            for _ in range(steps):
                jac = pin.computeFrameJacobian(self.model, self.data, qc, self.tool, pin.LOCAL)
                n = np.linalg.svd(jac)[2][-1]  # the null direction; its sign is fixed by the side, then kept
                if prev is None:
                    n = sign * n * (1.0 if n[2] >= 0 else -1.0)
                elif n @ prev < 0:
                    n = -n
                prev = n
                r = self.ik(target, seeds=[qc + step * n], max_iter=30)
                if not r.ok:  # IK clips to the joint limits: at one the pose is lost
                    return
                qc = r.q
                yield qc

        walks = [walk(1.0), walk(-1.0)]
        while walks:  # alternately, until both sides have ended
            for w in list(walks):
                try:
                    yield next(w)
                except StopIteration:
                    walks.remove(w)

    def posture_seeds(self, target: np.ndarray, k: int = 3) -> list[np.ndarray]:
        """The ``k`` postures (``posture_library``) whose tool poses lie nearest ``target`` (4, 4, world): IK seeds.

        Nearness: metres of tool position plus 0.2 m per radian between the
        tool orientations. A posture reaching the right way round starts DLS
        in the right branch (elbow up, wrist clear), where the ready pose or a
        random draw often converges to one that collides.
        """
        goal = self.T_base_world @ np.asarray(target, float)
        poses, qs = posture_library()  # (P, 4, 4), (P, 7)
        cos = (np.einsum("pij,ij->p", poses[:, :3, :3], goal[:3, :3]) - 1.0) / 2.0  # (P,) cosine of each rotation angle
        d = np.linalg.norm(poses[:, :3, 3] - goal[:3, 3], axis=1) + 0.2 * np.arccos(np.clip(cos, -1.0, 1.0))
        return list(qs[np.argsort(d)[:k]])


# Tool poses in the base frame whose IK solutions seed IK elsewhere (PandaKinematics.posture_seeds):
# the hand horizontal, reaching forward (into a shelf) at four heights, three bearings and two distances, and pointing down (a table).
_POSTURE_POSITIONS = [(r * np.cos(b), r * np.sin(b), z) for r in (0.45, 0.65) for b in (-0.5, 0.0, 0.5) for z in (-0.1, 0.1, 0.3, 0.5)]


@functools.lru_cache(maxsize=1)
def posture_library() -> tuple[np.ndarray, np.ndarray]:
    """Tool poses in the base frame (P, 4, 4) and their joint angles (P, 7), solved once per process from the ready pose (seeded)."""
    kin = PandaKinematics(RobotBase())
    rng = np.random.default_rng(0)
    out = []
    for x, y, z in _POSTURE_POSITIONS:
        bearing = np.array([x, y, 0.0]) / np.hypot(x, y)
        side = np.array([-bearing[1], bearing[0], 0.0])
        wanted = [tool_pose(np.array([x, y, z]), bearing, s * side) for s in (1.0, -1.0)]  # horizontal, either way up
        wanted += [tool_pose(np.array([x, y, z]), np.array([0.0, 0.0, -1.0]), s * side) for s in (1.0, -1.0)]  # pointing down
        for t in wanted:
            r = kin.ik(t, seeds=[READY], rng=rng, restarts=8)
            if r.ok:
                out.append((kin.fk(r.q), r.q))
    return np.stack([t for t, _ in out]), np.stack([q for _, q in out])


def tool_pose(position: np.ndarray, approach: np.ndarray, closing: np.ndarray) -> np.ndarray:
    """(4, 4) tool pose at ``position`` with z along ``approach`` and y along ``closing`` (made orthogonal)."""
    z = np.asarray(approach, float)
    z = z / np.linalg.norm(z)
    y = np.asarray(closing, float) - float(np.dot(closing, z)) * z
    y = y / np.linalg.norm(y)
    x = np.cross(y, z)
    t = np.eye(4)
    t[:3, :3] = np.stack([x, y, z], axis=1)
    t[:3, 3] = position
    return t


def translated(pose: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(4, 4) ``pose`` moved by ``d`` (3,) in the world frame, its orientation kept."""
    out = pose.copy()
    out[:3, 3] = pose[:3, 3] + d
    return out


def load_panda(client: int, base: RobotBase | None = None, kin: PandaKinematics | None = None, flags: int = 0) -> tuple[int, dict[str, int]]:
    """The Panda's URDF loaded into a pybullet client at ``base`` (fixed), and its joint indices by name.

    With ``kin``, pybullet's joint table is checked against Pinocchio's (``check_joint_tables``).
    """
    import pybullet as p

    position, yaw = (base.position, base.yaw) if base is not None else ((0.0, 0.0, 0.0), 0.0)
    body = p.loadURDF(urdf_path(), list(position), p.getQuaternionFromEuler([0.0, 0.0, yaw]), useFixedBase=True, flags=flags,
                      physicsClientId=client)
    if kin is not None:
        check_joint_tables(client, body, kin)
    return body, joint_index(client, body)


def joint_index(client: int, body: int) -> dict[str, int]:
    """A pybullet body's joint indices by joint name."""
    import pybullet as p

    return {p.getJointInfo(body, j, physicsClientId=client)[1].decode(): j for j in range(p.getNumJoints(body, physicsClientId=client))}


def check_joint_tables(client: int, body: int, kin: PandaKinematics) -> None:
    """Raise unless pybullet's joint names and limits for ``body`` match Pinocchio's model."""
    import pybullet as p

    names = joint_index(client, body)
    for k, n in enumerate(ARM_JOINTS):
        if n not in names:
            raise RuntimeError(f"{urdf_path()}: pybullet has no joint {n}")
        info = p.getJointInfo(body, names[n], physicsClientId=client)
        if abs(info[8] - kin.lower[k]) > 1e-6 or abs(info[9] - kin.upper[k]) > 1e-6:
            raise RuntimeError(f"{n}: pybullet limits [{info[8]}, {info[9]}] differ from Pinocchio's [{kin.lower[k]}, {kin.upper[k]}]")
