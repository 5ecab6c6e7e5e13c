"""What the hand meets in a shelf: the boards over an object and its goal, the faces a grasp can enter by.

Shared by the built-in skills' arm-facing methods (``feasible``, ``key_poses``)
and the reachability benchmark.
"""

from __future__ import annotations

import numpy as np

FRONT_CONE = np.deg2rad(50.0)  # a front grasp is square to a face of the object within this of straight into the shelf
OVERHEAD = 0.25  # m: an object (or its goal) with a board closer than this above it stands under the board: a front grasp must point in there
TOP_OVERHEAD = 0.32  # m: a board closer than this above an object (or its goal) rules out a grasp from above (the hand and wrist pointing down do not fit)
FRONT_PITCH = np.deg2rad(25.0)  # a front grasp or push also tried with the hand tilted this far down (the wrist rises clear of the board below)


def front_faces(h0: float, side_u: float, side_w: float, context) -> list[tuple[np.ndarray, float, float]]:
    """(approach (3,), side along it, side across it) for each face of the footprint rectangle (heading ``h0``) that
    a front grasp can enter by: within ``FRONT_CONE`` of straight into the shelf, narrower across than the hand opens."""
    from tamp.motion.panda import MAX_GRASP_WIDTH

    if context.approach != "front":
        return []
    e1, e2 = np.array([np.cos(h0), np.sin(h0), 0.0]), np.array([-np.sin(h0), np.cos(h0), 0.0])
    inward = -np.array([*context.front, 0.0])
    faces = ((e1, side_u, side_w), (-e1, side_u, side_w), (e2, side_w, side_u), (-e2, side_w, side_u))
    return [(e, along, across) for e, along, across in faces if float(e @ inward) >= np.cos(FRONT_CONE) and across < MAX_GRASP_WIDTH]


def board_gaps(geometry, target: int, theta: np.ndarray, context=None) -> tuple[float, np.ndarray]:
    """(m from the target's top up to a board over it, (n,) the same at its goal in each candidate (n, 4)): ``board_gap``."""
    half_h = 0.5 * float(geometry.hi[target, 2] - geometry.lo[target, 2])
    c = geometry.centre(target)
    here = float(board_gap(geometry, target, c[None, :2], geometry.hi[target, 2:3], context)[0])
    return here, board_gap(geometry, target, theta[:, :2], theta[:, 2] + half_h, context)


def holdable(mode: str, e: np.ndarray, here: float, there: np.ndarray, turn: np.ndarray, context) -> np.ndarray:
    """(n,) bool: a grasp (``mode`` "top" or "front", approach ``e``) serves both the grasp and the release in a shelf,
    given the room over the object (``here``) and over its goal (``there``, (n,)): from above only with at least
    ``TOP_OVERHEAD`` at both; from the front, at a goal under a board (less than ``OVERHEAD``), only if it still points
    in there (``turn``: the yaw change, (n,))."""
    if mode == "top":
        return (there >= TOP_OVERHEAD) & (here >= TOP_OVERHEAD)
    return (there >= OVERHEAD) | points_in_at_release(e, turn, context)


def points_in_at_release(e: np.ndarray, turn: np.ndarray, context) -> np.ndarray:
    """(n,) bool: the front grasp's approach ``e`` (3,), turned by the yaw change ``turn`` (n,) taken modulo pi (as
    ``key_poses`` turns the grasp), still points within ``FRONT_CONE`` of straight into the shelf."""
    d = (np.asarray(turn, float) + np.pi / 2) % np.pi - np.pi / 2
    turned = np.stack([np.cos(d) * e[0] - np.sin(d) * e[1], np.sin(d) * e[0] + np.cos(d) * e[1]], axis=1)
    return turned @ -np.asarray(context.front, float) >= np.cos(FRONT_CONE)


def covered_by_board(geometry, target: int, xy: np.ndarray, top: np.ndarray, context=None) -> np.ndarray:
    """(n,) bool: a board (``board_gap``) lies over ``xy`` (n, 2), less than ``OVERHEAD`` above ``top`` (n,)."""
    return board_gap(geometry, target, xy, top, context) < OVERHEAD


def board_gap(geometry, target: int, xy: np.ndarray, top: np.ndarray, context=None) -> np.ndarray:
    """(n,) m from ``top`` (n,) up to the underside of the lowest board over ``xy`` (n, 2) and not below ``top`` (1 cm
    of overlap allowed); inf where there is none. Boards: the fixed, board-like segments seen (under 10 cm thick),
    and the ``context``'s known ones (``MotionContext.boards``), of which the camera may have seen only an edge."""
    from tamp.geometry import inside_depth

    mov = geometry.movable_mask()
    xy, top = np.atleast_2d(np.asarray(xy, float)), np.asarray(top, float).reshape(-1)
    boards = [(np.asarray(outline, float), z) for outline, z in (getattr(context, "boards", ()) or ())]
    for k in range(len(geometry.names)):
        if mov[k] or k == target or geometry.hi[k, 2] - geometry.lo[k, 2] > 0.10:
            continue
        outline = geometry.top_outline(k)
        if len(outline) >= 3:
            boards.append((outline, float(geometry.lo[k, 2])))
    out = np.full(len(xy), np.inf)
    for outline, z in boards:
        over = inside_depth(xy, outline) >= 0.0
        gap = z - top
        out = np.where(over & (gap > -0.01), np.minimum(out, gap), out)
    return out


def pitch_down(approach: np.ndarray, tilt: float) -> np.ndarray:
    """A horizontal approach direction (3,) tilted ``tilt`` rad downwards (unit)."""
    a = np.asarray(approach, float)
    return a if tilt == 0.0 else np.cos(tilt) * a - np.sin(tilt) * np.array([0.0, 0.0, 1.0])
