"""Tests of `tamp.cli.plan` (tamp/cli/plan.py)."""

from __future__ import annotations

import json

import pytest

from conftest import REPO_ROOT, tamp

TABLE = REPO_ROOT / "domains" / "table" / "problems"


SHELF = REPO_ROOT / "domains" / "shelf" / "problems"


FAST = ["--samples", "30", "--max-depth", "2", "--timeout", "30"]


def write(tmp_path, domain, name, goal, objects):
    d = tmp_path / domain
    (d / "problems").mkdir(parents=True, exist_ok=True)
    (d / "domain.pddl").write_text((REPO_ROOT / "domains" / domain / "domain.pddl").read_text())
    scene = REPO_ROOT / "domains" / domain / "scenes" / ("two_boards.yaml" if domain == "shelf" else "three_blocks.yaml")
    p = d / "problems" / f"{name}.pddl"
    p.write_text(f"; @scene {scene}\n(define (problem {name}) (:domain {domain})\n  (:objects {objects})\n  (:goal {goal}))\n")
    return p


SHELF_OBJ = "block_0 block_1 block_2 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture"


def test_unreachable_goal_exits_2_naming_skill_and_pose(tmp_path):
    scene = tmp_path / "far.yaml"
    src = (SHELF.parent / "scenes" / "two_boards.yaml").read_text()
    scene.write_text(src + "robot: {position: [-0.2, 0.0, 0.2], yaw: 0.0}\n")  # 0.95 m off: out of reach, within the slack
    out = tmp_path / "plan.json"
    r = tamp("plan", SHELF / "to_top_board.pddl", "--scene", scene, "--json", out, "--samples", "60", "--max-depth", "1")
    assert r.returncode == 2, r.stdout + r.stderr
    res = json.loads(out.read_text())
    assert res["status"] == "unreachable"
    u = res["unreachable"]
    assert u["skill"] in ("pick_place", "push") and u["failed_pose"] and len(u["position"]) == 3
    assert "unreachable:" in r.stdout and u["failed_pose"] in r.stdout


def test_bad_motion_flags_fail_with_one_line():
    for flags, word in ((["--path-budget", "0"], "--path-budget"), (["--robot", "--max-replans", "-1"], "--max-replans"),
                        (["--record", "x"], "--record"), (["--path-checks", "0"], "--path-checks"),
                        (["--hold-threshold", "1.5"], "--hold-threshold")):
        r = tamp("plan", SHELF / "left.pddl", *flags)
        assert r.returncode == 1 and word in r.stderr, (flags, r.stdout, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1


def test_plan_execute_writes_json(tiny_checkpoint, tmp_path):
    out = tmp_path / "plan.json"
    png = tmp_path / "plan.png"
    r = tamp("plan", TABLE / "left.pddl", "--checkpoint", tiny_checkpoint, "--execute", "--json", out, "--png", png, *FAST)
    res = json.loads(out.read_text())  # the tiny model may fail to plan: the exit code must say which it was (below)
    assert res["status"] in ("solved", "no_plan") and res["goal"] == ["(left block_0 block_1)"]
    assert {"plan", "planning_time_s", "success", "true_relations"} <= set(res)
    assert set(res["true_relations"]) == {"(left block_0 block_1)"}
    assert res["search"]["search"] == "cost" and res["search"]["weight"] == 3.0  # what to rerun it with
    for step in res["plan"]:
        assert step["skill"] in ("push", "pick_place") and step["object"].startswith("block_")
        assert set(step["p_goal"]) == {"(left block_0 block_1)"}
    assert r.returncode == (0 if res["status"] == "solved" and res["success"] else 2), r.stderr
    assert "goal literals" in r.stdout and "leaked" not in r.stdout + r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if res["status"] == "solved":  # ground truth after every executed step, and the first belief that did not hold
        assert len(res["true_after_steps"]) == res["executed_steps"] == len(res["plan"])
        wrong = res["first_mispredicted"]
        assert (wrong is None) == ("first belief that did not hold" not in r.stdout)
        if wrong is not None:
            assert all(not res["true_after_steps"][wrong["step"] - 1][g] for g in wrong["literals"])


def test_plan_closed_loop_with_the_fast_executors(tmp_path):
    """``--closed-loop`` (implies --execute): each step observed and verified, the report lists what ran."""
    out = tmp_path / "plan.json"
    r = tamp("plan", TABLE / "left.pddl", "--closed-loop", "--no-reach", "--json", out, "--samples", "60")
    res = json.loads(out.read_text())
    assert r.returncode == (0 if res["success"] else 2), r.stdout + r.stderr
    assert res["status"] == "solved" and res["executed_steps"] >= 1 and res["replans"] == sum(r["status"] != "kept" for r in res["replan_log"])
    assert all(e["reachability"] == {"ok": True, "stage": "fast executor"} and len(e["params"]) for e in res["execution"])
    assert f"execution: {res['executed_steps']} step(s), {res['replans']} replan(s)" in r.stdout
    assert "leaked" not in r.stdout + r.stderr


def test_plan_from_a_recorded_observation_matches_the_simulated_one(tiny_checkpoint, tmp_path):
    obs = tmp_path / "obs.npz"
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    runs = [tamp("plan", SHELF / "stack.pddl", "--checkpoint", tiny_checkpoint, "--any-domain", *flags, "--json", out, "--no-reach", *FAST)
            for flags, out in ((("--save-observation", obs), a), (("--observation", obs), b))]
    ra, rb = json.loads(a.read_text()), json.loads(b.read_text())
    for r, res in zip(runs, (ra, rb)):  # solved or not (a tiny model), the exit code says which
        assert r.returncode == (0 if res["status"] == "solved" else 2), r.stderr
    assert ra["p_goal_initial"] == pytest.approx(rb["p_goal_initial"], abs=1e-5)
    # Same perception and seed: a plan of the same skills reaching the same predicted goal probabilities. The two
    # runs agree on p_goal_initial to 1e-5, not bit for bit, so where the one-epoch model scores candidates equally (in
    # a fresh clone's run, the same p_goal to 16 digits for parameters 5 cm apart) CEM may pick another of the tied
    # ones; the parameters are not compared.
    assert [s["skill"] for s in ra["plan"]] == [s["skill"] for s in rb["plan"]]
    for sa, sb in zip(ra["plan"], rb["plan"]):
        assert sa["p_goal"].keys() == sb["p_goal"].keys()
        assert [sa["p_goal"][k] for k in sa["p_goal"]] == pytest.approx([sb["p_goal"][k] for k in sa["p_goal"]], abs=1e-4)


def test_ground_prints_init_facts(tiny_checkpoint, tmp_path):
    r = tamp("ground", SHELF / "left.pddl", "--checkpoint", tiny_checkpoint, "--any-domain", "--min-p", "0")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert "  (:init" in lines
    facts = [ln for ln in lines if "; p = " in ln]
    n = 6  # segments of two_boards.yaml
    assert len(facts) == n * (n - 1) * 8 + n  # every relation of every ordered pair, plus movable
    from tamp.pddl import read_problem

    out = tmp_path / "grounded.pddl"  # what it prints is a problem that reads back, with the same goal
    out.write_text(r.stdout)
    back = read_problem(out, read_problem(SHELF / "left.pddl").domain)
    assert [str(g) for g in back.goal] == [str(g) for g in read_problem(SHELF / "left.pddl").goal] and len(back.objects) == n


@pytest.mark.parametrize(
    "goal, objects, needle",
    [
        ("(left block_0 block_9)", SHELF_OBJ, "unknown object 'block_9'"),
        ("(left block_0 block_1)", "block_0 block_1 block_7 - movable", "object 'block_7' is not a segment of the scene"),
        ("(left block_0 block_1)", "block_0 block_1 - movable shelf_frame - movable", "'shelf_frame' is declared movable but is a fixture"),
    ],
)
def test_plan_bad_input_exits_1_with_one_line(tiny_checkpoint, tmp_path, goal, objects, needle):
    p = write(tmp_path, "shelf", "bad", goal, objects)
    r = tamp("plan", p, "--checkpoint", tiny_checkpoint, "--any-domain", *FAST)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 1 and len(lines) == 1 and needle in lines[0], r.stderr + r.stdout


def test_plan_errors_without_model(tmp_path):
    r = tamp("plan", tmp_path / "missing.pddl")
    assert r.returncode == 1 and "cannot read problem file" in r.stderr
    r = tamp("plan", TABLE / "left.pddl", "--checkpoint", "no-such-model")
    assert r.returncode == 1 and "neither a folder nor a shipped name" in r.stderr


def test_ply_observation_with_colour_labels_matches_npz(tmp_path):
    """A .ply whose colours label segments, with its JSON sidecar, loads like the .npz it came from."""
    import numpy as np

    try:
        import open3d as o3d
    except ImportError as exc:  # make installs libusb; a machine where it could not gets a reason, not a failure
        pytest.skip(f"open3d cannot load here ({exc}); install libusb-1.0-0")

    from tamp.perception.observation import load_observation, perceive
    from tamp.scenefile import load_scene
    from tamp.world.sim import World

    with World(load_scene(REPO_ROOT / "domains" / "table" / "scenes" / "three_blocks.yaml")) as w:
        w.settle()
        per = perceive(w)
    per.save(tmp_path / "obs.npz")
    colours = {n: [40 * k + 10, 255 - 30 * k, 7 * k] for k, n in enumerate(per.names)}
    xyz = per.points_world.reshape(-1, 3).astype(np.float64)
    rgb = np.repeat(np.array([colours[n] for n in per.names], float) / 255.0, per.points_world.shape[1], axis=0)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    cloud.colors = o3d.utility.Vector3dVector(rgb)
    o3d.io.write_point_cloud(str(tmp_path / "obs.ply"), cloud)
    (tmp_path / "obs.ply.json").write_text(json.dumps({"segments": colours, "view_rotation": per.view_rotation.tolist()}))
    a, b = load_observation(tmp_path / "obs.npz"), load_observation(tmp_path / "obs.ply")
    assert a.names == b.names
    for i in range(len(a.names)):  # the same point sets (FPS may reorder them)
        pa = np.unique(np.round(a.points_world[i], 4), axis=0)
        pb = np.unique(np.round(b.points_world[i], 4), axis=0)
        assert pa.shape == pb.shape and np.allclose(pa, pb, atol=1e-3)
    np.testing.assert_allclose(a.view_rotation, b.view_rotation)
    (tmp_path / "obs.ply.json").unlink()
    with pytest.raises(ValueError, match="missing sidecar obs.ply.json"):
        load_observation(tmp_path / "obs.ply")


def test_scene_flag_overrides_the_problems_scene(tiny_checkpoint):
    scene = REPO_ROOT / "domains" / "table" / "scenes" / "stack_four.yaml"  # 5 segments instead of three_blocks' 4
    r = tamp("ground", TABLE / "left.pddl", "--checkpoint", tiny_checkpoint, "--min-p", "0", "--scene", scene)
    assert r.returncode == 0, r.stderr
    assert len([ln for ln in r.stdout.splitlines() if "; p = " in ln]) == 5 * 4 * 8 + 5



def test_ground_writes_the_problem_and_the_probabilities_at_the_planners_threshold(tiny_checkpoint, tmp_path):
    out, js = tmp_path / "g.pddl", tmp_path / "g.json"
    r = tamp("ground", SHELF / "left.pddl", "--checkpoint", tiny_checkpoint, "--any-domain", "--problem", out, "--json", js)
    assert r.returncode == 0, r.stderr
    facts = json.loads(js.read_text())
    assert facts["min_p"] == 0.8 and len(facts["facts"]) == 6 * 5 * 8 + 6  # every fact's probability, whatever the cut-off
    written = [ln for ln in out.read_text().splitlines() if "; p = " in ln]
    assert len(written) == sum(f["p"] >= 0.8 for f in facts["facts"])  # the :init holds what the planner takes as observed
    from tamp.pddl import read_problem

    assert [str(g) for g in read_problem(out, read_problem(SHELF / "left.pddl").domain).goal] == ["(left block_1 block_0)"]


def test_plan_picture_lists_the_steps_as_run_with_replans_in_place():
    """With --robot, plan.png shows what the arm did: each step tried with its parameters and outcome, each replan after it."""
    from tamp.cli.plan import _executed_lines

    def tried(step, obj, executed, verified=False, reason=""):
        e = {"step": step, "skill": "pick_place", "object": obj, "params": [0.8, 0.1, 0.3, 1.5], "executed": executed,
             "reachability": {"ok": executed, "failed_pose": None if executed else "pre-grasp"}}
        if executed:
            e.update(verified=verified, motion={"ok": not reason, "reason": reason})
        return e

    res = {
        "plan": [{"skill": "pick_place", "object": "block_0"}, {"skill": "push", "object": "block_1"}],
        "execution": [tried(1, "block_0", True, reason="dropped"), tried(2, "block_2", False), tried(2, "block_3", True, verified=True)],
        "replan_log": [
            {"after_step": 1, "after_attempts": 1, "reason": "step 1 dropped", "status": "solved", "plan": [{"skill": "pick_place", "object": "block_2"}]},
            {"after_step": 1, "after_attempts": 2, "reason": "unreachable", "status": "solved", "plan": [{"skill": "pick_place", "object": "block_3"}]},
        ],
    }
    text = "\n".join(_executed_lines(res))
    order = [text.index(s) for s in ("first plan: pick_place(block_0), push(block_1)", "1. pick_place(block_0) x=0.80 y=0.10 z=0.30 yaw=1.50",
                                     "not verified: dropped", "then pick_place(block_2)", "2. pick_place(block_2)", "not run: unreachable at pre-grasp",
                                     "then pick_place(block_3)", "2. pick_place(block_3)", "   verified")]
    assert order == sorted(order)
    assert max(len(line) for line in text.splitlines()) <= 62
