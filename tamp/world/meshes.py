"""Novel object shapes shipped with pybullet_data, for generalisation tests.

Meshes are scaled so that their longest side equals the body's ``size[0]``.
"""

from __future__ import annotations

import os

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


def load_mesh_body(client: int, path: str, scale: float, mass: float) -> int:
    """Load a mesh (URDF, OBJ or STL) at the origin with a uniform ``scale``; returns the body id."""
    full = resolve_mesh(path)
    if full.lower().endswith(".urdf"):
        return p.loadURDF(full, globalScaling=scale, physicsClientId=client)
    col = p.createCollisionShape(p.GEOM_MESH, fileName=full, meshScale=[scale] * 3, physicsClientId=client)
    vis = p.createVisualShape(p.GEOM_MESH, fileName=full, meshScale=[scale] * 3, physicsClientId=client)
    return p.createMultiBody(mass, col, vis, physicsClientId=client)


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
