"""Ground-truth relations between segments, computed from 3D bounding boxes.

The vocabulary is ``RELATIONS``; a relation tensor ``R`` has shape (N, N, 8) with
``R[i, j, k]`` true when ``RELATIONS[k](segment_i, segment_j)`` holds. The
diagonal is always false.

Frame. Spatial relations are read in the *view frame*: the camera frame made
gravity aligned. ``x`` is the camera's right vector projected on the floor,
``y`` the horizontal viewing direction (away from the camera) and ``z`` world
up. left/right and behind/in-front therefore depend on the viewpoint, as in
Paxton et al. (2021), while above/below follow gravity even when the camera is
tilted. Boxes are axis aligned in this frame: the box of a rotated object is the
bounding box of its oriented box's eight corners.

Rules (``c`` centre, ``lo``/``hi`` the box's min/max corners, ``tan = tan(theta)``
with ``theta = pi/4`` by default):

``left(a, b)``
    the gap ``g = lo_b.x - c_a.x`` is positive; ``c_a`` lies inside the wedge
    opened by the two half-spaces through ``b``'s extreme corners tilted by
    ``theta``, checked in the x-y plane and in the x-z plane, i.e. the distance of
    ``c_a.y`` outside ``[lo_b.y, hi_b.y]`` and of ``c_a.z`` outside
    ``[lo_b.z, hi_b.z]`` are each at most ``g * tan``; and ``a`` does not reach
    past ``b``'s centre: ``hi_a.x < c_b.x``.
``behind(a, b)``
    the same rule along ``+y`` (farther from the camera):
    ``g = c_a.y - hi_b.y > 0``, lateral checks in y-x and y-z, ``lo_a.y > c_b.y``.
``above(a, b)``
    the same rule along ``+z``: ``g = c_a.z - hi_b.z > 0``, lateral checks in
    z-x and z-y, ``lo_a.z > c_b.z``.
``right(a, b) = left(b, a)``, ``in-front(a, b) = behind(b, a)``, ``below(a, b) = above(b, a)``
    the opposite relations are the converses, so that every goal literal has one
    meaning whichever way it is written (the authors' release mirrors the rule
    instead, which disagrees for boxes of different size).
``contact(a, b)``
    the physics engine's closest distance between the two bodies is at most
    ``CONTACT_DISTANCE`` (2 mm); symmetric. Computed by
    :meth:`tamp.world.sim.World.contact_matrix` and passed in here.
``boundary(a, b)``
    ``above(a, b)``, and ``a``'s centre projected on the floor is less than
    ``BOUNDARY_EDGE_DISTANCE`` (0.10 m) from the nearest edge of ``b``'s
    footprint (its oriented top outline: rectangle, disc or polygon), and the
    smallest horizontal extent of ``b``'s own oriented box exceeds
    ``BOUNDARY_MIN_EXTENT`` (0.20 m).

``movable`` is a per-segment flag from the scene (cuboids and meshes are
movable; the table, shelf boards and shelf frame are not).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tamp.geometry import point_polygon_edge_distance

RELATIONS: tuple[str, ...] = (
    "left",
    "right",
    "behind",
    "in-front",
    "above",
    "below",
    "contact",
    "boundary",
)
RELATION_INDEX = {name: k for k, name in enumerate(RELATIONS)}

DEFAULT_THETA = np.pi / 4
CONTACT_DISTANCE = 0.002  # m
BOUNDARY_EDGE_DISTANCE = 0.10  # m
BOUNDARY_MIN_EXTENT = 0.20  # m


@dataclass(frozen=True)
class SegmentBoxes:
    """Geometry of N segments needed by the relation rules.

    lo, hi: (N, 3) view-frame axis-aligned box corners (m).
    footprints: N polygons (V_i, 2) in world xy (m), the oriented top outline.
    min_horizontal_extent: (N,) smallest of the oriented box's x/y sizes (m).
    """

    lo: np.ndarray
    hi: np.ndarray
    footprints: tuple[np.ndarray, ...]
    min_horizontal_extent: np.ndarray
    centers_world: np.ndarray  # (N, 3) box centres in the world frame

    @property
    def n(self) -> int:
        return int(self.lo.shape[0])


def _directional(
    lo: np.ndarray, hi: np.ndarray, axis: int, sign: int, tan_theta: float
) -> np.ndarray:
    """(N, N) bool: a's centre in the wedge on the `sign` side of b along `axis`."""
    c = 0.5 * (lo + hi)  # (N, 3)
    ca = c[:, None, :]  # (N, 1, 3) subject a
    lob, hib = lo[None, :, :], hi[None, :, :]  # (1, N, 3) reference b
    if sign < 0:
        gap = lob[..., axis] - ca[..., axis]  # (N, N)
        no_overlap = hi[:, None, axis] < c[None, :, axis]
    else:
        gap = ca[..., axis] - hib[..., axis]
        no_overlap = lo[:, None, axis] > c[None, :, axis]
    ok = (gap > 0) & no_overlap
    for other in range(3):
        if other == axis:
            continue
        outside = np.maximum.reduce(
            [lob[..., other] - ca[..., other], np.zeros_like(gap), ca[..., other] - hib[..., other]]
        )  # (N, N) distance of a's centre outside b's extent on this axis
        ok &= outside <= gap * tan_theta
    return ok


def compute_relations(
    boxes: SegmentBoxes,
    contact: np.ndarray,
    theta: float = DEFAULT_THETA,
) -> np.ndarray:
    """Relation tensor (N, N, len(RELATIONS)) of bools from boxes and a contact matrix (N, N)."""
    n = boxes.n
    contact = np.asarray(contact, dtype=bool)
    if contact.shape != (n, n):
        raise ValueError(f"contact matrix has shape {contact.shape}, expected {(n, n)}")
    tan_t = float(np.tan(theta))
    left = _directional(boxes.lo, boxes.hi, axis=0, sign=-1, tan_theta=tan_t)
    behind = _directional(boxes.lo, boxes.hi, axis=1, sign=+1, tan_theta=tan_t)
    above = _directional(boxes.lo, boxes.hi, axis=2, sign=+1, tan_theta=tan_t)
    out = np.zeros((n, n, len(RELATIONS)), dtype=bool)
    out[..., RELATION_INDEX["left"]] = left
    out[..., RELATION_INDEX["right"]] = left.T
    out[..., RELATION_INDEX["behind"]] = behind
    out[..., RELATION_INDEX["in-front"]] = behind.T
    out[..., RELATION_INDEX["above"]] = above
    out[..., RELATION_INDEX["below"]] = above.T
    out[..., RELATION_INDEX["contact"]] = contact | contact.T
    out[..., RELATION_INDEX["boundary"]] = above & _near_edge(boxes)
    idx = np.arange(n)
    out[idx, idx, :] = False
    return out


def _directional_margin(lo: np.ndarray, hi: np.ndarray, axis: int, sign: int, tan_theta: float) -> np.ndarray:
    """(..., N, N) signed slack (m) of ``_directional``'s rule: the smallest of its conditions' slacks, positive where
    the relation holds; its size is how far the pair is from the rule's decision boundary."""
    c = 0.5 * (lo + hi)
    ca = c[..., :, None, :]
    lob, hib = lo[..., None, :, :], hi[..., None, :, :]
    if sign < 0:
        gap = lob[..., axis] - ca[..., axis]
        clear = c[..., None, :, axis] - hi[..., :, None, axis]
    else:
        gap = ca[..., axis] - hib[..., axis]
        clear = lo[..., :, None, axis] - c[..., None, :, axis]
    slack = np.minimum(gap, clear)
    for other in range(3):
        if other != axis:
            outside = np.maximum(np.maximum(lob[..., other] - ca[..., other], 0.0), ca[..., other] - hib[..., other])
            slack = np.minimum(slack, gap * tan_theta - outside)
    return slack


def rule_margins(lo: np.ndarray, hi: np.ndarray, theta: float = DEFAULT_THETA) -> np.ndarray:
    """(..., N, N, len(RELATIONS)) signed distance (m) of each pair from the ground-truth rule's decision boundary,
    positive where the relation holds, from view-frame boxes ``lo``, ``hi`` (..., N, 3).

    Exact for the six directional relations (the rules above). ``contact``: ``CONTACT_DISTANCE`` minus the distance
    between the two axis-aligned boxes, an approximation (the rule measures the bodies; a rotated object's box is
    larger than it). ``boundary`` needs the footprints and is NaN. The diagonal is NaN.
    """
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    tan_t = float(np.tan(theta))
    left = _directional_margin(lo, hi, 0, -1, tan_t)
    behind = _directional_margin(lo, hi, 1, +1, tan_t)
    above = _directional_margin(lo, hi, 2, +1, tan_t)
    sep = np.maximum(np.maximum(lo[..., :, None, :] - hi[..., None, :, :], lo[..., None, :, :] - hi[..., :, None, :]), 0.0)
    swap = lambda m: np.swapaxes(m, -1, -2)  # noqa: E731  the converse relation
    out = np.stack([left, swap(left), behind, swap(behind), above, swap(above),
                    CONTACT_DISTANCE - np.linalg.norm(sep, axis=-1), np.full(left.shape, np.nan)], axis=-1)
    n = lo.shape[-2]
    out[..., np.arange(n), np.arange(n), :] = np.nan
    return out


def _near_edge(boxes: SegmentBoxes) -> np.ndarray:
    """(N, N) bool: a's centre within the edge distance of b's footprint, b wide enough."""
    n = boxes.n
    xy = boxes.centers_world[:, :2]  # (N, 2)
    near = np.zeros((n, n), dtype=bool)
    for j in range(n):  # loop over reference fixtures only; N <= ~16
        if boxes.min_horizontal_extent[j] <= BOUNDARY_MIN_EXTENT:
            continue
        d = point_polygon_edge_distance(xy, boxes.footprints[j])  # (N,)
        near[:, j] = d < BOUNDARY_EDGE_DISTANCE
    return near

