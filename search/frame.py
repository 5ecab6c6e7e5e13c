"""The frame of a step: which segments it can change.

A pick-and-place or a push moves its target (and what rests on it) from one
place to another. What stands apart from both places, and from the path a
push slides along, stays as it was. The learned dynamics do not know this:
setting a block down under the upper board of a shelf can lower the model's
belief that a block standing on that board is still on it (in a swap of 8
blocks, from 0.98 to 0.2), and the search then backtracks for a step that was
right.

``touched`` gives, per candidate, what the skill moves (its target and what
rests on it), the movable segments within ``margin`` of where the moved boxes
start or end (a push: of the box its target sweeps, and of the boxes of what
that runs into swept as far, ``KNOCK_ON`` deep), and what rests on those (it
may fall with them). Fixtures (what the movable head calls immobile) are
never touched: they do not move. A skill that does not say where its target
goes (``Skill.displacement`` is None) touches everything. ``LatentRollout``
keeps every other segment's latent as it was before the step, so every
relation between two segments the step did not touch reads as before.

Measured (``benchmarks/frame_f1.py``, docs/results.md): on held-out table
transitions, with the touched sets from the true boxes, the one-step
prediction F1 is 0.938 with the frame and 0.936 without (0.929 and 0.928 on
pushes that knock others on), so the decoders read latents kept from before
the step as well as stepped ones. Letting fixtures be touched (a board
something is set on) kept the swap above at 30 CEM calls; not touching them, 8.
"""

from __future__ import annotations

import numpy as np

MARGIN = 0.03  # m: a segment whose box comes this close to a moved box is touched
KNOCK_ON = 2  # a push: how many objects deep a chain of objects pushed on by the one before is followed


def touched(geometry, skill, target: int, theta: np.ndarray, margin: float = MARGIN, riders: list[list[int]] | None = None) -> np.ndarray:
    """(n, N) bool: the segments each of the n candidates ``theta`` (world frame) may change. ``riders``: the
    geometry's ``rider_table``, when the caller keeps it."""
    n, big = len(theta), len(geometry.names)
    d = skill.displacement(geometry, target, theta)  # (n, 3) or None
    if d is None:
        return np.ones((n, big), bool)
    riders = rider_table(geometry) if riders is None else riders
    moved = [target, *riders[target]]
    lo, hi = geometry.lo, geometry.hi
    out = np.zeros((n, big), bool)
    grow = _turn_growth(geometry, target) if skill.turns else 0.0
    for k in moved:
        a, b = lo[k][None] + d, hi[k][None] + d  # (n, 3) the box where it ends
        a[:, :2] -= grow
        b[:, :2] += grow
        if skill.sweeps:  # it slides there: the box over the whole path
            a, b = np.minimum(a, lo[k][None]), np.maximum(b, hi[k][None])
        out |= _meets(lo[k][None] - margin, hi[k][None] + margin, lo, hi)  # (1, N) where it starts
        out |= _meets(a - margin, b + margin, lo, hi)  # (n, N)
    mov = geometry.movable_mask()
    out[:, ~mov] = False
    out[:, moved] = True
    if skill.sweeps:  # what the target slides into may be pushed on as far, into what lies beyond it
        new = out.copy()
        new[:, moved] = False
        for _ in range(KNOCK_ON):
            if not new.any():
                break
            reach = np.zeros_like(out)
            for j in np.flatnonzero(new.any(0)):
                a, b = np.minimum(lo[j][None], lo[j][None] + d), np.maximum(hi[j][None], hi[j][None] + d)  # (n, 3)
                reach |= new[:, [j]] & _meets(a - margin, b + margin, lo, hi)
            reach &= mov[None]
            new = reach & ~out
            out |= reach
    for j in range(big):  # what stands on a touched object may fall with it
        if mov[j] and riders[j]:
            out[:, riders[j]] |= out[:, [j]]
    return out


def rider_table(geometry) -> list[list[int]]:
    """Per segment, what rests on it, up its stack."""
    return [_riders(geometry, k) for k in range(len(geometry.names))]


def _riders(geometry, k: int) -> list[int]:
    out, todo = [], [k]
    while todo:
        for j in geometry.resting_on(todo.pop()):
            if j not in out and j != k:
                out.append(j)
                todo.append(j)
    return out


def _turn_growth(geometry, k: int) -> float:
    """How far a box's footprint can reach past its axis-aligned box when it turns: half-diagonal minus half the
    shorter side."""
    side = geometry.hi[k, :2] - geometry.lo[k, :2]
    return float(0.5 * (np.hypot(*side) - side.min()))


def _meets(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(n, N): box (a[i], b[i]) overlaps box (lo[j], hi[j])."""
    return np.all((a[:, None] <= hi[None]) & (b[:, None] >= lo[None]), axis=-1)
