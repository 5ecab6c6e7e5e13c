"""Tests of `tamp.pddl.reader` (tamp/pddl/reader.py)."""

from __future__ import annotations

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

