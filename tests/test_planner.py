"""Tests of `tamp.planner` (tamp/planner.py)."""

from __future__ import annotations

import pytest

from support.planning import LineModel, Slide, line_scene
from tamp.pddl import ProblemError, read_problem
from tamp.search.cem import CEMConfig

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



def test_rescoring_a_plan_from_its_observation_gives_its_predicted_probabilities(slide_registered, tmp_path):
    """The closed loop's warm start rolls the rest of a plan out from a new observation (Planner.rescore)."""
    import numpy as np

    from tamp.planner import PlanConfig, Planner

    per, _ = line_scene([0.0, 0.5, 0.0, -0.5])
    prob = line_problem(tmp_path, "(and (left s1 s2) (left s2 s3))")
    planner = Planner(LineModel(immobile=(0,)), {"slide": Slide()})
    out = planner.plan(prob, per, PlanConfig(cem=CEMConfig(samples=60)))
    steps = out.result.steps
    np.testing.assert_allclose(planner.rescore(prob, per, steps), np.stack([s.probs for s in steps]), atol=1e-5)
    assert np.all(planner.rescore(prob, per, steps)[-1] > 0.5) and not np.all(planner.rescore(prob, per, steps[:1])[-1] > 0.5)


def test_the_search_flags_choose_the_search_and_its_budget(slide_registered, tmp_path):
    from tamp.planner import PlanConfig, Planner

    per, _ = line_scene([0.0, 0.5, 0.0, -0.5])
    prob = line_problem(tmp_path, "(and (left s1 s2) (left s2 s3))")
    planner = Planner(LineModel(immobile=(0,)), {"slide": Slide()})
    for search in ("cost", "exhaustive"):
        out = planner.plan(prob, per, PlanConfig(cem=CEMConfig(samples=60), search=search))
        assert out.status == "solved" and len(out.result.steps) == 2
    out = planner.plan(prob, per, PlanConfig(cem=CEMConfig(samples=60), max_expansions=1))
    assert out.result.status == "budget" and out.result.cem_calls == 1
    with pytest.raises(ValueError, match="search 'greedy'"):
        PlanConfig(search="greedy")


def test_a_step_is_planned_only_where_its_actions_precondition_holds_in_the_state_it_starts_from(slide_registered, tmp_path, caplog):
    """Only the leftmost movable segment may slide: (left s1 s2) is then reached by sliding s2 (the leftmost), where
    without the precondition (the planner's flag off) the search slides s1."""
    from tamp.planner import PlanConfig, Planner

    leftmost = ":precondition (forall (?x - movable) (not (left ?x ?o))))"
    line_problem(tmp_path, "(left s1 s2)")
    (tmp_path / "domain.pddl").write_text(SLIDE_DOMAIN.replace("(:action slide :parameters (?o - movable)))",
                                                               f"(:action slide :parameters (?o - movable) {leftmost})"))
    prob = read_problem(tmp_path / "p.pddl")
    assert prob.domain.actions["slide"].precondition is not None
    per, _ = line_scene([0.0, 0.5, 0.0, 0.9])  # wall, s1, s2, s3: s2 is the leftmost movable
    planner = Planner(LineModel(immobile=(0,)), {"slide": Slide()})
    for seed in (0, 1):
        with caplog.at_level("INFO", logger="tamp.planner"):
            out = planner.plan(prob, per, PlanConfig(seed=seed, cem=CEMConfig(samples=60)))
        assert out.status == "solved" and [per.names[s.target] for s in out.result.steps] == ["s2"]
        assert "precondition of slide does not hold at the start for s1, s3" in caplog.text  # tamp -v says so
        out = planner.plan(prob, per, PlanConfig(seed=seed, cem=CEMConfig(samples=60), preconditions=False))
        assert out.status == "solved" and [per.names[s.target] for s in out.result.steps] == ["s1"]


def test_a_precondition_the_model_cannot_read_is_an_error_naming_the_action(slide_registered, tmp_path):
    from tamp.planner import Planner

    domain = SLIDE_DOMAIN.replace("(movable ?a - segment))", "(movable ?a - segment) (heavy ?a - segment))").replace(
        "(:action slide :parameters (?o - movable)))", "(:action slide :parameters (?o - movable) :precondition (not (heavy ?o))))")
    prob = line_problem(tmp_path, "(left s1 s2)")
    (tmp_path / "domain.pddl").write_text(domain)
    prob = read_problem(tmp_path / "p.pddl")
    per, _ = line_scene([0.0, 0.5, 0.0, -0.5])
    with pytest.raises(ProblemError, match=r"domain.pddl:5: action 'slide': its precondition reads 'heavy', which is not in "):
        Planner(LineModel(immobile=(0,)), {"slide": Slide()}).plan(prob, per)


def _result(status: str, last: list[float] | None, calls: int):
    import numpy as np

    from tamp.search.graph import SearchResult, Step

    steps = [] if last is None else [Step("slide", 1, np.zeros(1), np.asarray(last))]
    return SearchResult(status, steps, np.zeros(2), None, calls, 0.1)


def test_a_plan_ending_with_a_doubtful_literal_is_searched_again_at_the_confident_threshold():
    """``_refined``: a stricter search within a budget bounded by the first plan's work; its plan when it finds one,
    else the first; a plan sure of every literal, or a refinement turned off, is left alone."""
    import time

    from tamp.planner import REFINE_FACTOR, REFINE_MIN, PlanConfig, _refined

    asked = []

    def search(found):
        def run(budget, left):
            asked.append(budget)
            return _result("solved" if found else "budget", [0.95, 0.9] if found else [0.2, 0.1], 5)
        return run

    t0 = time.perf_counter()
    doubtful = _result("solved", [0.95, 0.6], 6)
    out = _refined(doubtful, search(True), PlanConfig(), t0)
    assert out.solved and min(out.steps[-1].probs) > 0.7 and out.cem_calls == 11 and asked == [max(REFINE_MIN, REFINE_FACTOR * 6)]
    out = _refined(_result("solved", [0.95, 0.6], 6), search(False), PlanConfig(), t0)
    assert out.solved and list(out.steps[-1].probs) == [0.95, 0.6] and out.cem_calls == 11  # the first plan, the work counted
    asked.clear()
    out = _refined(_result("solved", [0.95, 0.6], 6), search(True), PlanConfig(max_expansions=10), t0)
    assert asked == [4]  # what the budget leaves
    asked.clear()
    for first, cfg in ((_result("solved", [0.95, 0.8], 6), PlanConfig()), (_result("solved", [0.95, 0.6], 6), PlanConfig(confident=0.5)),
                       (_result("solved", [0.95, 0.6], 6), PlanConfig(max_expansions=6))):
        assert _refined(first, search(True), cfg, t0) is first
    assert asked == []


def _plan_of(*probs):
    """A solved plan of one step per entry of ``probs`` (the goal literals' probabilities after it)."""
    import numpy as np

    from tamp.search.graph import SearchResult, Step
    return SearchResult("solved", [Step("slide", 1, np.zeros(1), np.asarray(p)) for p in probs], np.zeros(3), None, 4, 0.1)


def _strict(asked: list):
    """A stricter search that records its budget and finds a sure plan."""
    def search(budget, left):
        asked.append(budget)
        return _plan_of([0.9, 0.9, 0.9])
    return search


def test_a_plan_whose_doubt_is_the_last_steps_own_is_not_searched_again():
    """``last_steps_own``: when every doubtful literal was unmet before the last step (the top block of a tall tower),
    no stricter search runs; a doubtful literal an earlier step achieved still calls for one, and so does a one-step plan."""
    import time

    from tamp.planner import PlanConfig, _refined, last_steps_own

    asked, cfg = [], PlanConfig()
    own = _plan_of([0.9, 0.1, 0.0], [0.9, 0.9, 0.1], [0.9, 0.85, 0.6])  # the third literal, at 0.6, is the last step's
    earlier = _plan_of([0.9, 0.1, 0.0], [0.9, 0.65, 0.1], [0.9, 0.6, 0.9])  # the second, now 0.6, was achieved a step before
    assert last_steps_own(own, cfg) and not last_steps_own(earlier, cfg) and not last_steps_own(_plan_of([0.6, 0.9, 0.9]), cfg)
    assert _refined(own, _strict(asked), cfg, time.perf_counter()) is own and asked == []
    assert min(_refined(earlier, _strict(asked), cfg, time.perf_counter()).steps[-1].probs) > 0.7 and len(asked) == 1


def test_a_plan_whose_doubt_came_with_later_steps_near_a_sure_literal_is_not_searched_again():
    """``guessed_earlier``: a literal at 0.95 after the step that achieved it and 0.6 after the last step (a block
    set down near it) is no guess near the rule's boundary; one achieved at 0.65 is, and so is any doubt of a
    one-step plan."""
    import time

    from tamp.planner import PlanConfig, _refined, guessed_earlier

    asked, cfg = [], PlanConfig()
    decayed = _plan_of([0.9, 0.1, 0.0], [0.9, 0.95, 0.1], [0.9, 0.6, 0.9])
    guessed = _plan_of([0.9, 0.1, 0.0], [0.9, 0.65, 0.1], [0.9, 0.6, 0.9])
    assert not guessed_earlier(decayed, cfg) and guessed_earlier(guessed, cfg) and guessed_earlier(_plan_of([0.6, 0.9]), cfg)
    assert _refined(decayed, _strict(asked), cfg, time.perf_counter()) is decayed and asked == []
    assert min(_refined(guessed, _strict(asked), cfg, time.perf_counter()).steps[-1].probs) > 0.7 and len(asked) == 1
