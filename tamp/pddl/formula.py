"""Action preconditions: formulas over the learned predicates, read from a domain's ``:precondition``.

A precondition is built from atoms over the action's parameter and quantified
variables, ``and``, ``or``, ``not``, ``forall`` and ``exists``::

    (:action push :parameters (?o - movable)
      :precondition (forall (?x - movable) (and (not (on ?o ?x)) (not (on ?x ?o)))))

The planner grounds it for each target (``ground``: a quantifier ranges over
the problem's objects of its type, other than those already bound, since a
relation never holds between a segment and itself) and reads it with the
learned predicates' probabilities (``probability``): ``and`` and ``forall``
multiply, ``not`` is ``1 - p``, ``or`` and ``exists`` are the noisy-or
``1 - prod(1 - p)``, as the search already scores a goal (the product of its
literals' probabilities). A derived predicate stands for its body.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Union

from tamp.predicates import GroundAtom

QUANTIFIERS = ("forall", "exists")


@dataclass(frozen=True)
class Atom:
    predicate: str
    args: tuple[str, ...]  # ?variables

    def pddl_str(self) -> str:
        return f"({self.predicate} {' '.join(self.args)})"


@dataclass(frozen=True)
class Not:
    body: "Formula"

    def pddl_str(self) -> str:
        return f"(not {self.body.pddl_str()})"


@dataclass(frozen=True)
class Junction:
    op: str  # "and" | "or"
    parts: tuple["Formula", ...]

    def pddl_str(self) -> str:
        return f"({self.op} {' '.join(p.pddl_str() for p in self.parts)})"


@dataclass(frozen=True)
class Quantified:
    op: str  # "forall" | "exists"
    var: str
    type: str
    body: "Formula"

    def pddl_str(self) -> str:
        return f"({self.op} ({self.var} - {self.type}) {self.body.pddl_str()})"


Formula = Union[Atom, Not, Junction, Quantified]

# A ground formula: a GroundAtom (positive), or (op, parts) with op in and / or / not.
Ground = Union[GroundAtom, tuple]


def requirements(f: Formula) -> set[str]:
    """The PDDL requirements a formula needs beyond ``:strips :typing :negative-preconditions``."""
    if isinstance(f, Atom):
        return set()
    if isinstance(f, Not):
        return requirements(f.body)
    if isinstance(f, Junction):
        out = set().union(*(requirements(p) for p in f.parts))
        return out | ({":disjunctive-preconditions"} if f.op == "or" else set())
    return requirements(f.body) | {":universal-preconditions" if f.op == "forall" else ":existential-preconditions"}


def ground(f: Formula, binding: dict[str, str], objects: Callable[[str], list[str]], derived: dict) -> Ground:
    """``f`` with its variables bound (``binding``: ?var -> object) and its quantifiers expanded over ``objects(type)``;
    ``derived``: the domain's derived predicates (``tamp.pddl.model.Derived``), each replaced by its body."""
    if isinstance(f, Atom):
        args = tuple(binding[v] for v in f.args)  # distinct: the reader refuses (p ?x ?x), quantifiers skip bound objects
        d = derived.get(f.predicate)
        if d is None:
            return GroundAtom(f.predicate, args)
        return ("and", tuple(("not", (GroundAtom(a.predicate, a.args),)) if a.negated else GroundAtom(a.predicate, a.args)
                             for a in d.expand(args)))
    if isinstance(f, Not):
        return ("not", (ground(f.body, binding, objects, derived),))
    if isinstance(f, Junction):
        return (f.op, tuple(ground(p, binding, objects, derived) for p in f.parts))
    taken = set(binding.values())
    parts = tuple(ground(f.body, {**binding, f.var: o}, objects, derived) for o in objects(f.type) if o not in taken)
    return ("and" if f.op == "forall" else "or", parts)


def atoms(g: Ground) -> list[GroundAtom]:
    """The ground atoms a ground formula reads, each once, in first-seen order."""
    out: dict[GroundAtom, None] = {}

    def walk(x: Ground) -> None:
        if isinstance(x, GroundAtom):
            out.setdefault(x, None)
        else:
            for p in x[1]:
                walk(p)

    walk(g)
    return list(out)


def probability(g: Ground, p: dict[GroundAtom, float]) -> float:
    """The probability that ``g`` holds, from its atoms' probabilities ``p`` (independent, as the goal's score takes them)."""
    if isinstance(g, GroundAtom):
        return float(p[g])
    op, parts = g
    if op == "not":
        return 1.0 - probability(parts[0], p)
    out = 1.0
    for part in parts:
        out *= probability(part, p) if op == "and" else 1.0 - probability(part, p)
    return out if op == "and" else 1.0 - out
