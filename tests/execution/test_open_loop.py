"""Tests of `tamp.execution.open_loop` (tamp/execution/open_loop.py)."""

import numpy as np

from support.bench import seeded_scene


def test_executing_a_step_on_a_fixture_fails_cleanly():
    from types import SimpleNamespace

    from tamp.execution import execute_plan
    from tamp.predicates import GroundAtom
    from tamp.search.graph import Step
    from tamp.skills.registry import get_skill
    from tamp.world.sim import World

    rec, spec = seeded_scene()
    world = World(spec)
    try:
        fixture = int(np.nonzero(~world.movable)[0][0])
        pick = get_skill("pick_place")
        lo, hi = pick.bounds()
        step = Step("pick_place", fixture, (lo + hi) / 2, np.ones(1))
        out = SimpleNamespace(result=SimpleNamespace(steps=[step], solved=True), goal=[GroundAtom("movable", (world.names[fixture],))])
        before = world.snapshot()
        res = execute_plan(world, out, {"pick_place": pick})
        assert res["success"] is False and "is a fixture" in res["execution_failures"][0]["reason"]
        np.testing.assert_allclose(world.snapshot(), before, atol=1e-6)  # nothing was moved
    finally:
        world.close()


def test_the_first_step_after_which_a_belief_did_not_hold_is_named():
    from types import SimpleNamespace

    from tamp.execution.open_loop import first_mispredicted
    from tamp.predicates import GroundAtom

    goal = [GroundAtom("left", ("a", "b")), GroundAtom("above", ("a", "t")), GroundAtom("left", ("b", "c"))]
    names = [g.pddl_str() for g in goal]
    steps = [SimpleNamespace(skill="push", target=0, probs=np.array([0.9, 0.2, 0.1])),
             SimpleNamespace(skill="pick_place", target=1, probs=np.array([0.9, 0.95, 0.4]))]
    world = SimpleNamespace(names=["a", "b", "c", "t"])
    out = SimpleNamespace(goal=goal, result=SimpleNamespace(steps=steps))
    held = [dict(zip(names, v)) for v in ([True, False, False], [True, True, False])]
    assert first_mispredicted(world, out, held) is None  # the false ones were not believed (0.2, 0.1, 0.4)
    broke = [dict(zip(names, v)) for v in ([True, False, False], [True, False, True])]
    assert first_mispredicted(world, out, broke) == {"step": 2, "skill": "pick_place", "object": "b",
                                                      "literals": {names[1]: 0.95}}
    assert first_mispredicted(world, out, broke, threshold=0.96) is None


def test_executing_records_ground_truth_after_every_step():
    from types import SimpleNamespace

    from tamp.execution import execute_plan
    from tamp.predicates import GroundAtom
    from tamp.search.graph import Step
    from tamp.skills.registry import get_skill
    from tamp.world.sim import World

    rec, spec = seeded_scene()
    world = World(spec)
    try:
        block = int(np.nonzero(world.movable)[0][0])
        fixture = int(np.nonzero(~world.movable)[0][0])
        pick = get_skill("pick_place")
        theta = pick.sample(world, block, np.random.default_rng(0))
        goal = [GroundAtom("movable", (world.names[block],)), GroundAtom("movable", (world.names[fixture],))]
        step = Step("pick_place", block, theta, np.array([0.99, 0.8]))  # believes the fixture movable: wrong
        out = SimpleNamespace(result=SimpleNamespace(steps=[step, step], solved=True), goal=goal)
        res = execute_plan(world, out, {"pick_place": pick})
        assert len(res["true_after_steps"]) == res["executed_steps"] == 2
        assert res["true_after_steps"][0] == {goal[0].pddl_str(): True, goal[1].pddl_str(): False}
        assert res["first_mispredicted"] == {"step": 1, "skill": "pick_place", "object": world.names[block],
                                             "literals": {goal[1].pddl_str(): 0.8}}
    finally:
        world.close()
