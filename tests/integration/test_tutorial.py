"""The README's five-minute tutorial: its files are the ones in examples/tutorial, and its commands do what it says."""

from __future__ import annotations

import json
import re

from conftest import REPO_ROOT, tamp

TUTORIAL = REPO_ROOT / "examples" / "tutorial"


def _readme_block(after: str, lang: str) -> str:
    text = (REPO_ROOT / "README.md").read_text()
    start = text.index(after)
    return re.search(rf"```{lang}\n(.*?)```", text[start:], re.S).group(1)


def _without_comments(text: str, mark: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip() and not line.lstrip().startswith(mark)]


def test_the_readme_shows_the_tutorial_files_as_they_are():
    assert _without_comments(_readme_block("**1. Write a scene.**", "yaml"), "#") == _without_comments((TUTORIAL / "my_table.yaml").read_text(), "#")
    problem = (TUTORIAL / "stack_red_on_blue.pddl").read_text()
    shown = _readme_block("**3. Write a goal**", "pddl")
    assert [line for line in shown.splitlines() if not line.startswith("; ") or "@scene" in line] == \
        [line for line in problem.splitlines() if not line.startswith("; ") or "@scene" in line]


def test_the_tutorial_scene_and_goal_plan_and_are_achieved_as_the_readme_says(tmp_path):
    r = tamp("scene", "--scene", TUTORIAL / "my_table.yaml", "--png", tmp_path / "scene.png")
    assert r.returncode == 0, r.stderr
    assert re.search(r"left\s*│\s*duck red_block", r.stdout) and re.search(r"behind\s*│\s*blue_block red_block, blue_block duck", r.stdout)
    out = tmp_path / "plan.json"
    # the problem lies outside domains/: it finds the shipped table domain by the name it gives
    r = tamp("plan", TUTORIAL / "stack_red_on_blue.pddl", "--no-reach", "--execute", "--png", tmp_path / "plan.png", "--json", out)
    assert r.returncode == 0, r.stdout + r.stderr
    shown = _readme_block("**4. Plan and carry it out**", "").splitlines()[1:]  # the output below the command
    printed = [line.rstrip() for line in r.stdout.splitlines() if not line.startswith("wrote ")]
    assert [re.sub(r"in [\d.]+ s", "in T s", line.rstrip()) for line in shown if not line.startswith("wrote ")] == \
        [re.sub(r"in [\d.]+ s", "in T s", line) for line in printed]  # the README shows what the command prints
    res = json.loads(out.read_text())
    assert res["status"] == "solved" and res["success"] is True
    assert [(st["skill"], st["object"]) for st in res["plan"]] == [("pick_place", "red_block"), ("pick_place", "duck")]
    assert (tmp_path / "plan.png").read_bytes()[:4] == b"\x89PNG"
