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



def test_the_training_speed_script_prints_throughput_and_the_same_losses_for_a_seed(tiny_table):
    import sys

    def run():
        r = subprocess.run([sys.executable, str(REPO_ROOT / "benchmarks" / "train_speed.py"), "--data", str(tiny_table), "--batches", "1",
                            "--batch-size", "2", "--set", "point_feature=32", "--set", "id_dim=32"], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
        return r.stdout

    a, b = run(), run()
    assert "transitions/s (1 batches of 2 sequences of 2 steps" in a
    assert a.splitlines()[1] == b.splitlines()[1] and len(a.splitlines()[1].split()) == 1 + 3  # "losses:" and warm-up + timed batches
    r = subprocess.run([sys.executable, str(REPO_ROOT / "benchmarks" / "train_speed.py"), "--data", str(tiny_table), "--batches", "50"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 1 and "the data hold 6 sequences" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_the_box_rules_script_compares_the_rules_on_seen_and_predicted_boxes_with_a_checkpoint(tiny_table, tmp_path):
    import sys

    from conftest import SMALL_ERDT
    from support.training import cfg
    from tamp.training.train import train

    train(cfg(tiny_table, epochs=1, model_overrides=dict(SMALL_ERDT, box_rules=True)), tmp_path / "run")
    out = tmp_path / "rules.json"
    r = subprocess.run([sys.executable, str(REPO_ROOT / "benchmarks" / "box_rules.py"), "--data", str(tiny_table),
                        "--checkpoint", str(tmp_path / "run" / "last"), "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(out.read_text())
    assert set(res) >= {"seen boxes", "detection", "prediction", "rules on predicted boxes (detection)", "rules on predicted boxes (prediction)"}
    assert res["seen boxes"]["f1"]["above"] > 0.9  # the points' extents decide `above` on a table nearly alone
    assert len(res["rules on predicted boxes (detection)"]["box_error_cm"]["median_xyz"]) == 3
    bad = subprocess.run([sys.executable, str(REPO_ROOT / "benchmarks" / "box_rules.py"), "--data", str(tmp_path / "none")],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 1 and len(bad.stderr.strip().splitlines()) == 1 and "none" in bad.stderr


def test_the_long_script_refuses_a_candidate_checkpoint_that_is_not_there_in_one_line(tmp_path):
    import sys

    r = subprocess.run([sys.executable, str(REPO_ROOT / "benchmarks" / "long_reduced.py"), "--out", str(tmp_path / "rows.json"),
                        "--checkpoint", f"table={tmp_path / 'missing'}"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 1 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "--checkpoint table=" in r.stderr and "missing" in r.stderr and not (tmp_path / "rows.json").exists()
    r = subprocess.run([sys.executable, str(REPO_ROOT / "benchmarks" / "long_reduced.py"), "--out", str(tmp_path / "rows.json"),
                        "--checkpoint", "desk=somewhere"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 1 and "expected table=PATH or shelf=PATH" in r.stderr
