"""Geometry the built-in skills share: tops, riders, surfaces."""

from __future__ import annotations

import numpy as np

from tamp.world.sim import World


def z_range(world: World, i: int, poses: np.ndarray) -> tuple[float, float]:
    """Bottom and top (m) of segment i's oriented box."""
    c = world.corners(poses)[i]
    return float(c[:, 2].min()), float(c[:, 2].max())


def riders(world: World, i: int, poses: np.ndarray) -> set[int]:
    """Indices of segments resting (transitively) on segment i."""
    contact = world.contact_matrix()
    out: set[int] = set()
    frontier = [i]
    while frontier:
        k = frontier.pop()
        for j in np.nonzero(contact[k])[0]:
            j = int(j)
            if j != i and j not in out and world.segments[j].movable and poses[j, 2] > poses[k, 2] + 0.01:
                out.add(j)
                frontier.append(j)
    return out


def inside_convex(point: np.ndarray, polygon: np.ndarray) -> bool:
    """True if a 2D point lies inside a convex polygon (V, 2), either winding."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    cross = (b[:, 0] - a[:, 0]) * (point[1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (point[0] - a[:, 0])
    return bool(np.all(cross >= 0) or np.all(cross <= 0))
