"""Tests of `tamp.search.applicable` (search/applicable.py): action preconditions read in a search state."""

from __future__ import annotations

import numpy as np

from conftest import REPO_ROOT


def test_the_shipped_push_applies_to_no_block_of_a_stack_and_pick_and_place_to_every_block():
    """The shipped domains' push precondition (one object, never one of a stack), read with the shipped table model
    on the tower of ``reverse3_s0`` (block_2 on block_1 on block_0) and after the top block is set down apart."""
    from tamp.pddl import read_problem
    from tamp.perception.observation import perceive
    from tamp.planner import Planner, _pairs, planning_geometry
    from tamp.predicates.grounding import LiteralScorer
    from tamp.scenefile import load_scene
    from tamp.search.applicable import applicable, ground_preconditions
    from tamp.search.cem import LatentRollout, operators
    from tamp.training.checkpoint import load_checkpoint
    from tamp.world.sim import World

    problem = read_problem(REPO_ROOT / "domains" / "table" / "problems" / "reverse3_s0.pddl")
    planner = Planner(load_checkpoint("erdt-table")[0])
    with World(load_scene(problem.scene)) as world:
        per = perceive(world)
        names = per.names
        grounding = LiteralScorer(planner.model, names)
        state = planner.encode(per)
        ops = operators(planner.model, {a: planner.skills[a] for a in problem.domain.actions})
        pairs, _, _ = _pairs(problem, names, ops, None)
        ground_preconditions(problem, names, pairs)
        rollout = LatentRollout(planner.model, grounding, per.frame())
        tower = {names.index(f"block_{k}") for k in range(3)}
        kept = {(op.skill.name, t) for op, t in applicable(rollout, state, pairs)}
        assert kept == {("pick_place", t) for t in tower}
        # the top block set down on the table, 25 cm aside: it may be pushed; the remaining pair of the stack may not
        top = names.index("block_2")
        geometry = planning_geometry(per, grounding.movable_probability(state))
        c = geometry.centre(top)
        z = geometry.hi[names.index("table")][2] + (geometry.hi[top][2] - geometry.lo[top][2]) / 2 + 0.005
        theta = np.array([c[0], c[1] + 0.25, z, 0.0])
        place = next(op for op, t in pairs if op.skill.name == "pick_place")
        theta = place.skill.repair(geometry, top, theta[None])[0]
        nxt, probs = rollout.rollout(state, [(place, top)], [theta[None]], rollout.compile([]), geometry=geometry)
        after = {(op.skill.name, t) for op, t in applicable(rollout, rollout.select(nxt, 0), pairs)}
        assert ("push", top) in after and not ({("push", t) for t in tower - {top}} & after)


def test_no_preconditions_on_the_command_line_and_in_the_benchmark_turns_them_off():
    import argparse

    from tamp.bench.long import PLAN_SETTINGS, SWITCHES
    from tamp.cli.common import add_search_arguments, plan_config

    p = argparse.ArgumentParser()
    add_search_arguments(p)
    assert plan_config(p.parse_args([])).preconditions and not plan_config(p.parse_args(["--no-preconditions"])).preconditions
    assert "preconditions" in PLAN_SETTINGS and "preconditions" in SWITCHES  # long_reduced.py --no-preconditions
