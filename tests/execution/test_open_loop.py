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

