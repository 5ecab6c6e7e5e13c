"""Hostile input through the CLI: exit 1, no traceback, one error line under 300 characters that names the fault,
and nothing written. Run in-process (``tamp.cli.main``) to stay fast; the crash cases also in a subprocess."""

from __future__ import annotations

import functools
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import REPO_ROOT, tamp_exe
from tamp.cli import main

TABLE, SHELF = REPO_ROOT / "domains" / "table", REPO_ROOT / "domains" / "shelf"


SCENE_HEAD = "domain: table\ncamera: {seed: 0}\nfixtures:\n  - {name: table, kind: table, position: [0.65, 0.0], size: [0.8, 0.6, 0.6]}\n"


PROBLEM = """(define (problem p) (:domain table)
  (:objects a b - movable table - fixture)
  (:goal (left a b)))
"""


def _scene(tmp: Path, objects: str, head: str = SCENE_HEAD) -> Path:
    f = tmp / "scene.yaml"
    f.write_text(head + "objects:\n" + objects)
    return f


def _problem(tmp: Path, scene: Path | None = None, text: str = PROBLEM) -> Path:
    p = tmp / "p.pddl"
    p.write_text((f"; @scene {scene.name}\n" if scene else "") + text)
    return p


def run_cli(capsys, tmp_path, *args: object) -> tuple[int, str]:
    """(exit code, the one error line); asserts the error contract and that nothing new was written in tmp_path."""
    before = {p for p in tmp_path.rglob("*")}
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse's errors exit from inside main, as in the console script
        code = exc.code
    out, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 1, (code, out, err)
    assert "Traceback" not in err + out
    assert len(lines) == 1 and lines[0].startswith("tamp: error: ") and len(lines[0]) < 300, err
    assert {p for p in tmp_path.rglob("*")} == before, "a failed command left files behind"
    return code, lines[0]


A = "  - {name: a, size: [0.05, 0.05, 0.05], on: table, at: [0.6, -0.1]}\n"


B = "  - {name: b, size: [0.05, 0.05, 0.05], on: table, at: [0.6, 0.1]}\n"


SCENES = {
    "nan size": ("  - {name: a, size: [.nan, 0.05, 0.05], on: table}\n" + B, "object 'a': size (x, y, z) must be finite, got nan"),
    "inf size": ("  - {name: a, size: [.inf, 0.05, 0.05], on: table}\n" + B, "must be finite, got inf"),
    "boolean size": ("  - {name: a, size: [true, 0.05, 0.05], on: table}\n" + B, "must be a number, got True"),
    "nan position": ("  - {name: a, size: [0.05, 0.05, 0.05], position: [.nan, 0, 0.625]}\n" + B, "position (x, y, z) must be finite"),
    "10 m away": ("  - {name: a, size: [0.05, 0.05, 0.05], position: [10.0, 0.0, 0.625]}\n" + B, "object 'a' at (10.000, 0.000, 0.625) rests on nothing"),
    "off the table": ("  - {name: a, size: [0.05, 0.05, 0.05], on: table, at: [2.0, 0.0]}\n" + B, "off its support 'table'"),
    "same place": (A + "  - {name: b, size: [0.05, 0.05, 0.05], on: table, at: [0.6, -0.1]}\n", "objects 'a' and 'b' interpenetrate"),
    "mass heavy": ("  - {name: a, size: [0.05, 0.05, 0.05], on: table, mass: heavy}\n" + B, "mass (kg) must be a number, got 'heavy'"),
    "negative mass": ("  - {name: a, size: [0.05, 0.05, 0.05], on: table, mass: -1}\n" + B, "mass (kg) must lie in"),
    "huge side": ("  - {name: a, size: [40, 0.05, 0.05], on: table}\n" + B, "size (x, y, z) must lie in [0.005, 1], got 40"),
    "alias bomb": ("  - {name: a, size: &x [0.05, 0.05, 0.05], on: table}\n  - {name: b, size: *x, on: table, at: [0.6, 0.1]}\n",
                   "aliases (*name) are not allowed"),
    "unknown support": ("  - {name: a, size: [0.05, 0.05, 0.05], on: roof}\n" + B, "give 'position' or 'on' one of"),
    "bad yaw": ("  - {name: a, size: [0.05, 0.05, 0.05], on: table, yaw: [1, 2]}\n" + B, "yaw must be a number"),
    "bad colour": ("  - {name: a, size: [0.05, 0.05, 0.05], on: table, color: [2, 0, 0]}\n" + B, "color must lie in [0, 1]"),
}


def _npz(path: Path, **arrays) -> Path:
    np.savez(path, **arrays)
    return path


OBS = {
    "no points": (dict(points=np.zeros((0, 8, 3)), names=np.array([], dtype="<U4"), view_rotation=np.eye(3)), "must be (N, K, 3)"),
    "nan points": (dict(points=np.full((2, 8, 3), np.nan), names=np.array(["a", "b"]), view_rotation=np.eye(3)), "contain NaN"),
    "pickled": (dict(points=np.zeros((1, 8, 3)), names=np.array([{"x": 1}], dtype=object), view_rotation=np.eye(3)), "never loaded"),
    "bad rotation": (dict(points=np.ones((2, 8, 3)), names=np.array(["a", "b"]), view_rotation=np.ones((3, 3))), "not a rotation"),
    "nan rotation": (dict(points=np.ones((2, 8, 3)), names=np.array(["a", "b"]), view_rotation=np.full((3, 3), np.nan)), "not a rotation"),
    "all padded": (dict(points=np.ones((2, 8, 3)), names=np.array(["a", "b"]), view_rotation=np.eye(3), flags=np.array([1, 1])),
                   "no segment has any observed point"),
}


def _dataset_with_bad_shard(src: Path, dst: Path, content: bytes) -> Path:
    import shutil

    shutil.copytree(src, dst)
    shard = sorted(dst.glob("shard_*.h5"))[0]
    shard.write_bytes(content)
    return shard


def _corrupt_mesh_scene(tmp: Path, mesh_name: str, content: bytes) -> Path:
    (tmp / mesh_name).write_bytes(content)
    return _scene(tmp, f"  - {{name: a, mesh: {mesh_name}, size: 0.08, on: table}}\n" + B)


_atoms = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                   st.text(max_size=12), st.sampled_from(["table", "a", "b", "shelf_board_0", "duck_vhacd.urdf", "x.stl"]))


_values = st.recursive(_atoms, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
                       max_leaves=8)


_numbers = st.one_of(st.floats(-2, 2), st.floats(allow_nan=True, allow_infinity=True), st.booleans(), st.text(max_size=3))


_object = st.fixed_dictionaries(
    {"name": st.one_of(st.sampled_from(["a", "b", "c"]), _atoms)},
    optional={"size": st.one_of(st.lists(_numbers, min_size=0, max_size=4), _values), "on": _atoms, "at": st.lists(_numbers, max_size=3),
              "offset": st.lists(_numbers, max_size=3), "yaw": _numbers, "position": st.lists(_numbers, max_size=4),
              "mass": _numbers, "color": st.lists(_numbers, max_size=5), "mesh": _atoms, "extra": _values},
)


_fixture = st.fixed_dictionaries(
    {"kind": st.sampled_from(["table", "shelf", "sofa"])},
    optional={"name": _atoms, "position": st.lists(_numbers, max_size=3), "size": st.lists(_numbers, max_size=4), "yaw": _numbers,
              "shape": st.sampled_from(["rect", "round", "star"]), "width": _numbers, "depth": _numbers,
              "boards": st.lists(_numbers, max_size=4)},
)


_scene_doc = st.fixed_dictionaries(
    {"domain": st.sampled_from(["table", "shelf", "moon"])},
    optional={"fixtures": st.one_of(st.lists(_fixture, max_size=3), _values), "objects": st.one_of(st.lists(_object, max_size=4), _values),
              "camera": st.one_of(st.fixed_dictionaries({}, optional={"seed": _numbers, "eye": st.lists(_numbers, max_size=3),
                                                                      "fov_deg": _numbers, "viewpoint": _atoms}), _values),
              "robot": _values},
)


_tokens = st.sampled_from(["(", ")", "define", "problem", "p", ":domain", "table", ":objects", "a", "b", "-", "movable", "fixture",
                           ":goal", "and", "not", "left", "above", "?x", ":init", "(left a b)", "; @scene x.yaml\n", "\n", "\u00e9", "\x00"])


@functools.lru_cache(maxsize=1)
def _table_domain():
    from tamp.pddl import read_domain

    return read_domain(TABLE / "domain.pddl")


@pytest.mark.parametrize("case", sorted(SCENES))
def test_impossible_scene_is_refused_before_planning(capsys, tmp_path, case):
    objects, needle = SCENES[case]
    scene = _scene(tmp_path, objects)
    problem = _problem(tmp_path, scene)
    _, line = run_cli(capsys, tmp_path, "plan", problem, "--domain-file", TABLE / "domain.pddl", "--no-reach", "--execute")
    assert str(scene) in line and needle in line, line


def test_alias_bomb_message_stays_short(capsys, tmp_path):
    bomb = "x0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(f"x{i}: &a{i} [*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}]\n" for i in range(1, 40))
    scene = tmp_path / "bomb.yaml"
    scene.write_text(bomb)
    _, line = run_cli(capsys, tmp_path, "plan", _problem(tmp_path, scene), "--domain-file", TABLE / "domain.pddl")
    assert "aliases" in line


def test_a_wrong_domain_scene_is_named_as_such(capsys, tmp_path):
    problem = _problem(tmp_path, None)
    _, line = run_cli(capsys, tmp_path, "plan", problem, "--domain-file", TABLE / "domain.pddl", "--scene", SHELF / "scenes" / "two_boards.yaml")
    assert "domain 'table', but its scene is a shelf scene" in line


def test_a_table_checkpoint_is_refused_for_a_shelf_problem(capsys, tmp_path):
    _, line = run_cli(capsys, tmp_path, "plan", SHELF / "problems" / "stack.pddl", "--checkpoint", "erdt-table")
    assert "trained on table data, not shelf" in line and "--any-domain" in line


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_fifo_and_device_files_are_refused_without_reading(capsys, tmp_path):
    fifo = tmp_path / "scene.yaml"
    os.mkfifo(fifo)
    problem = _problem(tmp_path, fifo)
    _, line = run_cli(capsys, tmp_path, "plan", problem, "--domain-file", TABLE / "domain.pddl")
    assert "not a regular file" in line and str(fifo) in line
    _, line = run_cli(capsys, tmp_path, "plan", problem, "--domain-file", TABLE / "domain.pddl", "--scene", "/dev/zero")
    assert "/dev/zero: not a regular file" in line
    _, line = run_cli(capsys, tmp_path, "plan", "/dev/zero")
    assert "/dev/zero: not a regular file" in line


def test_binary_and_oversized_problem_files(capsys, tmp_path):
    p = tmp_path / "bin.pddl"
    p.write_bytes(b"(define \xff\xfe\x00garbage")
    _, line = run_cli(capsys, tmp_path, "plan", p)
    assert f"{p}:1: not a UTF-8 text problem file" in line
    big = tmp_path / "big.pddl"
    with open(big, "wb") as f:
        f.truncate(5 * 1024 * 1024)
    _, line = run_cli(capsys, tmp_path, "plan", big)
    assert "over the 4 MiB limit" in line


@pytest.mark.parametrize("flag, value, needle", [
    ("--timeout", "nan", "--timeout must be finite"),
    ("--timeout", "inf", "--timeout must be finite"),
    ("--timeout", "-1", "--timeout must lie in (0, 86400]"),
    ("--samples", "1000000000", "--samples must be at most 5000"),
    ("--threshold", "1.5", "--threshold must lie in (0, 1)"),
    ("--hold-threshold", "nan", "--hold-threshold must be finite"),
    ("--max-depth", "1000", "--max-depth must be at most 20"),
    ("--path-budget", "0", "--path-budget must lie in (0, 86400]"),
    ("--max-replans", "-2", "--max-replans must be non-negative"),
    ("--weight", "0.5", "--weight must lie in [1, 20]"),
    ("--weight", "nan", "--weight must be finite"),
])
def test_plan_flags_are_finite_and_bounded(capsys, tmp_path, flag, value, needle):
    _, line = run_cli(capsys, tmp_path, "plan", TABLE / "problems" / "left.pddl", flag, value)
    assert needle in line, line


def test_outputs_are_checked_before_work(capsys, tmp_path):
    problem = TABLE / "problems" / "left.pddl"
    _, line = run_cli(capsys, tmp_path, "plan", problem, "--json", tmp_path / "no" / "such" / "plan.json")
    assert "does not exist (for --json)" in line
    _, line = run_cli(capsys, tmp_path, "plan", problem, "--png", tmp_path)
    assert "is a folder; --png needs a file name" in line
    existing = tmp_path / "report.md"
    existing.write_text("mine")
    _, line = run_cli(capsys, tmp_path, "bench", "speed", "--quick", "--out", existing)
    assert "is a file; --out needs a folder" in line and existing.read_text() == "mine"


def test_ship_never_destroys_what_it_did_not_create(capsys, tmp_path):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "precious.txt").write_text("keep me")
    for name in ("../victim", str(victim), "a/b", ".."):
        _, line = run_cli(capsys, tmp_path, "ship", "runs/x", "--name", name, "--test", "data/t", "--dest", tmp_path / "ck")
        assert "no path separators or '..'" in line
    _, line = run_cli(capsys, tmp_path, "ship", "runs/x", "--name", "victim", "--test", "data/t", "--dest", tmp_path)
    assert "pass --force to replace it" in line
    assert (victim / "precious.txt").read_text() == "keep me"


@pytest.mark.parametrize("case", sorted(OBS))
def test_bad_observations(capsys, tmp_path, case):
    arrays, needle = OBS[case]
    obs = _npz(tmp_path / "obs.npz", **arrays)
    _, line = run_cli(capsys, tmp_path, "plan", TABLE / "problems" / "left.pddl", "--observation", obs)
    assert str(obs) in line and needle in line, line


def test_random_bytes_npz_is_not_unpickled(capsys, tmp_path):
    obs = tmp_path / "obs.npz"
    obs.write_bytes(np.random.default_rng(0).bytes(4096))
    _, line = run_cli(capsys, tmp_path, "plan", TABLE / "problems" / "left.pddl", "--observation", obs)
    assert "not a readable .npz" in line and "pickle" not in line


def test_checkpoint_config_without_model(capsys, tmp_path):
    ck = tmp_path / "ck"
    ck.mkdir()
    cfg = json.loads((REPO_ROOT / "checkpoints" / "erdt-table" / "config.json").read_text())
    cfg.pop("model")
    (ck / "config.json").write_text(json.dumps(cfg))
    _, line = run_cli(capsys, tmp_path, "plan", TABLE / "problems" / "left.pddl", "--checkpoint", ck)
    assert "no 'model' object" in line


@pytest.mark.parametrize("content, needle", [(b"", "unreadable shard"), (b"\x89HDF\r\n\x1a\n" + b"\x00" * 64, "unreadable shard")])
def test_bad_shards_are_named_by_eval_info_and_train(capsys, tmp_path, tiny_table, tiny_checkpoint, content, needle):
    data = tmp_path / "data"
    shard = _dataset_with_bad_shard(tiny_table, data, content)
    for args in (("eval", "--checkpoint", tiny_checkpoint, "--data", data), ("data", "info", data),
                 ("train", "--data", data, "--epochs", "1", "--out", tmp_path / "run")):
        _, line = run_cli(capsys, tmp_path, *args)
        assert str(shard) in line and needle in line, line


def test_nan_points_in_a_shard_are_refused(capsys, tmp_path, tiny_table, tiny_checkpoint):
    import shutil

    import h5py

    data = tmp_path / "data"
    shutil.copytree(tiny_table, data)
    shard = sorted(data.glob("shard_*.h5"))[0]
    with h5py.File(shard, "r+") as f:
        key = sorted(k for k in f if k.startswith("episode_"))[0]
        pts = f[key]["points_world"]
        arr = pts[()]
        arr[0, 0, 0, 0] = np.nan
        pts[...] = arr
    _, line = run_cli(capsys, tmp_path, "eval", "--checkpoint", tiny_checkpoint, "--data", data)
    assert str(shard) in line and "NaN or infinite points" in line


@pytest.mark.parametrize("mesh, content", [
    ("bad.stl", b"solid x\n" + bytes(range(256)) * 8),
    ("bad.stl", b"\x00" * 80 + (1_000_000).to_bytes(4, "little") + b"\x01" * 100),  # binary STL claiming a million facets
    ("bad.obj", b"v nan nan nan\nv 1 2\nf 1 2 9\n"),
    ("empty.obj", b""),
    ("flat.obj", b"v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n"),
])
def test_corrupt_meshes_are_refused_before_pybullet(capsys, tmp_path, mesh, content):
    scene = _corrupt_mesh_scene(tmp_path, mesh, content)
    _, line = run_cli(capsys, tmp_path, "plan", _problem(tmp_path, scene), "--domain-file", TABLE / "domain.pddl")
    assert mesh in line and "object 'a'" in line, line


def test_corrupt_stl_does_not_crash_the_process(tmp_path):
    """Once a SIGSEGV inside pybullet; now a named error, in a real process."""
    scene = _corrupt_mesh_scene(tmp_path, "bad.stl", b"\x00" * 80 + (1_000_000).to_bytes(4, "little") + b"\x01" * 100)
    problem = _problem(tmp_path, scene)
    r = subprocess.run(tamp_exe() + ["plan", str(problem), "--domain-file", str(TABLE / "domain.pddl")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "bad.stl" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_a_failed_atomic_write_leaves_no_temporary_file(tmp_path):
    from tamp.io import atomic_write_json

    target = tmp_path / "plan.json"
    target.mkdir()  # the rename onto a folder fails
    with pytest.raises(OSError):
        atomic_write_json(target, {"a": 1})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(doc=_scene_doc)
def test_any_scene_document_loads_or_gives_a_named_error(tmp_path, doc):
    import yaml

    from tamp.scenefile import SceneFileError, load_scene

    f = tmp_path / "scene.yaml"
    f.write_text(yaml.safe_dump(doc))
    try:
        spec = load_scene(f)
    except SceneFileError as exc:
        assert str(exc).startswith(str(f)) and len(str(exc)) < 300
    else:  # what loads is physically possible: finite numbers everywhere
        assert all(np.all(np.isfinite(b.position)) and np.all(np.isfinite(b.size)) for b in spec.bodies)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tokens=st.lists(_tokens, max_size=40))
def test_any_problem_text_reads_or_gives_a_file_line_error(tmp_path, tokens):
    from tamp.pddl import ProblemError, read_problem

    domain = _table_domain()
    f = tmp_path / "p.pddl"
    f.write_text(" ".join(tokens))
    try:
        read_problem(f, domain)
    except ProblemError as exc:
        assert str(exc).startswith(str(f)) and len(str(exc)) < 300, str(exc)


@pytest.mark.parametrize("case", ["no matching colour", "all nan", "bad colour"])
def test_bad_ply_observations(capsys, tmp_path, case):
    try:
        import open3d as o3d
    except ImportError as exc:
        pytest.skip(f"open3d cannot load here ({exc}); install libusb-1.0-0")
    xyz = np.random.default_rng(0).uniform(0, 1, (64, 3))
    if case == "all nan":
        xyz[:] = np.nan
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    cloud.colors = o3d.utility.Vector3dVector(np.full((64, 3), 0.5))
    ply = tmp_path / "obs.ply"
    o3d.io.write_point_cloud(str(ply), cloud)
    colour = [300, 0, 0] if case == "bad colour" else [10, 20, 30]
    (tmp_path / "obs.ply.json").write_text(json.dumps({"segments": {"a": colour, "b": [1, 2, 3]}, "view_rotation": np.eye(3).tolist()}))
    needle = {"no matching colour": "no point has any colour obs.ply.json names", "all nan": "NaN",
              "bad colour": "colour must be [r, g, b] integers 0-255"}[case]
    _, line = run_cli(capsys, tmp_path, "plan", TABLE / "problems" / "left.pddl", "--observation", ply)
    assert needle in line, line


def test_a_run_that_failed_before_its_first_checkpoint_can_be_started_again(tmp_path, tiny_table):
    from conftest import SMALL_ERDT
    from tamp.training.train import TrainConfig, train

    run = tmp_path / "run"
    run.mkdir()
    (run / "train_config.json").write_text("{}")  # what a start that failed before epoch 1 ended left, before the fix
    train(TrainConfig(data=[str(tiny_table)], model="erdt", epochs=1, batch_size=4, val_fraction=0.0, model_overrides=dict(SMALL_ERDT)), run)
    assert (run / "last" / "config.json").exists()
    with pytest.raises(Exception, match="already holds a run"):
        train(TrainConfig(data=[str(tiny_table)], model="erdt", epochs=1, batch_size=4, val_fraction=0.0, model_overrides=dict(SMALL_ERDT)), run)


def test_an_object_out_of_the_arms_reach_is_refused_when_the_arm_plans(capsys, tmp_path):
    head = ("domain: table\ncamera: {seed: 0}\nrobot: {position: [0.0, 0.0, 0.55], yaw: 0.0}\n"
            "fixtures:\n  - {name: table, kind: table, position: [1.0, 0.0], size: [1.6, 0.6, 0.6]}\n")
    scene = _scene(tmp_path, "  - {name: a, size: [0.05, 0.05, 0.05], on: table, at: [1.7, 0.0]}\n"
                             "  - {name: b, size: [0.05, 0.05, 0.05], on: table, at: [0.5, 0.1]}\n", head)
    problem = _problem(tmp_path, scene)
    _, line = run_cli(capsys, tmp_path, "plan", problem, "--domain-file", TABLE / "domain.pddl")
    assert "object 'a' stands 1.70 m from the arm's base axis" in line and "--no-reach" in line, line


@pytest.mark.parametrize("z, ok", [(0.625, True), (0.65, True), (0.66, False), (0.62, True), (0.61, False), (0.40, False)])
def test_a_given_position_must_rest_on_a_support(tmp_path, z, ok):
    """The table's top is at 0.6 m; a 5 cm cube's centre at z has its bottom at z - 0.025."""
    from tamp.scenefile import SceneFileError, load_scene

    scene = _scene(tmp_path, f"  - {{name: a, size: [0.05, 0.05, 0.05], position: [0.6, 0.0, {z}]}}\n" + B)
    if ok:
        load_scene(scene)
    else:
        with pytest.raises(SceneFileError, match="rests on nothing"):
            load_scene(scene)


@pytest.mark.parametrize("override, needle", [
    ("d_model=32", "model 'erdt' has no hyperparameter 'd_model'; it has: "),
    ("skills=3", "--set skills: taken from the data"),
    ("points=64", "--set points: taken from the data"),
])
def test_train_set_keys_are_checked_before_the_data_are_read(capsys, tmp_path, tiny_table, override, needle):
    _, line = run_cli(capsys, tmp_path, "train", "--data", tiny_table, "--epochs", "1", "--out", tmp_path / "run", "--set", override)
    assert needle in line, line

