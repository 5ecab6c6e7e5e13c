"""Novel object shapes shipped with pybullet_data, for generalisation tests.

Meshes are scaled so that their longest side equals the body's ``size[0]``.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np
import pybullet as p
import pybullet_data

# Short name (used in segment names such as ``duck_2``) -> file in pybullet_data.
MESHES: dict[str, str] = {
    "duck": "duck_vhacd.urdf",
    "teddy": "teddy_vhacd.urdf",
    "mug": "objects/mug.urdf",
    "blob0": "random_urdfs/000/000.urdf",
    "blob1": "random_urdfs/001/001.urdf",
    "blob2": "random_urdfs/002/002.urdf",
    "blob3": "random_urdfs/003/003.urdf",
    "blob4": "random_urdfs/004/004.urdf",
}
MESH_CATALOG: tuple[str, ...] = tuple(MESHES)
MESH_SUFFIXES = (".urdf", ".obj", ".stl")


def resolve_mesh(path: str) -> str:
    """Absolute path of a mesh file, looked up in pybullet_data when relative."""
    if not path.lower().endswith(MESH_SUFFIXES):
        raise ValueError(f"mesh {path!r}: expected one of {MESH_SUFFIXES}")
    candidates = [path] if os.path.isabs(path) else [path, os.path.join(pybullet_data.getDataPath(), path)]
    for c in candidates:
        if os.path.isfile(c):
            return os.path.abspath(c)
    raise FileNotFoundError(f"mesh file {path!r} not found (also looked in pybullet_data)")


class MeshError(ValueError):
    """A mesh file that cannot be used; names the file and what is wrong with it."""


MIN_MESH_EXTENT = 1e-4  # m at scale 1: a smaller bounding box is degenerate


def check_mesh_file(path: str) -> None:
    """Load a mesh (or every mesh a URDF references) with trimesh and check it before pybullet sees it.

    pybullet's own loaders crash the process (SIGSEGV) on some corrupt files,
    so nothing reaches them unchecked: each mesh must parse, have faces, and
    have finite vertices spanning a non-degenerate box.
    """
    from tamp.inputs import MAX_MESH_BYTES, MAX_TEXT_BYTES, read_text, regular_file

    full = resolve_mesh(path)
    if not full.lower().endswith(".urdf"):
        _check_one(regular_file(full, "mesh file", MAX_MESH_BYTES))
        return
    try:
        root = ET.fromstring(read_text(full, "URDF file", MAX_TEXT_BYTES))
    except ET.ParseError as exc:
        raise MeshError(f"{full}:{exc.position[0]}: invalid URDF XML ({exc})") from None
    meshes = [m.get("filename", "") for m in root.iter("mesh")]
    if not meshes and not any(root.iter(g) for g in ("box", "sphere", "cylinder", "capsule")):
        raise MeshError(f"{full}: URDF has no geometry")
    for name in meshes:
        if "://" in name:
            raise MeshError(f"{full}: mesh {name!r}: only file paths relative to the URDF are supported")
        _check_one(regular_file(os.path.join(os.path.dirname(full), name), "mesh file (referenced by the URDF)", MAX_MESH_BYTES))


def _check_one(path) -> None:
    import trimesh

    if not str(path).lower().endswith((".obj", ".stl")):
        raise MeshError(f"{path}: mesh must be .obj or .stl")
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 - a corrupt file can make trimesh raise anything; it is the user's file
        raise MeshError(f"{path}: unreadable mesh ({type(exc).__name__}: {str(exc)[:80]})") from None
    v = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), float)
    f = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), int)
    if len(v) < 3 or len(f) < 1:
        raise MeshError(f"{path}: mesh has no faces ({len(v)} vertices, {len(f)} faces)")
    if not np.all(np.isfinite(v)):
        raise MeshError(f"{path}: mesh has non-finite vertex coordinates")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"{path}: mesh faces index missing vertices")
    ext = v.max(0) - v.min(0)
    if float(ext.max()) < MIN_MESH_EXTENT or np.count_nonzero(ext > MIN_MESH_EXTENT * 1e-2) < 2:
        raise MeshError(f"{path}: degenerate mesh (bounding box {np.round(ext, 6).tolist()} m)")


def load_mesh_body(client: int, path: str, scale: float, mass: float) -> int:
    """Load a mesh (URDF, OBJ or STL) at the origin with a uniform ``scale``; returns the body id."""
    full = resolve_mesh(path)
    try:
        if full.lower().endswith(".urdf"):
            return p.loadURDF(full, globalScaling=scale, physicsClientId=client)
        col = p.createCollisionShape(p.GEOM_MESH, fileName=full, meshScale=[scale] * 3, physicsClientId=client)
        vis = p.createVisualShape(p.GEOM_MESH, fileName=full, meshScale=[scale] * 3, physicsClientId=client)
        return p.createMultiBody(mass, col, vis, physicsClientId=client)
    except p.error as exc:  # a file trimesh read but pybullet cannot
        raise MeshError(f"{full}: pybullet cannot load this mesh ({exc})") from None


def unit_extent(client: int, path: str) -> float:
    """Longest side (m) of a mesh's bounding box at scale 1.

    Measured afresh every time (not cached) so that a scene's sequence of
    simulator calls, and so its physics, does not depend on what a process
    loaded before.
    """
    bid = load_mesh_body(client, path, 1.0, 0.1)
    lo, hi = p.getAABB(bid, physicsClientId=client)
    p.removeBody(bid, physicsClientId=client)
    ext = max(h - l for l, h in zip(lo, hi))
    if ext <= 0:
        raise ValueError(f"mesh {path!r} has an empty bounding box")
    return ext
