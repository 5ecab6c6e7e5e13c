"""Tests of `tamp.search.cost` (search/cost.py): the cost-bounded search on the line world, whose dynamics are known."""

from __future__ import annotations

import numpy as np
import torch

from support.planning import LineModel, Slide, StackModel, atom, line_scene
from tamp.predicates.grounding import LiteralScorer
from tamp.search.cem import CEMConfig, LatentRollout, Operator
from tamp.search.cost import CostSearch, progress
from tamp.search.graph import UNMET_FLOOR, SearchConfig


def _search(model, per, config=SearchConfig()):
    op = Operator(Slide(), 0, 1)
    pairs = [(op, i) for i in range(len(per.names)) if i not in model.immobile]
    return CostSearch(LatentRollout(model, LiteralScorer(model, per.names), (np.eye(3), np.zeros(3))), pairs, config, seed=0)


def _lineup(n):
    """n segments in reverse order along the line, and the goal s1 < s2 < ... < sn (left of each other)."""
    xs = [0.0] + list(np.linspace(0.75, -0.75, n))
    per, x = line_scene(xs)
    goal = [atom("left", f"s{i}", f"s{i + 1}") for i in range(1, n)]
    return per, x, goal


def _run(n, config=SearchConfig(max_depth=8, cem=CEMConfig(samples=100))):
    per, x, goal = _lineup(n)
    model = LineModel()
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    return _search(model, per, config).plan(lat, goal, per.geometry()), x


def test_a_reversed_lineup_gets_the_shortest_plan_with_work_linear_in_its_length():
    for n in (3, 5, 6):
        res, x = _run(n)
        assert res.solved and len(res.steps) == n - 1, (n, res.status, len(res.steps))  # two segments never keep their order
        xs = x.copy()
        for s in res.steps:
            xs[s.target] = s.theta[0]
        assert all(xs[i] < xs[i + 1] - 0.1 for i in range(1, n)), xs  # the plan works under the true dynamics
        assert res.cem_calls <= 10 * (n - 1), (n, res.cem_calls)  # a few CEM calls per step taken (measured: 2, 7, 44)


def test_achieved_literals_stay_achieved():
    res, _ = _run(6)
    held = set()
    for s in res.steps:
        now = {i for i, p in enumerate(s.probs) if p > 0.5}
        assert held <= now, (held, now)  # no step undoes a literal an earlier step achieved
        assert len(now) > len(held)  # and each achieves another
        held = now


def test_the_work_budget_returns_the_best_partial_plan_the_same_way_every_time():
    config = SearchConfig(max_depth=8, cem=CEMConfig(samples=100), max_expansions=3)
    (a, _), (b, _) = _run(6, config), _run(6, config)
    assert a.status == "budget" and a.cem_calls == 3 and 0 < len(a.steps) <= 3
    assert [(s.target, float(s.theta[0])) for s in a.steps] == [(s.target, float(s.theta[0])) for s in b.steps]


def test_the_timeout_returns_the_best_partial_plan():
    res, _ = _run(6, SearchConfig(max_depth=8, cem=CEMConfig(samples=100), timeout=0.0))
    assert res.status == "timeout" and res.steps == [] and res.cem_calls <= 1


def test_a_goal_beyond_the_depth_limit_is_no_plan_with_the_best_partial_one():
    res, _ = _run(6, SearchConfig(max_depth=3, cem=CEMConfig(samples=100)))
    assert res.status == "no_plan" and 0 < len(res.steps) <= 3
    assert np.sum(res.steps[-1].probs > 0.5) >= 3  # the best partial plan keeps what it achieved


def test_a_heavier_heuristic_weight_still_finds_the_shortest_lineups_with_no_more_work():
    for n in (3, 5):
        plain, _ = _run(n, SearchConfig(max_depth=8, cem=CEMConfig(samples=100), weight=1.0))
        heavy, x = _run(n, SearchConfig(max_depth=8, cem=CEMConfig(samples=100), weight=3.0))
        assert plain.solved and heavy.solved and len(heavy.steps) == len(plain.steps) == n - 1
        assert heavy.cem_calls <= plain.cem_calls


def _tower(n, config=SearchConfig(max_depth=8, cem=CEMConfig(samples=60))):
    """n blocks on the table (segments 1..n); the goal: block k on block k - 1 for k = 2..n (a tower on block 1)."""
    model = StackModel(n + 1)
    per, _ = line_scene([0.0] * (n + 1))
    goal = [atom(rel, f"s{k}", f"s{k - 1}") for k in range(2, n + 1) for rel in ("above", "contact")]
    op = Operator(Slide(), 0, 1)
    pairs = [(op, i) for i in range(n, 0, -1)]  # the top block's pair first: ties go the wrong way round
    search = CostSearch(LatentRollout(model, LiteralScorer(model, per.names), (np.eye(3), np.zeros(3))), pairs, config, seed=0)
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    return search.plan(lat, goal, per.geometry()), model


def test_a_tower_is_built_from_its_base_first_with_one_cem_call_per_step():
    for n in (3, 4, 5):
        res, model = _tower(n)
        assert res.solved and len(res.steps) == n - 1, (n, res.status, len(res.steps))
        onto = [int(model.onto(torch.tensor([s.theta[0]]))) for s in res.steps]
        assert [s.target for s in res.steps] == list(range(2, n + 1)) and onto == list(range(1, n)), (n, res.steps)
        assert res.cem_calls == n - 1  # a top block set down first would drop off when its bearer moves: no detour


def test_the_whole_goal_objective_prefers_achieving_literals_to_raising_all_of_them_a_little():
    probs = torch.tensor([[0.95, 0.97, 0.01, 0.0, 0.0, 0.0], [0.33, 0.22, 0.06, 0.01, 0.02, 0.98]])  # a tower's next block on, beside
    assert LiteralScorer.score(probs).argmax() == 1  # the log-probability that every literal holds: the spread
    assert progress(6, frozenset())(probs).argmax() == 0  # unmet literals counted at no less than UNMET_FLOOR: on it
    confident = progress(6, frozenset())(torch.tensor([[0.95, 0.97, 0.0, 0.0, 0.0, 0.0], [0.6, 0.6, 0.0, 0.0, 0.0, 0.0]]))
    assert confident.argmax() == 0  # the confidence of what it achieves still counts
    kept = progress(2, frozenset({0}))(torch.tensor([[0.01, 0.5], [0.1, 0.5], [0.9, 0.5]]))
    assert kept[0] < kept[1] < kept[2]  # a satisfied literal counts at its full log-probability, never floored


def test_an_unmet_floor_of_zero_is_the_plain_summed_log_probability():
    probs = torch.rand(5, 7)
    assert torch.allclose(progress(7, frozenset({1, 4}), 0.0)(probs), LiteralScorer.score(probs))
    assert SearchConfig().unmet_floor == UNMET_FLOOR == 0.1


class _ArmReachesAll:
    """A reachability checker under which every step is reachable: what the arm changes is only the walk."""

    def __init__(self) -> None:
        self.checked = 0

    def prefilter(self, skill, geometry, target, thetas, wide=False):
        return np.ones(len(thetas), bool)

    def check(self, skill, geometry, target, theta, paths=True, **_):
        from tamp.motion.reach import Verdict

        self.checked += 1
        return Verdict(True, "ok", "", "", [0.0, 0.0, 0.0])


def test_with_the_arm_checked_a_tower_is_still_built_from_its_base_with_alternatives_kept():
    """The reach walk checks the candidates in the order the search keeps them (least h first) and returns up to
    ``branching``: with reachability on, the tower is the same as without, one CEM call per step, and a node keeps
    its alternatives. (Walked best-scored first, one per node, the top block went down first.)"""
    from tamp.search.cem import ReachConfig

    for n in (3, 4):
        checker = _ArmReachesAll()
        config = SearchConfig(max_depth=8, cem=CEMConfig(samples=60), reach=ReachConfig(checker))
        res, model = _tower(n, config)
        assert res.solved and len(res.steps) == n - 1, (n, res.status, len(res.steps))
        onto = [int(model.onto(torch.tensor([s.theta[0]]))) for s in res.steps]
        assert [s.target for s in res.steps] == list(range(2, n + 1)) and onto == list(range(1, n)), (n, res.steps)
        assert res.cem_calls == n - 1 and all(s.reach is not None and s.reach.ok for s in res.steps)
        assert checked_per_call(checker, res) > 1  # more than the one best-scored candidate per node


def checked_per_call(checker: _ArmReachesAll, res) -> float:
    """Path checks per CEM call (each reachable candidate costs an IK and a path check)."""
    return checker.checked / 2 / res.cem_calls
