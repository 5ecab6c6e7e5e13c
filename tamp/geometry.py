"""Small rigid-body helpers on numpy arrays.

Quaternions are (x, y, z, w) as in pybullet; positions are metres; angles radians.
"""

from __future__ import annotations

import numpy as np


def wrap_angle(a):
    """Angles (rad, scalar or array) wrapped into [-pi, pi)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w) -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def yaw_quat(yaw: float) -> np.ndarray:
    """Quaternion (x, y, z, w) of a rotation by `yaw` rad about world z."""
    return np.array([0.0, 0.0, np.sin(yaw / 2.0), np.cos(yaw / 2.0)])


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def heading(q: np.ndarray) -> float:
    """Yaw (rad) of the body x axis projected on the world xy plane."""
    r = quat_to_matrix(q)
    return float(np.arctan2(r[1, 0], r[0, 0]))


def pose_matrix(position: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """(4, 4) homogeneous transform from a position (3,) and quaternion (4,)."""
    t = np.eye(4)
    t[:3, :3] = quat_to_matrix(quat)
    t[:3, 3] = position
    return t


def transform_points(t: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a (4, 4) transform to (..., 3) points."""
    return points @ t[:3, :3].T + t[:3, 3]


_CORNER_SIGNS = np.array(
    [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64
)  # (8, 3)


def box_corners(center: np.ndarray, half_extents: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Corners (8, 3) of a box with world `center` (3,), `half_extents` (3,), `rotation` (3, 3)."""
    local = _CORNER_SIGNS * half_extents  # (8, 3)
    return local @ rotation.T + center


def point_polygon_edge_distance(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Distance (P,) from 2D points (P, 2) to the boundary of a closed polygon (V, 2)."""
    a = polygon  # (V, 2)
    b = np.roll(polygon, -1, axis=0)  # (V, 2)
    ab = b - a  # (V, 2)
    ap = points[:, None, :] - a[None, :, :]  # (P, V, 2)
    denom = np.maximum((ab * ab).sum(-1), 1e-12)  # (V,)
    t = np.clip((ap * ab[None]).sum(-1) / denom, 0.0, 1.0)  # (P, V)
    closest = a[None] + t[..., None] * ab[None]  # (P, V, 2)
    d = np.linalg.norm(points[:, None, :] - closest, axis=-1)  # (P, V)
    return d.min(axis=1)


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (V, 2) of 2D points (P, 2) (Andrew's monotone chain); V >= 1."""
    pts = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    if len(pts) < 3:
        return pts

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def inside_depth(points: np.ndarray, hull: np.ndarray) -> np.ndarray:
    """Signed depth (P,) of 2D points inside a CCW convex polygon (V >= 3): min distance to the edge lines, negative outside."""
    a = hull  # (V, 2)
    e = np.roll(hull, -1, axis=0) - a  # (V, 2) edges
    n = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-12)  # inward normals
    return ((points[:, None, :] - a[None]) * n[None]).sum(-1).min(axis=1)  # (P,)


def push_outside(points: np.ndarray, hull: np.ndarray, clearance: float) -> np.ndarray:
    """Move 2D points (P, 2) away from the hull's centroid, along the ray through each, until they are ``clearance``
    outside it (``inside_depth`` at most -clearance); points already that far out stay."""
    c = hull.mean(0)
    a = hull
    e = np.roll(hull, -1, axis=0) - a
    n = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-12)  # inward normals
    v = points - c  # (P, 2)
    nv = v @ n.T  # (P, V): along v, each edge line's depth falls where this is negative
    reach = ((c - a) * n).sum(-1) + clearance  # (V,) how far the depth must fall from the centroid's
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(nv < 0, reach[None] / -nv, np.inf).min(axis=1)  # (P,) along the ray to the first line that far out
    t = np.where(np.isfinite(t), np.maximum(t, 1.0), 1.0)
    return c + t[:, None] * v


def pull_inside(points: np.ndarray, hull: np.ndarray, margin: float) -> np.ndarray:
    """Move 2D points (P, 2) towards the hull's centroid until they are ``margin`` deep inside (or at the centroid)."""
    c = hull.mean(0)
    a = hull
    e = np.roll(hull, -1, axis=0) - a
    n = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-12)  # (V, 2)
    v = points - c  # (P, 2)
    nv = v @ n.T  # (P, V)
    slack = ((c - a) * n).sum(-1) - margin  # (V,) depth of the centroid beyond the margin
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(nv < 0, slack[None] / -nv, np.inf)  # (P, V)
    t = np.clip(np.nan_to_num(t.min(axis=1), nan=0.0, posinf=1.0), 0.0, 1.0)  # (P,)
    return c + t[:, None] * v


def min_area_rect(hull: np.ndarray) -> tuple[float, float, float]:
    """(angle, side along angle, side across) of the minimum-area rectangle around a convex polygon (V, 2).

    The angle (rad) lies in [-pi/4, pi/4): a box's footprint gives its heading
    modulo pi/2. Fewer than 3 vertices give the axis-aligned bounds.
    """
    hull = np.asarray(hull, float)
    if len(hull) < 3:
        ext = hull.max(0) - hull.min(0) if len(hull) else np.zeros(2)
        return 0.0, float(ext[0]), float(ext[1])
    e = np.roll(hull, -1, axis=0) - hull
    ang = np.arctan2(e[:, 1], e[:, 0])  # (V,) candidate directions: the rectangle shares a side with the hull
    c, s = np.cos(ang), np.sin(ang)
    u = hull @ np.stack([c, s])  # (V_pts, V_dirs)
    w = hull @ np.stack([-s, c])
    lu, lw = u.max(0) - u.min(0), w.max(0) - w.min(0)
    k = int(np.argmin(lu * lw))
    return _quarter_turned(float(ang[k]), float(lu[k]), float(lw[k]))


def _quarter_turned(a: float, su: float, sw: float) -> tuple[float, float, float]:
    """The rectangle (angle, side along it, side across) with its angle turned by quarter turns into [-pi/4, pi/4)."""
    turns = int(np.floor((a + np.pi / 4) / (np.pi / 2)))
    a -= turns * np.pi / 2
    return (a, su, sw) if turns % 2 == 0 else (a, sw, su)


FOOTPRINT_TIE = 0.15  # rectangles within this fraction of the smallest area are told apart by how close the points lie to their sides


def _rect_along(points: np.ndarray, a: float) -> tuple[float, float, np.ndarray]:
    """(side along a, side across, centre (2,)) of the rectangle at angle ``a`` around 2D points (P, 2)."""
    c, s = np.cos(a), np.sin(a)
    u, w = points @ [c, s], points @ [-s, c]
    mu, mw = 0.5 * (u.max() + u.min()), 0.5 * (w.max() + w.min())
    return float(u.max() - u.min()), float(w.max() - w.min()), np.array([c * mu - s * mw, s * mu + c * mw])


def footprint_rect(points: np.ndarray, hull: np.ndarray | None = None) -> tuple[float, float, float, np.ndarray]:
    """(angle, side along angle, side across, centre (2,)) of a box's footprint from the points seen on it (P, 2).

    The minimum-area rectangle of the points' convex hull, except where
    another rectangle sharing a side with the hull comes within
    ``FOOTPRINT_TIE`` of its area: then the one whose sides the points lie
    closest to (their mean distance to the nearest side). A camera below a
    box's top sees two of its sides, an L whose hull is a right triangle; the
    rectangle on the triangle's long side has the same area as the box's own,
    and min-area alone picks either (a block 8.1 by 6.8 cm was read as 5.0 by
    10.5 cm, turned 50 degrees). The points lie on the box's sides, so the
    closeness test picks the box. The angle lies in [-pi/4, pi/4), as
    ``min_area_rect``'s. ``hull``: the points' convex hull, if already known.
    """
    pts = np.asarray(points, float)
    hull = convex_hull_2d(pts) if hull is None else np.asarray(hull, float)
    if len(hull) == 2:  # points on a line (a face seen edge-on from above, or face-on from level): the line's own
        d = hull[1] - hull[0]
        return (*_quarter_turned(float(np.arctan2(d[1], d[0])), float(np.linalg.norm(d)), 0.0), hull.mean(0))
    if len(hull) < 3:
        a, su, sw = min_area_rect(hull)
        return a, su, sw, (0.5 * (pts.max(0) + pts.min(0)) if len(pts) else np.zeros(2))
    e = np.roll(hull, -1, axis=0) - hull
    angles = np.arctan2(e[:, 1], e[:, 0])
    rects = [(a, *_rect_along(hull, float(a))) for a in angles]
    areas = np.array([su * sw for _, su, sw, _ in rects])
    near = np.nonzero(areas <= (1.0 + FOOTPRINT_TIE) * areas.min())[0]
    best = int(near[0]) if len(near) == 1 else min(near, key=lambda k: _side_distance(pts, *rects[k]))
    a, su, sw, centre = rects[best]
    return (*_quarter_turned(float(a), su, sw), centre)


def _side_distance(points: np.ndarray, a: float, su: float, sw: float, centre: np.ndarray) -> float:
    """Mean distance of 2D points (P, 2) to the nearest side of the rectangle (angle a, sides su x sw, centre)."""
    c, s = np.cos(a), np.sin(a)
    d = points - centre
    u, w = np.abs(d @ [c, s]), np.abs(d @ [-s, c])
    return float(np.minimum(np.abs(0.5 * su - u), np.abs(0.5 * sw - w)).mean())


def min_area_rect_centre(hull: np.ndarray) -> np.ndarray:
    """(2,) centre of the minimum-area rectangle around a convex polygon (V, 2)."""
    hull = np.asarray(hull, float)
    if len(hull) == 0:
        return np.zeros(2)
    return _rect_along(hull, min_area_rect(hull)[0])[2]
