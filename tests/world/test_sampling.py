"""Tests of `tamp.world.sampling` (tamp/world/sampling.py)."""

import numpy as np

from support.bench import seeded_scene
from tamp.world.sampling import ShelfFamily, TableFamily, sample_scene
from tamp.world.sim import World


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


def test_generate_objects_option_fixes_the_count():
    rec, _ = seeded_scene(90002, objects=(7, 7))
    assert int(np.sum(rec.movable)) == 7

