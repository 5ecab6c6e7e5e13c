"""The benchmarks' reports (tamp bench ... --quick): each writes its table, plot and JSON."""

import json

import pytest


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
        from tamp.bench.long import CASES

        long = data["long"]  # every quick case with both searches, each trial's record counted
        assert {(r["family"], r["search"]) for r in long} == {(c[0], s) for c in CASES["quick"] for s in ("cost", "exhaustive")}
        for row in long:
            assert row["trials"] == len(row["per_trial"]) == 1 and row["success"] == row["per_trial"][0]["success"]
            assert row["per_trial"][0]["min_steps"] == row["min_steps"] and row["literals"] >= 2
        stored = sorted((folder / "long-trials").glob("*.json"))  # each trial kept for a rerun to reuse
        assert len(stored) == sum(row["trials"] for row in long) and data["long_trials"]["reused"] == 0
    elif name == "generalisation":
        from tamp.bench.generalisation import VARIATIONS

        assert [x["variation"] for x in data["rows"]] == list(VARIATIONS)
        assert "## Per variation: `erdt-shelf` (shelf), `erdt-table` (table)" in text  # the checkpoints it tested
        assert all(x["transitions"] > 0 and 0 <= x["prediction_f1"] <= 1 for x in data["rows"])
    else:
        lp = data["latent_vs_physics"]
        assert len(lp["trials"]) == 2 and all(t["physics"]["simulated_candidates"] > 0 for t in lp["trials"])
        assert all(t["latent"]["simulated_candidates"] == 0 for t in lp["trials"])
        assert data["throughput"]["train_tps"] > 0 and data["throughput"]["gen_tps"]["1"] > 0

