"""Tests of `tamp.bench.f1` (tamp/bench/f1.py)."""

import subprocess

import pytest

from conftest import tamp_exe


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



def _metrics(tmp_path, curve):
    f = tmp_path / "metrics.csv"
    f.write_text("epoch,loss,val_prediction_f1\n" + "".join(f"{k + 1},1.0,{v}\n" for k, v in enumerate(curve)))
    return f


def test_plateau_tells_a_flat_curve_from_a_rising_one(tmp_path):
    from tamp.bench.f1 import PLATEAU_GAIN, plateau

    flat = plateau(_metrics(tmp_path, [0.5, 0.7, 0.8, 0.85, 0.86, 0.862, 0.861, 0.863, 0.862, 0.862]))
    assert flat["plateaued"] and abs(flat["late_gain"] - 0.001) < 1e-9 and len(flat["val_curve"]) == 10
    rising = plateau(_metrics(tmp_path, [0.5 + 0.03 * k for k in range(10)]))
    assert not rising["plateaued"] and rising["late_gain"] > PLATEAU_GAIN
    short = plateau(_metrics(tmp_path, [0.5, 0.6, 0.6, 0.6, 0.6]))  # too few epochs to tell
    assert short["late_gain"] is None and not short["plateaued"]
