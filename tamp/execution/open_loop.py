"""Open loop: the plan's steps by the skills' fast executors (a floating gripper), judged by ground truth."""

from __future__ import annotations

from typing import Any

from tamp.predicates import GroundAtom
from tamp.predicates.grounding import MOVABLE
from tamp.relations import RELATIONS


def true_literals(world, goal: list[GroundAtom]) -> dict[str, bool]:
    """Ground truth of each goal literal in the simulator's current state."""
    rel = world.relations()
    idx = {n: i for i, n in enumerate(world.names)}
    out = {}
    for a in goal:
        if a.predicate == MOVABLE:
            v = bool(world.movable[idx[a.args[0]]])
        else:
            v = bool(rel[idx[a.args[0]], idx[a.args[1]], RELATIONS.index(a.predicate)])
        out[a.pddl_str()] = v != a.negated
    return out


def execute_plan(world, outcome, skills: dict[str, Any]) -> dict[str, Any]:
    """Run the plan (a ``tamp.planner.PlanOutcome``) with the skills' fast executors; judge the goal by ground truth."""
    executed = 0
    failures = []
    for s in outcome.result.steps:
        if not world.segments[s.target].movable:  # only possible when the problem leaves fixtures untyped and pruning is off
            executed += 1
            failures.append({"step": executed, "skill": s.skill, "reason": f"target {world.names[s.target]!r} is a fixture"})
            break
        res = skills[s.skill].execute(world, s.target, s.theta)
        world.settle()
        executed += 1
        if not res.ok:
            failures.append({"step": executed, "skill": s.skill, "reason": res.reason})
            break
    truth = true_literals(world, outcome.goal)
    return {
        "success": bool(outcome.result.solved and not failures and all(truth.values())),
        "true_relations": truth,
        "executed_steps": executed,
        "execution_failures": failures,
    }
