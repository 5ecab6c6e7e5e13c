"""The arm's key poses of a pick-and-place (``tamp.skills.pick_place``): through a shelf's open side, or from above."""

from __future__ import annotations

import numpy as np


def front_waypoints(g: np.ndarray, pl: np.ndarray, a: np.ndarray, place_p: np.ndarray, depth: float, pre: float,
                     rz: np.ndarray, context) -> list:
    """A front grasp's key poses: in level through the open side, grasp, lift, out past the front, in again, release, back."""
    from tamp.motion.panda import translated
    from tamp.motion.reach import Waypoint

    up = np.array([0.0, 0.0, 1.0])
    f = np.array([*context.front, 0.0])
    back = np.array([a[0], a[1], 0.0]) / max(1e-9, float(np.hypot(a[0], a[1])))  # in and out level, tilted or not
    fd = lambda p, m: f * max(0.05, context.outside(p, m))  # noqa: E731
    lift = translated(g, 0.015 * up)
    return [
        Waypoint("pre_grasp", translated(g, -pre * back)),
        Waypoint("grasp", g, "linear", "target", touch="fingers", gripper="close"),
        Waypoint("lift", lift, "linear", carrying=True),
        Waypoint("withdraw", translated(lift, fd(lift[:3, 3], 0.02 + 0.5 * depth)), "linear", carrying=True),
        Waypoint("pre_place", translated(pl, 0.015 * up + fd(place_p, 0.02 + 0.5 * depth)), "free", carrying=True),
        Waypoint("place_above", translated(pl, 0.015 * up), "linear", carrying=True),
        Waypoint("place", pl, "linear", carrying=True, gripper="open"),
        Waypoint("retreat", translated(pl, -0.08 * rz @ back), "linear", "target"),
    ]


def top_waypoints(g: np.ndarray, pl: np.ndarray, rise: tuple[float, float]) -> list:
    """A grasp from above: down onto it, grasp, lift, carry, lower, release, up."""
    from tamp.motion.panda import translated
    from tamp.motion.reach import Waypoint

    up = np.array([0.0, 0.0, 1.0])
    rg, rp = rise
    return [
        Waypoint("pre_grasp", translated(g, rg * up)),
        Waypoint("grasp", g, "linear", "target", touch="fingers", gripper="close"),
        Waypoint("lift", translated(g, rg * up), "linear", carrying=True),
        Waypoint("pre_place", translated(pl, rp * up), "free", carrying=True),
        Waypoint("place", pl, "linear", carrying=True, gripper="open"),
        Waypoint("retreat", translated(pl, rp * up), "linear", "target"),
    ]
