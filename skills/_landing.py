"""Where a pick-and-place lands (``tamp.skills.pick_place.PickPlace.repair``): on what its centre is over, clear of the
objects beside it, and inside its surface's observed outline."""

from __future__ import annotations

import numpy as np

from tamp.geometry import inside_depth, pull_inside, push_outside

CLEARANCE = 0.01  # m: a placement beside a movable object keeps its footprint this far from the object's observed outline


def _standing(s: int, j: np.ndarray, lo, hi) -> np.ndarray:
    """(n,) bool: segment ``s`` stands on each placement's landing surface ``j`` (its bottom at that top, its own top
    above it), and is not that surface."""
    top = hi[j, 2]
    return (lo[s, 2] <= top + 0.01) & (hi[s, 2] > top + 0.01) & (j != s)


def land_on_cover(j: np.ndarray, depth: np.ndarray, ok, mov, lo, hi, top) -> np.ndarray:
    """The landing surfaces ``j`` (n,) with each placement whose centre is over a movable object standing on its
    surface (``depth`` (n, S) into each outline) landed on that object, up a stack of them."""
    for _ in range(3):
        t = hi[j, 2][:, None]  # (n, 1)
        cover = ok[None] & (depth >= 0) & mov[None] & (lo[None, :, 2] <= t + 0.01) & (top > t + 0.01)
        if not cover.any():
            break
        j = np.where(cover.any(1), np.where(cover, top, -np.inf).argmax(1), j)
    return j


def land_in_crowd(j: np.ndarray, theta: np.ndarray, hulls, ok, lo, hi, mov, inner: float) -> np.ndarray:
    """The landing surfaces ``j`` (n,) with each placement whose centre, not over a movable object standing on its
    surface, is still within ``inner`` (half the target's shorter side) of one's outline, landed on the highest such
    object: ``clear_neighbours`` found no room between two of them, and the released object comes down on one. Only a
    placement ``clear_neighbours`` moved can be one (it moves every other one that near)."""
    out, best = j.copy(), np.full(len(j), -np.inf)
    for s in np.flatnonzero(mov & ok):
        standing = _standing(s, j, lo, hi)
        if not standing.any():
            continue
        d = inside_depth(theta[:, :2], hulls[s])
        sel = standing & (d < 0) & (d > -inner) & (hi[s, 2] > best)
        out[sel], best[sel] = s, hi[s, 2]
    return out


def clear_neighbours(theta: np.ndarray, j: np.ndarray, hulls, ok, lo, hi, mov, margin, radius: float) -> None:
    """Move placements (in place) whose footprint of ``radius`` (the target's half-diagonal) would touch a movable
    support standing on their landing surface ``j`` without the centre over it, ``CLEARANCE`` clear of its outline;
    one pushed off its landing surface is pulled back onto it."""
    pushed = np.zeros(len(theta), bool)
    for s in np.flatnonzero(mov & ok):
        standing = _standing(s, j, lo, hi)
        d = inside_depth(theta[:, :2], hulls[s])
        sel = standing & (d < 0) & (d > -(radius + CLEARANCE))
        if sel.any():
            theta[sel, :2] = push_outside(theta[sel, :2], hulls[s], radius + CLEARANCE)
            pushed |= sel
    off = np.zeros(len(theta), bool)  # pushed off their landing surface
    for s in np.unique(j[pushed]):
        on = pushed & (j == s)
        if ok[s]:
            off[on] = inside_depth(theta[on, :2], hulls[s]) < margin[s]
    pull_onto(theta, off, j, hulls, ok, margin)


def pull_onto(theta: np.ndarray, sel: np.ndarray, j: np.ndarray, hulls, ok, margin) -> None:
    """Pull the selected placements (in place) ``margin`` deep into the outline of their surface ``j``."""
    for s in np.unique(j[sel]):
        on = sel & (j == s)
        if ok[s]:
            theta[on, :2] = pull_inside(theta[on, :2], hulls[s], float(margin[s]))
