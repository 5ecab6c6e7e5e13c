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


def execute_plan(world, outcome, skills: dict[str, Any], threshold: float = 0.5) -> dict[str, Any]:
    """Run the plan (a ``tamp.planner.PlanOutcome``) with the skills' fast executors; judge the goal by ground truth.

    Ground truth is also read after every step (``true_after_steps``), and ``first_mispredicted`` names the first
    step after which a goal literal the plan believed (above ``threshold``) did not hold: where a failed plan first
    went wrong, and with which skill (None when every belief held)."""
    executed = 0
    failures = []
    after: list[dict[str, bool]] = []
    for s in outcome.result.steps:
        if not world.segments[s.target].movable:  # only possible when the problem leaves fixtures untyped and pruning is off
            executed += 1
            failures.append({"step": executed, "skill": s.skill, "reason": f"target {world.names[s.target]!r} is a fixture"})
            break
        res = skills[s.skill].execute(world, s.target, s.theta)
        world.settle()
        executed += 1
        after.append(true_literals(world, outcome.goal))
        if not res.ok:
            failures.append({"step": executed, "skill": s.skill, "reason": res.reason})
            break
    truth = after[-1] if len(after) == executed > 0 else true_literals(world, outcome.goal)  # nothing moved since the last read
    return {
        "success": bool(outcome.result.solved and not failures and all(truth.values())),
        "true_relations": truth,
        "executed_steps": executed,
        "execution_failures": failures,
        "true_after_steps": after,
        "first_mispredicted": first_mispredicted(world, outcome, after, threshold),
    }


def first_mispredicted(world, outcome, after: list[dict[str, bool]], threshold: float = 0.5) -> dict[str, Any] | None:
    """The first step whose predicted goal literals (``Step.probs`` over ``threshold``) include one that ground truth
    (``after``, per executed step) says is false: the step, its skill and object, and those literals with their
    probabilities; None when every belief held."""
    names = [a.pddl_str() for a in outcome.goal]
    for k, (s, truth) in enumerate(zip(outcome.result.steps, after), 1):
        wrong = {g: round(float(p), 3) for g, p in zip(names, s.probs) if p > threshold and not truth[g]}
        if wrong:
            return {"step": k, "skill": s.skill, "object": world.names[s.target], "literals": wrong}
    return None
