"""The README's worked example: a skill from another package, installed, trained on and planned with."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

from conftest import REPO_ROOT, tamp_exe

EXAMPLE = REPO_ROOT / "examples" / "nudge_skill"


@pytest.mark.slow
def test_plugin_skill_installs_trains_and_plans(tmp_path):
    site, src = tmp_path / "site", tmp_path / "nudge_src"
    shutil.copytree(EXAMPLE, src)  # build from a copy: setuptools writes build/ and egg-info next to the sources
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--target", str(site), str(src)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    env = dict(os.environ, PYTHONPATH=str(site))

    def tamp(*args):
        return subprocess.run(tamp_exe() + [str(a) for a in args], capture_output=True, text=True, timeout=600, env=env, cwd=tmp_path)

    r = tamp("generate", "--domain", "table", "--skills", "push,nudge", "--episodes", "6", "--steps", "2", "--workers", "1",
             "--seed", "4", "--out", "data", "--shard-size", "3")
    assert r.returncode == 0, r.stderr
    manifest = json.loads((tmp_path / "data" / "manifest.json").read_text())
    assert manifest["config"]["skills"] == ["push", "nudge"]
    # the new skill onto the shipped model: its dynamics only, on the frozen encoder, decoders and old skills
    r = tamp("train", "--data", "data", "--epochs", "1", "--batch-size", "4", "--val-fraction", "0", "--out", "run",
             "--init", "erdt-table", "--add-skill", "nudge")
    assert r.returncode == 0, r.stderr
    ck = json.loads((tmp_path / "run" / "last" / "config.json").read_text())
    assert ck["model"]["skills"] == {"push": 5, "pick_place": 5, "nudge": 3} and ck["skills"]["nudge"]["params"][1]["name"] == "distance"

    text = (REPO_ROOT / "domains" / "table" / "domain.pddl").read_text()
    action = "(:action pick_place :parameters (?o - movable) :precondition (and) :effect (and))"
    assert action in text
    dom = text.replace(action, action + "\n  (:action nudge :parameters (?o - movable) :precondition (and) :effect (and))")
    (tmp_path / "nudge" / "problems").mkdir(parents=True)
    (tmp_path / "nudge" / "domain.pddl").write_text(dom)
    prob = tmp_path / "nudge" / "problems" / "left.pddl"
    prob.write_text((REPO_ROOT / "domains" / "table" / "problems" / "left.pddl").read_text().replace(
        "../scenes/", str(REPO_ROOT / "domains" / "table" / "scenes") + "/"))
    r = tamp("plan", prob, "--checkpoint", "run/last", "--samples", "20", "--max-depth", "1", "--json", "plan.json", "--execute")
    res = json.loads((tmp_path / "plan.json").read_text())
    assert r.returncode == (0 if res["status"] == "solved" and res["success"] else 2), r.stderr  # a one-epoch model may not solve it
    assert all(st["skill"] in ("push", "pick_place", "nudge") for st in res["plan"])
    assert res["candidates"] and "success" in res
    # without the plugin on the path the same domain is rejected, naming the action
    r = subprocess.run(tamp_exe() + ["plan", str(prob), "--checkpoint", "run/last"], capture_output=True, text=True, cwd=tmp_path,
                       env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"}, timeout=300)
    assert r.returncode == 1 and "action 'nudge' is not a registered skill" in r.stderr
    # the shipped model lacks the skill's dynamics: the error names the checkpoint and how to add them
    r = tamp("plan", prob, "--checkpoint", "erdt-table")
    assert r.returncode == 1 and "has no dynamics for nudge" in r.stderr and "--add-skill nudge" in r.stderr, r.stderr

