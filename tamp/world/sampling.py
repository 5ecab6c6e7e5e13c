"""Seeded random scene families: ``table`` and ``shelf``.

Every random choice is drawn from the ``numpy.random.Generator`` passed in, so a
seed fixes the scene. Sizes are metres, angles radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tamp.geometry import yaw_quat
from tamp.world.camera import VIEWPOINT_NAMES, sample_camera
from tamp.world.meshes import MESH_CATALOG, MESHES
from tamp.world.spec import BodySpec, SceneSpec

SHAPE_SETS = ("cuboid", "mesh", "mixed")


@dataclass
class ObjectFamily:
    """Movable objects: cuboid side ranges (m) and which shapes to draw."""

    side_xy: tuple[float, float] = (0.04, 0.10)
    side_z: tuple[float, float] = (0.04, 0.12)
    mesh_size: tuple[float, float] = (0.06, 0.12)
    shapes: str = "cuboid"
    density: float = 400.0  # kg/m^3


@dataclass
class TableFamily:
    """Tables: top 0.4-1.2 m, height 0.3-0.9 m, random yaw; 2-6 objects, stacks of 2-3."""

    top_size: tuple[float, float] = (0.4, 1.2)
    height: tuple[float, float] = (0.3, 0.9)
    top_shapes: tuple[str, ...] = ("rect",)
    n_objects: tuple[int, int] = (2, 6)
    p_stack: float = 0.6
    center_x: tuple[float, float] = (0.55, 0.75)
    center_y: tuple[float, float] = (-0.15, 0.15)
    objects: ObjectFamily = field(default_factory=ObjectFamily)


@dataclass
class ShelfFamily:
    """Bookshelves opening towards the robot: 2 boards in training, 3-6 for tests."""

    n_boards: int = 2
    varied_spacing: bool = False
    width: tuple[float, float] = (0.6, 0.9)
    depth: tuple[float, float] = (0.3, 0.4)
    bottom: tuple[float, float] = (0.05, 0.35)
    spacing: tuple[float, float] = (0.30, 0.40)
    varied_spacing_range: tuple[float, float] = (0.24, 0.45)
    n_objects: tuple[int, int] = (3, 6)
    center_x: tuple[float, float] = (0.65, 0.8)
    center_y: tuple[float, float] = (-0.15, 0.15)
    yaw_jitter: float = 0.3
    objects: ObjectFamily = field(default_factory=ObjectFamily)


BOARD_THICKNESS = 0.02
PANEL_THICKNESS = 0.02
TABLE_THICKNESS = 0.03


def _color(rng: np.random.Generator) -> tuple[float, float, float, float]:
    c = rng.uniform(0.15, 0.95, size=3)
    return (float(c[0]), float(c[1]), float(c[2]), 1.0)


def _object_shape(rng: np.random.Generator, fam: ObjectFamily) -> tuple[str, str | None]:
    """("cuboid", None) or ("mesh", short mesh name)."""
    if fam.shapes == "cuboid":
        return "cuboid", None
    if fam.shapes == "mesh" or rng.random() < 0.5:
        return "mesh", MESH_CATALOG[int(rng.integers(len(MESH_CATALOG)))]
    return "cuboid", None


def _draw_object(rng: np.random.Generator, fam: ObjectFamily, index: int, max_h: float) -> BodySpec:
    """Object ``index`` (named block_<i> or <mesh>_<i>) with random size and colour, unplaced."""
    kind, mesh_name = _object_shape(rng, fam)
    name = f"block_{index}" if mesh_name is None else f"{mesh_name}_{index}"
    mesh = None if mesh_name is None else MESHES[mesh_name]
    if kind == "mesh":
        s = float(rng.uniform(*fam.mesh_size))
        s = min(s, max_h)
        size = (s, 0.0, 0.0)
        mass = 0.15
    else:
        sx, sy = rng.uniform(*fam.side_xy, size=2)
        sz = min(float(rng.uniform(*fam.side_z)), max_h)
        size = (float(sx), float(sy), sz)
        mass = float(fam.density * sx * sy * sz)
    return BodySpec(
        name=name, kind=kind, movable=True, position=(0.0, 0.0, 0.0), size=size, mesh=mesh,
        color=_color(rng), mass=mass,
    )


def object_radius(b: BodySpec) -> float:
    """Radius (m) of a footprint circle that holds the object at any yaw."""
    if b.kind == "mesh":
        return 0.5 * b.size[0]
    return 0.5 * float(np.hypot(b.size[0], b.size[1]))


def object_height(b: BodySpec) -> float:
    """Nominal height (m); meshes are scaled so their longest side is size[0]."""
    return b.size[0] if b.kind == "mesh" else b.size[2]


def _place_disjoint(
    rng: np.random.Generator,
    radii: list[float],
    inside,  # callable (xy local, radius) -> bool
    bound: tuple[float, float],
    tries: int = 200,
) -> list[np.ndarray] | None:
    """Rejection-sample non-overlapping footprint circles in a local 2D region."""
    placed: list[np.ndarray] = []
    for r in radii:
        for _ in range(tries):
            p = rng.uniform(-1.0, 1.0, size=2) * np.asarray(bound)
            if not inside(p, r):
                continue
            if all(np.linalg.norm(p - q) > r + rq + 0.01 for q, rq in zip(placed, radii)):
                placed.append(p)
                break
        else:
            return None
    return placed


def _stack_on(rng: np.random.Generator, base: BodySpec, above: list[BodySpec]) -> None:
    """Pile ``above`` on ``base``, each shifted a little from the base's centre and turned at random."""
    top_z = base.position[2] + object_height(base) / 2.0
    half_min = 0.3 * min(object_radius(base), 0.05)
    for o in above:
        off = rng.uniform(-half_min, half_min, size=2)
        o.position = (
            base.position[0] + float(off[0]), base.position[1] + float(off[1]),
            top_z + object_height(o) / 2.0,
        )
        o.orientation = tuple(yaw_quat(float(rng.uniform(-np.pi, np.pi))))
        top_z += object_height(o)


def sample_table_scene(
    rng: np.random.Generator, fam: TableFamily | None = None, viewpoint: str = "train"
) -> SceneSpec:
    """A table with 2-6 objects (some stacked) and a randomised camera."""
    fam = fam or TableFamily()
    shape = str(fam.top_shapes[int(rng.integers(len(fam.top_shapes)))])
    sx, sy = (float(v) for v in rng.uniform(*fam.top_size, size=2))
    if shape != "rect":
        sx = sy = min(sx, sy)
    h = float(rng.uniform(*fam.height))
    yaw = float(rng.uniform(-np.pi, np.pi))
    cx, cy = float(rng.uniform(*fam.center_x)), float(rng.uniform(*fam.center_y))
    table = BodySpec(
        name="table", kind="table", movable=False, position=(cx, cy, h / 2.0),
        orientation=tuple(yaw_quat(yaw)), size=(sx, sy, h), shape=shape,
        color=(0.55, 0.4, 0.25, 1.0), mass=0.0,
    )
    n = int(rng.integers(fam.n_objects[0], fam.n_objects[1] + 1))
    objs = [_draw_object(rng, fam.objects, k, max_h=0.2) for k in range(n)]

    # Stacks: objects 1..s-1 sit on object 0 of the stack.
    stack = 0
    if n >= 2 and rng.random() < fam.p_stack:
        stack = int(rng.integers(2, min(3, n) + 1))
    ground = [objs[0]] + objs[stack:] if stack else objs
    radii = [object_radius(o) for o in ground]

    def inside(p: np.ndarray, r: float) -> bool:
        inset = 0.6 * r
        if shape == "rect":
            return abs(p[0]) <= sx / 2 - inset and abs(p[1]) <= sy / 2 - inset
        rad = sx / 2 if shape == "round" else sx / 2 * np.cos(np.pi / 6)
        return float(np.linalg.norm(p)) <= rad - inset

    spots = _place_disjoint(rng, radii, inside, (sx / 2, sy / 2))
    if spots is None:  # crowded: fewer objects rather than overlap
        return sample_table_scene(rng, fam, viewpoint)
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    for o, p in zip(ground, spots):
        xy = np.array([cx, cy]) + rot @ p
        o.position = (float(xy[0]), float(xy[1]), h + object_height(o) / 2.0)
        o.orientation = tuple(yaw_quat(float(rng.uniform(-np.pi, np.pi))))
    if stack:
        _stack_on(rng, objs[0], objs[1:stack])
    extent = 0.5 * float(np.hypot(sx, sy))
    cam = sample_camera(rng, target=np.array([cx, cy, h]), extent=extent, domain="table", viewpoint=viewpoint)
    return SceneSpec(
        domain="table", bodies=[table, *objs], camera=cam, approach="top",
        meta={"table_shape": shape, "stack": stack, "viewpoint": viewpoint},
    )


def shelf_fixtures(
    cx: float, cy: float, yaw: float, width: float, depth: float, tops: list[float]
) -> tuple[BodySpec, list[BodySpec], np.ndarray, np.ndarray]:
    """The shelf frame and its boards (top surfaces at ``tops``, m); local +x is the open front.

    Returns (frame, boards, board centre xy (2,), local-to-world rotation (2, 2)).
    """
    height = tops[-1]
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    q = tuple(yaw_quat(yaw))
    frame = BodySpec(
        name="shelf_frame", kind="shelf_frame", movable=False, position=(cx, cy, height / 2.0),
        orientation=q, size=(depth, width, height), color=(0.45, 0.32, 0.2, 1.0), mass=0.0,
    )
    inner_w = width - 2 * PANEL_THICKNESS
    inner_d = depth - PANEL_THICKNESS
    board_xy = np.array([cx, cy]) + rot @ np.array([PANEL_THICKNESS / 2.0, 0.0])
    boards = [
        BodySpec(
            name=f"shelf_board_{k}", kind="shelf_board", movable=False,
            position=(float(board_xy[0]), float(board_xy[1]), top - BOARD_THICKNESS / 2.0),
            orientation=q, size=(inner_d, inner_w, BOARD_THICKNESS),
            color=(0.7, 0.55, 0.35, 1.0), mass=0.0,
        )
        for k, top in enumerate(tops)
    ]
    return frame, boards, board_xy, rot


def sample_shelf_scene(
    rng: np.random.Generator, fam: ShelfFamily | None = None, viewpoint: str = "train"
) -> SceneSpec:
    """A bookshelf with ``n_boards`` boards opening towards the robot and 3-6 objects on them."""
    fam = fam or ShelfFamily()
    if fam.n_boards < 1:
        raise ValueError(f"a shelf needs at least one board, got n_boards={fam.n_boards}")
    width = float(rng.uniform(*fam.width))
    depth = float(rng.uniform(*fam.depth))
    yaw = float(np.pi + rng.uniform(-fam.yaw_jitter, fam.yaw_jitter))  # local +x = front
    cx, cy = float(rng.uniform(*fam.center_x)), float(rng.uniform(*fam.center_y))
    # Board top surfaces, bottom to top.
    tops = [float(rng.uniform(*fam.bottom))]
    gap_range = fam.varied_spacing_range if fam.varied_spacing else fam.spacing
    gap = float(rng.uniform(*fam.spacing))
    for _ in range(fam.n_boards - 1):
        if fam.varied_spacing:
            gap = float(rng.uniform(*gap_range))
        tops.append(tops[-1] + gap)
    height = tops[-1]
    frame, boards, board_xy, rot = shelf_fixtures(cx, cy, yaw, width, depth, tops)
    inner_w = width - 2 * PANEL_THICKNESS
    inner_d = depth - PANEL_THICKNESS
    n = int(rng.integers(fam.n_objects[0], fam.n_objects[1] + 1))
    assign = rng.integers(0, fam.n_boards, size=n)
    objs: list[BodySpec] = []
    for k in range(n):
        b = int(assign[k])
        headroom = (tops[b + 1] - BOARD_THICKNESS - tops[b]) if b + 1 < len(tops) else 0.25
        objs.append(_draw_object(rng, fam.objects, k, max_h=max(headroom - 0.07, 0.03)))
    for b in range(fam.n_boards):
        on_b = [o for o, a in zip(objs, assign) if a == b]
        if not on_b:
            continue
        radii = [object_radius(o) for o in on_b]
        hx, hy = inner_d / 2.0, inner_w / 2.0

        def inside(p: np.ndarray, r: float, hx: float = hx, hy: float = hy) -> bool:
            return abs(p[0]) <= hx - r - 0.01 and abs(p[1]) <= hy - r - 0.01

        spots = _place_disjoint(rng, radii, inside, (hx, hy))
        if spots is None:
            return sample_shelf_scene(rng, fam, viewpoint)
        for o, p in zip(on_b, spots):
            xy = board_xy + rot @ p
            o.position = (float(xy[0]), float(xy[1]), tops[b] + object_height(o) / 2.0)
            o.orientation = tuple(yaw_quat(float(rng.uniform(-np.pi, np.pi))))
    front = rot @ np.array([1.0, 0.0])
    extent = 0.5 * float(np.hypot(width, height))
    cam = sample_camera(
        rng, target=np.array([cx, cy, height / 2.0]), extent=extent, domain="shelf", viewpoint=viewpoint,
    )
    return SceneSpec(
        domain="shelf", bodies=[frame, *boards, *objs], camera=cam, approach="front",
        front=(float(front[0]), float(front[1])), front_origin=(cx, cy), front_offset=depth / 2.0,
        meta={"n_boards": fam.n_boards, "board_tops": tops, "viewpoint": viewpoint},
    )


def sample_scene(
    domain: str,
    rng: np.random.Generator,
    viewpoint: str = "train",
    table: TableFamily | None = None,
    shelf: ShelfFamily | None = None,
) -> SceneSpec:
    """Draw a scene of ``domain`` ("table" or "shelf")."""
    if viewpoint not in VIEWPOINT_NAMES:
        raise ValueError(f"viewpoint {viewpoint!r} not one of {VIEWPOINT_NAMES}")
    if domain == "table":
        return sample_table_scene(rng, table, viewpoint)
    if domain == "shelf":
        return sample_shelf_scene(rng, shelf, viewpoint)
    raise ValueError(f"unknown domain {domain!r}; expected 'table' or 'shelf'")
