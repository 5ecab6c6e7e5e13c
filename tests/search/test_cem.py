"""Tests of `tamp.search.cem` (search/cem.py)."""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch

from support.planning import LineModel, Slide, atom, line_scene, searcher
from tamp.predicates.grounding import LiteralScorer
from tamp.search.cem import CEMConfig, LatentRollout, Operator, cem
from tamp.search.graph import SearchConfig


class _TwoModes:
    """A rollout whose single literal peaks at x = 0.9 (0.99) and at x = 0.2 (0.8) of a Slide's parameter."""

    def rollout(self, state, pairs, thetas, goal, geometry=None):
        x = torch.from_numpy(np.concatenate([t[:, 0] for t in thetas]))
        p = 0.99 * torch.exp(-((x - 0.9) ** 2) / 0.005) + 0.8 * torch.exp(-((x - 0.2) ** 2) / 0.005)
        return None, p.clamp(1e-6, 1.0)[:, None].float()

    def select(self, states, m):
        return None


class _ReachBelow:
    """A reachability checker: every sample passes the prefilter; a candidate passes IK when x < 0.6, each check
    taking ``delay`` seconds; ``calls`` counts the checks."""

    def __init__(self, delay: float = 0.0) -> None:
        self.delay, self.calls = delay, 0

    def prefilter(self, skill, geometry, target, thetas, wide=False):
        return np.ones(len(thetas), bool)

    def check(self, skill, geometry, target, theta, paths=True, **_):
        from tamp.motion.reach import Verdict

        self.calls += 1
        if self.delay:
            time.sleep(self.delay)
        ok = theta[0] < 0.6
        return Verdict(ok, "ok" if ok else "ik", "" if ok else "place", "" if ok else "collision: fixture", [float(theta[0]), 0.0, 0.0])


def test_cem_rejects_unreachable_candidates():
    """With a model that rewards moving the block far away, CEM with reachability returns only reachable steps."""
    from tamp.motion.reach import Verdict
    from tamp.search.cem import Candidate, ReachConfig
    from tamp.search.walk import reachable_first

    class FakeChecker:
        def check(self, skill, geometry, target, theta, paths=True, **_):
            return Verdict(theta[0] < 1.0, "ok" if theta[0] < 1.0 else "ik", "place", "ik", [float(theta[0]), 0.0, 0.0])

        def prefilter(self, skill, geometry, target, thetas, wide=False):
            return thetas[:, 0] < 1.0

    class Op:
        class skill:
            name = "pick_place"

    pool = [Candidate("pick_place", 1, np.array([x, 0.0, 0.4, 0.0]), x * 0.1, np.array([0.9])) for x in (1.4, 1.2, 0.6, 0.3)]
    cfg = ReachConfig(FakeChecker())
    out = reachable_first(pool, [(Op, 1)], None, cfg)
    assert len(out) == 1 and out[0].theta[0] == pytest.approx(0.6) and out[0].reach.ok
    cfg = ReachConfig(FakeChecker())
    out = reachable_first(pool[:2], [(Op, 1)], None, cfg)
    assert out == [] and cfg.failures and cfg.failures[0].theta[0] == pytest.approx(1.4)  # the best-scored one


def test_the_reach_walk_takes_the_callers_order_and_returns_up_to_want_reachable_candidates():
    """With an order, the walk checks only what it keeps, in its order; with ``want``, it returns that many
    reachable candidates, none a near-copy of one found already."""
    from tamp.motion.reach import Verdict
    from tamp.search.cem import Candidate, ReachConfig
    from tamp.search.walk import reachable_first
    from tamp.skills.registry import get_skill

    push = get_skill("push")
    checked = []

    class Checker:
        def check(self, skill, geometry, target, theta, paths=True, **_):
            checked.append((target, float(theta[2])))
            return Verdict(True, "ok", "", "", [0.0, 0.0, 0.0])

    class Op:
        skill = push

    def c(target, angle, score):
        return Candidate("push", target, np.array([0.5, 0.0, angle, 0.1]), score, np.array([0.9]))

    pool = [c(1, 2.0, -0.1), c(1, 2.005, -0.2), c(2, 1.0, -0.5), c(3, -1.0, -0.9), c(4, 0.0, -0.05)]
    least_score_first = lambda cands: sorted([x for x in cands if x.target != 4], key=lambda x: x.score)  # noqa: E731
    out = reachable_first(pool, [(Op, t) for t in (1, 2, 3, 4)], None, ReachConfig(Checker()), order=least_score_first, want=3)
    assert [x.target for x in out] == [3, 2, 1] and all(x.reach.ok for x in out)  # target 4 is not in the order: never checked
    assert all(t != 4 for t, _ in checked)
    checked.clear()
    out = reachable_first(pool, [(Op, t) for t in (1, 2, 3, 4)], None, ReachConfig(Checker()), want=3)
    assert [(x.target, x.theta[2]) for x in out] == [(4, 0.0), (1, 2.0), (2, 1.0)]  # best-scored first; 2.005 is a copy of 2.0
    assert len(checked) == 6  # an IK and a path check for each of the three


def test_the_reach_walk_skips_near_copies_of_a_candidate_that_failed_ik():
    """CEM's converged elites are near-copies: after one fails IK the walk spends its checks on the others."""
    from tamp.motion.reach import Verdict
    from tamp.search.cem import Candidate, ReachConfig
    from tamp.search.walk import reachable_first
    from tamp.skills.registry import get_skill

    push = get_skill("push")
    checked = []

    class Checker:
        def check(self, skill, geometry, target, theta, paths=True, **_):
            checked.append(float(theta[2]))
            ok = theta[2] < 0.0
            return Verdict(ok, "ok" if ok else "ik", "" if ok else "push_start", "" if ok else "collision: fixture", [0.0, 0.0, 0.0])

    class Op:
        skill = push

    # five near-copies pushing at +2.0 rad (0.5 to 2 degrees apart), then a different push at -1.0 rad
    pool = [Candidate("push", 1, np.array([0.5, 0.0, 2.0 + 0.01 * k, 0.1]), -0.01 * k, np.array([0.9])) for k in range(5)]
    pool.append(Candidate("push", 1, np.array([0.5, 0.0, -1.0, 0.1]), -1.0, np.array([0.9])))
    out = reachable_first(pool, [(Op, 1)], None, ReachConfig(Checker(), max_ik=2))
    assert len(out) == 1 and out[0].theta[2] == pytest.approx(-1.0)  # found with two IK checks
    assert checked[0] == pytest.approx(2.0) and checked.count(2.0) == 1 and len([x for x in checked if x > 0]) == 1
    checked.clear()
    assert reachable_first(pool, [(Op, 1)], None, ReachConfig(Checker(), max_ik=2, near=0.0)) == []  # without it: spent on copies
    assert len(checked) == 2 and all(x > 0 for x in checked)


def test_cem_refines_towards_the_goal():
    per, _ = line_scene([0.0, 0.5, 0.0])
    model = LineModel()
    g = LiteralScorer(model, per.names)
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    goal = g.compile([atom("left", "s1", "s2")])
    op = Operator(Slide(), 0, 1)
    rng = np.random.default_rng(0)
    best = cem(LatentRollout(model, g, (np.eye(3), np.zeros(3))), lat, goal, [(op, 1), (op, 2)], per.geometry(), rng, CEMConfig(samples=30, iterations=3))
    assert len(best) == 2 and best[0].score >= best[1].score
    top = best[0]
    if top.target == 1:
        assert top.theta[0] < per.network_points()[2, 0, 0] - 0.1
    else:
        assert top.theta[0] > per.network_points()[1, 0, 0] + 0.1
    assert top.probs[0] > 0.99


def test_cem_tries_the_flange_sphere_only_when_its_favourite_lay_outside_the_narrow_one():
    """Reach points beyond the narrow sphere (here x > 0.2) but with the flange inside (x < 0.9) are turned down
    first; when nothing narrow is reachable and the model's favourite lay in that band, CEM runs once more with the
    wide test and finds the step the arm can make (x < 0.8). Without the fallback there is no plan."""
    from tamp.motion.reach import Verdict
    from tamp.search.cem import ReachConfig

    class Checker:
        def __init__(self):
            self.wide_calls = 0

        def prefilter(self, skill, geometry, target, thetas, wide=False):
            self.wide_calls += int(wide)
            return thetas[:, 0] < (0.9 if wide else 0.2)

        def explain_prefilter(self, skill, geometry, target, theta, wide=False):
            return Verdict(False, "prefilter", "object", "beyond reach", [float(theta[0]), 0.0, 0.0])

        def check(self, skill, geometry, target, theta, paths=True, **_):
            ok = theta[0] < 0.8
            return Verdict(ok, "ok" if ok else "ik", "" if ok else "place", "" if ok else "ik", [float(theta[0]), 0.0, 0.0])

    per, x = line_scene([0.3, -0.5])
    model = LineModel()
    goal = [atom("left", "wall", "s1")]  # s1 right of the wall (x > 0.5 as centred): only 0.5..0.8 is reachable
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)

    def search(widen):
        checker = Checker()
        cfg = SearchConfig(max_depth=1, cem=CEMConfig(samples=60), reach=ReachConfig(checker, widen=widen, near=0.0), enable=False)
        s, _ = searcher(model, per.names, cfg)
        return s.plan(lat, goal, per.geometry()), checker

    res, checker = search(False)
    assert not res.solved and checker.wide_calls == 0
    res, checker = search(True)
    assert res.solved and checker.wide_calls > 0
    assert x[0] + 0.1 < res.steps[0].theta[0] < 0.8 and res.steps[0].reach.ok
    # where the wide test lets nothing more through (anything right of the wall is beyond even the flange), no second
    # CEM run: the same number of rollouts as without the fallback

    class Far(Checker):
        def prefilter(self, skill, geometry, target, thetas, wide=False):
            return thetas[:, 0] < 0.2

    calls = []
    for widen in (False, True):
        cfg = SearchConfig(max_depth=1, cem=CEMConfig(samples=60), reach=ReachConfig(Far(), widen=widen, near=0.0), enable=False)
        s, _ = searcher(model, per.names, cfg)
        assert not s.plan(lat, goal, per.geometry()).solved
        calls.append(s.rollout.dynamics_calls)
    assert calls[0] == calls[1] > 0


def test_cem_retries_away_from_a_mode_the_arm_cannot_reach():
    """The model's best mode (x = 0.9) fails IK and the walk finds nothing there; the retry bars the neighbourhood of
    the failed candidates and CEM settles on the second mode (x = 0.2), which the arm reaches. Without it (the walk's
    pool keeps one candidate per iteration here, all in the first mode): no step."""
    from tamp.search.cem import ReachConfig, cem
    from tamp.search.walk import taboo as barred

    pairs = [(Operator(Slide(), 0, 1), 1)]
    per, _ = line_scene([0.0, -0.5])

    def run(taboo):
        rc = ReachConfig(_ReachBelow(), taboo=taboo, widen=False)
        return cem(_TwoModes(), None, None, pairs, per.geometry(), np.random.default_rng(0), CEMConfig(samples=60, keep=1), rc)

    assert run(0.0) == []
    out = run(0.15)
    assert len(out) == 1 and out[0].reach.ok and abs(out[0].theta[0] - 0.2) < 0.1 and out[0].probs[0] > 0.5
    # the bar itself: within 0.15 of the range (2 m here: 0.3 m) of a failed candidate
    assert barred(Slide(), np.array([[0.85], [0.55], [0.2]]), [np.array([0.9])], 0.15).tolist() == [True, False, False]


def test_cem_stops_its_reach_walk_and_retries_at_the_deadline():
    """Past the search's deadline a CEM call checks no further candidate and starts no retry: it returns what it has,
    and the search's time-out follows (a long call no longer runs a trial far past --timeout)."""
    from tamp.search.cem import ReachConfig, cem

    pairs = [(Operator(Slide(), 0, 1), 1)]
    per, _ = line_scene([0.0, -0.5])

    def run(deadline):
        checker = _ReachBelow(delay=0.05)
        rc = ReachConfig(checker, widen=False)
        out = cem(_TwoModes(), None, None, pairs, per.geometry(), np.random.default_rng(0), CEMConfig(samples=60, keep=1), rc, deadline=deadline)
        return out, checker.calls

    out, calls = run(None)
    assert len(out) == 1 and out[0].reach.ok and calls > 2  # the walk fails in the first mode, the retry finds the second
    out, calls = run(time.perf_counter() + 0.06)  # time for the rollouts and one check (50 ms) at most
    assert out == [] and calls <= 2  # that check, and the one explaining the rejection (its best sample): no retry
    out, calls = run(time.perf_counter() - 1.0)
    assert out == [] and calls == 1  # already late: only the explaining check



def test_a_narrowed_cem_iterates_on_its_best_pairs_only_and_keeps_every_pairs_best():
    """``CEMConfig.narrow``: after the first iteration only the best-scored pairs are rolled out again; each pair
    still has a candidate, the dropped ones their first iteration's best."""

    class Counting(_TwoModes):
        def __init__(self):
            self.batches = []

        def rollout(self, state, pairs, thetas, goal, geometry=None):
            self.batches.append([t for _, t in pairs])
            return super().rollout(state, pairs, thetas, goal)

    per, _ = line_scene([0.0, -0.5, 0.3, 0.6])
    pairs = [(Operator(Slide(), 0, 1), t) for t in (1, 2, 3)]
    for narrow, second in ((0, [1, 2, 3]), (1, None), (3, [1, 2, 3])):
        r = Counting()
        out = cem(r, None, None, pairs, per.geometry(), np.random.default_rng(0), CEMConfig(samples=40, iterations=3, narrow=narrow))
        assert r.batches[0] == [1, 2, 3] and len(r.batches) == 3 and len(out) == 3
        assert r.batches[1] == r.batches[2] and (second is None and len(r.batches[1]) == 1 or r.batches[1] == second)
        assert out[0].target == r.batches[-1][0] or narrow != 1  # the pair that went on is the best of all
