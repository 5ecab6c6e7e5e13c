"""Scene files (YAML): what the simulator builds for a problem.

Two forms. A seeded scene family (the data generator's)::

    family: {domain: shelf, seed: 3, episode: 0, boards: 2, viewpoint: train, shapes: cuboid}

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
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tamp.geometry import yaw_quat
from tamp.world.spec import BodySpec, CameraSpec, SceneSpec

OBJECT_KEYS = {"name", "size", "on", "at", "offset", "yaw", "position", "mesh", "color", "mass"}
TABLE_KEYS = {"name", "kind", "position", "size", "yaw", "shape"}
SHELF_KEYS = {"kind", "position", "yaw", "width", "depth", "boards"}
CAMERA_KEYS = {"seed", "viewpoint", "eye", "target", "fov_deg", "width", "height"}
TOP_KEYS = {"domain", "camera", "fixtures", "objects", "family", "viewpoint", "robot"}
FAMILY_KEYS = {"domain", "seed", "episode", "boards", "varied_boards", "viewpoint", "shapes", "table_shapes"}
PALETTE = [(0.85, 0.25, 0.2, 1), (0.2, 0.55, 0.85, 1), (0.3, 0.75, 0.35, 1), (0.95, 0.75, 0.2, 1),
           (0.6, 0.35, 0.75, 1), (0.95, 0.5, 0.15, 1), (0.4, 0.8, 0.8, 1), (0.8, 0.4, 0.6, 1)]


class _Loader(yaml.SafeLoader):
    """Safe YAML whose booleans are only true/false: YAML 1.1 would read the key ``on`` as true."""


_Loader.yaml_implicit_resolvers = {k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
                                   for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))


class SceneFileError(ValueError):
    """A scene file that cannot be built; the message names the file and the body or line."""


def _vec(v: Any, n: int, what: str, where: str) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n or not all(isinstance(x, (int, float)) for x in v):
        raise SceneFileError(f"{where}: {what} must be a list of {n} numbers, got {v!r}")
    return tuple(float(x) for x in v)


def _check_keys(d: Any, allowed: set[str], where: str) -> None:
    if not isinstance(d, dict):
        raise SceneFileError(f"{where}: expected a mapping, got {d!r}")
    extra = sorted(set(d) - allowed)
    if extra:
        raise SceneFileError(f"{where}: unknown key(s) {extra} (allowed: {', '.join(sorted(allowed))})")


def load_scene(path: str | Path) -> SceneSpec:
    """Build the SceneSpec a scene file describes (errors name the file and the body)."""
    path = Path(path)
    try:
        doc = yaml.load(path.read_text(), Loader=_Loader)
    except OSError as exc:
        raise SceneFileError(f"{path}: cannot read scene file ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        raise SceneFileError(f"{where}: invalid YAML ({getattr(exc, 'problem', None) or exc})") from None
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
    try:
        cfg = GenerationConfig(
            domain=f["domain"], viewpoint=f.get("viewpoint", "train"), shapes=f.get("shapes", "cuboid"),
            n_boards=int(f.get("boards", 2)), varied_boards=bool(f.get("varied_boards", False)),
            table_shapes=tuple(f.get("table_shapes", ["rect"])),
        )
        cfg.validate()
    except (ValueError, TypeError) as exc:
        raise SceneFileError(f"{where}: {exc}") from None
    seed, episode = int(f["seed"]), int(f.get("episode", 0))
    for attempt in range(cfg.max_attempts):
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
        raise SceneFileError(f"{path}: 'domain' must be 'table' or 'shelf', got {domain!r}")
    bodies: list[BodySpec] = []
    tops: dict[str, float] = {}  # support name -> top surface z
    frames: dict[str, tuple[np.ndarray, float, tuple[float, float]]] = {}  # name -> (centre xy, yaw, half extents xy)
    shelf_info: dict[str, Any] = {}
    approach = "top"
    fixtures = doc.get("fixtures") or []
    if not isinstance(fixtures, list) or not fixtures:
        raise SceneFileError(f"{path}: 'fixtures' must list at least one fixture (a table or a shelf)")
    look, extent = np.zeros(3), 0.3
    for k, fx in enumerate(fixtures):
        where = f"{path}: fixture {k + 1}"
        if not isinstance(fx, dict):
            raise SceneFileError(f"{where}: expected a mapping")
        kind = fx.get("kind")
        if kind == "table":
            _check_keys(fx, TABLE_KEYS, where)
            name = fx.get("name", "table")
            x, y = _vec(fx.get("position"), 2, "position (x, y)", where)
            sx, sy, h = _vec(fx.get("size"), 3, "size (top x, top y, height)", where)
            yaw = float(fx.get("yaw", 0.0))
            shape = fx.get("shape", "rect")
            bodies.append(BodySpec(name=name, kind="table", movable=False, position=(x, y, h / 2), orientation=tuple(yaw_quat(yaw)),
                                   size=(sx, sy, h), shape=shape, color=(0.55, 0.4, 0.25, 1.0), mass=0.0))
            tops[name] = h
            frames[name] = (np.array([x, y]), yaw, (sx / 2, sy / 2))
            look, extent = np.array([x, y, h]), 0.5 * float(np.hypot(sx, sy))
        elif kind == "shelf":
            from tamp.world.sampling import PANEL_THICKNESS, shelf_fixtures

            _check_keys(fx, SHELF_KEYS, where)
            x, y = _vec(fx.get("position"), 2, "position (x, y)", where)
            yaw = float(fx.get("yaw", np.pi))
            width, depth = float(fx.get("width", 0.7)), float(fx.get("depth", 0.35))
            boards = fx.get("boards")
            if not isinstance(boards, list) or not boards or sorted(boards) != boards:
                raise SceneFileError(f"{where}: 'boards' must list the board top heights (m), lowest first")
            frame, bspecs, board_xy, _ = shelf_fixtures(x, y, yaw, width, depth, [float(b) for b in boards])
            bodies += [frame, *bspecs]
            for b, top in zip(bspecs, boards):
                tops[b.name] = float(top)
                frames[b.name] = (board_xy, yaw, ((depth - PANEL_THICKNESS) / 2, width / 2 - PANEL_THICKNESS))
            approach = "front"
            front = (float(np.cos(yaw)), float(np.sin(yaw)))
            shelf_info = {"front": front, "front_origin": (x, y), "front_offset": depth / 2.0}
            look, extent = np.array([x, y, boards[-1] / 2]), 0.5 * float(np.hypot(width, boards[-1]))
        else:
            raise SceneFileError(f"{where}: kind must be 'table' or 'shelf', got {kind!r}")
    objects = doc.get("objects") or []
    if not isinstance(objects, list) or not objects:
        raise SceneFileError(f"{path}: 'objects' must list at least one movable object")
    for k, ob in enumerate(objects):
        where = f"{path}: object {k + 1}"
        _check_keys(ob, OBJECT_KEYS, where)
        name = ob.get("name")
        if not isinstance(name, str) or not name:
            raise SceneFileError(f"{where}: needs a 'name'")
        where = f"{path}: object {name!r}"
        yaw = float(ob.get("yaw", 0.0))
        mesh = ob.get("mesh")
        if mesh is not None:
            size_v = ob.get("size", 0.08)
            if not isinstance(size_v, (int, float)) or size_v <= 0:
                raise SceneFileError(f"{where}: a mesh's size is its longest side (m), a positive number; got {size_v!r}")
            local = (path.parent / mesh)
            mesh = str(local.resolve()) if local.exists() else str(mesh)
            if not mesh.lower().endswith((".urdf", ".obj", ".stl")):
                raise SceneFileError(f"{where}: mesh {mesh!r} must be .urdf, .obj or .stl")
            size, height, kind, mass = (float(size_v), 0.0, 0.0), float(size_v), "mesh", float(ob.get("mass", 0.15))
        else:
            size = _vec(ob.get("size"), 3, "size (x, y, z)", where)
            if min(size) <= 0:
                raise SceneFileError(f"{where}: size {list(size)} must be positive")
            height, kind = size[2], "cuboid"
            mass = float(ob.get("mass", 400.0 * size[0] * size[1] * size[2]))
        if "position" in ob:
            pos = _vec(ob["position"], 3, "position (x, y, z)", where)
        else:
            sup = ob.get("on")
            if sup not in tops:
                raise SceneFileError(f"{where}: give 'position' or 'on' one of {sorted(tops)} (got {sup!r})")
            c, syaw, _ = frames[sup]
            if "at" in ob:
                xy = np.array(_vec(ob["at"], 2, "at (x, y)", where))
            else:
                off = np.array(_vec(ob.get("offset", [0.0, 0.0]), 2, "offset (x, y)", where))
                cs, sn = np.cos(syaw), np.sin(syaw)
                xy = c + np.array([cs * off[0] - sn * off[1], sn * off[0] + cs * off[1]])
            pos = (float(xy[0]), float(xy[1]), tops[sup] + height / 2 + 0.001)
        color = tuple(ob.get("color", PALETTE[k % len(PALETTE)]))
        bodies.append(BodySpec(name=name, kind=kind, movable=True, position=pos, orientation=tuple(yaw_quat(yaw)),
                               size=size, mesh=mesh, color=color, mass=mass))
        tops[name] = pos[2] + height / 2
        frames[name] = (np.array(pos[:2]), yaw, (size[0] / 2, size[1] / 2) if kind == "cuboid" else (size[0] / 2,) * 2)
    camera = _camera(doc.get("camera", {}), doc.get("viewpoint", "train"), domain, look, extent, path)
    spec = SceneSpec(domain=domain, bodies=bodies, camera=camera, approach=approach, meta={"scene_file": str(path)},
                     robot=_robot(doc.get("robot"), path), **shelf_info)
    try:
        spec.validate()
    except ValueError as exc:
        raise SceneFileError(f"{path}: {exc}") from None
    return spec


def _robot(r: Any, path: Path) -> tuple[float, float, float, float] | None:
    """``robot: {position: [x, y, z], yaw: rad}``: where the Panda's base stands (default: tamp.motion.placement)."""
    if r is None:
        return None
    where = f"{path}: robot"
    if not isinstance(r, dict):
        raise SceneFileError(f"{where}: expected a mapping with 'position' (and 'yaw'), got {r!r}")
    _check_keys(r, {"position", "yaw"}, where)
    pos = _vec(r.get("position"), 3, "position (x, y, z)", where)
    yaw = r.get("yaw", 0.0)
    if not isinstance(yaw, (int, float)):
        raise SceneFileError(f"{where}: yaw must be a number (rad), got {yaw!r}")
    return (float(pos[0]), float(pos[1]), float(pos[2]), float(yaw))


def _camera(c: Any, viewpoint: str, domain: str, look: np.ndarray, extent: float, path: Path) -> CameraSpec:
    from tamp.perception.camera import sample_camera

    where = f"{path}: camera"
    _check_keys(c, CAMERA_KEYS, where)
    if "eye" in c:
        return CameraSpec(eye=_vec(c["eye"], 3, "eye", where), target=_vec(c.get("target", list(look)), 3, "target", where),
                          fov_deg=float(c.get("fov_deg", 55.0)), width=int(c.get("width", 320)), height=int(c.get("height", 240)))
    vp = c.get("viewpoint", viewpoint)
    if vp not in ("train", "novel"):
        raise SceneFileError(f"{where}: viewpoint must be 'train' or 'novel', got {vp!r}")
    rng = np.random.default_rng(int(c.get("seed", 0)))
    return sample_camera(rng, target=look, extent=extent, domain=domain, viewpoint=vp)
