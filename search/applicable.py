"""Where a skill applies: the domain's action preconditions, read in a search state with the learned predicates.

The planner grounds each action's ``:precondition`` (``tamp.pddl.formula``)
for every segment the action may take (``ground_preconditions``), and CEM
drops, at every state it starts from, the (skill, segment) pairs whose
precondition holds with probability below ``APPLIES`` there: the STRIPS
reading of an operator, with the learned classifiers as the groundings. A
pair without a precondition always applies. Both rollouts read it: the latent
one with the model's probabilities, the physics one with ground truth.
"""

from __future__ import annotations

from tamp.pddl.formula import Ground, atoms, ground, probability

APPLIES = 0.5  # a pair applies where its precondition holds with at least this probability


def ground_preconditions(problem, names: list[str], pairs: list) -> None:
    """Set ``op.applies`` ({segment index: ground formula}) on the operators of ``pairs`` whose action in ``problem``'s
    domain has a precondition. A quantifier ranges over the segments ``names`` whose declared type is its type
    (undeclared segments are of type ``segment``)."""
    domain = problem.domain

    def objects(typ: str) -> list[str]:
        return [n for n in names if domain.is_a(problem.objects.get(n, "segment"), typ)]

    for op, t in pairs:
        action = domain.actions.get(op.skill.name)
        if action is None or action.precondition is None:
            continue
        op.applies = op.applies or {}
        op.applies[t] = ground(action.precondition, {action.param: names[t]}, objects, domain.derived)


def applicable(rollout, state, pairs: list, threshold: float = APPLIES) -> list:
    """The pairs whose precondition (``op.applies``) holds in ``state`` with at least ``threshold``, in their order."""
    formulas: dict[tuple, Ground] = {}
    for op, t in pairs:
        f = op.applies.get(t) if getattr(op, "applies", None) else None
        if f is not None:
            formulas[(op.skill.name, t)] = f
    if not formulas:
        return pairs
    need = atoms(("and", tuple(formulas.values())))
    if not need:
        return pairs
    probs = rollout.probabilities(state, rollout.compile(need))[0]
    p = dict(zip(need, probs.tolist()))
    return [(op, t) for op, t in pairs
            if (op.skill.name, t) not in formulas or probability(formulas[(op.skill.name, t)], p) >= threshold]
