"""Tests of `tamp.search.graph` (search/graph.py)."""

from __future__ import annotations

import numpy as np
import torch

from support.planning import LineModel, Slide, atom, line_scene, searcher
from tamp.predicates.grounding import LiteralScorer
from tamp.search.cem import CEMConfig, LatentRollout, Operator
from tamp.search.graph import SearchConfig, SubgoalSearch


def test_search_finds_the_optimal_two_step_plan():
    per, x = line_scene([0.0, 0.5, 0.0, -0.5])  # s3 < s2 < s1; goal s1 < s2 < s3 needs two moves
    model = LineModel()
    search, g = searcher(model, per.names)
    goal = [atom("left", "s1", "s2"), atom("left", "s2", "s3")]
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    res = search.plan(lat, goal, per.geometry())
    assert res.solved and len(res.steps) == 2
    assert sorted(s.target for s in res.steps) == [1, 3]  # s2 stays; s1 and s3 move
    xs = x.copy()
    for s in res.steps:
        xs[s.target] = s.theta[0]
    assert xs[1] < xs[2] - 0.1 and xs[2] < xs[3] - 0.1  # the plan really achieves the goal under the known dynamics
    assert np.all(res.steps[-1].probs > 0.5)
    # the graph holds the satisfied subgoal, latent and action per node, and the failed depth-1 attempt
    assert any(d.get("failed") for _, _, d in res.graph.edges(data=True))
    assert all("latent" in res.graph.nodes[v] for v in res.graph.nodes if isinstance(v, int))


def test_one_batched_rollout_per_cem_iteration():
    per, _ = line_scene([0.0, 0.5, 0.0, -0.5])
    model = LineModel()
    search, g = searcher(model, per.names, SearchConfig(cem=CEMConfig(samples=50, iterations=3)))
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    res = search.plan(lat, [atom("left", "s1", "s2"), atom("left", "s2", "s3")], per.geometry())
    assert res.solved and model.steps == 3 * res.cem_calls  # one dynamics call per iteration, all pairs together


def test_goal_that_holds_gives_an_empty_plan():
    per, _ = line_scene([0.0, -0.5, 0.5])
    model = LineModel()
    search, _ = searcher(model, per.names)
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    res = search.plan(lat, [atom("left", "s1", "s2"), atom("right", "s1", "s2", neg=True)], per.geometry())
    assert res.solved and res.steps == [] and res.cem_calls == 0


def test_a_goal_believed_to_hold_only_weakly_is_planned_for():
    per, _ = line_scene([0.0, -0.01, 0.1])  # left(s1, s2) with probability sigmoid(0.6) = 0.65 at the root
    model = LineModel()
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    goal = [atom("left", "s1", "s2")]
    search, _ = searcher(model, per.names, SearchConfig(hold_threshold=0.5))
    assert search.plan(lat, goal, per.geometry()).steps == []  # the plain threshold: believed, nothing to do
    search, _ = searcher(model, per.names)
    res = search.plan(lat, goal, per.geometry())
    assert 0.5 < res.initial_probs[0] < 0.8
    assert res.solved and len(res.steps) == 1 and res.steps[0].probs[0] > 0.9  # one step makes it sure


def test_unreachable_goal_reports_no_plan_with_best_partial():
    per, _ = line_scene([0.0, 0.5, -0.5])
    model = LineModel(immobile=(0,))
    search, _ = searcher(model, per.names, SearchConfig(max_depth=2, cem=CEMConfig(samples=40)))
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    # the wall (immobile, at 0) must be left of s1 and right of s2 while s1 is left of s2: impossible
    goal = [atom("left", "wall", "s1"), atom("left", "s2", "wall"), atom("left", "s1", "s2")]
    res = search.plan(lat, goal, per.geometry())
    assert res.status == "no_plan"
    final = res.steps[-1].probs if res.steps else res.initial_probs
    assert np.sum(final > 0.5) == 2  # best partial: two of the three literals


def test_timeout_returns_best_partial_plan():
    per, _ = line_scene([0.0, 0.5, -0.5])
    model = LineModel()
    search, _ = searcher(model, per.names, SearchConfig(timeout=0.0))
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    res = search.plan(lat, [atom("left", "s1", "s2")], per.geometry())
    assert res.status == "timeout" and res.steps == []


def test_a_step_blocked_by_another_object_is_enabled_by_moving_that_object_first():
    """The arm cannot take s1 while s2 stands within 0.2 of it (the grasp collides with s2): the search first
    moves s2 (keeping the literal it already satisfies) and then s1; without enabling steps there is no plan."""
    from tamp.motion.reach import Verdict
    from tamp.search.cem import ReachConfig

    class Blocked(Slide):
        fixed_poses = ("grasp",)

        def imagine(self, geometry, target, theta):
            out = geometry.copy()
            out.shift(target, np.array([theta[0] - 0.5 * (geometry.lo[target, 0] + geometry.hi[target, 0]), 0.0, 0.0]))
            return out

    class Checker:
        def __init__(self):
            self.calls = 0

        def prefilter(self, skill, geometry, target, thetas, wide=False):
            return np.ones(len(thetas), bool)

        def check(self, skill, geometry, target, theta, paths=True, **_):
            self.calls += 1
            cx = 0.5 * (geometry.lo[:, 0] + geometry.hi[:, 0])
            if target == 1 and abs(cx[2] - cx[1]) < 0.2:
                return Verdict(False, "ik", "grasp", "collision: segment 2", [float(cx[1]), 0.0, 0.0])
            return Verdict(True, "ok")

    per, x = line_scene([0.0, -0.5, -0.45])
    model = LineModel()
    goal = [atom("left", "wall", "s1"), atom("left", "s2", "wall")]  # s1 to the right of the wall; s2 stays left of it
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    op = Operator(Blocked(), 0, 1)
    pairs = [(op, 1), (op, 2)]
    g = LiteralScorer(model, per.names)

    def search(enable):
        cfg = SearchConfig(max_depth=2, cem=CEMConfig(samples=60), reach=ReachConfig(Checker()), enable=enable)
        return SubgoalSearch(LatentRollout(model, g, (np.eye(3), np.zeros(3))), pairs, cfg, seed=0).plan(lat, goal, per.geometry())

    assert not search(False).solved
    res = search(True)
    assert res.solved and [s.target for s in res.steps] == [2, 1]
    moved_s2, moved_s1 = res.steps[0].theta[0], res.steps[1].theta[0]
    assert abs(moved_s2 - x[1]) >= 0.2 and moved_s2 < x[0] - 0.1  # out of s1's way, and still left of the wall
    assert moved_s1 > x[0] + 0.1 and all(s.reach.ok for s in res.steps)
    assert any(d.get("enabling") for _, _, d in res.graph.edges(data=True))
    assert res.steps[0].enables == ("slide", 1) and res.steps[1].enables is None  # it says what it makes reachable

