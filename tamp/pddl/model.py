"""The PDDL model: frozen value types for domains and problems, each printing itself as PDDL.

A domain declares types (``movable`` and ``fixture``, both ``segment``), the
predicates (the relation vocabulary plus ``movable``) and one action per
skill with one typed object parameter. Effects are learned, so an action
prints its ``:precondition`` (a formula over the learned predicates,
``tamp.pddl.formula``; empty unless written) and an empty ``:effect``, which
keeps the files portable to classical planners' parsers. A problem's initial state is
perceived, never written, so it prints an empty ``(:init)`` unless facts are
given (``tamp ground``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from tamp.pddl.formula import Formula, requirements
from tamp.predicates import GroundAtom

MOVABLE_TYPE, FIXTURE_TYPE, SEGMENT_TYPE = "movable", "fixture", "segment"


class ProblemError(ValueError):
    """A domain or problem file that cannot be used; the message is ``file:line: what``."""


@dataclass(frozen=True)
class Action:
    name: str  # = the skill name
    param: str  # variable name, e.g. ?o
    param_type: str
    line: int = 0
    precondition: Formula | None = None  # where the skill applies, read with the learned predicates; None: anywhere

    def pddl_str(self) -> str:
        pre = self.precondition.pddl_str() if self.precondition is not None else "(and)"
        return f"(:action {self.name}\n    :parameters ({self.param} - {self.param_type})\n    :precondition {pre}\n    :effect (and))"


@dataclass(frozen=True)
class Derived:
    """A predicate defined from others, ``(:derived (on ?a - segment ?b - segment) (and (above ?a ?b) (contact ?a ?b)))``:
    a conjunction of literals over its parameters. A goal literal of it stands for its body."""

    name: str
    params: tuple[tuple[str, str], ...]  # (?var, type)
    body: tuple[tuple[str, tuple[str, ...], bool], ...]  # (predicate, ?vars, negated)
    line: int = field(default=0, compare=False)

    def expand(self, args: tuple[str, ...]) -> list[GroundAtom]:
        """The body's atoms for these arguments."""
        bind = {v: a for (v, _), a in zip(self.params, args)}
        return [GroundAtom(pred, tuple(bind[v] for v in vs), neg) for pred, vs, neg in self.body]

    def pddl_str(self) -> str:
        head = " ".join(f"{v} - {t}" for v, t in self.params)
        parts = [f"({p} {' '.join(vs)})" for p, vs, _ in self.body]
        parts = [f"(not {x})" if neg else x for x, (_, _, neg) in zip(parts, self.body)]
        body = parts[0] if len(parts) == 1 else f"(and {' '.join(parts)})"
        return f"(:derived ({self.name} {head}) {body})"


@dataclass(frozen=True)
class Domain:
    name: str
    path: Path
    types: dict[str, str | None]  # type -> parent
    predicates: dict[str, list[str]]  # name -> parameter types (the derived ones included)
    actions: dict[str, Action]
    checkpoint: str | None = None
    derived: dict[str, Derived] = field(default_factory=dict)

    def is_a(self, t: str, ancestor: str) -> bool:
        seen = set()
        while t is not None and t not in seen:
            if t == ancestor:
                return True
            seen.add(t)
            t = self.types.get(t)
        return ancestor == "object"

    def pddl_str(self) -> str:
        children: dict[str, list[str]] = {}
        for t, parent in self.types.items():
            if parent is not None:
                children.setdefault(parent, []).append(t)
        roots = [t for t, parent in self.types.items() if parent is None and t not in children]
        types = " ".join([f"{' '.join(kids)} - {parent}" for parent, kids in children.items()] + roots)
        preds = "\n    ".join(f"({name} {' '.join(f'?{chr(97 + k)} - {t}' for k, t in enumerate(args))})"
                               for name, args in self.predicates.items())
        derived = "".join(f"{d.pddl_str()}\n  " for d in self.derived.values())
        actions = "\n  ".join(a.pddl_str() for a in self.actions.values())
        head = f"; @checkpoint {self.checkpoint}\n" if self.checkpoint else ""
        extra = sorted(set().union(*(requirements(a.precondition) for a in self.actions.values() if a.precondition is not None)))
        req = " ".join([":strips :typing :negative-preconditions", *extra] + ([":derived-predicates"] if self.derived else []))
        return (f"{head}(define (domain {self.name})\n  (:requirements {req})\n"
                f"  (:types {types})\n  (:predicates\n    {preds})\n  {derived}{actions})\n")


@dataclass(frozen=True)
class Literal:
    atom: GroundAtom
    line: int = 0

    def __str__(self) -> str:
        return self.atom.pddl_str()

    def pddl_str(self) -> str:
        return self.atom.pddl_str()


@dataclass(frozen=True)
class Problem:
    name: str
    path: Path
    domain: Domain
    objects: dict[str, str]  # name -> declared type
    goal: list[Literal] = field(default_factory=list)  # as written (derived predicates included)
    scene: Path | None = None

    @property
    def literals(self) -> list[Literal]:
        """The goal with every derived literal replaced by its body (each part keeps the line it came from), repeats dropped."""
        out: dict[tuple, Literal] = {}
        for lit in self.goal:
            d = self.domain.derived.get(lit.atom.predicate)
            for atom in (d.expand(lit.atom.args) if d is not None else [lit.atom]):
                out.setdefault((atom.predicate, atom.args, atom.negated), Literal(atom, lit.line))
        return list(out.values())

    @property
    def atoms(self) -> list[GroundAtom]:
        """What the planner plans for: the goal's literals, derived ones expanded (``literals``)."""
        return [lit.atom for lit in self.literals]

    def pddl_str(self, init: list[GroundAtom] | None = None, comments: dict[GroundAtom, str] | None = None) -> str:
        """The problem as PDDL; ``init``: facts for ``(:init ...)`` (each with an optional trailing comment)."""
        by_type: dict[str, list[str]] = {}
        for name, t in self.objects.items():
            by_type.setdefault(t, []).append(name)
        objects = " ".join(f"{' '.join(names)} - {t}" for t, names in by_type.items())
        facts = "".join(f"\n    {a.pddl_str()}" + (f"  ; {comments[a]}" if comments and a in comments else "") for a in (init or []))
        goal = " ".join(lit.pddl_str() for lit in self.goal)
        goal = goal if len(self.goal) == 1 else f"(and {goal})"
        scene = f"; @scene {self.scene}\n" if self.scene else ""
        init = f"(:init{facts}\n  )" if facts else "(:init)"  # the closing parenthesis apart from a fact's trailing comment
        return (f"{scene}(define (problem {self.name}) (:domain {self.domain.name})\n  (:objects {objects})\n"
                f"  {init}\n  (:goal {goal}))\n")
