"""Stacks that stand: a placement onto a stack keeps the centre of mass over every level of it.

A tower of blocks whose placements each keep their centre inside the block below still falls when the offsets add
up: the blocks above a level may then lean out past its edge. ``steady`` takes placements landing on movable
segments and, where the imagined stack above some level of the support (the placed object included) would have its
centre of mass less than ``STEADY_DEPTH`` of that level's inradius deep inside its top outline, moves the placement
towards the centre of the segment it lands on until every level holds (or it is centred there).
Masses are the volumes of the observed boxes, the only sizes the planner has.
"""

from __future__ import annotations

import numpy as np

from tamp.geometry import inside_depth, min_area_rect_centre

STEADY_DEPTH = 0.5  # the stack's centre of mass above a level stays this fraction of the level's inradius inside it
PULLS = (0.25, 0.5, 0.75, 1.0)  # fractions of the way to the support's centre tried, in order


def resting(geometry) -> list[list[int]]:
    """Per segment, the segments resting on it (``Geometry.resting_on``)."""
    return [geometry.resting_on(m) for m in range(len(geometry.names))]


def stack_below(rest: list[list[int]], k: int, movable: np.ndarray) -> list[int]:
    """The movable segments under ``k``, nearest first (what ``k`` rests on, what that rests on, ...); ``rest`` from
    ``resting``."""
    chain, seen, cur = [], {k}, k
    while True:
        under = [m for m in range(len(rest)) if movable[m] and m not in seen and cur in rest[m]]
        if not under:
            return chain
        cur = under[0]
        chain.append(cur)
        seen.add(cur)


def stack_above(rest: list[list[int]], k: int, skip: set[int]) -> list[int]:
    """Every segment resting on ``k``, transitively, but those in ``skip``; ``rest`` from ``resting``."""
    out: list[int] = []
    frontier = [k]
    while frontier:
        for m in rest[frontier.pop()]:
            if m not in skip and m not in out:
                out.append(m)
                frontier.append(m)
    return out


def steady(geometry, target: int, theta: np.ndarray, land: np.ndarray, carried: set[int]) -> None:
    """Move the xy (in place) of placements ``theta`` (n, >=2) of ``target`` landing on segments ``land`` (n,)
    (geometry indices) that would tip a stack over; placements on fixtures are left alone."""
    movable = geometry.movable_mask()
    if not movable[land].any():
        return
    rest = resting(geometry)
    volume = np.prod(np.maximum(geometry.hi - geometry.lo, 1e-3), axis=1)  # (N,) observed boxes
    group = sorted(carried)
    w_t = float(volume[group].sum())
    offset = (volume[group, None] * (_centres(geometry, group) - _centres(geometry, [target]))).sum(0) / w_t  # the carried group's COM
    for s in np.unique(land):
        s = int(s)
        if not movable[s]:
            continue
        levels = [s, *stack_below(rest, s, movable)]
        checks = []
        for b in levels:
            hull = geometry.top_outline(b)
            if len(hull) < 3:
                continue
            above = stack_above(rest, b, set(carried))
            w = volume[above]
            fixed = (w[:, None] * _centres(geometry, above)).sum(0) if above else np.zeros(2)
            need = STEADY_DEPTH * float(inside_depth(min_area_rect_centre(hull)[None], hull)[0])
            checks.append((hull, fixed, float(w.sum()), need))
        if not checks:
            continue
        rows = np.nonzero(land == s)[0]
        start = theta[rows, :2].copy()
        goal = min_area_rect_centre(geometry.top_outline(s))
        bad = ~_holds(start, checks, w_t, offset)
        for f in PULLS:
            if not bad.any():
                break
            moved = start[bad] + f * (goal - start[bad])
            theta[rows[bad], :2] = moved
            bad[np.nonzero(bad)[0][_holds(moved, checks, w_t, offset)]] = False


def _centres(geometry, ks: list[int]) -> np.ndarray:
    return 0.5 * (geometry.lo[ks, :2] + geometry.hi[ks, :2])


def _holds(xy: np.ndarray, checks, w_t: float, offset: np.ndarray) -> np.ndarray:
    """(P,) every level's stack, with the placed group at ``xy`` (P, 2), has its centre of mass deep enough inside."""
    ok = np.ones(len(xy), bool)
    for hull, fixed, w, need in checks:
        com = (w_t * (xy + offset) + fixed) / (w_t + w)
        ok &= inside_depth(com, hull) >= need
    return ok
