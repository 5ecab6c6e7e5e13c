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

