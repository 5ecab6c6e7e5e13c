"""Tests of `tamp.pddl.reader` (tamp/pddl/reader.py)."""

from __future__ import annotations

import re

import pytest

from conftest import REPO_ROOT
from tamp.pddl import ProblemError, read_domain, read_problem

DOMAIN = """; test domain
; @checkpoint some-model
(define (domain toy)
  (:requirements :strips :typing :negative-preconditions)
  (:types movable fixture - segment)
  (:predicates (left ?a - segment ?b - segment) (above ?a - segment ?b - segment) (movable ?a - segment))
  (:action push :parameters (?o - movable)))
"""


def write_problem(tmp_path, goal, objects="a b - movable t - fixture", domain=DOMAIN, name="p"):
    (tmp_path / "domain.pddl").write_text(domain)
    (tmp_path / "problems").mkdir(exist_ok=True)
    p = tmp_path / "problems" / f"{name}.pddl"
    p.write_text(f"; @scene ../scene.yaml\n(define (problem {name}) (:domain toy)\n  (:objects {objects})\n  (:goal {goal}))\n")
    return p


def test_read_problem_bare_and_conjunctive_goals(tmp_path):
    p = write_problem(tmp_path, "(left a b)")
    prob = read_problem(p)
    assert [str(lit) for lit in prob.goal] == ["(left a b)"] and prob.goal[0].line == 4
    assert prob.domain.checkpoint == "some-model" and prob.scene == (tmp_path / "scene.yaml").resolve()
    assert prob.objects == {"a": "movable", "b": "movable", "t": "fixture"}
    p = write_problem(tmp_path, "(and (left a b)\n   (not (above b t)))")
    prob = read_problem(p)
    assert [(str(lit), lit.line) for lit in prob.goal] == [("(left a b)", 4), ("(not (above b t))", 5)]


@pytest.mark.parametrize(
    "goal, objects, needle",
    [
        ("(lefty a b)", None, ":4: unknown predicate 'lefty'"),
        ("(and (left a b)\n (left a zz))", None, ":5: unknown object 'zz'"),
        ("(left a)", None, ":4: predicate 'left' takes 2 argument(s), got 1"),
        ("(and (left a b)\n (not (left a b)))", None, ":5: contradictory goal"),
        ("(or (left a b) (left b a))", None, "'or' is not supported"),
        ("(left a b", None, "never closed"),
        ("(left a b)", "a b - movable t - gadget", "unknown type 'gadget'"),
    ],
)
def test_problem_errors_name_file_and_line(tmp_path, goal, objects, needle):
    p = write_problem(tmp_path, goal, **({"objects": objects} if objects else {}))
    with pytest.raises(ProblemError) as e:
        read_problem(p)
    assert str(e.value).startswith(str(p)) and needle in str(e.value)


@pytest.mark.parametrize(
    "change, needle",
    [
        (("(:action push", "(:action shove"), ":7: action 'shove' is not a registered skill"),
        (("(?o - movable)", "(?o - movable ?p - movable)"), "exactly one object parameter"),
        (("(:predicates (left", "(:predicates (left (x)"), ":6: syntax error at '('"),
        (("movable fixture - segment", "thing - segment"), "domain must declare type 'movable'"),
        (("(?o - movable)", "(?o - gadget)"), "action 'push': unknown type 'gadget'"),
        (("(define (domain toy)", "(define (domian toy)"), ":3: expected (domain NAME) after define"),
    ],
)
def test_domain_errors_name_file_and_line(tmp_path, change, needle):
    from tamp.pddl import check_skills

    (tmp_path / "domain.pddl").write_text(DOMAIN.replace(*change))
    with pytest.raises(ProblemError) as e:
        check_skills(read_domain(tmp_path / "domain.pddl"))  # reading, then the skill check (a step apart)
    assert str(e.value).startswith(str(tmp_path / "domain.pddl")) and needle in str(e.value), str(e.value)


def test_shipped_domains_and_problems_parse():

    root = REPO_ROOT / "domains"
    for d in ("table", "shelf"):
        probs = sorted((root / d / "problems").glob("*.pddl"))
        assert len(probs) >= 6
        sizes = set()
        for p in probs:
            prob = read_problem(p)
            assert prob.scene is not None and prob.scene.exists(), p
            sizes.add(len(prob.goal))
        assert {1, 2, 3} <= sizes
        assert any(lit.atom.negated for p in probs for lit in read_problem(p).goal)



def test_a_derived_predicate_stands_for_its_body_in_goals(tmp_path):
    from tamp.pddl import read_problem

    prob = read_problem(REPO_ROOT / "domains" / "table" / "problems" / "stack.pddl")
    assert [str(g) for g in prob.goal] == ["(on block_0 block_2)"]  # as written
    assert [a.pddl_str() for a in prob.atoms] == ["(above block_0 block_2)", "(contact block_0 block_2)"]  # as planned
    assert all(lit.line == prob.goal[0].line for lit in prob.literals)


@pytest.mark.parametrize("goal, needle", [
    ("(not (on a b))", "a negated derived predicate is a disjunction"),
    ("(and (on a b) (not (contact a b)))", "contradictory goal"),
])
def test_derived_goals_that_are_no_conjunction_are_refused(tmp_path, goal, needle):
    from tamp.pddl import ProblemError, read_problem

    (tmp_path / "domain.pddl").write_text((REPO_ROOT / "domains" / "table" / "domain.pddl").read_text())
    (tmp_path / "p.pddl").write_text(f"(define (problem p) (:domain table) (:objects a b - movable) (:goal {goal}))")
    with pytest.raises(ProblemError, match=needle):
        read_problem(tmp_path / "p.pddl")


@pytest.mark.parametrize("rule, needle", [
    ("(:derived (on ?a - segment) (or (above ?a ?a)))", "conjunction of literals"),
    ("(:derived (on ?a - segment ?b - segment) (and (above ?a ?c)))", "must use 2 of its parameters"),
    ("(:derived (on ?a - segment ?b - segment) (and (atop ?a ?b)))", "unknown predicate 'atop'"),
])
def test_bad_derived_rules_name_the_line(tmp_path, rule, needle):
    from tamp.pddl import ProblemError, read_domain

    text = (REPO_ROOT / "domains" / "table" / "domain.pddl").read_text()
    text = text.replace("  (:derived (on ?a - segment ?b - segment) (and (above ?a ?b) (contact ?a ?b)))", "  " + rule)
    (tmp_path / "domain.pddl").write_text(text.replace("    (on ?a - segment ?b - segment))\n", "    )\n"))
    with pytest.raises(ProblemError, match=r"domain.pddl:\d+: .*" + re.escape(needle)):
        read_domain(tmp_path / "domain.pddl")


def test_every_shipped_file_parses_with_the_pddl_library_and_fast_downwards_translator(tmp_path):
    import subprocess
    import sys

    from pddl import parse_domain, parse_problem

    for domain in sorted((REPO_ROOT / "domains").glob("*/domain.pddl")):
        parse_domain(domain)
        for problem in sorted((domain.parent / "problems").glob("*.pddl")):
            parse_problem(problem)
            r = subprocess.run([sys.executable, "-m", "fast_downward.translate", str(domain), str(problem), "--sas-file",
                                str(tmp_path / "out.sas")], capture_output=True, text=True, timeout=120, cwd=tmp_path)
            assert r.returncode == 0 and "Done!" in r.stdout, (problem, r.stdout[-500:], r.stderr[-500:])


def test_a_problem_with_no_domain_file_near_it_uses_the_shipped_domain_it_names(tmp_path):
    prob = tmp_path / "mine.pddl"
    prob.write_text("(define (problem mine) (:domain table)\n (:objects a b - movable)\n (:goal (on a b)))\n")
    p = read_problem(prob)
    assert p.domain.path.resolve() == (REPO_ROOT / "domains" / "table" / "domain.pddl").resolve()
    prob.write_text("(define (problem mine) (:domain kitchen)\n (:objects a b - movable)\n (:goal (on a b)))\n")
    with pytest.raises(ProblemError, match=r"mine\.pddl:1: no domain\.pddl .* no shipped domain 'kitchen' \(shipped: shelf, table\); pass --domain-file"):
        read_problem(prob)
