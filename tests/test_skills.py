"""Skills: registry and plugins, parameter layouts, and what the executors do to objects."""

import sys
import textwrap

import numpy as np
import pytest

from conftest import cuboid, make_world
from tamp.geometry import heading
from tamp.skills import Skill, available_skills, get_skill
from tamp.world.sampling import sample_scene
from tamp.world.sim import World


def table_world(objects):
    from tamp.world.spec import BodySpec

    table = BodySpec(name="table", kind="table", movable=False, position=(0.6, 0.0, 0.3), size=(0.8, 0.8, 0.6), mass=0.0)
    w = make_world([table, *objects], target=(0.6, 0.0, 0.6))
    w.settle()
    return w


def test_builtin_skills_registered_with_layouts():
    skills = available_skills(refresh=True)
    assert {"push", "pick_place"} <= set(skills)
    push = get_skill("push")
    assert [q.name for q in push.params] == ["height", "offset", "direction", "length"]
    assert [q.unit for q in push.params] == ["1", "m", "rad", "m"]
    lo, hi = push.bounds()
    assert np.all(lo < hi)
    d = get_skill("pick_place").describe()
    assert d["target"] == "movable" and [p["name"] for p in d["params"]] == ["x", "y", "z", "yaw"]


def test_fixture_target_rejected():
    w = table_world([cuboid("block_0", (0.6, 0.0, 0.63), (0.06, 0.06, 0.06))])
    try:
        with pytest.raises(ValueError, match="'table' is not movable"):
            get_skill("push").execute(w, 0, np.array([0.5, 0.0, 0.0, 0.1]))
    finally:
        w.close()


def test_unknown_skill_lists_known():
    with pytest.raises(KeyError, match="registered skills: .*pick_place.*push"):
        get_skill("juggle")


def test_validate_names_bad_parameter():
    push = get_skill("push")
    with pytest.raises(ValueError, match="length=0.9 outside"):
        push.validate(np.array([0.5, 0.0, 0.0, 0.9]))
    with pytest.raises(ValueError, match="expected 4 parameters"):
        push.validate(np.zeros(3))


def test_encoding_is_bounded_and_periodic():
    push = get_skill("push")
    rng = np.random.default_rng(0)
    thetas = np.stack([push.uniform(rng) for _ in range(100)])
    enc = push.encode(thetas)
    assert enc.shape == (100, push.encoding_dim) == (100, 5)
    assert np.all(np.abs(enc) <= 1 + 1e-6)
    a, b = thetas[0].copy(), thetas[0].copy()
    a[2], b[2] = np.pi - 1e-9, -np.pi + 1e-9
    assert np.allclose(push.encode(a), push.encode(b), atol=1e-6)


def test_parameters_change_frame_like_geometry():
    pp = get_skill("pick_place")
    yaw = np.pi / 2
    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    origin = np.array([1.0, 0.0, 0.5])
    th = np.array([1.5, 0.0, 0.7, 0.1])
    v = pp.to_frame(th, rot, origin)
    assert np.allclose(v[:3], rot @ (th[:3] - origin)) and v[3] == pytest.approx(0.1 + yaw)
    enc = pp.encode(v)
    assert enc.shape == (5,) and np.allclose(enc[:3], v[:3], atol=1e-6)  # positions stay in metres
    push = get_skill("push")
    pv = push.to_frame(np.array([0.5, 0.0, 3.0, 0.1]), rot, origin)
    assert pv[2] == pytest.approx(3.0 + yaw - 2 * np.pi) and pv[3] == 0.1


def test_push_moves_object_along_direction():
    w = table_world([cuboid("block_0", (0.6, 0.0, 0.63), (0.06, 0.06, 0.06))])
    try:
        i = w.index("block_0")
        before = w.poses()[i, :3]
        out = get_skill("push").execute(w, i, np.array([0.5, 0.0, np.pi / 2, 0.15]))
        assert out.ok
        w.settle()
        moved = w.poses()[i, :3] - before
        assert moved[1] > 0.1 and abs(moved[0]) < 0.03  # pushed towards +y by about the length
    finally:
        w.close()


def test_push_reports_blocked_start():
    w = table_world([cuboid("block_0", (0.6, 0.0, 0.63), (0.06, 0.06, 0.06)), cuboid("block_1", (0.6, -0.06, 0.63), (0.04, 0.04, 0.06))])
    try:
        out = get_skill("push").execute(w, 1, np.array([0.5, 0.0, np.pi / 2, 0.1]))  # paddle would start inside block_1
        assert not out.ok and out.reason == "start_in_collision" and "block_1" in out.info["hits"]
    finally:
        w.close()


def test_pick_place_moves_stack_together():
    w = table_world([
        cuboid("block_0", (0.5, 0.0, 0.63), (0.07, 0.07, 0.06)),
        cuboid("block_1", (0.5, 0.0, 0.69), (0.05, 0.05, 0.06)),  # resting on block_0
    ])
    try:
        pp = get_skill("pick_place")
        out = pp.execute(w, 1, np.array([0.7, 0.2, 0.635, 0.5]))
        assert out.ok and out.info["carried"] == [1, 2]
        w.settle()
        poses = w.poses()
        assert np.linalg.norm(poses[1, :2] - [0.7, 0.2]) < 0.02
        assert np.linalg.norm(poses[2, :2] - [0.7, 0.2]) < 0.03  # the rider came along
        assert poses[2, 2] > poses[1, 2] + 0.04
        assert abs(((heading(poses[1, 3:]) - 0.5 + np.pi) % (2 * np.pi)) - np.pi) < 0.05
    finally:
        w.close()


def test_pick_place_between_shelf_boards():
    spec = sample_scene("shelf", np.random.default_rng(2))
    with World(spec) as w:
        w.settle()
        tops = spec.meta["board_tops"]
        i = next(k for k, s in enumerate(w.segments) if s.movable)
        poses = w.poses()
        on_lower = poses[i, 2] < tops[1]
        goal_board = w.index("shelf_board_1" if on_lower else "shelf_board_0")
        gxy = poses[goal_board, :2]
        half_h = w.segments[i].half_extents[2]
        gz = tops[1 if on_lower else 0] + half_h + 0.005
        out = get_skill("pick_place").execute(w, i, np.array([gxy[0], gxy[1], gz, 0.0]))
        assert out.ok
        w.settle()
        p = w.poses()[i]
        assert np.linalg.norm(p[:2] - gxy) < 0.03 and abs(p[2] - (gz - 0.005)) < 0.02


def test_samplers_stay_in_bounds(rng):
    spec = sample_scene("table", np.random.default_rng(1))
    with World(spec) as w:
        w.settle()
        for name in ("push", "pick_place"):
            sk = get_skill(name)
            lo, hi = sk.bounds()
            for _ in range(10):
                th = sk.sample(w, 1, rng)
                assert np.all(th >= lo - 1e-9) and np.all(th <= hi + 1e-9)


def test_plugin_skill_from_entry_point(tmp_path, monkeypatch):
    pkg = tmp_path / "nudge_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent('''
        import numpy as np
        from tamp.skills import Param, Skill, SkillOutcome

        class Nudge(Skill):
            name = "nudge"
            params = (Param("dx", "m", -0.05, 0.05),)

            def sample(self, world, target, rng):
                return self.uniform(rng)

            def execute(self, world, target, theta):
                return SkillOutcome(True, info={"dx": float(theta[0])})
    '''))
    dist = tmp_path / "nudge_pkg-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: nudge-pkg\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[tamp.skills]\nnudge = nudge_pkg:Nudge\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        skills = available_skills(refresh=True)
        assert "nudge" in skills and issubclass(skills["nudge"], Skill)
        assert get_skill("nudge").execute(None, 0, np.array([0.01])).info == {"dx": 0.01}
    finally:
        sys.modules.pop("nudge_pkg", None)
        monkeypatch.undo()
        available_skills(refresh=True)
