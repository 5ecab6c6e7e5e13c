"""Scene specifications: plain, JSON-serialisable descriptions the simulator builds.

Every body's ``position`` is the centre of its bounding box in the world frame
(m) and ``orientation`` its rotation (quaternion x, y, z, w), so a scene file
reads the same for cuboids, meshes and fixtures. The robot base sits at the
world origin facing +x; scenes are laid out in front of it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

BODY_KINDS = ("cuboid", "mesh", "table", "shelf_board", "shelf_frame")
TABLE_SHAPES = ("rect", "round", "hex")


@dataclass
class CameraSpec:
    """A pinhole RGB-D camera looking from ``eye`` at ``target`` (m); vertical ``fov_deg``."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov_deg: float = 55.0
    width: int = 320
    height: int = 240
    near: float = 0.05
    far: float = 5.0

    def validate(self) -> None:
        eye, tgt = np.asarray(self.eye, float), np.asarray(self.target, float)
        if eye.shape != (3,) or tgt.shape != (3,):
            raise ValueError("camera eye and target must be 3-vectors")
        if np.linalg.norm(tgt - eye) < 1e-6:
            raise ValueError("camera eye and target coincide")
        if not (1.0 < self.fov_deg < 170.0):
            raise ValueError(f"camera fov_deg={self.fov_deg} outside (1, 170)")
        if self.width < 16 or self.height < 16:
            raise ValueError(f"camera image {self.width}x{self.height} too small (min 16x16)")
        if not (0 < self.near < self.far):
            raise ValueError(f"camera near={self.near}, far={self.far}: need 0 < near < far")


@dataclass
class BodySpec:
    """One segment of the scene.

    size: full extents (m). cuboid: box size; mesh: (longest side, 0, 0) target;
    table: (top x, top y, height); shelf_board: (width, depth, thickness);
    shelf_frame: (width, depth, height) of the outer box.
    shape: table top outline (rect, round, hex). mesh: file path (.urdf/.obj/.stl),
    absolute or relative to pybullet_data.
    """

    name: str
    kind: str
    movable: bool
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    size: tuple[float, float, float] = (0.05, 0.05, 0.05)
    shape: str = "rect"
    mesh: str | None = None
    color: tuple[float, float, float, float] = (0.6, 0.6, 0.6, 1.0)
    mass: float = 0.1

    def validate(self) -> None:
        if self.kind not in BODY_KINDS:
            raise ValueError(f"body {self.name!r}: kind {self.kind!r} not one of {BODY_KINDS}")
        if self.kind == "mesh" and not self.mesh:
            raise ValueError(f"body {self.name!r}: kind 'mesh' needs a mesh file")
        if self.kind == "table" and self.shape not in TABLE_SHAPES:
            raise ValueError(f"body {self.name!r}: table shape {self.shape!r} not in {TABLE_SHAPES}")
        if self.kind != "mesh" and min(self.size) <= 0:
            raise ValueError(f"body {self.name!r}: size {self.size} must be positive")
        if self.kind == "mesh" and self.size[0] <= 0:
            raise ValueError(f"body {self.name!r}: mesh size {self.size[0]} must be positive")
        if len(self.position) != 3 or len(self.orientation) != 4:
            raise ValueError(f"body {self.name!r}: position needs 3 and orientation 4 numbers")
        if self.movable and self.mass <= 0:
            raise ValueError(f"body {self.name!r}: a movable body needs a positive mass")


@dataclass
class SceneSpec:
    """A whole scene: bodies, camera, and how a carried object may approach its goal.

    approach: "top" (lift over, lower down) or "front" (leave and enter a shelf
    horizontally through its open side). front: unit xy vector pointing out of
    the shelf's open side; front_offset: distance (m) from ``front_origin`` to
    the shelf's front plane along ``front``.
    """

    domain: str
    bodies: list[BodySpec]
    camera: CameraSpec
    approach: str = "top"
    front: tuple[float, float] = (-1.0, 0.0)
    front_origin: tuple[float, float] = (0.0, 0.0)
    front_offset: float = 0.0
    meta: dict[str, Any] = field(default_factory=dict)
    robot: tuple[float, float, float, float] | None = None  # Panda base x, y, z (m), yaw (rad); None: tamp.motion.placement decides

    def validate(self) -> None:
        names = [b.name for b in self.bodies]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"duplicate body names {sorted(dup)}")
        if not self.bodies:
            raise ValueError("scene has no bodies")
        if self.approach not in ("top", "front"):
            raise ValueError(f"approach {self.approach!r} not 'top' or 'front'")
        for b in self.bodies:
            b.validate()
        self.camera.validate()
        if self.robot is not None and (len(self.robot) != 4 or not all(isinstance(v, (int, float)) for v in self.robot)):
            raise ValueError(f"robot base {self.robot!r} must be [x, y, z, yaw]")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> "SceneSpec":
        bodies = [BodySpec(**_tuples(b)) for b in d["bodies"]]
        cam = CameraSpec(**_tuples(d["camera"]))
        rest = {k: v for k, v in d.items() if k not in ("bodies", "camera")}
        spec = SceneSpec(bodies=bodies, camera=cam, **_tuples(rest))
        spec.validate()
        return spec


def _tuples(d: dict[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
