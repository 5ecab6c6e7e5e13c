"""Tests of `tamp.search.frame` (search/frame.py): which segments a step touches, the latents the rollout keeps for
the others, and a search that the frame saves from a model's spurious knock-ons."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from support.models import small
from support.planning import LineModel, Slide, atom, line_scene
from tamp.perception.observation import Geometry
from tamp.predicates.grounding import LiteralScorer
from tamp.search.cem import CEMConfig, LatentRollout, Operator, operators
from tamp.search.cost import CostSearch
from tamp.search.frame import touched
from tamp.search.graph import SearchConfig
from tamp.skills.pick_place import PickPlace
from tamp.skills.push import Push

NAMES = ["table", "a", "b", "c", "d", "e"]


def _scene() -> Geometry:
    """The table; blocks a and b 1 cm apart, c far off, d on a, e 10 cm beyond c along +x."""
    def block(x, y, z=0.0):
        return [x - 0.025, y - 0.025, z], [x + 0.025, y + 0.025, z + 0.05]
    boxes = [([-1.0, -1.0, -0.02], [1.0, 1.0, 0.0]), block(0.0, 0.0), block(0.06, 0.0), block(0.5, 0.0), block(0.0, 0.0, 0.05),
             block(0.65, 0.0)]
    lo, hi = (np.array([b[k] for b in boxes], float) for k in (0, 1))
    return Geometry(list(NAMES), lo, hi, movable=np.array([False, True, True, True, True, True]))


def _names(mask: np.ndarray) -> set[str]:
    return {NAMES[k] for k in np.flatnonzero(mask)}


def test_a_placement_touches_what_it_moves_what_stands_by_either_end_and_no_fixture():
    geo = _scene()
    far = np.array([[-0.6, 0.5, 0.0525, 0.0]])  # a (and d on it) set down far from everything
    assert _names(touched(geo, PickPlace(), 1, far)[0]) == {"a", "d", "b"}  # b stood 1 cm from where a was
    beside_c = np.array([[0.5, 0.07, 0.0525, 1.0]])
    assert _names(touched(geo, PickPlace(), 1, beside_c)[0]) == {"a", "d", "b", "c"}
    assert not touched(geo, PickPlace(), 1, np.concatenate([far, beside_c]))[:, 0].any()  # the table: a fixture
    two = touched(geo, PickPlace(), 3, np.array([[-0.6, -0.5, 0.0525, 0.0], [0.0, 0.3, 0.0525, 0.0]]))
    assert _names(two[0]) == _names(two[1]) == {"c"}  # e stands 10 cm from where c was


def test_a_push_touches_what_lies_along_its_stroke():
    geo = _scene()
    along = np.array([[0.5, 0.0, 0.0, 0.2]])  # c pushed 20 cm along +x, through e's place
    assert _names(touched(geo, Push(), 3, along)[0]) == {"c", "e"}
    geo.lo[2], geo.hi[2] = [0.375, -0.025, 0.0], [0.425, 0.025, 0.05]  # b 5 cm before c
    assert _names(touched(geo, Push(), 2, np.array([[0.5, 0.0, 0.0, 0.12]]))[0]) == {"b", "c", "e"}  # b into c, c on into e
    away = np.array([[0.5, 0.0, np.pi / 2, 0.2]])  # along +y: clear of e
    assert _names(touched(geo, Push(), 3, away)[0]) == {"c"}
    assert touched(geo, Push(), 3, along).shape == (1, len(NAMES))


def test_a_skill_that_does_not_say_where_its_target_goes_touches_everything():
    assert touched(_scene(), Slide(), 1, np.zeros((3, 1))).all()


def _encoded(model):
    pts = np.zeros((len(NAMES), 128, 3), np.float32)
    centres = 0.5 * (_scene().lo + _scene().hi)
    pts += centres[:, None].astype(np.float32) + np.random.default_rng(0).normal(0.0, 0.01, pts.shape).astype(np.float32)
    n = len(NAMES)
    return model.encode(torch.from_numpy(pts)[None], torch.ones(1, n, dtype=torch.bool), torch.arange(n)[None])


@pytest.mark.parametrize("family", ["erdt", "rdgnn", "mlp"])
def test_the_rollout_keeps_every_relation_between_two_untouched_segments(family):
    model = small(family)
    with torch.no_grad():  # an untrained model's dynamics may start at zero (they would change nothing)
        for w in model.parameters():
            w.add_(0.05 * torch.randn_like(w))
    grounding = LiteralScorer(model, NAMES)
    lat = _encoded(model)
    goal = grounding.compile([atom("left", "c", "e"), atom("contact", "e", "table"), atom("left", "a", "c"), atom("above", "d", "a")])
    before = grounding.probabilities(lat, goal)[0]
    op = operators(model, {"pick_place": PickPlace()})["pick_place"]
    theta = np.array([[-0.6, 0.5, 0.0525, 0.0]])  # a and d set down far off: c, e and the table untouched
    after = {}
    for frame in (True, False):
        rollout = LatentRollout(model, grounding, (np.eye(3), np.zeros(3)), frame=frame)
        after[frame] = rollout.rollout(lat, [(op, 1)], [theta], goal, geometry=_scene())[1][0]
    assert torch.equal(after[True][:2], before[:2])  # (c, e) and (e, table): as before the step
    assert not torch.allclose(after[False][:2], before[:2], atol=1e-6)  # without the frame the model steps them too
    assert torch.allclose(after[True][3], after[False][3])  # (d, a): both touched, stepped as without the frame


class Knocking(LineModel):
    """A line model that believes every step drags all other movable segments to where the target went: the kind of
    spurious knock-on a learned model makes (above: setting a block under a shelf's upper board lowered its belief in
    a block on that board from 0.98 to 0.2)."""

    def _dynamics(self, skill, latent, target, action):
        self.steps += 1
        x = latent["x"].clone()
        rows = torch.arange(x.shape[0])
        moving = torch.ones_like(x, dtype=torch.bool)
        moving[:, sorted(self.immobile)] = False
        x = torch.where(moving, action[:, :1], x)  # everything movable follows the target
        x[rows, target] = action[:, 0]
        return {"x": x}

    segment_keys = ("x",)


class LineSlide(Slide):
    """Slide with its displacement declared (along x) and its geometry imagined."""

    def displacement(self, geometry, target, theta):
        d = np.zeros((len(theta), 3))
        d[:, 0] = np.asarray(theta, float)[:, 0] - geometry.centre(target)[0]
        return d

    def imagine(self, geometry, target, theta):
        g = geometry.copy()
        g.shift(target, self.displacement(geometry, target, np.asarray(theta)[None])[0])
        return g


@pytest.mark.parametrize("frame", [True, False])
def test_with_the_frame_a_model_that_believes_in_knock_ons_still_plans_two_independent_literals(frame):
    per, _ = line_scene([0.0, 0.5, 0.0, -0.2, -0.7])  # s1 right of s2, s3 right of s4
    model = Knocking()
    rollout = LatentRollout(model, LiteralScorer(model, per.names), (np.eye(3), np.zeros(3)), frame=frame)
    pairs = [(Operator(LineSlide(), 0, 1), i) for i in range(1, 5)]
    config = SearchConfig(max_depth=4, cem=CEMConfig(samples=80), max_expansions=30)
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    geo = per.geometry()
    geo.movable = np.array([False, True, True, True, True])
    res = CostSearch(rollout, pairs, config, seed=0).plan(lat, [atom("left", "s1", "s2"), atom("left", "s3", "s4")], geo)
    if not frame:
        assert not res.solved  # each step drags the other literal's pair together
        return
    assert res.solved and len(res.steps) == 2, res.status
    x = np.array(per.network_points()[:, 0, 0], float)  # the plan under the true (knock-free) dynamics
    for s in res.steps:
        x[s.target] = float(s.theta[0])
    assert x[1] < x[2] - 0.1 and x[3] < x[4] - 0.1


def test_no_frame_on_the_command_line_and_in_the_benchmark_turns_it_off():
    import argparse

    from tamp.bench.long import PLAN_SETTINGS
    from tamp.cli.common import add_search_arguments, plan_config

    p = argparse.ArgumentParser()
    add_search_arguments(p)
    assert plan_config(p.parse_args([])).frame and not plan_config(p.parse_args(["--no-frame"])).frame
    assert "frame" in PLAN_SETTINGS  # benchmarks/long_reduced.py --no-frame keys its trials apart


def test_the_closed_loops_rollout_of_a_plan_gives_the_probabilities_the_search_planned_with():
    """``Planner.rescore`` (the closed loop's check of the rest of a plan) rolls the steps out as the search did, the
    frame included: from the same observation it gives the same probabilities."""
    from support.motion import SHELF
    from tamp.pddl import read_problem
    from tamp.perception.observation import perceive
    from tamp.planner import PlanConfig, Planner
    from tamp.scenefile import load_scene
    from tamp.training.checkpoint import load_checkpoint
    from tamp.world.sim import World

    problem = read_problem(SHELF / "problems" / "swap2_s0.pddl")
    planner = Planner(load_checkpoint("erdt-shelf")[0])
    with World(load_scene(problem.scene)) as world:
        per = perceive(world)
        for frame in (True, False):
            out = planner.plan(problem, per, PlanConfig(cem=CEMConfig(samples=100), max_expansions=20, frame=frame), None)
            assert out.result.solved and len(out.result.steps) == 2
            planned = np.array([s.probs for s in out.result.steps])
            assert np.allclose(planner.rescore(problem, per, out.result.steps, frame=frame), planned, atol=1e-4)
