"""Fixtures of the tests of tamp.bench."""

import subprocess

import pytest

from conftest import tamp_exe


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
