"""Tests of `tamp.bench.trials` (tamp/bench/trials.py)."""

import numpy as np


def test_physics_planner_and_one_at_a_time_cem_run_the_same_search():
    from tamp.bench.trials import run_trial, trials
    from tamp.planner import PlanConfig, Planner
    from tamp.search.cem import CEMConfig
    from tamp.training.checkpoint import load_checkpoint

    planner = Planner(load_checkpoint("erdt-table")[0])
    t = next(trials("table", 1, 90000))
    cfg = PlanConfig(seed=t.index, cem=CEMConfig(samples=6))
    phys = run_trial(t, planner, cfg, physics=True)
    assert phys["success"] and phys["status"] == "solved"
    assert phys["simulated_candidates"] >= 6 * 2 * phys["cem_calls"]  # every sample of every iteration simulated
    a = run_trial(t, planner, cfg)
    b = run_trial(t, planner, PlanConfig(**{**cfg.__dict__, "batched": False}))
    assert (a["status"], a["plan_length"], a["success"]) == (b["status"], b["plan_length"], b["success"])


def test_trial_goals_changed_first_then_filled():
    from tamp.bench.trials import goal_candidates, sample_goal, trials

    rec = next(trials("table", 1, 90001)).record  # a trial's episode changed at least one relation
    changed = {a.pddl_str() for a in goal_candidates(rec, changed=True)}
    kept = {a.pddl_str() for a in goal_candidates(rec, changed=False)}
    assert changed and kept and not changed & kept
    goal = [a.pddl_str() for a in sample_goal(rec, np.random.default_rng(0), len(changed) + 3, fill=True)]
    assert len(goal) == len(changed) + 3 and len(set(goal)) == len(goal)
    assert changed <= set(goal) and set(goal) - changed <= kept


def test_arm_goals_come_from_actions_the_arm_can_carry_out(monkeypatch):
    """With arm=True every recorded step passed the arm's IK + path check in the scene it was drawn in."""
    from tamp.bench.trials import trials
    from tamp.motion.action_filter import ArmActionFilter

    calls = []
    real_call = ArmActionFilter.__call__

    def spy(self, world, skill, target, theta):
        ok = real_call(self, world, skill, target, theta)
        calls.append((skill.name, int(target), np.asarray(theta, float).copy(), ok))
        return ok

    monkeypatch.setattr(ArmActionFilter, "__call__", spy)
    t = next(trials("table", 1, 70000, max_episodes=5, arm=True))
    accepted = [c for c in calls if c[3]]
    assert accepted, "no action passed the arm's check"
    name, target, theta, _ = accepted[-1]
    assert t.record.action_skill == [name] and int(t.record.action_target[0]) == target
    np.testing.assert_allclose(t.record.action_params[0, : len(theta)], theta, rtol=1e-5, atol=1e-6)

