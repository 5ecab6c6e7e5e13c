"""Tests of `tamp.bench.long.TrialStore`: finished trials of the long-horizon benchmark kept and reused."""

import json

from tamp.bench.long import TrialStore


def _key(**over):
    key = {"instance": "tower3_s70000", "family": "tower", "domain": "table", "objects": 3, "steps": 0, "seed": 70000,
           "search": "cost", "robot": False, "samples": 200, "weight": 3.0, "timeout": 60.0}
    return {**key, **over}


def test_a_rerun_reuses_finished_trials_and_reruns_what_differs(tmp_path):
    calls = []

    def trial(n):
        def run():
            calls.append(n)
            return {"success": True, "n": n}
        return run

    first = TrialStore(tmp_path)
    assert first.run(_key(), trial(1)) == {"success": True, "n": 1}
    assert first.run(_key(search="exhaustive"), trial(2))["n"] == 2
    assert first.reused == 0 and sum(first.versions.values()) == 2
    again = TrialStore(tmp_path)
    assert again.run(_key(), trial(3))["n"] == 1  # reused, not run
    assert again.run(_key(samples=100), trial(4))["n"] == 4  # other settings: run
    assert calls == [1, 2, 4] and again.reused == 1
    stored = json.loads(next(tmp_path.glob("tower3_s70000-cost-200-*.json")).read_text())
    assert stored["key"]["weights"] == again.weights("table") and stored["code_version"] in again.versions
    assert not list(tmp_path.glob("*.tmp"))


def test_a_damaged_or_foreign_record_is_run_again(tmp_path):
    store = TrialStore(tmp_path)
    store.run(_key(), lambda: {"n": 1})
    path = next(tmp_path.glob("*.json"))
    path.write_text("{not json")
    assert TrialStore(tmp_path).run(_key(), lambda: {"n": 2}) == {"n": 2}
    record = json.loads(path.read_text())
    record["key"]["weights"] = "0" * 16  # made with other weights
    path.write_text(json.dumps(record))
    assert TrialStore(tmp_path).run(_key(), lambda: {"n": 3}) == {"n": 3}
    assert TrialStore(None).run(_key(), lambda: {"n": 4}) == {"n": 4} and not list(tmp_path.glob("*.tmp"))


def test_planner_settings_are_keyed_into_the_trial_and_its_file_name(tmp_path):
    store = TrialStore(tmp_path)
    store.run(_key(), lambda: {"n": 1})
    assert store.run(_key(threshold=0.7), lambda: {"n": 2}) == {"n": 2}  # another threshold: run, not reused
    assert store.run(_key(threshold=0.7, unmet_floor=0.2), lambda: {"n": 3}) == {"n": 3}
    assert store.run(_key(max_replans=4, closed_loop=True), lambda: {"n": 5}) == {"n": 5}  # the closed loop's replans
    names = sorted(p.name for p in tmp_path.glob("*.json"))
    assert len(names) == 4 and any(n.endswith("-t0.7.json") for n in names) and any(n.endswith("-f0.2-t0.7.json") for n in names)
    assert any(n.endswith("-r4-closed.json") for n in names)
    assert TrialStore(tmp_path).run(_key(threshold=0.7), lambda: {"n": 4}) == {"n": 2}


def test_an_unknown_planner_setting_is_refused_before_anything_runs(tmp_path):
    import pytest

    from tamp.bench.long import family_trial

    with pytest.raises(ValueError, match="planner setting 'thresold'"):
        family_trial(None, tmp_path, "cost", 0, settings={"thresold": 0.7})


def test_a_candidate_checkpoint_keys_its_own_trials_and_is_the_one_planned_with(tmp_path):
    """``TrialStore(folder, {"table": PATH})``: trials planned with a candidate are keyed by its weights, so they never
    stand in for the shipped model's (or the other way round); ``family_trial`` plans with the checkpoint it is given."""
    import shutil

    import pytest

    from tamp.bench.long import family_trial
    from tamp.families import make
    from tamp.training.checkpoint import CheckpointError, resolve_checkpoint

    candidate = tmp_path / "candidate"
    shutil.copytree(resolve_checkpoint("erdt-table"), candidate)
    with open(candidate / "model.safetensors", "ab") as f:
        f.write(b"\0")  # other bytes, so other weights by their hash
    kept = tmp_path / "kept"
    shipped, other = TrialStore(kept), TrialStore(kept, {"table": str(candidate)})
    assert other.checkpoint("table") == str(candidate) and other.checkpoint("shelf") == "erdt-shelf"
    assert shipped.weights("table") != other.weights("table") and shipped.weights("shelf") == other.weights("shelf")
    assert shipped.run(_key(), lambda: {"n": 1}) == {"n": 1}
    assert other.run(_key(), lambda: {"n": 2}) == {"n": 2}  # not the shipped model's record
    assert TrialStore(kept, {"table": str(candidate)}).run(_key(), lambda: {"n": 3}) == {"n": 2}  # its own, reused
    with pytest.raises(CheckpointError, match="no-such-checkpoint"):
        family_trial(make("tower", "table", 2, 70000), tmp_path / "trial", "cost", 70000,
                     checkpoint=str(tmp_path / "no-such-checkpoint"))
