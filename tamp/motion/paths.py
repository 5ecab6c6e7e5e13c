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
from functools import partial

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
    ss = _rrt_connect(scene, q0, q1, check, seed)
    if time.perf_counter() >= deadline:
        return done(None, "timeout")
    if scene.checks >= limit:
        return done(None, "no_path")
    from ompl import base as ob

    ss.solve(ob.PlannerTerminationCondition(lambda: scene.checks >= limit or time.perf_counter() >= deadline))
    if not ss.haveExactSolutionPath():
        return done(None, "no_path" if scene.checks >= limit else "timeout")
    stop = scene.checks + SIMPLIFY_CHECKS
    ss.simplifySolution(ob.PlannerTerminationCondition(lambda: scene.checks >= stop or time.perf_counter() >= deadline))
    sol = ss.getSolutionPath()
    path = [np.array([sol.getState(i)[k] for k in range(7)]) for i in range(sol.getStateCount())]
    return done(path, "ok")


def _rrt_connect(scene: CollisionScene, q0: np.ndarray, q1: np.ndarray, check, seed: int):
    """An OMPL SimpleSetup for RRTConnect in the arm's joint box from ``q0`` to ``q1``, seeded."""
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
    return ss


MAX_JUMP = 0.3  # rad: a joint moving further between neighbouring poses of a line is a branch switch
SWING_STEP = 0.05  # rad along the self-motion per try, where a line's tracked configuration collides
SWING_STEPS = 6  # tries each way (so at most SWING_STEP * SWING_STEPS = MAX_JUMP from the tracked configuration)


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

    Each intermediate pose is solved by IK seeded with the previous solution.
    Where that solution collides, or IK loses the pose (a joint at its limit),
    the elbow is swung along the arm's self-motion (``PandaKinematics.self_motion``,
    the tool held still) up to ``MAX_JUMP`` from it, nearest first, and the
    line goes on from the first configuration that is free; a joint jump larger
    than ``MAX_JUMP`` between neighbours (a branch switch) or no free
    configuration fails the move.
    """
    t0 = time.perf_counter()
    c0 = scene.checks
    kin = scene.kin
    start = kin.fk(q0)
    d = target[:3, 3] - start[:3, 3]
    n = max(1, int(np.ceil(np.linalg.norm(d) / step)))
    q = np.asarray(q0, float)
    path = [q]
    prev = start
    for k in range(1, n + 1):
        pose = target.copy()
        pose[:3, 3] = start[:3, 3] + d * (k / n)
        r = kin.ik(pose, seeds=[q], max_iter=40)
        ok = partial(_next_ok, scene, q, ignore, held, fingers_only)
        nxt = r.q if r.ok and ok(r.q) else None
        if nxt is None and SWING_STEPS:
            # the elbow may swing clear with the tool held where it is (the self-motion nearest first); where tracking
            # lost the pose (a joint at its limit), the last configuration swung along the last pose seeds it again
            for x in kin.self_motion(r.q if r.ok else q, pose if r.ok else prev, step=SWING_STEP, steps=SWING_STEPS):
                if not r.ok:
                    x = kin.ik(pose, seeds=[x], max_iter=40).q
                if x is not None and ok(x):
                    nxt = x
                    break
        if nxt is None:
            return PathResult(None, "no_path", time.perf_counter() - t0, scene.checks - c0)
        q, prev = nxt, pose
        path.append(q)
    return PathResult(path, "ok", time.perf_counter() - t0, scene.checks - c0)


def _next_ok(scene: CollisionScene, q: np.ndarray, ignore, held, fingers_only: bool, x: np.ndarray) -> bool:
    """A line's next configuration ``x``: no joint further than ``MAX_JUMP`` from the last, ``q``, and free."""
    return float(np.abs(x - q).max()) <= MAX_JUMP and scene.valid(x, ignore, held, fingers_only)
