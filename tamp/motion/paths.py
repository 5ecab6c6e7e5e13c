"""Joint-space paths: OMPL RRTConnect for free motion, IK-tracked straight lines for Cartesian moves.

OMPL (PyPI ``ompl`` 2.x) plans in the 7-D box of the joint limits with
``CollisionScene.valid`` as its state validity checker. The straight segment
is tried first (most free motions need no tree). A call's budget is counted
in collision checks (``max_checks``), so that the same seed finds the same
path however busy the machine is; a wall-clock limit (``budget_s``) is the
safety net, and a call that reaches it is reported as a time-out, never
waited out.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tamp.motion.collision import CollisionScene, Held

RESOLUTION = 0.04  # rad: largest joint step between validity checks along an edge
SIMPLIFY_CHECKS = 500  # collision checks the path simplifier may spend after a path is found


@dataclass
class PathResult:
    path: list[np.ndarray] | None  # joint waypoints, start and goal included
    status: str  # "ok" | "direct" | "no_path" | "timeout" | "invalid_start" | "invalid_goal"
    time_s: float
    checks: int

    @property
    def ok(self) -> bool:
        return self.path is not None


def _quiet_ompl():
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_NONE)


def segment_valid(scene: CollisionScene, q0: np.ndarray, q1: np.ndarray, check) -> bool:
    n = max(1, int(np.ceil(np.abs(q1 - q0).max() / RESOLUTION)))
    return all(check(q0 + (q1 - q0) * (k / n)) for k in range(1, n + 1))


def plan_free(
    scene: CollisionScene,
    q0: np.ndarray,
    q1: np.ndarray,
    budget_s: float = 1.0,
    ignore: set[int] = frozenset(),
    held: Held | None = None,
    seed: int = 0,
    max_checks: int | None = None,
) -> PathResult:
    """Collision-free joint path from ``q0`` to ``q1`` (7,) within ``max_checks`` collision checks and ``budget_s`` seconds.

    Status ``no_path``: none found within the checks (or the straight segment
    failed and ``max_checks`` is spent); ``timeout``: the wall clock ran out first.
    """
    t0 = time.perf_counter()
    c0 = scene.checks
    deadline = t0 + budget_s
    limit = c0 + (max_checks if max_checks is not None else 1 << 62)
    check = lambda q: scene.valid(q, ignore, held)  # noqa: E731
    done = lambda path, status: PathResult(path, status, time.perf_counter() - t0, scene.checks - c0)  # noqa: E731
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    if not check(q0):
        return done(None, "invalid_start")
    if not check(q1):
        return done(None, "invalid_goal")
    if segment_valid(scene, q0, q1, check):
        return done([q0, q1], "direct")
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    _quiet_ompl()
    ou.RNG.setSeed(int(seed) + 1)
    space = ob.RealVectorStateSpace(7)
    bounds = ob.RealVectorBounds(7)
    for k in range(7):
        bounds.setLow(k, float(scene.kin.lower[k]))
        bounds.setHigh(k, float(scene.kin.upper[k]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: check(np.array([s[k] for k in range(7)])))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(RESOLUTION / space.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    for k in range(7):
        start[k], goal[k] = float(q0[k]), float(q1[k])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(si))
    if time.perf_counter() >= deadline:
        return done(None, "timeout")
    if scene.checks >= limit:
        return done(None, "no_path")
    ss.solve(ob.PlannerTerminationCondition(lambda: scene.checks >= limit or time.perf_counter() >= deadline))
    if not ss.haveExactSolutionPath():
        return done(None, "no_path" if scene.checks >= limit else "timeout")
    stop = scene.checks + SIMPLIFY_CHECKS
    ss.simplifySolution(ob.PlannerTerminationCondition(lambda: scene.checks >= stop or time.perf_counter() >= deadline))
    sol = ss.getSolutionPath()
    path = [np.array([sol.getState(i)[k] for k in range(7)]) for i in range(sol.getStateCount())]
    return done(path, "ok")


def plan_linear(
    scene: CollisionScene,
    q0: np.ndarray,
    target: np.ndarray,
    step: float = 0.01,
    ignore: set[int] = frozenset(),
    held: Held | None = None,
    fingers_only: bool = False,
) -> PathResult:
    """Joint path moving the tool in a straight line (position lerp, fixed rotation) to ``target`` (4, 4).

    Each intermediate pose is solved by IK seeded with the previous solution; a
    joint jump larger than 0.3 rad between neighbours (a branch switch) or a
    collision fails the move.
    """
    t0 = time.perf_counter()
    c0 = scene.checks
    kin = scene.kin
    start = kin.fk(q0)
    d = target[:3, 3] - start[:3, 3]
    n = max(1, int(np.ceil(np.linalg.norm(d) / step)))
    q = np.asarray(q0, float)
    path = [q]
    for k in range(1, n + 1):
        pose = target.copy()
        pose[:3, 3] = start[:3, 3] + d * (k / n)
        r = kin.ik(pose, seeds=[q], max_iter=40)
        if not r.ok or np.abs(r.q - q).max() > 0.3 or not scene.valid(r.q, ignore, held, fingers_only):
            return PathResult(None, "no_path", time.perf_counter() - t0, scene.checks - c0)
        q = r.q
        path.append(q)
    return PathResult(path, "ok", time.perf_counter() - t0, scene.checks - c0)
