"""The outline of a segment as seen, for the ``boundary`` relation.

``boundary(a, b)`` holds when ``a`` is above ``b``, ``a``'s centre lies within 10 cm of the edge of ``b``'s top
outline and ``b`` is wider than 20 cm (``tamp.relations``). A network that pools a table's 128 points into one
vector does not resolve that 10 cm: the shipped table model's detection F1 on ``boundary`` was 0.72, while the
same rule applied to the convex hull of the table's observed points, with the true object centres, gives 0.97 on the
same test set (``docs/results.md``, "Where the boundary errors are"). So a model built with ``outline=True`` keeps,
next to each segment's latent vector, the outline of its observed points on the ground plane, and decodes
``boundary`` with the signed distance of one segment's predicted centre (the pose head) from the other's outline.

Shapes: B scenes, N segments, K points, V outline vertices.

* ``outline_polygon``: the farthest observed point in each of V directions of the ground plane (``xy`` of the
  network frame, whose ``z`` is up), in counter-clockwise order: the convex hull of the points' ground-plane
  projection, up to vertices whose outer angle is narrower than the directions' spacing. A segment with no points
  gets a polygon collapsed to a point, of width 0.
* ``polygon_width``: the smallest width of a convex polygon (over its edges' normals).
* ``signed_edge_distance``: distance of a point from a polygon's boundary, positive inside.

The outline is a fact of the observation and is carried unchanged through a skill's predicted effect: it is what
the camera saw of a fixture, which no skill moves. A movable object's outline goes stale once it moves; no object
is wide enough (over 20 cm) for ``boundary`` to use it.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

OUTLINE_VERTICES = 32
_EPS = 1e-8


def _directions(v: int, like: Tensor) -> Tensor:
    theta = torch.arange(v, dtype=like.dtype, device=like.device) * (2.0 * math.pi / v)
    return torch.stack([theta.cos(), theta.sin()], dim=-1)  # (V, 2)


def outline_polygon(points: Tensor, vertices: int = OUTLINE_VERTICES) -> Tensor:
    """points (..., K, 3) -> (..., V, 2): the ground-plane outline of the points, counter-clockwise."""
    xy = points[..., :2]
    far = (xy @ _directions(vertices, xy).T).argmax(dim=-2)  # (..., V): the farthest point in each direction
    return torch.gather(xy, -2, far[..., None].expand(*far.shape, 2))


def _edges(poly: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Start points (..., V, 2), edge vectors (..., V, 2) and which edges have a length (..., V)."""
    e = torch.roll(poly, -1, dims=-2) - poly
    return poly, e, (e * e).sum(-1) > _EPS


def polygon_width(poly: Tensor) -> Tensor:
    """(..., V, 2) convex, counter-clockwise -> (...,) its smallest width; 0 for a point or a segment."""
    a, e, ok = _edges(poly)
    normal = torch.stack([-e[..., 1], e[..., 0]], dim=-1) / (e * e).sum(-1, keepdim=True).clamp_min(_EPS).sqrt()
    height = ((poly[..., None, :, :] - a[..., :, None, :]) * normal[..., :, None, :]).sum(-1)  # (..., V edges, V vertices)
    width = height.amax(-1).masked_fill(~ok, float("inf")).amin(-1)
    return torch.where(ok.sum(-1) >= 3, width, torch.zeros_like(width))


def signed_edge_distance(p: Tensor, poly: Tensor) -> Tensor:
    """p (..., 2), poly (..., V, 2) convex, counter-clockwise -> (...,): distance from the polygon's boundary,
    positive inside, negative outside (the distance from its one point when it has collapsed)."""
    a, e, ok = _edges(poly)
    rel = p[..., None, :] - a  # (..., V, 2)
    t = ((rel * e).sum(-1) / (e * e).sum(-1).clamp_min(_EPS)).clamp(0.0, 1.0)
    gap = rel - t[..., None] * e
    dist = ((gap * gap).sum(-1) + _EPS).sqrt().masked_fill(~ok, float("inf")).amin(-1)
    point = ((rel[..., 0, :] ** 2).sum(-1) + _EPS).sqrt()
    cross = e[..., 0] * rel[..., 1] - e[..., 1] * rel[..., 0]  # >= 0: on the inner side of a counter-clockwise edge
    inside = ((cross >= 0) | ~ok).all(-1) & (ok.sum(-1) >= 3)
    dist = torch.where(ok.any(-1), dist, point)
    return torch.where(inside, dist, -dist)
