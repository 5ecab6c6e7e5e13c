"""Planner tests: PDDL reading and its errors, scene files, grounding, CEM and the subgoal search.

The search runs on a stub model whose dynamics are known exactly (segments on
a line, a ``slide`` skill sets one segment's position), so the optimal plan is
known and checked.
"""

from __future__ import annotations

import json

import time

import numpy as np
import pytest
import torch

from tamp.models.common import LatentModel, ModelConfig
from tamp.perception.observation import Observation
from tamp.predicates import GroundAtom
from tamp.predicates.grounding import Grounding
from tamp.pddl import ProblemError, read_domain, read_problem
from tamp.relations import RELATIONS
from tamp.search.cem import CEMConfig, LatentRollout, Operator, cem
from tamp.search.graph import SearchConfig, SubgoalSearch
from tamp.skills.base import Param, Skill, SkillOutcome

from conftest import tamp_exe

LEFT, RIGHT = RELATIONS.index("left"), RELATIONS.index("right")


class Slide(Skill):
    """Put the target at position x on a line (stub skill; never executed here)."""

    name = "slide"
    params = (Param("x", "m", -1.0, 1.0, "new position"),)

    def sample(self, world, target, rng):
        return self.uniform(rng)

    def execute(self, world, target, theta):
        return SkillOutcome(False, "stub")


class LineModel(LatentModel):
    """Latent = each segment's position on a line; left(a, b) iff x_a < x_b - 0.1 (sharp sigmoid)."""

    def __init__(self, immobile=(0,)) -> None:
        super().__init__()
        self.config = ModelConfig(model="line", skills={"slide": 1})
        self.immobile = set(immobile)
        self.steps = 0

    def encode(self, points, mask, ids):
        return {"x": points[..., 0].mean(-1)}  # (B, N)

    def _dynamics(self, skill, latent, target, action):
        self.steps += 1
        x = latent["x"].clone()
        x[torch.arange(x.shape[0]), target] = action[:, 0]  # encoding of x in [-1, 1] is x itself
        return {"x": x}

    def relation_logits(self, latent, pairs=None):
        x = latent["x"]
        b, n = x.shape
        full = pairs is None
        if full:
            pairs = torch.cartesian_prod(torch.arange(n), torch.arange(n))
        xi, xj = x[:, pairs[:, 0]], x[:, pairs[:, 1]]  # (B, P)
        out = torch.full((b, len(pairs), len(RELATIONS)), -20.0)
        out[..., LEFT] = 60.0 * (xj - xi - 0.1)
        out[..., RIGHT] = 60.0 * (xi - xj - 0.1)
        return out.reshape(b, n, n, -1) if full else out

    def movable_logits(self, latent):
        n = latent["x"].shape[1]
        return torch.tensor([-10.0 if i in self.immobile else 10.0 for i in range(n)]).expand(latent["x"].shape[0], n)


def line_scene(xs):
    """Observation scene with segments at line positions xs (identity view, origin 0)."""
    names = ["wall"] + [f"s{i}" for i in range(1, len(xs))]
    pts = np.zeros((len(xs), 4, 3), np.float32)
    pts[:, :, 0] = np.asarray(xs, np.float32)[:, None]
    pts[:, :, 1] = [-0.01, 0.01, -0.01, 0.01]
    pts -= pts.reshape(-1, 3).mean(0)  # make the centroid the origin
    return Observation(names, pts, np.zeros(len(xs), np.uint8), np.eye(3)), pts[:, 0, 0]


def searcher(model, names, config=SearchConfig(), prune=True):
    g = Grounding(model, names)
    op = Operator(Slide(), 0, 1)
    pairs = [(op, i) for i in range(len(names)) if not (prune and i in model.immobile)]
    return SubgoalSearch(LatentRollout(model, g, (np.eye(3), np.zeros(3))), pairs, config, seed=0), g


def atom(rel, a, b, neg=False):
    return GroundAtom(rel, (a, b), neg)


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


def test_cem_refines_towards_the_goal():
    per, _ = line_scene([0.0, 0.5, 0.0])
    model = LineModel()
    g = Grounding(model, per.names)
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


def test_grounding_probabilities_and_negation():
    per, _ = line_scene([0.0, -0.5, 0.5])
    model = LineModel()
    g = Grounding(model, per.names)
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    goal = g.compile([atom("left", "s1", "s2"), atom("left", "s1", "s2", neg=True), GroundAtom("movable", ("wall",)), GroundAtom("movable", ("s1",))])
    p = g.probabilities(lat, goal)[0].numpy()
    assert p[0] > 0.99 and p[1] < 0.01 and p[2] < 0.01 and p[3] > 0.99
    with pytest.raises(KeyError, match="no segment named 'nope'"):
        g.compile([atom("left", "s1", "nope")])
    facts = dict((a.pddl_str(), v) for a, v in g.all_facts(lat))
    assert facts["(left s1 s2)"] > 0.99 and facts["(right s2 s1)"] > 0.99 and facts["(left s2 s1)"] < 0.01


# ----------------------------------------------------------------- PDDL files

DOMAIN = """; test domain
; @checkpoint some-model
(define (domain toy)
  (:requirements :strips :typing :negative-preconditions)
  (:types movable fixture - segment)
  (:predicates (left ?a - segment ?b - segment) (above ?a - segment ?b - segment) (movable ?a - segment))
  (:action push :parameters (?o - movable)))
"""


def write_problem(tmp_path, goal, objects="a b - movable t - fixture", domain=DOMAIN, name="p"):
    (tmp_path / "domain.pddl").write_text(domain)
    (tmp_path / "problems").mkdir(exist_ok=True)
    p = tmp_path / "problems" / f"{name}.pddl"
    p.write_text(f"; @scene ../scene.yaml\n(define (problem {name}) (:domain toy)\n  (:objects {objects})\n  (:goal {goal}))\n")
    return p


def test_read_problem_bare_and_conjunctive_goals(tmp_path):
    p = write_problem(tmp_path, "(left a b)")
    prob = read_problem(p)
    assert [str(lit) for lit in prob.goal] == ["(left a b)"] and prob.goal[0].line == 4
    assert prob.domain.checkpoint == "some-model" and prob.scene == (tmp_path / "scene.yaml").resolve()
    assert prob.objects == {"a": "movable", "b": "movable", "t": "fixture"}
    p = write_problem(tmp_path, "(and (left a b)\n   (not (above b t)))")
    prob = read_problem(p)
    assert [(str(lit), lit.line) for lit in prob.goal] == [("(left a b)", 4), ("(not (above b t))", 5)]


@pytest.mark.parametrize(
    "goal, objects, needle",
    [
        ("(lefty a b)", None, ":4: unknown predicate 'lefty'"),
        ("(and (left a b)\n (left a zz))", None, ":5: unknown object 'zz'"),
        ("(left a)", None, ":4: predicate 'left' takes 2 argument(s), got 1"),
        ("(and (left a b)\n (not (left a b)))", None, ":5: contradictory goal"),
        ("(or (left a b) (left b a))", None, "'or' is not supported"),
        ("(left a b", None, "never closed"),
        ("(left a b)", "a b - movable t - gadget", "unknown type 'gadget'"),
    ],
)
def test_problem_errors_name_file_and_line(tmp_path, goal, objects, needle):
    p = write_problem(tmp_path, goal, **({"objects": objects} if objects else {}))
    with pytest.raises(ProblemError) as e:
        read_problem(p)
    assert str(e.value).startswith(str(p)) and needle in str(e.value)


@pytest.mark.parametrize(
    "change, needle",
    [
        (("(:action push", "(:action shove"), ":7: action 'shove' is not a registered skill"),
        (("(?o - movable)", "(?o - movable ?p - movable)"), "exactly one object parameter"),
        (("(:predicates (left", "(:predicates (left (x)"), ":6: syntax error at '('"),
        (("movable fixture - segment", "thing - segment"), "domain must declare type 'movable'"),
        (("(?o - movable)", "(?o - gadget)"), "action 'push': unknown type 'gadget'"),
        (("(define (domain toy)", "(define (domian toy)"), ":3: expected (domain NAME) after define"),
    ],
)
def test_domain_errors_name_file_and_line(tmp_path, change, needle):
    from tamp.pddl import check_skills

    (tmp_path / "domain.pddl").write_text(DOMAIN.replace(*change))
    with pytest.raises(ProblemError) as e:
        check_skills(read_domain(tmp_path / "domain.pddl"))  # reading, then the skill check (a step apart)
    assert str(e.value).startswith(str(tmp_path / "domain.pddl")) and needle in str(e.value), str(e.value)


def test_domains_and_problems_print_as_pddl_that_reads_back_and_parses_elsewhere(tmp_path):
    """The writer's PDDL reads back to the same model, and the pddl library (a second, independent parser) reads it too."""
    from pathlib import Path

    from pddl.parser.domain import DomainParser
    from pddl.parser.problem import ProblemParser

    root = Path(__file__).resolve().parent.parent / "domains"
    for d in ("table", "shelf"):
        dom = read_domain(root / d / "domain.pddl")
        (tmp_path / d / "problems").mkdir(parents=True)
        (tmp_path / d / "domain.pddl").write_text(dom.pddl_str())
        again = read_domain(tmp_path / d / "domain.pddl")
        assert (again.name, again.types, again.predicates, again.checkpoint) == (dom.name, dom.types, dom.predicates, dom.checkpoint)
        assert {a.name: (a.param, a.param_type) for a in again.actions.values()} == {a.name: (a.param, a.param_type) for a in dom.actions.values()}
        DomainParser()(dom.pddl_str())
        for p in sorted((root / d / "problems").glob("*.pddl")):
            prob = read_problem(p)
            out = tmp_path / d / "problems" / p.name
            out.write_text(prob.pddl_str(init=[lit.atom for lit in prob.goal if not lit.atom.negated][:1]))
            back = read_problem(out)
            assert (back.name, back.objects, [str(g) for g in back.goal], back.scene) == (prob.name, prob.objects, [str(g) for g in prob.goal], prob.scene)
            ProblemParser()(prob.pddl_str())


def test_shipped_domains_and_problems_parse():
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "domains"
    for d in ("table", "shelf"):
        probs = sorted((root / d / "problems").glob("*.pddl"))
        assert len(probs) >= 6
        sizes = set()
        for p in probs:
            prob = read_problem(p)
            assert prob.scene is not None and prob.scene.exists(), p
            sizes.add(len(prob.goal))
        assert {1, 2, 3} <= sizes
        assert any(lit.atom.negated for p in probs for lit in read_problem(p).goal)


# ----------------------------------------------------------------- scene files


def test_scene_file_builds_resting_objects(tmp_path):
    from tamp.scenefile import load_scene
    from tamp.world.sim import World

    f = tmp_path / "s.yaml"
    f.write_text("domain: table\nfixtures:\n  - {name: table, kind: table, position: [0.6, 0.0], size: [0.6, 0.5, 0.5]}\n"
                 "objects:\n  - {name: a, size: [0.05, 0.05, 0.06], on: table, at: [0.55, 0.1]}\n  - {name: b, size: [0.04, 0.04, 0.04], on: a}\n")
    spec = load_scene(f)
    with World(spec) as w:
        assert w.settle()
        rel = w.relations()
        i = {n: k for k, n in enumerate(w.names)}
        assert rel[i["b"], i["a"], RELATIONS.index("above")] and rel[i["a"], i["table"], RELATIONS.index("contact")]
        assert abs(w.poses()[i["a"], 2] - 0.53) < 0.005


@pytest.mark.parametrize(
    "text, needle",
    [
        ("domain: table\nfixtures: [{kind: table, position: [0, 0], size: [1, 1]}]\nobjects: []\n", "size (top x, top y, height) must be a list of 3"),
        ("domain: table\nfixtures:\n  - {name: table, kind: table, position: [0.6, 0], size: [0.6, 0.5, 0.5]}\nobjects:\n  - {name: a, size: [0.05, 0.05, 0.05], on: shelf}\n", "object 'a': give 'position' or 'on'"),
        ("domain: table\nfixtures: [\n", ":3: invalid YAML"),
        ("domain: table\nfixtures:\n  - {name: table, kind: table, position: [0.6, 0], size: [0.6, 0.5, 0.5], colour: red}\nobjects: []\n", "unknown key(s) ['colour']"),
    ],
)
def test_scene_file_errors(tmp_path, text, needle):
    from tamp.scenefile import SceneFileError, load_scene

    f = tmp_path / "s.yaml"
    f.write_text(text)
    with pytest.raises(SceneFileError) as e:
        load_scene(f)
    assert str(e.value).startswith(str(f)) and needle in str(e.value), str(e.value)


# ----------------------------------------------------------------- the Planner on the stub model

SLIDE_DOMAIN = """(define (domain line)
  (:requirements :strips :typing :negative-preconditions)
  (:types movable fixture - segment)
  (:predicates (left ?a - segment ?b - segment) (right ?a - segment ?b - segment) (movable ?a - segment))
  (:action slide :parameters (?o - movable)))
"""


@pytest.fixture
def slide_registered(monkeypatch):
    from tamp.skills import registry

    skills = registry.available_skills()
    monkeypatch.setattr(registry, "_cache", {**skills, "slide": Slide})


def line_problem(tmp_path, goal, objects="s1 s2 s3 - movable wall - fixture"):
    (tmp_path / "domain.pddl").write_text(SLIDE_DOMAIN)
    p = tmp_path / "p.pddl"
    p.write_text(f"(define (problem p) (:domain line)\n (:objects {objects})\n (:goal {goal}))\n")
    return read_problem(p)


def test_planner_plans_exactly_on_the_stub(slide_registered, tmp_path):
    from tamp.planner import PlanConfig, Planner

    per, _ = line_scene([0.0, 0.5, 0.0, -0.5])
    prob = line_problem(tmp_path, "(and (left s1 s2) (left s2 s3))")
    model = LineModel(immobile=(0,))
    out = Planner(model, {"slide": Slide()}).plan(prob, per, PlanConfig(cem=CEMConfig(samples=60)))
    assert out.status == "solved" and [per.names[s.target] for s in out.result.steps] in (["s1", "s3"], ["s3", "s1"])
    assert out.pruned == [] and out.candidates == ["s1", "s2", "s3"]  # the wall is typed fixture: never a candidate
    js = out.to_json()
    assert [st["object"] for st in js["plan"]] == [per.names[s.target] for s in out.result.steps]
    assert set(js["plan"][0]["params"]) == {"x"}


def test_planner_prunes_segments_predicted_immobile(slide_registered, tmp_path):
    from tamp.planner import PlanConfig, Planner

    per, _ = line_scene([0.0, 0.5, 0.0, -0.5])
    prob = line_problem(tmp_path, "(left s1 s2)", objects="s1 s2 s3 - segment wall - fixture")  # untyped: only the model decides
    model = LineModel(immobile=(0, 3))
    out = Planner(model, {"slide": Slide()}).plan(prob, per, PlanConfig(cem=CEMConfig(samples=30)))
    assert out.pruned == ["s3"] and out.candidates == ["s1", "s2"]
    out = Planner(model, {"slide": Slide()}).plan(prob, per, PlanConfig(prune=False, cem=CEMConfig(samples=30)))
    assert out.pruned == [] and out.candidates == ["s1", "s2", "s3"]


@pytest.mark.parametrize("goal", ["(left s2 wall)", "(movable wall)"])
def test_goal_needing_an_immobile_segment_is_an_error(slide_registered, tmp_path, goal):
    from tamp.planner import Planner

    per, _ = line_scene([0.0, 0.5, -0.5, 0.2])
    names = ["wall", "s1", "s2", "s3"]
    # s2 typed fixture too: (left s2 wall) relates fixtures only, and does not hold (s2 is right of the wall)
    prob = line_problem(tmp_path, f"(and (left s1 s3) {goal})".replace("(left s2 wall)", "(right s2 wall)"), objects="s1 s3 - movable wall s2 - fixture")
    model = LineModel(immobile=(0, 2))
    assert per.names == names
    with pytest.raises(ProblemError, match="needs an immobile segment to move"):
        Planner(model, {"slide": Slide()}).plan(prob, per)


def test_pick_place_repair_snaps_placements_onto_surfaces():
    from tamp.perception.observation import Geometry
    from tamp.skills.pick_place import PickPlace

    # a shelf: frame (fixture) around two boards (tops 0.15 and 0.50), a block on the lower board, the target elsewhere
    geo = Geometry(["frame", "board_0", "board_1", "box", "target"],
                   np.array([[0.6, -0.4, 0.0], [0.6, -0.38, 0.13], [0.6, -0.38, 0.48], [0.7, 0.0, 0.15], [0.65, 0.3, 0.15]]),
                   np.array([[0.95, 0.4, 0.5], [0.93, 0.38, 0.15], [0.93, 0.38, 0.50], [0.76, 0.06, 0.21], [0.69, 0.34, 0.23]]),
                   movable=np.array([False, False, False, True, True]))
    sk = PickPlace()
    half = 0.04
    theta = np.array([[0.8, -0.2, 0.22, 0.5],   # just above the lower board -> on the lower board
                      [0.8, -0.2, 0.60, 0.0],   # above the top board -> on the top board
                      [0.73, 0.03, 0.19, 0.0],  # over the block near the lower board -> on the block
                      [0.8, -0.9, 1.20, 0.0]])  # outside everything, high -> into the nearest box, on its top
    out = sk.repair(geo, 4, theta)
    assert out[0, 2] == pytest.approx(0.15 + half + 0.005) and out[0, :2] == pytest.approx([0.8, -0.2])
    assert out[1, 2] == pytest.approx(0.50 + half + 0.005)
    assert out[2, 2] == pytest.approx(0.21 + half + 0.005)
    assert out[3, 1] >= -0.4 and out[3, 2] == pytest.approx(0.50 + half + 0.005)
    assert out[0, 3] == 0.5


def test_placements_stay_on_a_rotated_top_not_its_bounding_box():
    from tamp.geometry import convex_hull_2d, inside_depth
    from tamp.perception.observation import Geometry
    from tamp.skills.pick_place import EDGE_MARGIN, PickPlace

    rng = np.random.default_rng(0)
    # a square top of side 0.6 turned by 45 degrees around (0.7, 0): its box reaches corners it does not cover
    u = rng.uniform(-0.3, 0.3, size=(400, 2))
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    top = u @ np.array([[c, s], [-s, c]]) + [0.7, 0.0]
    hull = convex_hull_2d(top)
    assert len(hull) >= 4 and inside_depth(np.array([[0.7, 0.0]]), hull)[0] > 0.25
    lo = np.array([[top[:, 0].min(), top[:, 1].min(), 0.0], [0.0, 0.0, 0.8]])
    hi = np.array([[top[:, 0].max(), top[:, 1].max(), 0.5], [0.04, 0.04, 0.86]])
    target_hull = np.array([[0.0, 0.0], [0.04, 0.0], [0.04, 0.04], [0.0, 0.04]])
    geo = Geometry(["table", "target"], lo, hi, tops=[hull, target_hull])
    corner = np.array([[lo[0, 0] + 0.02, lo[0, 1] + 0.02, 0.6, 0.0]])  # inside the box, off the turned top
    out = PickPlace().repair(geo, 1, corner)
    assert inside_depth(out[:, :2], hull)[0] >= EDGE_MARGIN - 1e-9
    assert out[0, 2] == pytest.approx(0.5 + 0.03 + 0.005)


def test_scene_file_family_and_mesh_objects(tmp_path):
    from tamp.scenefile import load_scene
    from tamp.world.sim import World

    fam = tmp_path / "fam.yaml"
    fam.write_text("family: {domain: shelf, seed: 5, episode: 2, boards: 3}\n")
    a, b = load_scene(fam), load_scene(fam)
    assert a.to_dict() == b.to_dict()  # seeded: the same scene
    assert sum(x.kind == "shelf_board" for x in a.bodies) == 3 and a.meta["family_seed"] == 5
    mesh = tmp_path / "mesh.yaml"
    mesh.write_text("domain: table\ncamera: {eye: [-0.3, 0.0, 1.2], target: [0.6, 0.0, 0.5]}\n"
                    "fixtures:\n  - {name: table, kind: table, position: [0.6, 0.0], size: [0.6, 0.6, 0.5], shape: round}\n"
                    "objects:\n  - {name: duck, mesh: duck_vhacd.urdf, size: 0.08, on: table}\n")
    spec = load_scene(mesh)
    with World(spec) as w:
        assert w.settle()
        i = w.names.index("duck")
        assert w.segments[i].kind == "mesh" and abs(2 * float(max(w.segments[i].half_extents)) - 0.08) < 0.01
        assert w.relations()[i, w.names.index("table"), RELATIONS.index("above")]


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
    g = Grounding(model, per.names)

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


class _TwoModes:
    """A rollout whose single literal peaks at x = 0.9 (0.99) and at x = 0.2 (0.8) of a Slide's parameter."""

    def rollout(self, state, pairs, thetas, goal):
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


def test_cem_retries_away_from_a_mode_the_arm_cannot_reach():
    """The model's best mode (x = 0.9) fails IK and the walk finds nothing there; the retry bars the neighbourhood of
    the failed candidates and CEM settles on the second mode (x = 0.2), which the arm reaches. Without it (the walk's
    pool keeps one candidate per iteration here, all in the first mode): no step."""
    from tamp.search.cem import ReachConfig, _taboo, cem

    pairs = [(Operator(Slide(), 0, 1), 1)]
    per, _ = line_scene([0.0, -0.5])

    def run(taboo):
        rc = ReachConfig(_ReachBelow(), taboo=taboo, widen=False)
        return cem(_TwoModes(), None, None, pairs, per.geometry(), np.random.default_rng(0), CEMConfig(samples=60, keep=1), rc)

    assert run(0.0) == []
    out = run(0.15)
    assert len(out) == 1 and out[0].reach.ok and abs(out[0].theta[0] - 0.2) < 0.1 and out[0].probs[0] > 0.5
    # the bar itself: within 0.15 of the range (2 m here: 0.3 m) of a failed candidate
    assert _taboo(Slide(), np.array([[0.85], [0.55], [0.2]]), [np.array([0.9])], 0.15).tolist() == [True, False, False]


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
