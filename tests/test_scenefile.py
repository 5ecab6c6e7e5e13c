"""Tests of `tamp.scenefile` (tamp/scenefile.py)."""

from __future__ import annotations

import pytest

from support.motion import SHELF
from tamp.relations import RELATIONS


def test_scene_file_robot_key(tmp_path):
    from tamp.scenefile import SceneFileError, load_scene

    p = tmp_path / "s.yaml"
    src = (SHELF / "scenes" / "two_boards.yaml").read_text()
    p.write_text(src + "robot: {position: [0.1, 0.2, 0.3], yaw: 0.5}\n")
    assert load_scene(p).robot == (0.1, 0.2, 0.3, 0.5)
    p.write_text(src + "robot: {position: [0.1, 0.2], yaw: 0.5}\n")
    with pytest.raises(SceneFileError, match="robot"):
        load_scene(p)


def test_scene_file_builds_resting_objects(tmp_path):
    from tamp.scenefile import load_scene
    from tamp.world.sim import World

    f = tmp_path / "s.yaml"
    f.write_text("domain: table\nfixtures:\n  - {name: table, kind: table, position: [0.6, 0.0], size: [0.6, 0.5, 0.5]}\n"
                 "objects:\n  - {name: a, size: [0.05, 0.05, 0.06], on: table, at: [0.55, 0.1]}\n  - {name: b, size: [0.04, 0.04, 0.04], on: a}\n")
    spec = load_scene(f)
    with World(spec) as w:
        assert w.settle()
        rel = w.relations()
        i = {n: k for k, n in enumerate(w.names)}
        assert rel[i["b"], i["a"], RELATIONS.index("above")] and rel[i["a"], i["table"], RELATIONS.index("contact")]
        assert abs(w.poses()[i["a"], 2] - 0.53) < 0.005


@pytest.mark.parametrize(
    "text, needle",
    [
        ("domain: table\nfixtures: [{kind: table, position: [0, 0], size: [1, 1]}]\nobjects: []\n", "size (top x, top y, height) must be a list of 3"),
        ("domain: table\nfixtures:\n  - {name: table, kind: table, position: [0.6, 0], size: [0.6, 0.5, 0.5]}\nobjects:\n  - {name: a, size: [0.05, 0.05, 0.05], on: shelf}\n", "object 'a': give 'position' or 'on'"),
        ("domain: table\nfixtures: [\n", ":3: invalid YAML"),
        ("domain: table\nfixtures:\n  - {name: table, kind: table, position: [0.6, 0], size: [0.6, 0.5, 0.5], colour: red}\nobjects: []\n", "unknown key(s) ['colour']"),
    ],
)
def test_scene_file_errors(tmp_path, text, needle):
    from tamp.scenefile import SceneFileError, load_scene

    f = tmp_path / "s.yaml"
    f.write_text(text)
    with pytest.raises(SceneFileError) as e:
        load_scene(f)
    assert str(e.value).startswith(str(f)) and needle in str(e.value), str(e.value)


def test_scene_file_family_and_mesh_objects(tmp_path):
    from tamp.scenefile import load_scene
    from tamp.world.sim import World

    fam = tmp_path / "fam.yaml"
    fam.write_text("family: {domain: shelf, seed: 5, episode: 2, boards: 3}\n")
    a, b = load_scene(fam), load_scene(fam)
    assert a.to_dict() == b.to_dict()  # seeded: the same scene
    assert sum(x.kind == "shelf_board" for x in a.bodies) == 3 and a.meta["family_seed"] == 5
    mesh = tmp_path / "mesh.yaml"
    mesh.write_text("domain: table\ncamera: {eye: [-0.3, 0.0, 1.2], target: [0.6, 0.0, 0.5]}\n"
                    "fixtures:\n  - {name: table, kind: table, position: [0.6, 0.0], size: [0.6, 0.6, 0.5], shape: round}\n"
                    "objects:\n  - {name: duck, mesh: duck_vhacd.urdf, size: 0.08, on: table}\n")
    spec = load_scene(mesh)
    with World(spec) as w:
        assert w.settle()
        i = w.names.index("duck")
        assert w.segments[i].kind == "mesh" and abs(2 * float(max(w.segments[i].half_extents)) - 0.08) < 0.01
        assert w.relations()[i, w.names.index("table"), RELATIONS.index("above")]

