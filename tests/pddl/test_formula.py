"""Tests of `tamp.pddl.formula` (tamp/pddl/formula.py) and of reading preconditions (tamp/pddl/reader.py)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tamp.pddl import ProblemError, read_domain
from tamp.pddl.formula import atoms, ground, probability
from tamp.predicates import GroundAtom

DOMAIN = """(define (domain toy)
  (:requirements :strips :typing :negative-preconditions :universal-preconditions :derived-predicates)
  (:types movable fixture - segment)
  (:predicates (above ?a - segment ?b - segment) (contact ?a - segment ?b - segment) (movable ?a - segment))
  (:derived (on ?a - segment ?b - segment) (and (above ?a ?b) (contact ?a ?b)))
  (:action push :parameters (?o - movable)
    :precondition PRE
    :effect (and)))
"""
OBJECTS = {"movable": ["a", "b", "c"], "fixture": ["t"], "segment": ["a", "b", "c", "t"]}


def _action(tmp_path, pre: str):
    (tmp_path / "domain.pddl").write_text(DOMAIN.replace("PRE", pre))
    return read_domain(tmp_path / "domain.pddl")


def _grounded(tmp_path, pre: str, target: str = "a"):
    dom = _action(tmp_path, pre)
    act = dom.actions["push"]
    return ground(act.precondition, {act.param: target}, OBJECTS.__getitem__, dom.derived)


def test_a_quantifier_ranges_over_its_type_without_the_bound_objects_and_a_derived_predicate_is_its_body(tmp_path):
    g = _grounded(tmp_path, "(forall (?x - movable) (not (on ?o ?x)))")
    assert atoms(g) == [GroundAtom("above", ("a", "b")), GroundAtom("contact", ("a", "b")),
                        GroundAtom("above", ("a", "c")), GroundAtom("contact", ("a", "c"))]  # never (on a a)
    p = {GroundAtom("above", ("a", "b")): 0.9, GroundAtom("contact", ("a", "b")): 0.5,
         GroundAtom("above", ("a", "c")): 0.1, GroundAtom("contact", ("a", "c")): 0.2}
    assert probability(g, p) == pytest.approx((1 - 0.9 * 0.5) * (1 - 0.1 * 0.2))


@pytest.mark.parametrize("pre, expected", [
    ("(exists (?x - movable) (above ?x ?o))", 1 - (1 - 0.7) * (1 - 0.4)),  # noisy-or over b, c
    ("(or (above b_is_not_here ?o) (movable ?o))", None),
    ("(and (movable ?o) (not (above ?o ?o)))", None),
    ("(and)", "none"),
    ("(movable ?o)", 0.8),
    ("(not (movable ?o))", 0.2),
    ("(or (movable ?o) (exists (?x - fixture) (above ?o ?x)))", 1 - 0.2 * (1 - 0.3)),
])
def test_the_probability_a_precondition_holds(tmp_path, pre, expected):
    p = {GroundAtom("above", ("b", "a")): 0.7, GroundAtom("above", ("c", "a")): 0.4, GroundAtom("movable", ("a",)): 0.8,
         GroundAtom("above", ("a", "t")): 0.3}
    if expected is None:
        with pytest.raises(ProblemError):
            _action(tmp_path, pre)
        return
    if expected == "none":
        assert _action(tmp_path, pre).actions["push"].precondition is None  # (and): anywhere
        return
    assert probability(_grounded(tmp_path, pre), p) == pytest.approx(expected)


@pytest.mark.parametrize("pre, needle", [
    ("(above ?o ?y)", "'?y' in (above ?o ?y) is not the action's parameter or a quantified variable"),
    ("(imply (movable ?o) (movable ?o))", "'imply' is not supported in a precondition"),
    ("(heavy ?o)", "unknown predicate 'heavy'"),
    ("(above ?o)", "(above ...) takes 2 argument(s)"),
    ("(forall (?o - movable) (movable ?o))", "forall: '?o' - 'movable' needs a new ?variable"),
    ("(forall (?x - gadget) (movable ?x))", "forall: '?x' - 'gadget' needs a new ?variable of a domain type"),
    ("(not)", "(not ...) takes one formula"),
    ("(not (and))", "(not (and)) is never true"),
])
def test_precondition_errors_name_the_file_the_line_and_the_action(tmp_path, pre, needle):
    with pytest.raises(ProblemError) as e:
        _action(tmp_path, pre)
    assert str(e.value).startswith(f"{tmp_path / 'domain.pddl'}:7: action 'push': precondition: ") and needle in str(e.value), str(e.value)


def test_a_precondition_prints_back_as_it_reads_with_the_requirements_it_needs(tmp_path):
    dom = _action(tmp_path, "(and (forall (?x - movable) (not (on ?o ?x))) (or (movable ?o) (exists (?y - fixture) (above ?o ?y))))")
    text = dom.pddl_str()
    for req in (":universal-preconditions", ":existential-preconditions", ":disjunctive-preconditions", ":derived-predicates"):
        assert req in text
    (tmp_path / "again.pddl").write_text(text)
    assert read_domain(tmp_path / "again.pddl").actions["push"].precondition == dom.actions["push"].precondition



@st.composite
def ground_formulas(draw, depth: int = 3):
    """A ground formula (``tamp.pddl.formula.Ground``) over the atoms (p x0) .. (p x3)."""
    if depth == 0 or draw(st.booleans()):
        return GroundAtom("p", (f"x{draw(st.integers(0, 3))}",))
    op = draw(st.sampled_from(["and", "or", "not"]))
    if op == "not":
        return ("not", (draw(ground_formulas(depth - 1)),))
    return (op, tuple(draw(st.lists(ground_formulas(depth - 1), max_size=3))))


def _truth(g, world: dict) -> bool:
    if isinstance(g, GroundAtom):
        return world[g]
    op, parts = g
    if op == "not":
        return not _truth(parts[0], world)
    return all(_truth(x, world) for x in parts) if op == "and" else any(_truth(x, world) for x in parts)


def _negated(g):
    """``(not g)`` pushed down to the atoms by De Morgan's laws."""
    if isinstance(g, GroundAtom):
        return ("not", (g,))
    op, parts = g
    return parts[0] if op == "not" else ("or" if op == "and" else "and", tuple(_negated(x) for x in parts))


ATOMS = [GroundAtom("p", (f"x{k}",)) for k in range(4)]


@settings(max_examples=200, deadline=None)
@given(ground_formulas(), st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4), st.lists(st.booleans(), min_size=4, max_size=4))
def test_precondition_probabilities_are_probabilities_obey_de_morgan_and_are_logic_on_certain_atoms(g, ps, bits):
    p = dict(zip(ATOMS, ps))
    v = probability(g, p)
    assert -1e-9 <= v <= 1 + 1e-9
    assert probability(_negated(g), p) == pytest.approx(1.0 - v, abs=1e-9)  # (not (and a b)) = (or (not a) (not b))
    world = dict(zip(ATOMS, bits))
    assert probability(g, {a: float(b) for a, b in world.items()}) == float(_truth(g, world))
