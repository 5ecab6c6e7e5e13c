"""The pybullet world a scene spec builds: segments, physics, contacts, faults.

A ``World`` owns one pybullet client (DIRECT unless ``gui=True``). Its floor is
not a segment. Segment ``i`` is the body ``segments[i].body_id``; its pose is
the centre (m) and orientation (quaternion x, y, z, w) of its bounding box.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pybullet as p
import pybullet_data

from tamp.geometry import box_corners, quat_to_matrix
from tamp.world.camera import CameraModel, Frame, render
from tamp.relations import CONTACT_DISTANCE, SegmentBoxes, compute_relations
from tamp.world.meshes import load_mesh_body, unit_extent
from tamp.world.sampling import PANEL_THICKNESS, TABLE_THICKNESS
from tamp.world.spec import BodySpec, SceneSpec

log = logging.getLogger(__name__)

TIME_STEP = 1.0 / 240.0
FLOOR_RGBA = [1.0, 1.0, 1.0, 1.0]  # pybullet_data's plane.urdf: white, under its checker texture
WORKSPACE_RADIUS = 2.5  # m from the camera's look-at point
PENETRATION_TOLERANCE = 0.003  # m


class SimulationFault(RuntimeError):
    """The simulation left its valid envelope (reason in ``reason``)."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


@dataclass
class Segment:
    """A scene body as the perception and relation code see it.

    local_center: (3,) box centre in the body frame (m); half_extents: (3,) (m);
    footprint: (V, 2) top outline in the body frame's xy, relative to the box centre.
    """

    name: str
    body_id: int
    movable: bool
    kind: str
    local_center: np.ndarray
    half_extents: np.ndarray
    footprint: np.ndarray


def _rect(hx: float, hy: float) -> np.ndarray:
    return np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])


def _ngon(r: float, n: int) -> np.ndarray:
    a = np.arange(n) * 2 * np.pi / n
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


# Connecting a headless client costs as much as building a scene, so a closed world's client is reset (every body and
# constraint removed) for the next world of the process; each world sets the engine parameters again (tests/world).
_SPARE_CLIENTS: list[int] = []
MAX_SPARE_CLIENTS = 2


def _direct_client() -> int:
    while _SPARE_CLIENTS:
        c = _SPARE_CLIENTS.pop()
        if p.isConnected(c):
            return c
    return p.connect(p.DIRECT)


class World:
    """A built scene in its own pybullet client."""

    def __init__(self, spec: SceneSpec, gui: bool = False) -> None:
        spec.validate()
        self.spec = spec
        if gui:
            from tamp.world.display import check_display

            check_display()
        self.client = p.connect(p.GUI) if gui else _direct_client()
        self._gui = gui
        c = self.client
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(TIME_STEP, physicsClientId=c)
        p.setPhysicsEngineParameter(numSolverIterations=50, deterministicOverlappingPairs=1, physicsClientId=c)
        self.floor = p.loadURDF("plane.urdf", physicsClientId=c)
        p.changeDynamics(self.floor, -1, lateralFriction=0.6, physicsClientId=c)
        self.segments: list[Segment] = [self._build(b) for b in spec.bodies]
        self.camera = CameraModel.from_spec(spec.camera)
        self._center = np.asarray(spec.camera.target, float)

    # ------------------------------------------------------------------ building
    def _shape(self, kind: int, half: np.ndarray, color, offset=(0.0, 0.0, 0.0), **kw) -> tuple[int, int]:
        c = self.client
        if kind == p.GEOM_BOX:
            col = p.createCollisionShape(kind, halfExtents=half.tolist(), collisionFramePosition=offset, physicsClientId=c)
            vis = p.createVisualShape(kind, halfExtents=half.tolist(), rgbaColor=color, visualFramePosition=offset, physicsClientId=c)
        elif kind == p.GEOM_CYLINDER:
            col = p.createCollisionShape(kind, radius=kw["radius"], height=kw["length"], collisionFramePosition=offset, physicsClientId=c)
            vis = p.createVisualShape(kind, radius=kw["radius"], length=kw["length"], rgbaColor=color, visualFramePosition=offset, physicsClientId=c)
        else:  # convex mesh from vertices
            col = p.createCollisionShape(p.GEOM_MESH, vertices=kw["vertices"], collisionFramePosition=offset, physicsClientId=c)
            vis = p.createVisualShape(p.GEOM_MESH, vertices=kw["vertices"], indices=kw["indices"], rgbaColor=color, visualFramePosition=offset, physicsClientId=c)
        return col, vis

    def _compound(self, b: BodySpec, base: tuple[int, int], links: list[tuple[int, int, list[float]]]) -> int:
        """A fixed body whose base frame is the box centre; extra parts as fixed links."""
        return p.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=base[0], baseVisualShapeIndex=base[1],
            basePosition=b.position, baseOrientation=b.orientation,
            linkMasses=[0.0] * len(links),
            linkCollisionShapeIndices=[lk[0] for lk in links],
            linkVisualShapeIndices=[lk[1] for lk in links],
            linkPositions=[lk[2] for lk in links],
            linkOrientations=[[0, 0, 0, 1]] * len(links),
            linkInertialFramePositions=[[0, 0, 0]] * len(links),
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * len(links),
            linkParentIndices=[0] * len(links),
            linkJointTypes=[p.JOINT_FIXED] * len(links),
            linkJointAxis=[[0, 0, 1]] * len(links),
            physicsClientId=self.client,
        )

    def _build(self, b: BodySpec) -> Segment:
        build = {"cuboid": self._build_cuboid, "mesh": self._build_mesh, "table": self._build_table, "shelf_board": self._build_board}
        seg = build.get(b.kind, self._build_frame)(b)
        p.changeDynamics(seg.body_id, -1, lateralFriction=0.6, spinningFriction=0.001, rollingFriction=0.0001, physicsClientId=self.client)
        return seg

    def _build_cuboid(self, b: BodySpec) -> Segment:
        """A box."""
        color, size, zero = list(b.color), np.asarray(b.size, float), np.zeros(3)
        c = self.client
        half = size / 2.0
        col, vis = self._shape(p.GEOM_BOX, half, color)
        bid = p.createMultiBody(b.mass, col, vis, basePosition=b.position, baseOrientation=b.orientation, physicsClientId=c)
        return Segment(b.name, bid, b.movable, b.kind, zero, half, _rect(half[0], half[1]))

    def _build_mesh(self, b: BodySpec) -> Segment:
        """A mesh scaled to the spec's size, its box centre placed at the spec's position."""
        color, size = list(b.color), np.asarray(b.size, float)
        c = self.client
        assert b.mesh is not None
        scale = float(size[0]) / unit_extent(c, b.mesh)
        bid = load_mesh_body(c, b.mesh, scale, b.mass)
        lo, hi = (np.asarray(v) for v in p.getAABB(bid, physicsClientId=c))
        base_pos = np.asarray(p.getBasePositionAndOrientation(bid, physicsClientId=c)[0])
        local_c = (lo + hi) / 2.0 - base_pos
        half = (hi - lo) / 2.0
        pos = np.asarray(b.position) - quat_to_matrix(np.asarray(b.orientation)) @ local_c
        p.resetBasePositionAndOrientation(bid, pos.tolist(), b.orientation, physicsClientId=c)
        p.changeVisualShape(bid, -1, rgbaColor=color, physicsClientId=c)
        if b.mass > 0:
            p.changeDynamics(bid, -1, mass=b.mass, physicsClientId=c)
        return Segment(b.name, bid, b.movable, b.kind, local_c, half, _rect(half[0], half[1]))

    def _build_table(self, b: BodySpec) -> Segment:
        """A rectangular, round or hexagonal top on legs."""
        color, size, zero = list(b.color), np.asarray(b.size, float), np.zeros(3)
        sx, sy, h = size
        t = TABLE_THICKNESS
        top_off = [0.0, 0.0, h / 2.0 - t / 2.0]
        leg_len = h - t
        if b.shape == "rect":
            top = self._shape(p.GEOM_BOX, np.array([sx / 2, sy / 2, t / 2]), color, offset=top_off)
            fp = _rect(sx / 2, sy / 2)
            inset = 0.05
            leg_xy = [(sx / 2 - inset) * i for i in (-1, 1)], [(sy / 2 - inset) * j for j in (-1, 1)]
            legs = [(x, y) for x in leg_xy[0] for y in leg_xy[1]]
        else:
            r = sx / 2.0
            if b.shape == "round":
                top = self._shape(p.GEOM_CYLINDER, zero, color, offset=top_off, radius=r, length=t)
                fp = _ngon(r, 32)
            else:
                ring = _ngon(r, 6)
                verts = [[x, y, z] for z in (-t / 2, t / 2) for x, y in ring]
                idx = []
                for k in range(6):  # side quads and top/bottom fans
                    a, bb = k, (k + 1) % 6
                    idx += [a, bb, 6 + bb, a, 6 + bb, 6 + a]
                for k in range(1, 5):
                    idx += [0, k + 1, k, 6, 6 + k, 6 + k + 1]
                top = self._shape(-1, zero, color, offset=top_off, vertices=verts, indices=idx)
                fp = ring
            legs = [(0.0, 0.0)]
        leg_shapes = []
        for x, y in legs:
            col, vis = self._shape(p.GEOM_BOX, np.array([0.02, 0.02, leg_len / 2]), color)
            leg_shapes.append((col, vis, [x, y, -t / 2.0]))
        bid = self._compound(b, top, leg_shapes)
        return Segment(b.name, bid, False, b.kind, zero, size / 2.0, fp)

    def _build_board(self, b: BodySpec) -> Segment:
        """One shelf board."""
        color, size, zero = list(b.color), np.asarray(b.size, float), np.zeros(3)
        half = size / 2.0
        base = self._shape(p.GEOM_BOX, half, color)
        bid = self._compound(b, base, [])
        return Segment(b.name, bid, False, b.kind, zero, half, _rect(half[0], half[1]))

    def _build_frame(self, b: BodySpec) -> Segment:
        """The shelf frame: back panel as base, side panels as links; local +x is the open front."""
        color, size, zero = list(b.color), np.asarray(b.size, float), np.zeros(3)
        d, w, h = size
        tp = PANEL_THICKNESS
        back = self._shape(p.GEOM_BOX, np.array([tp / 2, w / 2, h / 2]), color, offset=[-d / 2 + tp / 2, 0, 0])
        sides = []
        for sgn in (-1, 1):
            col, vis = self._shape(p.GEOM_BOX, np.array([d / 2, tp / 2, h / 2]), color)
            sides.append((col, vis, [0.0, sgn * (w / 2 - tp / 2), 0.0]))
        bid = self._compound(b, back, sides)
        return Segment(b.name, bid, False, b.kind, zero, size / 2.0, _rect(d / 2, w / 2))

    # ------------------------------------------------------------------ state
    @property
    def names(self) -> list[str]:
        return [s.name for s in self.segments]

    @property
    def movable(self) -> np.ndarray:
        return np.array([s.movable for s in self.segments], dtype=bool)

    @property
    def body_ids(self) -> list[int]:
        return [s.body_id for s in self.segments]

    def index(self, name: str) -> int:
        for i, s in enumerate(self.segments):
            if s.name == name:
                return i
        raise KeyError(f"no segment named {name!r}; segments are {self.names}")

    def poses(self) -> np.ndarray:
        """(N, 7) box centre (m) and orientation quaternion of every segment."""
        out = np.zeros((len(self.segments), 7))
        for i, s in enumerate(self.segments):
            pos, orn = p.getBasePositionAndOrientation(s.body_id, physicsClientId=self.client)
            r = quat_to_matrix(np.asarray(orn))
            out[i, :3] = np.asarray(pos) + r @ s.local_center
            out[i, 3:] = orn
        return out

    def snapshot(self) -> np.ndarray:
        """(N, 7) base position and quaternion of every segment's body, for ``restore``."""
        out = np.zeros((len(self.segments), 7))
        for i, s in enumerate(self.segments):
            pos, orn = p.getBasePositionAndOrientation(s.body_id, physicsClientId=self.client)
            out[i, :3], out[i, 3:] = pos, orn
        return out

    def restore(self, state: np.ndarray) -> None:
        """Put every body back where ``snapshot`` saw it, at rest."""
        if state.shape != (len(self.segments), 7):
            raise ValueError(f"state of shape {state.shape} does not fit {len(self.segments)} segments")
        for s, row in zip(self.segments, state):
            p.resetBasePositionAndOrientation(s.body_id, row[:3].tolist(), row[3:].tolist(), physicsClientId=self.client)
            p.resetBaseVelocity(s.body_id, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=self.client)

    def oriented_boxes(self, poses: np.ndarray | None = None) -> np.ndarray:
        """(N, 10): box centre (3), half extents (3), quaternion (4) in the world frame."""
        poses = self.poses() if poses is None else poses
        half = np.stack([s.half_extents for s in self.segments])
        return np.concatenate([poses[:, :3], half, poses[:, 3:]], axis=1)

    def corners(self, poses: np.ndarray | None = None) -> np.ndarray:
        """(N, 8, 3) world-frame corners of every segment's oriented box."""
        poses = self.poses() if poses is None else poses
        return np.stack(
            [box_corners(poses[i, :3], s.half_extents, quat_to_matrix(poses[i, 3:])) for i, s in enumerate(self.segments)]
        )

    def segment_boxes(self, view_rotation: np.ndarray | None = None, poses: np.ndarray | None = None) -> SegmentBoxes:
        """Boxes for the relation rules, axis aligned in the view frame."""
        view = self.camera.view_rotation if view_rotation is None else view_rotation
        poses = self.poses() if poses is None else poses
        corners = self.corners(poses) @ view.T  # (N, 8, 3) in the view frame
        footprints = []
        for i, s in enumerate(self.segments):
            r = quat_to_matrix(poses[i, 3:])
            fp3 = np.concatenate([s.footprint, np.zeros((len(s.footprint), 1))], axis=1)
            footprints.append((fp3 @ r.T + poses[i, :3])[:, :2])
        ext = np.array([2.0 * min(s.half_extents[0], s.half_extents[1]) for s in self.segments])
        return SegmentBoxes(
            lo=corners.min(1), hi=corners.max(1), footprints=tuple(footprints),
            min_horizontal_extent=ext, centers_world=poses[:, :3],
        )

    def contact_matrix(self, distance: float = CONTACT_DISTANCE) -> np.ndarray:
        """(N, N) symmetric bool: bodies closer than ``distance`` (m) per the physics engine."""
        n = len(self.segments)
        out = np.zeros((n, n), dtype=bool)
        for i in range(n):
            for j in range(i + 1, n):
                pts = p.getClosestPoints(self.segments[i].body_id, self.segments[j].body_id, distance, physicsClientId=self.client)
                out[i, j] = out[j, i] = len(pts) > 0
        return out

    def relations(self, poses: np.ndarray | None = None) -> np.ndarray:
        """Ground-truth relation tensor (N, N, 8) in this world's camera view frame."""
        return compute_relations(self.segment_boxes(poses=poses), self.contact_matrix())

    def render(self, camera=None, floor: bool = True) -> Frame:
        """The robot's camera (or ``camera``, a ``CameraSpec``): RGB, depth and the body-id mask.

        ``floor=False`` leaves the floor out (its pixels read as background, id -1): perception
        uses only the segments' pixels, nothing lies below the floor, and the textured floor
        is four fifths of the TinyRenderer's time.
        """
        if floor:
            return render(self.client, camera or self.spec.camera)
        p.changeVisualShape(self.floor, -1, rgbaColor=[1.0, 1.0, 1.0, 0.0], physicsClientId=self.client)
        try:
            return render(self.client, camera or self.spec.camera)
        finally:
            p.changeVisualShape(self.floor, -1, rgbaColor=FLOOR_RGBA, physicsClientId=self.client)

    # ------------------------------------------------------------------ physics
    def step(self, n: int = 1) -> None:
        for _ in range(n):
            p.stepSimulation(physicsClientId=self.client)

    def max_speed(self) -> tuple[float, float]:
        """Largest linear (m/s) and angular (rad/s) speed over movable segments."""
        lin, ang = 0.0, 0.0
        for s in self.segments:
            if s.movable:
                v, w = p.getBaseVelocity(s.body_id, physicsClientId=self.client)
                lin, ang = max(lin, float(np.linalg.norm(v))), max(ang, float(np.linalg.norm(w)))
        return lin, ang

    def settle(self, max_time: float = 3.0, min_time: float = 0.1, lin_tol: float = 0.005, ang_tol: float = 0.05) -> bool:
        """Step until every movable body rests; False if still moving after ``max_time`` s."""
        steps = 0
        check_every = 12
        while steps * TIME_STEP < max_time:
            self.step(check_every)
            steps += check_every
            if steps * TIME_STEP >= min_time:
                lin, ang = self.max_speed()
                if lin < lin_tol and ang < ang_tol:
                    return True
        return False

    def penetrations(self, tolerance: float = PENETRATION_TOLERANCE) -> list[tuple[str, str, float]]:
        """Pairs of segments (and the floor) interpenetrating by more than ``tolerance`` (m)."""
        out = []
        ids = self.body_ids + [self.floor]
        names = self.names + ["floor"]
        for i in range(len(ids)):
            for j in range(i + 1, len(ids)):
                if not (i < len(self.segments) and self.segments[i].movable) and not (
                    j < len(self.segments) and self.segments[j].movable
                ):
                    continue  # fixture-fixture overlaps are by construction (legs, boards in frame)
                pts = p.getClosestPoints(ids[i], ids[j], 0.0, physicsClientId=self.client)
                depth = min((pt[8] for pt in pts), default=0.0)
                if depth < -tolerance:
                    out.append((names[i], names[j], float(-depth)))
        return out

    def check_workspace(self) -> None:
        """Raise SimulationFault if a movable body left the workspace or the state is not finite."""
        poses = self.poses()
        if not np.all(np.isfinite(poses)):
            raise SimulationFault("non_finite_state")
        for i, s in enumerate(self.segments):
            if not s.movable:
                continue
            d = float(np.linalg.norm(poses[i, :2] - self._center[:2]))
            if d > WORKSPACE_RADIUS or poses[i, 2] < -0.05:
                raise SimulationFault("left_workspace", f"{s.name} at {np.round(poses[i, :3], 3).tolist()}")

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            if self._gui or len(_SPARE_CLIENTS) >= MAX_SPARE_CLIENTS:
                p.disconnect(self.client)
            else:  # emptied and kept for the next world of this process
                p.resetSimulation(physicsClientId=self.client)
                _SPARE_CLIENTS.append(self.client)
        self.client = None  # type: ignore[assignment]

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
