"""Tests of `tamp.search.clearing` (search/clearing.py): clearing steps in the cost search, on the stack world whose
dynamics are known (a moved block carries what rests on it, as pick-and-place does)."""

from __future__ import annotations

import numpy as np
import torch

from support.planning import Slide, StackModel, atom, line_scene
from tamp.predicates.grounding import LiteralScorer
from tamp.search.cem import CEMConfig, LatentRollout, Operator
from tamp.search.clearing import _clear_tops, riders, stacked_over, suspects
from tamp.search.cost import CostSearch
from tamp.search.graph import SearchConfig


class Lift(Slide):
    """Slide as a lifting skill whose imagined geometry moves the target (the search's states differ by it)."""

    lifts = True

    def imagine(self, geometry, target, theta):
        g = geometry.copy()
        g.shift(target, np.array([0.0, 0.0, 1.0 + float(theta[0])]))
        return g


def _on(top, base):
    return [atom("above", top, base), atom("contact", top, base)]


def _plan(start, goal, clear=True):
    """Plan ``goal`` from supports ``start`` (segment 0 the table); the result and the supports after replaying it."""
    model = StackModel(len(start), carry=True, start=start)
    per, _ = line_scene([0.0] * len(start))
    op = Operator(Lift(), 0, 1)
    pairs = [(op, i) for i in range(1, len(start))]
    config = SearchConfig(max_depth=8, cem=CEMConfig(samples=60), clear=clear, max_expansions=60)
    search = CostSearch(LatentRollout(model, LiteralScorer(model, per.names), (np.eye(3), np.zeros(3))), pairs, config, seed=0)
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    res = search.plan(lat, goal, per.geometry())
    state = lat
    for s in res.steps:  # the plan under the true dynamics
        state = model.step(state, torch.tensor([0]), torch.tensor([s.target]), torch.tensor([[float(s.theta[0])]]))
    return res, state["s"][0].long().tolist(), model


def test_a_tower_is_turned_upside_down_with_its_top_block_taken_off_first():
    start = [0, 0, 1, 2]  # s1 on the table, s2 on s1, s3 on s2
    res, after, model = _plan(start, _on("s2", "s3") + _on("s1", "s2"))
    assert res.solved and len(res.steps) == 3, (res.status, [(s.target, float(s.theta[0])) for s in res.steps])
    assert [s.target for s in res.steps] == [3, 2, 1]  # s3 down to the table, s2 onto it, s1 onto s2
    assert after[3] == 0 and after[2] == 3 and after[1] == 2, after  # it holds under the true dynamics


def test_without_clearing_steps_the_upside_down_tower_has_no_plan():
    res, after, _ = _plan([0, 0, 1, 2], _on("s2", "s3") + _on("s1", "s2"), clear=False)
    assert not res.solved  # its first step achieves no goal literal
    assert not (after[2] == 3 and after[1] == 2)


def test_the_sussman_anomaly_is_solved_in_three_steps():
    start = [0, 0, 0, 1]  # s3 on s1, s2 on the table; the goal: s1 on s2 on s3
    res, after, _ = _plan(start, _on("s1", "s2") + _on("s2", "s3"))
    assert res.solved and len(res.steps) == 3, (res.status, [(s.target, float(s.theta[0])) for s in res.steps])
    assert after[1] == 2 and after[2] == 3, after


def test_blockers_are_what_stands_on_a_goal_object_unless_the_goal_stacks_it_there():
    goal = _on("a", "b") + _on("b", "c")  # a on b on c: a above c is wanted too
    names = ["table", "a", "b", "c", "d"]
    got = {str(x) for x in suspects(goal, set(range(len(goal))), names, {"a", "b", "c", "d"})}
    assert "(above c a)" in got and "(above d b)" in got  # c or d in the way
    assert "(above a b)" not in got and "(above a c)" not in got and "(above b c)" not in got  # the goal's own stack
    assert not any(x.endswith(" table)") for x in got)  # a fixture is no end: things land beside each other there
    assert suspects(goal, set(), names, {"a", "b", "c", "d"}) == []  # nothing unmet, nothing to clear


def test_what_rides_on_an_object_is_what_rests_on_it_directly_or_higher_up():
    on = {("b", "a"), ("c", "b"), ("e", "d")}  # c on b on a; e on d (over: above, no board between)
    assert riders(on, {"a"}) == {("b", "a"), ("c", "a")}
    assert riders(on, {"b", "d"}) == {("c", "b"), ("e", "d")}
    assert riders(on, {"c"}) == set()  # a block on a shelf's upper board is above one below, and rests on neither
    assert _clear_tops(on, ["b", "c"]) == ["c"]  # the top of the stack comes off first
    assert _clear_tops({("b", "a"), ("a", "b")}, ["a", "b"]) == ["a", "b"]  # none is clear: all of them


def test_a_block_over_another_with_a_shelf_board_between_them_is_not_over_it():
    from types import SimpleNamespace
    from tamp.predicates.thresholds import Thresholds
    # u on the upper board; a on the lower board under it; b on a
    true = {("u", "a"), ("u", "b"), ("b", "a"), ("u", "board_1"), ("board_1", "a"), ("board_1", "b"), ("a", "board_0"),
            ("b", "board_0"), ("u", "board_0"), ("board_1", "board_0")}

    class Rollout:
        def compile(self, atoms):
            return atoms

        def probabilities(self, latent, atoms):
            return torch.tensor([[0.9 if tuple(a.args) in true else 0.1 for a in atoms]])
    run = SimpleNamespace(names=["board_0", "board_1", "a", "b", "u"], rollout=Rollout(), thresholds=Thresholds())
    assert stacked_over(run, None, ["a", "b", "u"]) == {("b", "a")}


def test_the_whole_goals_cem_moves_only_objects_of_literals_still_open(monkeypatch):
    import tamp.search.cost as cost
    offered = []

    def spy(rollout, latent, goal, pairs, *args, **kw):
        offered.append(sorted(t for _, t in pairs))
        return real(rollout, latent, goal, pairs, *args, **kw)
    real = cost.cem
    monkeypatch.setattr(cost, "cem", spy)
    res, after, _ = _plan([0, 0, 0, 0, 0], _on("s2", "s1") + _on("s3", "s2"))  # s4 is in no literal
    assert res.solved and after[2] == 1 and after[3] == 2, after
    assert offered == [[1, 2, 3], [2, 3]]  # s4, in no literal, never; s1 not once s2 rests on it


def test_the_planner_and_the_cli_pass_the_clearing_switch_to_the_search():
    import argparse

    from tamp.cli.common import add_search_arguments, plan_config
    from tamp.planner import PlanConfig, _search

    p = argparse.ArgumentParser()
    add_search_arguments(p)
    assert plan_config(p.parse_args([])).clearing and not plan_config(p.parse_args(["--no-clearing"])).clearing
    start, goal = [0, 0, 1, 2], _on("s2", "s3") + _on("s1", "s2")
    model = StackModel(len(start), carry=True, start=start)
    per, _ = line_scene([0.0] * len(start))
    rollout = LatentRollout(model, LiteralScorer(model, per.names), (np.eye(3), np.zeros(3)))
    pairs = [(Operator(Lift(), 0, 1), i) for i in range(1, len(start))]
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    solved = {}
    for clearing in (True, False):
        config = PlanConfig(max_expansions=60, clearing=clearing, cem=CEMConfig(samples=60))
        solved[clearing] = _search(rollout, pairs, config, None, lat, goal, per.geometry()).solved
    assert solved == {True: True, False: False}
