"""Tests of `tamp.cli.data` (tamp/cli/data.py)."""

import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest

from conftest import tamp, tamp_exe
from tamp.data.dataset import iter_episodes
from tamp.data.episode import GenerationConfig
from tamp.data.generate import generate


@pytest.mark.parametrize(
    "args, needle",
    [
        (["generate", "--domain", "kitchen", "--episodes", "2", "--seed", "1", "--out", "x"], "invalid choice: 'kitchen'"),
        (["generate", "--domain", "table", "--episodes", "0", "--seed", "1", "--out", "x"], "--episodes must be at least 1"),
        (["generate", "--domain", "table", "--episodes", "2", "--seed", "-3", "--out", "x"], "--seed must be non-negative"),
        (["generate", "--domain", "table", "--episodes", "2", "--seed", "1", "--out", "x", "--skills", "fly"], "unknown skill 'fly'"),
        (["generate", "--domain", "table", "--episodes", "2", "--seed", "1", "--out", "x", "--image", "big"], "WIDTHxHEIGHT"),
        (["data", "info", "no/such/dir"], "no manifest.json"),
        (["generate", "--domain", "table", "--episodes", "2", "--seed", "1", "--out", "x", "--objects", "5-3"], "need 1 <= MIN <= MAX"),
        (["generate", "--domain", "table", "--episodes", "2", "--seed", "1", "--out", "x", "--objects", "lots"], "expected MIN-MAX"),
        (["generate", "--domain", "table", "--episodes", "2", "--seed", "1", "--out", "x", "--sample-option", "pick_place.stack=1.5"],
         "pick_place.stack=1.5: expected a number in [0.0, 1.0]"),
        (["generate", "--domain", "table", "--episodes", "2", "--seed", "1", "--out", "x", "--sample-option", "stack=1"],
         "expected SKILL.NAME=NUMBER"),
        (["bench", "f1", "--quick", "--rows", "transformer"], "invalid choice: 'transformer'"),
        (["bench", "generalisation", "--quick", "--checkpoint", "kitchen=x"], "'kitchen=x': expected table=PATH or shelf=PATH"),
        (["bench", "generalisation", "--quick", "--checkpoint", "shelf=no/such/ckpt", "--out", "x"],
         "checkpoint 'no/such/ckpt' is neither a folder nor a shipped name"),
    ],
)
def test_bad_input_one_line_exit_1(tmp_path, args, needle):
    r = tamp(*args, cwd=tmp_path)
    assert r.returncode == 1
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert not (tmp_path / "x").exists() or not list((tmp_path / "x").glob("*.h5"))


def test_generate_check_info_and_corruption(tmp_path):
    out = tmp_path / "d"
    r = tamp("generate", "--domain", "table", "--episodes", "4", "--steps", "1", "--workers", "2", "--seed", "2", "--out", str(out), "--shard-size", "2")
    assert r.returncode == 0, r.stderr
    assert "wrote 4 episodes, 4 transitions in 2 shards" in " ".join(r.stdout.split())
    assert "pybullet build time" not in r.stdout + r.stderr
    r = tamp("data", "check", str(out))
    assert r.returncode == 0 and "ok: 2 shards" in r.stdout
    r = tamp("data", "info", str(out), "--json")
    info = json.loads(r.stdout)
    assert info["transitions"] == 4 and set(info) >= {"transitions", "relations", "skills"}
    assert set(info["relations"]["left"]) == {"true", "false"}
    r = tamp("data", "info", str(out))
    assert r.returncode == 0 and "boundary" in r.stdout
    shard = out / "shard_00001.h5"
    shard.write_bytes(shard.read_bytes()[:1000])
    r = tamp("data", "check", str(out))
    assert r.returncode == 1 and "shard_00001.h5" in r.stderr and "shard_00000.h5" not in r.stderr
    r = tamp("generate", "--domain", "table", "--episodes", "4", "--steps", "1", "--seed", "2", "--out", str(out), "--shard-size", "2")
    assert r.returncode == 1 and "pass --resume" in r.stderr


def test_scene_png(tmp_path):
    png = tmp_path / "scene.png"
    r = tamp("scene", "--domain", "shelf", "--seed", "3", "--png", str(png))
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert "shelf_board_1" in r.stdout and "above" in r.stdout


def test_scene_png_of_the_users_own_scene_file(tmp_path):
    from conftest import REPO_ROOT

    png = tmp_path / "mine.png"
    r = tamp("scene", "--scene", REPO_ROOT / "domains" / "table" / "scenes" / "three_blocks.yaml", "--png", png)
    assert r.returncode == 0, r.stderr
    shown = "".join(r.stdout.split())  # rich wraps long lines to the terminal's width
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "block_2" in shown and "three_blocks.yaml" in shown
    r = tamp("scene", "--png", png)
    assert r.returncode == 1 and "give --domain" in r.stderr


@pytest.mark.slow  # a real process killed mid-run and resumed
def test_sigkill_then_resume_equals_uninterrupted(tmp_path):
    args = ["--domain", "table", "--episodes", "8", "--steps", "2", "--seed", "5", "--shard-size", "2"]
    out = tmp_path / "killed"
    proc = subprocess.Popen(tamp_exe() + ["generate", *args, "--workers", "2", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (out / "shard_00000.h5").exists() and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = sorted(p.name for p in out.glob("shard_*.h5"))
    assert len(done_before) < 4, "the run finished before it could be killed; make it longer"
    r = tamp("generate", *args, "--workers", "2", "--out", str(out), "--resume")
    assert r.returncode == 0, r.stderr
    ref = tmp_path / "ref"
    generate(GenerationConfig(domain="table", steps=2), ref, episodes=8, seed=5, workers=1, shard_size=2)
    a, b = list(iter_episodes(out)), list(iter_episodes(ref))
    assert [e.index for e in a] == [e.index for e in b] == list(range(8))
    for x, y in zip(a, b):
        for name in ("points_cam", "points_world", "relations", "poses", "action_params", "action_target"):
            assert np.array_equal(getattr(x, name), getattr(y, name), equal_nan=True), (x.index, name)
        assert x.action_skill == y.action_skill
    assert tamp("data", "check", str(out)).returncode == 0


@pytest.mark.slow
def test_ray_local_cluster(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    r = tamp("generate", "--domain", "table", "--episodes", "4", "--steps", "1", "--seed", "9", "--shard-size", "2",
             "--workers", "2", "--out", str(out), "--ray", "local")
    assert r.returncode == 0, r.stderr
    ref = tmp_path / "ref"
    generate(GenerationConfig(domain="table", steps=1), ref, episodes=4, seed=9, workers=1, shard_size=2)
    for x, y in zip(iter_episodes(out), iter_episodes(ref)):
        assert np.array_equal(x.points_world, y.points_world) and np.array_equal(x.relations, y.relations)

