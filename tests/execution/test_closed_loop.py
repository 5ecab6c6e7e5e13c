"""Tests of `tamp.execution.closed_loop` (tamp/execution/closed_loop.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import tamp
from support.motion import SHELF, world_with_arm


def _planned_to_top_board():
    """The shelf's to_top_board problem planned with the shipped checkpoint and the arm's reachability:
    (problem, planner, config, outcome, world, arm, reach); the caller closes ``reach`` and ``world``."""
    from tamp.pddl import read_problem
    from tamp.perception.observation import perceive
    from tamp.planner import PlanConfig, Planner
    from tamp.scenefile import load_scene
    from tamp.search.cem import CEMConfig
    from tamp.training.checkpoint import load_checkpoint, resolve_checkpoint

    problem = read_problem(SHELF / "problems" / "to_top_board.pddl")
    model, _ = load_checkpoint(resolve_checkpoint("erdt-shelf"))
    world, arm, reach = world_with_arm(load_scene(problem.scene))
    try:
        planner = Planner(model)
        cfg = PlanConfig(cem=CEMConfig(samples=100))
        out = planner.plan(problem, perceive(world), cfg, reach)
        assert out.result.solved
    except BaseException:
        reach.close()
        world.close()
        raise
    return problem, planner, cfg, out, world, arm, reach


def test_closed_loop_plan_with_the_arm(tmp_path):
    """The shipped shelf checkpoint plans, the Panda executes, the step is verified and the goal holds."""
    out = tmp_path / "plan.json"
    rec = tmp_path / "rec"
    r = tamp("plan", SHELF / "problems" / "to_top_board.pddl", "--robot", "--json", out, "--record", rec, "--samples", "100", "--path-budget", "5")
    res = json.loads(out.read_text())
    assert r.returncode == 0, r.stdout + r.stderr
    assert res["status"] == "solved" and res["success"] is True and res["reachability_checked"] is True
    assert res["executed_steps"] >= 1 and res["replans"] == sum(r["status"] != "kept" for r in res["replan_log"]) <= 2  # --max-replans 2
    assert all(st["reachability"]["ok"] for st in res["plan"])
    assert all(len(e["params"]) == 4 for e in res["execution"])  # every executed step with its parameters (pick_place: x y z yaw)
    assert all("params" in st for r in res["replan_log"] for st in r["plan"])
    ex = res["execution"][-1]  # the step that finished the goal (an earlier one may have been replanned)
    assert ex["executed"] and ex["verified"] and ex["motion"]["ok"]
    assert len(res["execution"]) == res["executed_steps"] + sum(1 for e in res["execution"] if not e["executed"])
    assert set(ex["learned"]) == set(res["goal"]) and ex["reachability"]["ok"]
    assert (rec / "before.png").read_bytes()[:4] == b"\x89PNG" and (rec / "execution.gif").read_bytes()[:3] == b"GIF"
    assert "leaked" not in r.stdout + r.stderr


def test_a_step_is_verified_on_several_encodings_of_the_observation():
    """The closed loop's verification averages the classifier over resampled, jittered copies of the observed points."""
    from tamp.data.episode import GenerationConfig, episode_rng, reset_world
    from tamp.execution import observed_probabilities
    from tamp.perception.observation import perceive
    from tamp.planner import Planner
    from tamp.predicates import GroundAtom
    from tamp.predicates.grounding import LiteralScorer
    from tamp.training.checkpoint import load_checkpoint

    world = reset_world(GenerationConfig(domain="shelf", carry_out_of_view=False), episode_rng(9100, 1, 0))
    try:
        per = perceive(world)
        planner = Planner(load_checkpoint("erdt-shelf")[0])
        grounding = LiteralScorer(planner.model, world.names)
        movable = [n for n, m in zip(world.names, world.movable) if m]
        atoms = [GroundAtom(r, (a, b)) for r in ("left", "behind", "contact") for a in movable[:2] for b in movable[:3] if a != b]
        compiled = grounding.compile(atoms)
        one = observed_probabilities(planner, grounding, per, compiled, samples=1)
        assert one == pytest.approx(grounding.probabilities(planner.encode(per), compiled)[0].numpy())
        eight = observed_probabilities(planner, grounding, per, compiled, samples=8, seed=3)
        assert eight == pytest.approx(observed_probabilities(planner, grounding, per, compiled, samples=8, seed=3))  # seeded
        assert np.all((eight >= 0) & (eight <= 1)) and not np.allclose(eight, one)  # the copies differ from the observation
        assert np.abs(eight - one).max() < 0.5  # ... by sampling noise, not by seeing another scene
    finally:
        world.close()


def test_closed_loop_replans_after_a_failed_step(monkeypatch):
    """A grasp that slips (forced here) is caught by verification and the planner replans from the new observation."""
    from tamp.execution import execute_with_robot

    problem, planner, cfg, out, world, arm, reach = _planned_to_top_board()
    try:
        real_run, calls = arm.run, []

        def flaky(verdict, body):
            calls.append(body)
            if len(calls) == 1:
                return {"ok": False, "reason": "grasp_failed", "tracking_error": 0.0}
            return real_run(verdict, body)

        monkeypatch.setattr(arm, "run", flaky)
        res = execute_with_robot(world, planner, problem, out, cfg, reach, arm, max_replans=2)
        assert res["replans"] >= 1 and res["replan_log"][0]["reason"].startswith("step 1")
        assert res["execution"][0]["verified"] is False and res["executed_steps"] >= 2
        assert res["success"] is True
    finally:
        reach.close()
        world.close()


def test_the_closed_loops_rule_after_a_step():
    from tamp.execution.closed_loop import after_step
    from tamp.predicates.thresholds import Thresholds

    t = Thresholds(holds=0.5, hold=0.8)
    p = np.array
    assert after_step(p([0.9, 0.85]), False, False, "grasp failed", 2, 1, t).action == "done"  # observed: nothing else matters
    d = after_step(p([0.9, 0.3]), False, True, "", 2, 1, t)
    assert (d.action, d.reason) == ("replan", "step 1 subgoal not verified")
    d = after_step(p([0.9, 0.3]), True, False, "grasp failed", 0, 3, t)
    assert (d.action, d.reason) == ("replan", "step 3 grasp failed")
    assert after_step(p([0.9, 0.3]), True, True, "", 1, 1, t).action == "continue"
    d = after_step(p([0.9, 0.7]), True, True, "", 0, 2, t)  # carried out, likely: stop rather than gamble it
    assert d.action == "stop" and "not all above 0.8" in d.reason
    d = after_step(p([0.9, 0.5]), True, True, "", 0, 2, t)  # a literal at the planning threshold: replan
    assert (d.action, d.reason) == ("replan", "plan carried out, goal not verified (a literal at or below 0.5)")
    assert after_step(p([0.7, 0.7]), True, True, "", 0, 1, Thresholds(holds=0.5, hold=0.6)).action == "done"


def test_after_a_carried_out_plan_the_loop_replans_only_when_a_goal_literal_is_observed_unlikely(monkeypatch):
    """The plan is carried out. With every goal literal observed above the planning threshold 0.5 but one below the
    hold threshold 0.8 (at 0.7), the goal is likely and the robot stops: no replan. With that literal at 0.3 it
    replans from the observation and runs the new step; the next observation (0.95) verifies the goal."""
    import dataclasses

    import tamp.execution.closed_loop as tp
    from tamp.execution import execute_with_robot

    problem, planner, cfg, out, world, arm, reach = _planned_to_top_board()
    try:
        assert len(out.result.steps) == 1

        def with_probs(probs):  # the outcome with its one step predicting these literal probabilities
            step = dataclasses.replace(out.result.steps[0], probs=np.asarray(probs, float))
            return dataclasses.replace(out, result=dataclasses.replace(out.result, steps=[step]))

        planned = with_probs([0.4] + [0.95] * (len(out.goal) - 1))  # the first literal not one the step expects to hold
        monkeypatch.setattr(arm, "run", lambda verdict, body: {"ok": True, "reason": "", "tracking_error": 0.0})
        monkeypatch.setattr(planner, "plan", lambda *a, **k: with_probs([0.95] * len(out.goal)))
        for first, ran in ((0.7, 1), (0.3, 2)):  # what the predicates observe after the first step; then 0.95
            seen = []
            monkeypatch.setattr(tp, "observed_probabilities", lambda *a, **k: (
                seen.append(1), np.r_[first, np.full(len(out.goal) - 1, 0.95)] if len(seen) == 1 else np.full(len(out.goal), 0.95))[1])
            res = execute_with_robot(world, planner, problem, planned, cfg, reach, arm, max_replans=2)
            assert res["executed_steps"] == ran and len(seen) == ran, (first, res["replan_log"])
            assert res["replans"] == ran - 1
            if ran == 2:
                assert "goal not verified" in res["replan_log"][0]["reason"]
    finally:
        reach.close()
        world.close()



def test_the_fast_executors_in_closed_loop_replan_after_a_step_that_went_wrong(monkeypatch):
    """``--closed-loop`` without the arm: a step whose object is knocked back (forced here) is observed not to hold, and
    the loop replans from the new observation with no reachability check; the open loop gives up on the same plan."""
    from tamp.execution import execute_closed_loop, execute_plan
    from tamp.pddl import read_problem
    from tamp.perception.observation import perceive
    from tamp.planner import PlanConfig, Planner
    from tamp.scenefile import load_scene
    from tamp.search.cem import CEMConfig
    from tamp.skills import get_skill
    from tamp.training.checkpoint import load_checkpoint
    from tamp.world.sim import World

    problem = read_problem(SHELF / "problems" / "to_top_board.pddl")
    planner = Planner(load_checkpoint("erdt-shelf")[0])
    cfg = PlanConfig(cem=CEMConfig(samples=100))
    pick = type(get_skill("pick_place"))
    real, calls = pick.execute, []

    def undone(self, world, target, theta):  # the first step is carried out, then the object is put back where it was
        calls.append(target)
        before = world.poses()[target].copy()
        out = real(self, world, target, theta)
        if len(calls) == 1:
            import pybullet as p

            p.resetBasePositionAndOrientation(world.segments[target].body_id, before[:3].tolist(), before[3:].tolist(),
                                              physicsClientId=world.client)
        return out

    monkeypatch.setattr(pick, "execute", undone)
    results = {}
    for loop in ("open", "closed"):
        calls.clear()
        with World(load_scene(problem.scene)) as world:
            out = planner.plan(problem, perceive(world), cfg, None)
            assert out.result.solved and [s.skill for s in out.result.steps] == ["pick_place"]
            results[loop] = (execute_plan(world, out, planner.skills) if loop == "open"
                             else execute_closed_loop(world, planner, problem, out, cfg, max_replans=2))
    assert results["open"]["success"] is False
    res = results["closed"]
    assert res["replans"] >= 1 and res["replan_log"][0]["reason"] == "step 1 subgoal not verified"
    assert res["execution"][0]["verified"] is False and res["execution"][0]["reachability"] == {"ok": True, "stage": "fast executor"}
    assert res["executed_steps"] >= 2 and res["success"] is True


def test_a_kept_plan_does_not_spend_the_replan_budget(monkeypatch):
    """A step observed not to hold whose remaining plan still reaches the goal is kept without a search, and with
    ``max_replans=0`` the loop still runs the rest of the plan."""
    import tamp.execution.closed_loop as tp
    from tamp.pddl import read_problem
    from tamp.perception.observation import perceive
    from tamp.planner import PlanConfig, Planner
    from tamp.scenefile import load_scene
    from tamp.search.cem import CEMConfig
    from tamp.training.checkpoint import load_checkpoint
    from tamp.world.sim import World

    problem = read_problem(SHELF / "problems" / "swap2_s0.pddl")
    planner = Planner(load_checkpoint("erdt-shelf")[0])
    cfg = PlanConfig(cem=CEMConfig(samples=100))
    with World(load_scene(problem.scene)) as world:
        out = planner.plan(problem, perceive(world), cfg, None)
        assert out.result.solved and len(out.result.steps) == 2
        monkeypatch.setattr(tp, "observed_probabilities", lambda *a, **k: np.zeros(len(out.goal)))  # nothing verifies
        monkeypatch.setattr(planner, "rescore", lambda problem, perceived, steps, frame=True: np.ones((len(steps), len(out.goal))))
        res = tp.execute_closed_loop(world, planner, problem, out, cfg, max_replans=0)
    assert res["executed_steps"] == 2 and res["replans"] == 0
    assert res["replan_log"][0]["status"] == "kept" and res["replan_log"][0]["after_step"] == 1
    assert len(res["replan_log"]) == 1  # after step 2 nothing is left to keep, and the budget, 0, allows no search
