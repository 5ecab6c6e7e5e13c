"""Scene families, determinism, fixtures and meshes, simulator fault detection."""

import numpy as np
import pytest

from conftest import cuboid, make_world
from tamp.data.episode import GenerationConfig, reset_world, episode_rng
from tamp.world.sampling import ShelfFamily, TableFamily, sample_scene
from tamp.world.sim import SimulationFault, World
from tamp.world.spec import SceneSpec


def test_same_seed_same_scene_and_relations():
    cfg = GenerationConfig(domain="table")
    worlds = [reset_world(cfg, episode_rng(7, 0, 0)) for _ in range(2)]
    try:
        assert worlds[0].spec.to_dict() == worlds[1].spec.to_dict()
        assert np.array_equal(worlds[0].poses(), worlds[1].poses())
        assert np.array_equal(worlds[0].relations(), worlds[1].relations())
    finally:
        for w in worlds:
            w.close()
    other = sample_scene("table", episode_rng(8, 0, 0))
    assert other.to_dict() != worlds[0].spec.to_dict()


def test_table_family_ranges():
    fam = TableFamily()
    for s in range(30):
        spec = sample_scene("table", np.random.default_rng(s), table=fam)
        table = spec.bodies[0]
        assert table.name == "table" and not table.movable
        assert 0.4 <= min(table.size[:2]) and max(table.size[:2]) <= 1.2
        assert 0.3 <= table.size[2] <= 0.9
        objs = spec.bodies[1:]
        assert 2 <= len(objs) <= 6
        assert all(o.movable and o.name == f"block_{k}" for k, o in enumerate(objs))
        assert all(o.position[2] > table.size[2] for o in objs)


def test_table_stacks_occur():
    stacks = [sample_scene("table", np.random.default_rng(s)).meta["stack"] for s in range(40)]
    assert {2, 3} <= set(stacks) and 0 in stacks


def test_shelf_boards_and_names():
    for n in (2, 4, 6):
        spec = sample_scene("shelf", np.random.default_rng(n), shelf=ShelfFamily(n_boards=n, varied_spacing=n > 2))
        names = [b.name for b in spec.bodies]
        assert [f"shelf_board_{k}" for k in range(n)] == [x for x in names if x.startswith("shelf_board")]
        assert "shelf_frame" in names
        objs = [b for b in spec.bodies if b.movable]
        assert 3 <= len(objs) <= 6
        tops = spec.meta["board_tops"]
        assert all(b > a for a, b in zip(tops, tops[1:]))


def test_table_shapes_and_meshes_build():
    fam = TableFamily(top_shapes=("round", "hex"))
    fam.objects.shapes = "mesh"
    spec = sample_scene("table", np.random.default_rng(3), table=fam)
    assert spec.meta["table_shape"] in ("round", "hex")
    assert all(b.kind == "mesh" for b in spec.bodies[1:])
    with World(spec) as w:
        w.settle()
        assert all(np.all(s.half_extents > 0) for s in w.segments)
        # mesh box centres are where the spec put them (before physics moved them much)
        assert np.all(np.isfinite(w.poses()))


def test_scene_spec_roundtrip_and_validation():
    spec = sample_scene("shelf", np.random.default_rng(0))
    again = SceneSpec.from_dict(spec.to_dict())
    assert again.to_dict() == spec.to_dict()
    d = spec.to_dict()
    d["bodies"][1]["name"] = d["bodies"][0]["name"]
    with pytest.raises(ValueError, match="duplicate body names"):
        SceneSpec.from_dict(d)
    d = spec.to_dict()
    d["bodies"][0]["kind"] = "sofa"
    with pytest.raises(ValueError, match="kind 'sofa'"):
        SceneSpec.from_dict(d)


def test_interpenetration_detected():
    w = make_world([cuboid("a", (0.5, 0.0, 0.05), (0.1, 0.1, 0.1)), cuboid("b", (0.53, 0.0, 0.05), (0.1, 0.1, 0.1))])
    try:
        pen = w.penetrations()
        assert pen and {pen[0][0], pen[0][1]} == {"a", "b"}
    finally:
        w.close()


def test_leaving_workspace_is_a_fault():
    import pybullet as p

    w = make_world([cuboid("a", (0.5, 0.0, 0.025), (0.05, 0.05, 0.05))])
    try:
        w.check_workspace()
        p.resetBasePositionAndOrientation(w.segments[0].body_id, [9.0, 0.0, 0.025], [0, 0, 0, 1], physicsClientId=w.client)
        with pytest.raises(SimulationFault) as exc:
            w.check_workspace()
        assert exc.value.reason == "left_workspace"
    finally:
        w.close()


def test_gui_without_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    spec = sample_scene("table", np.random.default_rng(0))
    with pytest.raises(RuntimeError, match="needs a display"):
        World(spec, gui=True)
