"""The scripts in benchmarks/."""

import json
import subprocess

import pytest

from conftest import REPO_ROOT


@pytest.mark.slow
def test_the_planning_script_reruns_chosen_episodes_with_the_same_goals(tmp_path):
    """``--episodes`` picks trials out of the same seeded stream: their goals and outcomes are those of the full run."""
    import sys

    script = REPO_ROOT / "benchmarks" / "planning.py"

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

