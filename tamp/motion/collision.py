"""Collision checking for the arm in its own pybullet client (DIRECT, never stepped).

The scene the arm is checked against is what the planner knows: the scene
file's fixtures exactly (tables, boards, shelf frames: a static map), and every
movable segment as the world-frame box of its observed points (or the box the
planner imagines after earlier steps). A held object moves with the tool.
Self-collision covers the base, link1 and link2 against link5, link6, link7,
the hand and the fingers (the pairs the Panda's usual SRDF keeps).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from tamp.motion.panda import ARM_JOINTS, FINGER_JOINTS, FINGER_OPEN, READY, PandaKinematics, RobotBase, load_panda, urdf_path

CLEARANCE = 0.003  # m: a contact closer than this (or penetrating) is a collision
SWING_STARTS = 3  # colliding IK solutions whose self-motion ``solve`` walks before it gives up on a pose
SWING_WALK = (0.25, 6)  # rad per step, steps each way: the walk (1.5 rad each way; 0.15 rad x 10 reached as many poses for 21% more planning CPU)
PROBE_PARK = [0.0, 0.0, 100.0]  # m: where the hand probe waits between checks, out of reach of everything


@dataclass
class Held:
    """Segments carried by the tool: indices and their fixed poses (4, 4) in the tool frame."""

    segments: list[int]
    T_tool_obj: list[np.ndarray]


def _quat_from_matrix(r: np.ndarray) -> list[float]:
    w = np.sqrt(max(1e-12, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    if w > 1e-3:
        return [(r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w), w]
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = np.sqrt(max(1e-12, 1.0 + r[i, i] - r[j, j] - r[k, k])) * 2.0
    q = [0.0, 0.0, 0.0, 0.0]
    q[i] = s / 4.0
    q[j] = (r[j, i] + r[i, j]) / s
    q[k] = (r[k, i] + r[i, k]) / s
    q[3] = (r[k, j] - r[j, k]) / s
    return q


@dataclass
class CollisionScene:
    """The arm plus the known scene in one pybullet client; ``valid(q)`` is the OMPL checker."""

    base: RobotBase
    fixtures: list = field(default_factory=list)  # BodySpec of the scene's fixtures (exact shapes)
    client: int = -1

    def __post_init__(self) -> None:
        from tamp.world.sim import World
        from tamp.world.spec import CameraSpec, SceneSpec

        self.kin = PandaKinematics(self.base)
        self._world = None
        if self.fixtures:
            spec = SceneSpec("fixtures", list(self.fixtures), CameraSpec((-1.0, 0.0, 1.0), (0.0, 0.0, 0.0)))
            self._world = World(spec)
            self.client = self._world.client
        else:
            import pybullet_data

            self.client = p.connect(p.DIRECT)
            p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        c = self.client
        self.robot, idx = load_panda(c, self.base, self.kin, flags=p.URDF_USE_SELF_COLLISION)
        self.arm = [idx[n] for n in ARM_JOINTS]
        for n in FINGER_JOINTS:
            p.resetJointState(self.robot, idx[n], FINGER_OPEN, physicsClientId=c)
        hand = [idx["panda_hand_joint"], idx[FINGER_JOINTS[0]], idx[FINGER_JOINTS[1]]]
        # link pairs that can collide (as the Panda's usual SRDF has it): base, link1, link2 against link5..link7, the hand and fingers
        far = [idx["panda_joint5"], idx["panda_joint6"], idx["panda_joint7"], *hand]
        self.self_pairs = {tuple(sorted((a, b))) for a in (-1, idx["panda_joint1"], idx["panda_joint2"]) for b in far}
        self.finger_links = set(hand[1:])  # link indices of the two fingers
        self.boxes: dict[int, int] = {}  # segment index -> box body
        self.box_half: dict[int, np.ndarray] = {}
        self.box_pose: dict[int, np.ndarray] = {}  # segment index -> (4, 4) world pose of its box
        self.floor = p.loadURDF("plane.urdf", physicsClientId=c) if self._world is None else self._world.floor
        self.checks = 0
        self._geometry_key: tuple | None = None  # set_geometry's last geometry, and the boxes it made of it
        self._geometry_boxes: tuple = ([], {})
        # A second arm, the probe: its base is placed so that its tool lands on a pose asked about, and only its links
        # that the tool pose alone places (link7, the hand, the fingers) are checked. A key pose whose hand meets the
        # scene is turned down without IK; otherwise it is parked far away, out of every other check.
        self.probe = p.loadURDF(urdf_path(), PROBE_PARK, [0.0, 0.0, 0.0, 1.0], useFixedBase=True, physicsClientId=c)
        for j, v in zip(self.arm, READY):
            p.resetJointState(self.probe, j, float(v), physicsClientId=c)
        for n in FINGER_JOINTS:
            p.resetJointState(self.probe, idx[n], FINGER_OPEN, physicsClientId=c)
        self.hand_links = {idx["panda_joint7"], *hand}
        for link in range(-1, p.getNumJoints(self.probe, physicsClientId=c)):  # out of every check until asked (see hand_hits)
            p.setCollisionFilterGroupMask(self.probe, link, 0, 0, physicsClientId=c)
        # the probe's base inertial frame (what resetBasePositionAndOrientation places) in its tool frame at READY
        info = p.getDynamicsInfo(self.probe, -1, physicsClientId=c)
        inertial = np.eye(4)
        inertial[:3, :3] = np.array(p.getMatrixFromQuaternion(info[4])).reshape(3, 3)
        inertial[:3, 3] = info[3]
        self._tool_in_base = np.linalg.inv(self.kin.T_base_world @ self.kin.fk(READY)) @ inertial

    # ------------------------------------------------------------------ scene
    def set_boxes(self, lo: np.ndarray, hi: np.ndarray, indices: list[int], yaw: dict[int, tuple] | None = None) -> None:
        """Place (creating if needed) a box for each segment in ``indices`` from world bounds lo/hi (N, 3).

        ``yaw[k] = (angle, centre_xy, side_u, side_w)`` turns segment k's box to
        an oriented one with that footprint (the z range stays lo..hi).
        """
        c = self.client
        for k in indices:
            half = np.maximum((hi[k] - lo[k]) / 2.0, 0.005)
            centre = (hi[k] + lo[k]) / 2.0
            t = np.eye(4)
            if yaw is not None and k in yaw:
                a, cxy, su, sw = yaw[k]
                half = np.maximum(np.array([su / 2.0, sw / 2.0, half[2]]), 0.005)
                centre = np.array([cxy[0], cxy[1], centre[2]])
                t[:3, :3] = [[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]]
            t[:3, 3] = centre
            if k not in self.boxes or np.any(np.abs(self.box_half[k] - half) > 1e-4):
                if k in self.boxes:
                    p.removeBody(self.boxes[k], physicsClientId=c)
                shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=c)
                self.boxes[k] = p.createMultiBody(0.0, shape, -1, centre.tolist(), physicsClientId=c)
                self.box_half[k] = half
            p.resetBasePositionAndOrientation(self.boxes[k], centre.tolist(), _quat_from_matrix(t[:3, :3]), physicsClientId=c)
            self.box_pose[k] = t
        for k in list(self.boxes):
            if k not in indices:
                p.removeBody(self.boxes.pop(k), physicsClientId=c)
                self.box_half.pop(k)
                self.box_pose.pop(k)

    def set_geometry(self, geometry, movable_only: bool = True) -> None:
        """Boxes for the movable segments of ``geometry`` (all segments when there are no fixtures).

        A movable segment's box is turned to the rectangle of its observed
        footprint (``Geometry.footprint``; an axis-aligned box of a turned block is up to 41 %
        wider and would block the gripper's way beside it).
        """
        mov = geometry.movable_mask()
        tops = None if geometry.tops is None else tuple(np.asarray(t).tobytes() for t in geometry.tops)
        key = (movable_only, geometry.lo.tobytes(), geometry.hi.tobytes(), mov.tobytes(), tops)
        if key != self._geometry_key:  # the rectangles of the last geometry set are kept: a check sets it per alternative
            use = [k for k in range(len(geometry.names)) if mov[k] or not (movable_only and self.fixtures)]
            yaw = {}
            for k in use:
                if mov[k] and geometry.tops is not None and len(geometry.tops[k]) >= 3:
                    a, su, sw, centre = geometry.footprint(k)
                    yaw[k] = (a, centre, su, sw)
            self._geometry_key, self._geometry_boxes = key, (use, yaw)
        self.set_boxes(geometry.lo, geometry.hi, *self._geometry_boxes)

    # ------------------------------------------------------------------ checks
    def set_q(self, q: np.ndarray) -> None:
        # one call for the seven joints (a quarter of the time of seven resetJointState calls)
        p.resetJointStatesMultiDof(self.robot, self.arm, [[float(v)] for v in q], physicsClientId=self.client)

    def valid(self, q: np.ndarray, ignore: set[int] = frozenset(), held: Held | None = None, fingers_only: bool = False) -> bool:
        """True when ``q`` is within limits and free of self- and scene collisions.

        ``ignore``: segment indices (their boxes) the arm may touch (with
        ``fingers_only``, only the fingers may); held segments move with
        the tool and are checked against everything else.
        """
        c = self.client
        self.checks += 1
        q = np.asarray(q, float)
        if not self.kin.within_limits(q):
            return False
        self.set_q(q)
        skip = {self.boxes[k] for k in ignore if k in self.boxes}
        held_ids = set()
        if held is not None:
            t_tool = self.kin.fk(q)
            for k, t_rel in zip(held.segments, held.T_tool_obj):
                if k in self.boxes:
                    self._put_box(k, t_tool @ t_rel)
                    held_ids.add(self.boxes[k])
        p.performCollisionDetection(physicsClientId=c)
        for pt in p.getContactPoints(bodyA=self.robot, physicsClientId=c):
            other = pt[2]
            if pt[8] >= CLEARANCE:
                continue
            if other == self.robot:
                a, b = sorted((pt[3], pt[4]))
                if (a, b) in self.self_pairs:
                    return False
            elif other in held_ids:
                continue
            elif other not in skip or (fingers_only and pt[3] not in self.finger_links):
                return False
        for hid in held_ids:
            for pt in p.getContactPoints(bodyA=hid, physicsClientId=c):
                if pt[8] < -CLEARANCE and pt[2] not in held_ids and pt[2] != self.robot and pt[2] not in skip:
                    return False
        return True

    def place_held(self, held: Held, q: np.ndarray) -> None:
        """Leave the held segments' boxes where the tool at ``q`` (7,) holds them (a release)."""
        t_tool = self.kin.fk(q)
        for k, t_rel in zip(held.segments, held.T_tool_obj):
            if k in self.boxes:
                self.box_pose[k] = t_tool @ t_rel
                self._put_box(k, self.box_pose[k])

    def _put_box(self, k: int, t: np.ndarray) -> None:
        """Move segment k's box to the world pose ``t`` (4, 4)."""
        p.resetBasePositionAndOrientation(self.boxes[k], t[:3, 3].tolist(), _quat_from_matrix(t[:3, :3]), physicsClientId=self.client)

    def _what(self, body: int, inv: dict[int, int], names: list[str] | None = None) -> str:
        """A body the arm touches, for messages: a segment's name (or "segment k"), "floor" or "fixture"."""
        if body in inv:
            return names[inv[body]] if names else f"segment {inv[body]}"
        return "floor" if body == self.floor else "fixture"

    def hand_hits(self, pose: np.ndarray, ignore: set[int] = frozenset(), fingers_only: bool = False) -> list[str]:
        """What the hand (link7, hand, fingers: placed by the tool pose alone) touches with the tool at ``pose`` (4, 4).

        The same contacts ``valid`` would find on those links in any arm
        configuration reaching ``pose`` (self-contacts aside), found without IK.
        """
        c = self.client
        t = pose @ self._tool_in_base
        p.resetBasePositionAndOrientation(self.probe, t[:3, 3].tolist(), _quat_from_matrix(t[:3, :3]), physicsClientId=c)
        for link in self.hand_links:
            p.setCollisionFilterGroupMask(self.probe, link, 1, -1, physicsClientId=c)
        try:
            p.performCollisionDetection(physicsClientId=c)
            skip = {self.boxes[k] for k in ignore if k in self.boxes}
            inv = {b: k for k, b in self.boxes.items()}
            out = set()
            for pt in p.getContactPoints(bodyA=self.probe, physicsClientId=c):
                other = pt[2]
                if pt[3] not in self.hand_links or pt[8] >= CLEARANCE or other == self.robot:
                    continue
                if other in skip and not (fingers_only and pt[3] not in self.finger_links):
                    continue
                out.add(self._what(other, inv))
            return sorted(out)
        finally:
            for link in self.hand_links:
                p.setCollisionFilterGroupMask(self.probe, link, 0, 0, physicsClientId=c)
            p.resetBasePositionAndOrientation(self.probe, PROBE_PARK, [0.0, 0.0, 0.0, 1.0], physicsClientId=c)

    def solve(self, pose: np.ndarray, seeds: list[np.ndarray], rng: np.random.Generator, restarts: int = 6,
              ignore: set[int] = frozenset(), held: Held | None = None, fingers_only: bool = False):
        """A collision-free IK solution for the tool pose (4, 4): each seed, the nearest postures of the library, then random restarts;
        when every solution found collides, the first ``SWING_STARTS`` of them walked along their self-motion
        (``PandaKinematics.self_motion``: the elbow swung, the tool held still).

        Returns (q or None, reason) with reason "" | "ik" (no solution within the
        joint limits) | "collision: <what>" (every solution collides). A pose
        whose hand alone meets the scene (``hand_hits``) is turned down first.
        """
        if held is None:
            hand = self.hand_hits(pose, ignore, fingers_only)
            if hand:
                return None, "collision: " + ", ".join(hand)
        hit: list[str] = []
        starts = list(seeds) + self.kin.posture_seeds(pose) + [rng.uniform(self.kin.lower, self.kin.upper) for _ in range(restarts)]
        colliding = []
        for s in starts:
            r = self.kin.ik(pose, seeds=[s])
            if not r.ok:
                continue
            if self.valid(r.q, ignore, held, fingers_only):
                return r.q, ""
            colliding.append(r.q)
            if not hit:
                hit = self.collisions(r.q, ignore=set() if fingers_only else ignore) or ["held object"]
        for q0 in colliding[:SWING_STARTS]:  # the elbow swung about the shoulder-wrist line, the tool held still
            for q in self.kin.self_motion(q0, pose, *SWING_WALK):
                if self.valid(q, ignore, held, fingers_only):
                    return q, ""
        return None, ("collision: " + ", ".join(hit)) if hit else "ik"

    def collisions(self, q: np.ndarray, names: list[str] | None = None, ignore: set[int] = frozenset()) -> list[str]:
        """What the arm at ``q`` touches (for messages): 'self', 'fixture', 'floor' or segment names, less the ``ignore``d segments."""
        c = self.client
        self.set_q(q)
        p.performCollisionDetection(physicsClientId=c)
        inv = {b: k for k, b in self.boxes.items()}
        out = set()
        for pt in p.getContactPoints(bodyA=self.robot, physicsClientId=c):
            if pt[8] >= CLEARANCE:
                continue
            if pt[2] == self.robot:
                if tuple(sorted((pt[3], pt[4]))) in self.self_pairs:
                    out.add("self")
            elif pt[2] not in inv or inv[pt[2]] not in ignore:
                out.add(self._what(pt[2], inv, names))
        return sorted(out)

    def close(self) -> None:
        if self._world is not None:
            self._world.close()
        elif p.isConnected(self.client):
            p.disconnect(self.client)
