"""Is a scene physically possible? Objects rest on a support, inside its outline, without interpenetrating.

Checked on the scene's description, before the simulator builds it: a scene
that fails here would otherwise settle into something else (an object falls
off the table, two boxes in one place fly apart) and be planned as if it were
what the file says.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tamp.geometry import quat_to_matrix

REST_BELOW, REST_ABOVE = 0.005, 0.03  # m a given position's bottom may sink below / float above a support's top
PENETRATION = 0.003  # m of overlap between two cuboids that counts as interpenetration
MESH_PENETRATION = 0.25  # share of a mesh's size: its footprint is only its bounding square


class LayoutError(ValueError):
    """A scene no simulator can hold as described; the message names the bodies."""


@dataclass(frozen=True)
class Support:
    """Something an object can rest on: a top surface at height ``top`` (m) with a rectangular (or round) outline."""

    name: str
    centre: np.ndarray  # (2,) world xy
    yaw: float
    half: tuple[float, float]  # half extents along its own x and y (a round top: its radius is half[0])
    top: float
    round: bool = False

    def to_world(self, local: np.ndarray) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return self.centre + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])

    def to_local(self, xy: np.ndarray) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        d = np.asarray(xy, float) - self.centre
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])

    def holds(self, xy: np.ndarray) -> bool:
        """Whether a centre at world ``xy`` lies on the top surface."""
        u = self.to_local(xy)
        if self.round:
            return float(np.hypot(*u)) <= self.half[0] + 1e-9
        return bool(abs(u[0]) <= self.half[0] + 1e-9 and abs(u[1]) <= self.half[1] + 1e-9)


def check_layout(placed: list, supports: dict[str, Support]) -> None:
    """``placed``: (movable BodySpec, support name or None for an explicit position), in file order."""
    for body, sup in placed:
        _check_rest(body, sup, supports)
    for i, (a, _) in enumerate(placed):
        for b, _ in placed[i + 1:]:
            depth = _penetration(a, b)
            tol = PENETRATION if a.kind == b.kind == "cuboid" else MESH_PENETRATION * max(_height(a), _height(b))
            if depth > tol:
                raise LayoutError(f"objects {a.name!r} and {b.name!r} interpenetrate by {100 * depth:.1f} cm "
                                  f"(at {_xyz(a)} and {_xyz(b)})")


def _check_rest(body, sup: str | None, supports: dict[str, Support]) -> None:
    xy = np.asarray(body.position[:2], float)
    if sup is not None:
        s = supports[sup]
        if not s.holds(xy):
            raise LayoutError(f"object {body.name!r} at {_xyz(body)} is off its support {sup!r} (outside its outline)")
        return
    bottom = float(body.position[2]) - _height(body) / 2  # a mesh's size is its longest side: its bottom is no lower
    highest = bottom + REST_BELOW if body.kind == "cuboid" else float(body.position[2])
    for s in supports.values():
        if s.name != body.name and bottom - REST_ABOVE <= s.top <= highest and s.holds(xy):
            return
    raise LayoutError(f"object {body.name!r} at {_xyz(body)} rests on nothing: no table, board or object top under its "
                      f"centre from {100 * REST_ABOVE:.0f} cm below to {1000 * REST_BELOW:.0f} mm above its bottom (z {bottom:.3f})")


def _height(body) -> float:
    return float(body.size[2]) if body.kind == "cuboid" else float(body.size[0])


def _rect(body) -> np.ndarray:
    """(4, 2) footprint corners of a body: a cuboid's sides, a mesh's bounding square."""
    r = quat_to_matrix(np.asarray(body.orientation, float))[:2, :2]
    sx, sy = (body.size[0], body.size[1]) if body.kind == "cuboid" else (body.size[0], body.size[0])
    local = 0.5 * np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]])
    return np.asarray(body.position[:2], float) + local @ r.T


def _penetration(a, b) -> float:
    """Least overlap (m) along the separating axes of two footprints and the vertical; <= 0 when apart."""
    za = (a.position[2] - _height(a) / 2, a.position[2] + _height(a) / 2)
    zb = (b.position[2] - _height(b) / 2, b.position[2] + _height(b) / 2)
    depth = min(za[1], zb[1]) - max(za[0], zb[0])
    ra, rb = _rect(a), _rect(b)
    for poly in (ra, rb):
        for k in range(2):
            edge = poly[k + 1] - poly[k]
            axis = np.array([-edge[1], edge[0]]) / max(float(np.linalg.norm(edge)), 1e-12)
            pa, pb = ra @ axis, rb @ axis
            depth = min(depth, float(min(pa.max(), pb.max()) - max(pa.min(), pb.min())))
    return depth


def _xyz(body) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in body.position) + ")"
