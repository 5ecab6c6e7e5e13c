"""Scene files (YAML): what the simulator builds for a problem.

Two forms. A seeded scene family (the data generator's)::

    family: {domain: shelf, seed: 3, episode: 0, boards: 2, viewpoint: train, shapes: cuboid}

(``attempt``: start from that draw of the episode, as the data generator's record names it)

or explicit bodies::

    domain: table
    camera: {seed: 0}                  # drawn from the domain's viewpoint range (or eye/target/fov_deg)
    fixtures:
      - {name: table, kind: table, position: [0.65, 0.0], size: [0.8, 0.6, 0.6], yaw: 0.0, shape: rect}
      # a shelf: {kind: shelf, position: [0.75, 0.0], yaw: 3.1416, width: 0.7, depth: 0.35, boards: [0.1, 0.45]}
    objects:
      - {name: block_0, size: [0.05, 0.06, 0.08], on: table, at: [0.55, -0.1], yaw: 0.3}
      - {name: block_1, size: [0.05, 0.05, 0.05], on: block_0}
      - {name: duck, mesh: duck_vhacd.urdf, size: 0.08, on: table, offset: [0.1, 0.1]}
      - {name: block_2, size: [0.05, 0.05, 0.05], position: [0.7, 0.1, 0.625]}

Units are metres and radians. ``position`` of a fixture is its centre on the
floor (x, y); of an object, its box centre (x, y, z). ``on: NAME`` rests an
object on a fixture or an earlier object: ``at`` is a world (x, y), ``offset``
an (x, y) in the support's own frame, the default its centre. ``size`` of a
cuboid is its three sides; of a mesh (``.urdf``, ``.obj``, ``.stl``, absolute,
relative to the scene file, or in ``pybullet_data``), its longest side.
Shelf boards are named ``shelf_board_0`` (lowest) upwards, the frame
``shelf_frame``.

Everything is checked before the simulator sees it (``tamp.world.layout``
checks that objects rest on a support, inside its outline, and do not
interpenetrate); every error names the file and the body.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tamp.geometry import yaw_quat
from tamp.inputs import InputError, finite_number, read_text, short
from tamp.world.layout import LayoutError, Support, check_layout
from tamp.world.spec import TABLE_SHAPES, BodySpec, CameraSpec, SceneSpec

OBJECT_KEYS = {"name", "size", "on", "at", "offset", "yaw", "position", "mesh", "color", "mass"}
TABLE_KEYS = {"name", "kind", "position", "size", "yaw", "shape"}
SHELF_KEYS = {"kind", "position", "yaw", "width", "depth", "boards"}
CAMERA_KEYS = {"seed", "viewpoint", "eye", "target", "fov_deg", "width", "height"}
TOP_KEYS = {"domain", "camera", "fixtures", "objects", "family", "viewpoint", "robot"}
FAMILY_KEYS = {"domain", "seed", "episode", "attempt", "objects", "boards", "varied_boards", "viewpoint", "shapes", "table_shapes"}
PALETTE = [(0.85, 0.25, 0.2, 1), (0.2, 0.55, 0.85, 1), (0.3, 0.75, 0.35, 1), (0.95, 0.75, 0.2, 1),
           (0.6, 0.35, 0.75, 1), (0.95, 0.5, 0.15, 1), (0.4, 0.8, 0.8, 1), (0.8, 0.4, 0.6, 1)]

# What a scene may hold (m, kg): outside these a body is a typo, not a scene.
COORD_LIMIT = 20.0  # |x|, |y|, |z| of any position
OBJECT_SIDE = (0.005, 1.0)
MESH_SIZE = (0.01, 1.0)
OBJECT_MASS = (1e-3, 50.0)
TABLE_SIDE, TABLE_HEIGHT = (0.1, 5.0), (0.05, 2.0)
SHELF_WIDTH, SHELF_DEPTH, BOARD_TOP = (0.2, 3.0), (0.1, 2.0), (0.0, 3.0)
MAX_OBJECTS, MAX_FIXTURES, MAX_BOARDS = 32, 4, 12
REST_GAP = 0.001  # m an object is dropped above its support


class _Loader(yaml.SafeLoader):
    """Safe YAML whose booleans are only true/false (YAML 1.1 would read the key ``on`` as true); no aliases."""

    def compose_node(self, parent, index):  # noqa: ANN001 - PyYAML's signature
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise yaml.composer.ComposerError(None, None, "aliases (*name) are not allowed in scene files", mark)
        return super().compose_node(parent, index)


_Loader.yaml_implicit_resolvers = {k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
                                   for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))


class SceneFileError(ValueError):
    """A scene file that cannot be built; the message names the file and the body or line."""


def _num(v: Any, what: str, where: str, lo: float | None = None, hi: float | None = None, lo_open: bool = False) -> float:
    try:
        return finite_number(v, what, lo, hi, lo_open=lo_open)
    except InputError as exc:
        raise SceneFileError(f"{where}: {exc}") from None


def _vec(v: Any, n: int, what: str, where: str, lo: float = -COORD_LIMIT, hi: float = COORD_LIMIT) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise SceneFileError(f"{where}: {what} must be a list of {n} numbers, got {short(v)}")
    return tuple(_num(x, what, where, lo, hi) for x in v)


def _check_keys(d: Any, allowed: set[str], where: str) -> None:
    if not isinstance(d, dict):
        raise SceneFileError(f"{where}: expected a mapping, got {short(d)}")
    extra = sorted(str(k) for k in set(d) - allowed)
    if extra:
        raise SceneFileError(f"{where}: unknown key(s) {short(extra)} (allowed: {', '.join(sorted(allowed))})")


def load_scene(path: str | Path) -> SceneSpec:
    """Build the SceneSpec a scene file describes (errors name the file and the body)."""
    path = Path(path)
    try:
        doc = yaml.load(read_text(path, "scene file"), Loader=_Loader)
    except InputError as exc:
        raise SceneFileError(str(exc)) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        raise SceneFileError(f"{where}: invalid YAML ({str(getattr(exc, 'problem', None) or exc)[:120]})") from None
    return spec_from_document(doc, path)


def spec_from_document(doc: Any, path: str | Path = "<scene document>") -> SceneSpec:
    """The SceneSpec of a scene document already read (``path`` names it in errors, and meshes are found beside it)."""
    path = Path(path)
    _check_keys(doc, TOP_KEYS, str(path))
    if "family" in doc:
        spec = _family(doc["family"], path)
        spec.robot = _robot(doc.get("robot"), path)
        return spec
    return _explicit(doc, path)


def _family(f: Any, path: Path) -> SceneSpec:
    from tamp.data.episode import EpisodeRejected, GenerationConfig, episode_rng, reset_world
    from tamp.world.sim import SimulationFault

    where = f"{path}: family"
    _check_keys(f, FAMILY_KEYS, where)
    for k in ("domain", "seed"):
        if k not in f:
            raise SceneFileError(f"{where}: needs {k!r}")
    seed = int(_num(f["seed"], "seed", where, 0, 2**31 - 1))
    episode = int(_num(f.get("episode", 0), "episode", where, 0, 2**31 - 1))
    try:
        cfg = GenerationConfig(
            domain=f["domain"], viewpoint=f.get("viewpoint", "train"), shapes=f.get("shapes", "cuboid"),
            n_boards=int(_num(f.get("boards", 2), "boards", where, 1, MAX_BOARDS)), varied_boards=f.get("varied_boards", False) is True,
            table_shapes=tuple(f.get("table_shapes", ["rect"])),
            objects=tuple(int(_num(v, "objects", where, 1, 12)) for v in f["objects"]) if "objects" in f else None,
        )
        cfg.validate()
    except (ValueError, TypeError, KeyError) as exc:
        raise SceneFileError(f"{where}: {str(exc)[:160]}") from None
    first = int(_num(f.get("attempt", 0), "attempt", where, 0, cfg.max_attempts - 1))  # the data generator's attempt, when known
    for attempt in range(first, cfg.max_attempts):
        try:
            world = reset_world(cfg, episode_rng(seed, episode, attempt))
        except (EpisodeRejected, SimulationFault):
            continue
        spec = world.spec
        world.close()
        spec.meta.update({"family_seed": seed, "family_episode": episode, "family_attempt": attempt})
        return spec
    raise SceneFileError(f"{where}: no stable scene in {cfg.max_attempts} attempts for seed {seed}")


def _explicit(doc: dict, path: Path) -> SceneSpec:
    domain = doc.get("domain")
    if domain not in ("table", "shelf"):
        raise SceneFileError(f"{path}: 'domain' must be 'table' or 'shelf', got {short(domain)}")
    fixtures = doc.get("fixtures") or []
    if not isinstance(fixtures, list) or not fixtures or len(fixtures) > MAX_FIXTURES:
        raise SceneFileError(f"{path}: 'fixtures' must list 1 to {MAX_FIXTURES} fixtures (a table or a shelf)")
    scene = _Scene()
    for k, fx in enumerate(fixtures):
        _fixture(fx, f"{path}: fixture {k + 1}", scene)
    objects = doc.get("objects") or []
    if not isinstance(objects, list) or not objects or len(objects) > MAX_OBJECTS:
        raise SceneFileError(f"{path}: 'objects' must list 1 to {MAX_OBJECTS} movable objects")
    for k, ob in enumerate(objects):
        _object(ob, k, path, scene)
    camera = _camera(doc.get("camera", {}), doc.get("viewpoint", "train"), domain, scene.look, scene.extent, path)
    spec = SceneSpec(domain=domain, bodies=scene.bodies, camera=camera, approach=scene.approach, meta={"scene_file": str(path)},
                     robot=_robot(doc.get("robot"), path), **scene.shelf_info)
    try:
        spec.validate()
        check_layout(scene.placed, scene.supports)
    except (ValueError, LayoutError) as exc:
        raise SceneFileError(f"{path}: {exc}") from None
    return spec


class _Scene:
    """What the fixtures and objects read so far add up to."""

    def __init__(self) -> None:
        self.bodies: list[BodySpec] = []
        self.supports: dict[str, Support] = {}  # name -> what can carry an object
        self.placed: list[tuple[BodySpec, str | None]] = []  # movable body, the support it was put on (None: given position)
        self.shelf_info: dict[str, Any] = {}
        self.approach = "top"
        self.look, self.extent = np.zeros(3), 0.3

    def add_support(self, name: str, where: str, support: Support) -> None:
        if name in self.supports:
            raise SceneFileError(f"{where}: name {short(name)} is used twice")
        self.supports[name] = support


def _fixture(fx: Any, where: str, scene: _Scene) -> None:
    if not isinstance(fx, dict):
        raise SceneFileError(f"{where}: expected a mapping, got {short(fx)}")
    kind = fx.get("kind")
    if kind == "table":
        _table(fx, where, scene)
    elif kind == "shelf":
        _shelf(fx, where, scene)
    else:
        raise SceneFileError(f"{where}: kind must be 'table' or 'shelf', got {short(kind)}")


def _table(fx: dict, where: str, scene: _Scene) -> None:
    _check_keys(fx, TABLE_KEYS, where)
    name = fx.get("name", "table")
    if not isinstance(name, str) or not name:
        raise SceneFileError(f"{where}: 'name' must be a non-empty string, got {short(name)}")
    x, y = _vec(fx.get("position"), 2, "position (x, y)", where)
    if not isinstance(fx.get("size"), (list, tuple)) or len(fx["size"]) != 3:
        raise SceneFileError(f"{where}: size (top x, top y, height) must be a list of 3 numbers, got {short(fx.get('size'))}")
    sx, sy = (_num(v, "size (top x, top y)", where, *TABLE_SIDE) for v in fx["size"][:2])
    h = _num(fx["size"][2], "size: height", where, *TABLE_HEIGHT)
    yaw = _num(fx.get("yaw", 0.0), "yaw", where, -COORD_LIMIT, COORD_LIMIT)
    shape = fx.get("shape", "rect")
    if shape not in TABLE_SHAPES:
        raise SceneFileError(f"{where}: shape must be one of {', '.join(TABLE_SHAPES)}, got {short(shape)}")
    scene.bodies.append(BodySpec(name=name, kind="table", movable=False, position=(x, y, h / 2), orientation=tuple(yaw_quat(yaw)),
                                 size=(sx, sy, h), shape=shape, color=(0.55, 0.4, 0.25, 1.0), mass=0.0))
    round_top = shape != "rect"
    scene.add_support(name, where, Support(name, np.array([x, y]), yaw, (sx / 2, sy / 2), h, round=round_top))
    scene.look, scene.extent = np.array([x, y, h]), 0.5 * float(np.hypot(sx, sy))


def _shelf(fx: dict, where: str, scene: _Scene) -> None:
    from tamp.world.sampling import PANEL_THICKNESS, shelf_fixtures

    _check_keys(fx, SHELF_KEYS, where)
    x, y = _vec(fx.get("position"), 2, "position (x, y)", where)
    yaw = _num(fx.get("yaw", np.pi), "yaw", where, -COORD_LIMIT, COORD_LIMIT)
    width = _num(fx.get("width", 0.7), "width", where, *SHELF_WIDTH)
    depth = _num(fx.get("depth", 0.35), "depth", where, *SHELF_DEPTH)
    boards = fx.get("boards")
    if not isinstance(boards, list) or not boards or len(boards) > MAX_BOARDS:
        raise SceneFileError(f"{where}: 'boards' must list 1 to {MAX_BOARDS} board top heights (m), lowest first")
    tops = [_num(b, "boards", where, *BOARD_TOP) for b in boards]
    if any(b - a < 0.05 for a, b in zip(tops, tops[1:])) or tops[-1] <= 0:
        raise SceneFileError(f"{where}: 'boards' {short(boards)} must rise by at least 5 cm, lowest first")
    frame, bspecs, board_xy, _ = shelf_fixtures(x, y, yaw, width, depth, tops)
    scene.bodies += [frame, *bspecs]
    for b, top in zip(bspecs, tops):
        scene.add_support(b.name, where, Support(b.name, board_xy, yaw, ((depth - PANEL_THICKNESS) / 2, width / 2 - PANEL_THICKNESS), top))
    scene.approach = "front"
    scene.shelf_info = {"front": (float(np.cos(yaw)), float(np.sin(yaw))), "front_origin": (x, y), "front_offset": depth / 2.0}
    scene.look, scene.extent = np.array([x, y, tops[-1] / 2]), 0.5 * float(np.hypot(width, tops[-1]))


def _object(ob: Any, k: int, path: Path, scene: _Scene) -> None:
    where = f"{path}: object {k + 1}"
    _check_keys(ob, OBJECT_KEYS, where)
    name = ob.get("name")
    if not isinstance(name, str) or not name or len(name) > 64 or not re.fullmatch(r"[A-Za-z][\w-]*", name):
        raise SceneFileError(f"{where}: needs a 'name' (a letter, then letters, digits, _ or -), got {short(name)}")
    where = f"{path}: object {name!r}"
    yaw = _num(ob.get("yaw", 0.0), "yaw", where, -COORD_LIMIT, COORD_LIMIT)
    if ob.get("mesh") is not None:
        mesh, size, height, kind = _mesh(ob, path, where)
        mass = _num(ob.get("mass", 0.15), "mass (kg)", where, *OBJECT_MASS)
    else:
        size = _vec(ob.get("size"), 3, "size (x, y, z)", where, *OBJECT_SIDE)
        mesh, height, kind = None, size[2], "cuboid"
        mass = _num(ob.get("mass", 400.0 * size[0] * size[1] * size[2]), "mass (kg)", where, *OBJECT_MASS)
    pos, support = _place(ob, where, height, scene)
    body = BodySpec(name=name, kind=kind, movable=True, position=pos, orientation=tuple(yaw_quat(yaw)),
                    size=size, mesh=mesh, color=_colour(ob.get("color"), k, where), mass=mass)
    scene.bodies.append(body)
    scene.placed.append((body, support))
    half = (size[0] / 2, size[1] / 2) if kind == "cuboid" else (size[0] / 2,) * 2
    scene.add_support(name, where, Support(name, np.array(pos[:2]), yaw, half, pos[2] + height / 2))


def _mesh(ob: dict, path: Path, where: str) -> tuple[str, tuple[float, float, float], float, str]:
    from tamp.world.meshes import MESH_SUFFIXES, MeshError, check_mesh_file

    size = _num(ob.get("size", 0.08), "a mesh's size (its longest side, m)", where, *MESH_SIZE)
    mesh = ob["mesh"]
    if not isinstance(mesh, str) or not mesh.lower().endswith(MESH_SUFFIXES):
        raise SceneFileError(f"{where}: mesh {short(mesh)} must be a .urdf, .obj or .stl file name")
    local = path.parent / mesh
    mesh = str(local.resolve()) if local.exists() else mesh
    try:
        check_mesh_file(mesh)
    except (MeshError, InputError, FileNotFoundError, ValueError) as exc:
        raise SceneFileError(f"{where}: {exc}") from None
    return mesh, (size, 0.0, 0.0), size, "mesh"


def _place(ob: dict, where: str, height: float, scene: _Scene) -> tuple[tuple[float, float, float], str | None]:
    """The box centre of an object, and the support it was put on (None for an explicit position)."""
    if "position" in ob:
        for key in ("on", "at", "offset"):
            if key in ob:
                raise SceneFileError(f"{where}: give either 'position' or 'on' (with 'at' or 'offset'), not both ({key!r})")
        return _vec(ob["position"], 3, "position (x, y, z)", where), None
    sup = ob.get("on")
    if not isinstance(sup, str) or sup not in scene.supports:
        raise SceneFileError(f"{where}: give 'position' or 'on' one of {sorted(scene.supports)} (got {short(sup)})")
    s = scene.supports[sup]
    if "at" in ob and "offset" in ob:
        raise SceneFileError(f"{where}: give 'at' or 'offset', not both")
    if "at" in ob:
        xy = np.array(_vec(ob["at"], 2, "at (x, y)", where))
    else:
        xy = s.to_world(np.array(_vec(ob.get("offset", [0.0, 0.0]), 2, "offset (x, y)", where)))
    return (float(xy[0]), float(xy[1]), s.top + height / 2 + REST_GAP), sup


def _colour(c: Any, k: int, where: str) -> tuple[float, ...]:
    if c is None:
        return tuple(PALETTE[k % len(PALETTE)])
    if not isinstance(c, (list, tuple)) or len(c) not in (3, 4):
        raise SceneFileError(f"{where}: color must be [r, g, b] or [r, g, b, a] in 0-1, got {short(c)}")
    rgba = [_num(v, "color", where, 0.0, 1.0) for v in c]
    return tuple(rgba + [1.0] * (4 - len(rgba)))


def _robot(r: Any, path: Path) -> tuple[float, float, float, float] | None:
    """``robot: {position: [x, y, z], yaw: rad}``: where the Panda's base stands (default: tamp.motion.placement)."""
    if r is None:
        return None
    where = f"{path}: robot"
    if not isinstance(r, dict):
        raise SceneFileError(f"{where}: expected a mapping with 'position' (and 'yaw'), got {short(r)}")
    _check_keys(r, {"position", "yaw"}, where)
    pos = _vec(r.get("position"), 3, "position (x, y, z)", where)
    yaw = _num(r.get("yaw", 0.0), "yaw (rad)", where, -COORD_LIMIT, COORD_LIMIT)
    return (float(pos[0]), float(pos[1]), float(pos[2]), float(yaw))


def _camera(c: Any, viewpoint: Any, domain: str, look: np.ndarray, extent: float, path: Path) -> CameraSpec:
    from tamp.world.camera import sample_camera

    where = f"{path}: camera"
    _check_keys(c, CAMERA_KEYS, where)
    if "eye" in c:
        return CameraSpec(eye=_vec(c["eye"], 3, "eye", where), target=_vec(c.get("target", list(look)), 3, "target", where),
                          fov_deg=_num(c.get("fov_deg", 55.0), "fov_deg", where, 1.0, 170.0, lo_open=True),
                          width=int(_num(c.get("width", 320), "width (px)", where, 16, 4096)),
                          height=int(_num(c.get("height", 240), "height (px)", where, 16, 4096)))
    vp = c.get("viewpoint", viewpoint)
    if vp not in ("train", "novel"):
        raise SceneFileError(f"{where}: viewpoint must be 'train' or 'novel', got {short(vp)}")
    rng = np.random.default_rng(int(_num(c.get("seed", 0), "seed", where, 0, 2**31 - 1)))
    return sample_camera(rng, target=look, extent=extent, domain=domain, viewpoint=vp)
