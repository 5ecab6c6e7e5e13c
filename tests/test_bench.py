"""Benchmarks: the physics-in-the-loop rollout, trial goals, the object-count option, and every `tamp bench X --quick`."""

import itertools
import json
import subprocess

import numpy as np
import pytest

from conftest import tamp_exe


def _scene(seed=90000, objects=None):
    from tamp.data.episode import GenerationConfig, run_episode
    from tamp.world.spec import SceneSpec

    rec = run_episode(GenerationConfig(domain="table", steps=1, carry_out_of_view=False, objects=objects), seed, 0).record
    return rec, SceneSpec.from_dict(rec.scene)


def test_physics_rollout_simulates_each_candidate_and_restores_the_state():
    from tamp.predicates import GroundAtom
    from tamp.search.cem import Operator
    from tamp.search.physics import PhysicsRollout
    from tamp.skills.registry import get_skill
    from tamp.world.sim import World

    rec, spec = _scene()
    real, twin = World(spec), World(spec)
    try:
        real.settle()
        twin.restore(real.snapshot())
        roll = PhysicsRollout(twin, real.names)
        push = get_skill("push")
        target = int(np.nonzero(real.movable)[0][0])
        names = real.names
        other = next(n for k, n in enumerate(names) if k != target)
        atoms = [GroundAtom(r, (names[target], other)) for r in ("left", "behind", "contact")] + [GroundAtom("movable", (names[target],))]
        goal = roll.compile(atoms)
        rng = np.random.default_rng(3)
        thetas = np.stack([push.sample(real, target, rng) for _ in range(3)])
        start = roll.capture()
        nxt, probs = roll.rollout(start, [(Operator(push, 0, push.encoding_dim), target)], [thetas], goal)
        assert nxt.shape == (3, len(names), 7) and probs.shape == (3, len(atoms)) and roll.simulated == 3
        np.testing.assert_allclose(twin.snapshot(), start[0], atol=1e-6)  # the planning copy is back where it started
        for k, th in enumerate(thetas):  # each candidate's literals equal what executing it in the real scene gives
            real.restore(start[0])
            ok = push.execute(real, target, th).ok
            real.settle()
            truth = real.relations()
            for a, p in zip(atoms, probs[k].numpy()):
                if a.predicate == "movable":
                    assert p > 0.5
                    continue
                want = bool(truth[names.index(a.args[0]), names.index(a.args[1]), ["left", "right", "behind", "in-front", "above", "below",
                                                                                      "contact", "boundary"].index(a.predicate)])
                assert (p > 0.5) == (want and ok) or not ok
            np.testing.assert_allclose(roll.probabilities(nxt[k:k + 1], goal)[0].numpy(), probs[k].numpy())
    finally:
        real.close(), twin.close()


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


def test_generate_objects_option_fixes_the_count():
    rec, _ = _scene(90002, objects=(7, 7))
    assert int(np.sum(rec.movable)) == 7


@pytest.fixture(scope="module")
def quick_benches(tmp_path_factory):
    root = tmp_path_factory.mktemp("bench")
    out = {}
    for name in ("f1", "planning", "generalisation", "speed"):
        extra = ["--compare", str(root / "f1")] if name == "planning" else []
        r = subprocess.run(tamp_exe() + ["bench", name, "--quick", "--out", str(root / name), *extra], capture_output=True, text=True,
                           timeout=900, cwd=root)
        assert r.returncode == 0, r.stderr[-3000:]
        out[name] = (root / name, r)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["f1", "planning", "generalisation", "speed"])
def test_bench_quick_writes_table_plot_and_json(quick_benches, name):
    folder, r = quick_benches[name]
    md, png, js = folder / f"{name}.md", folder / f"{name}.png", folder / f"{name}.json"
    assert f"wrote {md}" in r.stdout
    text = md.read_text()
    assert f"`tamp bench {name} --quick" in text and "hardware:" in text and "quick mode" in text and "|---|" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    data = json.loads(js.read_text())
    assert data["quick"] is True
    if name == "f1":
        from tamp.bench.f1 import ROWS

        assert [row["row"] for row in data["rows"]] == list(ROWS)
        for row in data["rows"]:
            assert 0.0 <= row["prediction_f1"] <= 1.0 and 0.0 <= row["detection_f1"] <= 1.0
            assert (row["env_f1"] is None) == (row["row"] == "rdgnn")
    elif name == "planning":
        assert {(x["domain"], x["steps"]) for x in data["by_steps"]} == {(d, s) for d in ("table", "shelf") for s in (1, 2)}
        assert all(x["trials"] == 2 for x in data["by_steps"])
        assert {x["model"] for x in data["models"]} == {"erdt", "ergnn", "erdt-mlp-dyn"}  # compared from the f1 runs
        assert {x["reach"] for x in data["reachability"]} == {True, False}
        assert {x["goals"] for x in data["reachability"]} == {"gripper", "arm"}
        for row in data["by_steps"] + data["reachability"]:  # each trial named, so a failure can be rerun alone
            per = row["per_trial"]
            assert len(per) == row["trials"] and len({t["trial"] for t in per}) == len(per)
            assert sum(t["success"] for t in per) == round(row["success"] * row["trials"])
            assert all(t["trial"].startswith(f"{row['domain']}-{row['steps']}-") for t in per)
    elif name == "generalisation":
        from tamp.bench.generalisation import VARIATIONS

        assert [x["variation"] for x in data["rows"]] == list(VARIATIONS)
        assert all(x["transitions"] > 0 and 0 <= x["prediction_f1"] <= 1 for x in data["rows"])
    else:
        lp = data["latent_vs_physics"]
        assert len(lp["trials"]) == 2 and all(t["physics"]["simulated_candidates"] > 0 for t in lp["trials"])
        assert all(t["latent"]["simulated_candidates"] == 0 for t in lp["trials"])
        assert data["throughput"]["train_tps"] > 0 and data["throughput"]["gen_tps"]["1"] > 0


def test_executing_a_step_on_a_fixture_fails_cleanly():
    from types import SimpleNamespace

    from tamp.execution import execute_plan
    from tamp.predicates import GroundAtom
    from tamp.search.graph import Step
    from tamp.skills.registry import get_skill
    from tamp.world.sim import World

    rec, spec = _scene()
    world = World(spec)
    try:
        fixture = int(np.nonzero(~world.movable)[0][0])
        pick = get_skill("pick_place")
        lo, hi = pick.bounds()
        step = Step("pick_place", fixture, (lo + hi) / 2, np.ones(1))
        out = SimpleNamespace(result=SimpleNamespace(steps=[step], solved=True), goal=[GroundAtom("movable", (world.names[fixture],))])
        before = world.snapshot()
        res = execute_plan(world, out, {"pick_place": pick})
        assert res["success"] is False and "is a fixture" in res["execution_failures"][0]["reason"]
        np.testing.assert_allclose(world.snapshot(), before, atol=1e-6)  # nothing was moved
    finally:
        world.close()


@pytest.mark.slow
def test_f1_refuses_a_run_trained_with_other_settings(quick_benches):
    folder, _ = quick_benches["f1"]
    other = quick_benches["generalisation"][0] / "data" / "table-reference"
    before = (folder / "f1.md").read_text()
    r = subprocess.run(tamp_exe() + ["bench", "f1", "--quick", "--out", str(folder), "--rows", "erdt", "--train", str(other)],
                       capture_output=True, text=True, timeout=300)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 1 and "holds a run with other settings (data)" in lines[-1], r.stderr
    assert (folder / "f1.md").read_text() == before  # the earlier report is untouched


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


@pytest.mark.slow
def test_the_planning_script_reruns_chosen_episodes_with_the_same_goals(tmp_path):
    """``--episodes`` picks trials out of the same seeded stream: their goals and outcomes are those of the full run."""
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "planning.py"

    def run(*extra):
        out = tmp_path / f"run{len(extra)}.json"
        r = subprocess.run([sys.executable, str(script), "--domains", "table", "--steps", "1", "--json", str(out), *extra],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
        return json.loads(out.read_text())["trials"]

    full = run("--trials", "3")
    chosen = [t["episode"] for t in full[1:]]
    again = run("--episodes", *map(str, chosen))
    assert [t["episode"] for t in again] == chosen
    assert [(t["goal"], t["success"]) for t in again] == [(t["goal"], t["success"]) for t in full[1:]]
