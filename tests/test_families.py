"""Tests of `tamp.families` (tamp/families.py): each family's instances are valid problems whose witness plan, of the
stated length, reaches the goal with the fast executors, judged by ground truth."""

import json

import numpy as np
import pytest

from tamp.families import FamilyError, make, write
from tamp.pddl import read_problem
from tamp.relations import RELATIONS
from tamp.scenefile import load_scene
from tamp.skills.registry import get_skill
from tamp.world.sim import World

from conftest import REPO_ROOT


def _holds(world, literal: str) -> bool:
    neg = literal.startswith("(not ")
    pred, *args = literal.replace("(not ", "").strip("()").split()
    rel = world.relations()
    value = bool(rel[world.names.index(args[0]), world.names.index(args[1]), RELATIONS.index(pred)])
    return value != neg


def _carry_out(goal, witness, scene_file):
    world = World(load_scene(scene_file))
    try:
        world.settle()
        before = [_holds(world, g) for g in goal]
        for step in witness:
            out = get_skill(step["skill"]).execute(world, world.names.index(step["object"]), np.asarray(step["params"], float))
            assert out.ok, (step, out)
            world.settle()
        return before, [_holds(world, g) for g in goal]
    finally:
        world.close()


@pytest.mark.parametrize("family, domain, objects, seed", [
    ("tower", "table", 3, 0), ("tower", "table", 5, 1), ("lineup", "table", 4, 0), ("sort", "shelf", 3, 0),
    ("swap", "shelf", 4, 0), ("swap", "shelf", 8, 3), ("reverse", "table", 2, 0), ("reverse", "table", 7, 2), ("arrange", "table", 4, 0),
    ("arrange", "shelf", 3, 1),
])
def test_witness_of_the_stated_length_reaches_the_goal(tmp_path, family, domain, objects, seed):
    inst = make(family, domain, objects, seed, steps=3)
    index = write([inst], tmp_path, REPO_ROOT / "domains" / domain / "domain.pddl")
    entry = json.loads(index.read_text())["instances"][0]
    assert entry["min_steps"] == len(inst.witness) and entry["exact"] == (family != "arrange")
    problem = read_problem(tmp_path / entry["problem"])
    assert [str(lit) for lit in problem.goal] == inst.goal
    goal = [a.pddl_str() for a in problem.atoms]  # derived literals (on) as the relations they stand for
    assert (f"minimal plan {inst.min_steps} step" if inst.exact else f"made by {inst.min_steps} random steps") in (tmp_path / entry["problem"]).read_text()
    before, after = _carry_out(goal, inst.witness, tmp_path / entry["scene"])
    assert not all(before), "the goal holds before any step"
    assert all(after), [g for g, ok in zip(goal, after) if not ok]


def test_the_same_seed_gives_the_same_instance_and_another_seed_another():
    a, b, c = make("tower", "table", 4, 3), make("tower", "table", 4, 3), make("tower", "table", 4, 4)
    assert a.scene == b.scene and a.witness == b.witness and a.scene != c.scene


@pytest.mark.parametrize("family, domain, objects, needle", [
    ("tower", "table", 1, "a tower takes 2 to 6 objects"),
    ("sort", "table", 3, "family 'sort' is a shelf family, not table"),
    ("swap", "shelf", 9, "a swap takes 2 to 8 objects"),
    ("pyramid", "table", 3, "unknown family 'pyramid'"),
])
def test_impossible_requests_are_refused(family, domain, objects, needle):
    with pytest.raises(FamilyError, match=needle):
        make(family, domain, objects, 0)


def test_the_panda_can_pick_a_block_from_every_spot_of_the_shelf_families():
    """The sort and swap families stand objects only where the arm's hand fits through the open side: a block on
    the lower board (under the top board, so grasped from the front) at every spot can be picked up and set on the
    top board (IK and paths). 4 cm further out, the hand closing across the block meets a side panel."""
    from tamp.families import SHELF_SPOTS, _block, _board_point, _release, _shelf_scene
    from tamp.motion.action_filter import ArmActionFilter
    from tamp.scenefile import spec_from_document

    pick = get_skill("pick_place")

    def can_pick(offset: float) -> bool:
        scene = _shelf_scene(0, [_block("block_0", 0.06, on="shelf_board_0", offset=[0.0, offset])])
        world = World(spec_from_document(scene))
        arm = ArmActionFilter(seed=0)
        try:
            x, y, top = _board_point(scene, 1, 0.0)
            return arm(world, pick, world.names.index("block_0"), np.asarray(_release(x, y, top, 0.06), float))
        finally:
            arm.close()
            world.close()

    assert [can_pick(s) for s in SHELF_SPOTS] == [True] * len(SHELF_SPOTS)
    assert not can_pick(max(SHELF_SPOTS) + 0.04) and not can_pick(min(SHELF_SPOTS) - 0.04)
