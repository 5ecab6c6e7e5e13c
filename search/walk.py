"""The reachability walk: which of CEM's candidates the arm can carry out, checked in the order the caller wants.

CEM (``tamp.search.cem``) keeps the top candidates of every (skill, segment)
pair and iteration in a pool; the walk checks them one by one, IK first,
then the paths (``tamp.motion.reach.Reachability``), within the IK and path
check budgets of ``ReachConfig``, and returns the first ``want`` reachable
ones. The default order is best-scored first; the cost search walks the
candidates that make progress, fewest estimated steps left first
(``tamp.search.cost``), so its children are the ones it would have kept
without the arm.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from tamp.geometry import wrap_angle

if TYPE_CHECKING:
    from tamp.search.cem import Candidate, ReachConfig

Order = Callable[[list], list]  # candidates -> those worth checking, in the order to check them


def by_score(pool: list) -> list:
    """The default walk order: best-scored first."""
    return sorted(pool, key=lambda c: -c.score)


def past(deadline: float | None) -> bool:
    return deadline is not None and time.perf_counter() > deadline


def left(deadline: float | None, budget_s: float | None) -> float | None:
    """The path planner's wall-clock budget: its own, cut to what is left before the search's deadline."""
    if deadline is None:
        return budget_s
    left = max(0.0, deadline - time.perf_counter())
    return left if budget_s is None else min(budget_s, left)


def _scaled_diff(skill, thetas: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """(n, P) differences of ``thetas`` (n, P) from ``b`` (P,) as fractions of each parameter's range (angles the
    short way round); None for a skill without bounds."""
    if not hasattr(skill, "bounds"):
        return None
    lo, hi = skill.bounds()
    d = np.atleast_2d(np.asarray(thetas, float)) - np.asarray(b, float)
    for k, q in enumerate(skill.params):
        if q.angle:
            d[:, k] = wrap_angle(d[:, k])
    return d / (hi - lo)


def near(skill, a: np.ndarray, b: np.ndarray, frac: float) -> bool:
    """Every parameter of ``a`` within ``frac`` of its range of ``b``."""
    d = _scaled_diff(skill, a, b) if frac > 0 else None
    return d is not None and bool(np.all(np.abs(d) <= frac))


def taboo(skill, thetas: np.ndarray, bad: list[np.ndarray], radius: float) -> np.ndarray:
    """(n,) bool: each of ``thetas`` (n, P) within ``radius`` (Euclidean, over the parameters' ranges) of one of ``bad``."""
    out = np.zeros(len(thetas), bool)
    for b in bad:
        d = _scaled_diff(skill, thetas, b)
        if d is not None:
            out |= np.linalg.norm(d, axis=1) < radius
    return out


def reachable_first(pool: list[Candidate], pairs, geometry, reach: ReachConfig, deadline: float | None = None,
                    order: Order | None = None, want: int = 1) -> list[Candidate]:
    """Walk the pool in ``order`` (default ``by_score``): IK, then paths; the first ``want`` fully reachable
    candidates, in walk order.

    A (skill, target) pair whose candidate failed at a pose its parameters do
    not move (the skill's ``fixed_poses``, e.g. the grasp of a pick) is not
    tried again: its other candidates would fail there too, nor is a
    candidate within ``reach.near`` of one of its pair that failed IK or was
    found already. The best-scored failure of each pair walked before the last
    result (all of them when none is reachable) goes to ``reach.failures``: what
    an enabling step may make reachable (``SubgoalSearch``), and what an
    ``unreachable`` report names.
    """
    skills = {op.skill.name: op.skill for op, _ in pairs}
    pool = (order or by_score)(pool)
    n_ik = n_path = 0
    seen = set()
    dead: set[tuple[str, int]] = set()
    fails: dict[tuple[str, int], Candidate] = {}  # the first failure of each (skill, target) pair, in walk order
    failed_ik: dict[tuple[str, int], list[np.ndarray]] = {}
    found: list[Candidate] = []
    for c in pool:
        pair = (c.skill, c.target)
        key = (*pair, tuple(np.round(c.theta, 3)))
        if key in seen or pair in dead:
            continue
        seen.add(key)
        sk = skills[c.skill]
        if any(near(sk, c.theta, f, reach.near) for f in failed_ik.get(pair, ())):
            continue  # a near-copy of a candidate that failed IK
        if any((f.skill, f.target) == pair and near(sk, c.theta, f.theta, reach.near) for f in found):
            continue  # a near-copy of one found
        if n_ik >= reach.max_ik or n_path >= reach.max_paths or past(deadline):
            break
        n_ik += 1
        v = reach.checker.check(sk, geometry, c.target, c.theta, paths=False, deadline=deadline)
        if v.ok and v.stage != "unchecked":
            n_path += 1
            v = reach.checker.check(sk, geometry, c.target, c.theta, paths=True, budget_s=left(deadline, getattr(reach.checker, "path_budget_s", None)))
        c.reach = v
        if v.ok:
            found.append(c)
            if len(found) >= want:
                break
            continue
        if v.failed_pose in getattr(sk, "fixed_poses", ()):
            dead.add(pair)
        if v.stage == "ik":
            failed_ik.setdefault(pair, []).append(c.theta)
        fails.setdefault(pair, c)
    reach.failures.extend(fails.values())  # with a result: better-placed pairs the arm could not carry out, enabling cues
    reach.last_failed_ik = failed_ik
    return found
