"""Tests of `tamp.pddl.model` (tamp/pddl/model.py)."""

from __future__ import annotations

from conftest import REPO_ROOT
from tamp.pddl import read_domain, read_problem


def test_domains_and_problems_print_as_pddl_that_reads_back_and_parses_elsewhere(tmp_path):
    """The writer's PDDL reads back to the same model, and the pddl library (a second, independent parser) reads it too."""

    from pddl.parser.domain import DomainParser
    from pddl.parser.problem import ProblemParser

    root = REPO_ROOT / "domains"
    for d in ("table", "shelf"):
        dom = read_domain(root / d / "domain.pddl")
        (tmp_path / d / "problems").mkdir(parents=True)
        (tmp_path / d / "domain.pddl").write_text(dom.pddl_str())
        again = read_domain(tmp_path / d / "domain.pddl")
        assert (again.name, again.types, again.predicates, again.checkpoint) == (dom.name, dom.types, dom.predicates, dom.checkpoint)
        assert again.derived == dom.derived and "on" in dom.derived
        assert {a.name: (a.param, a.param_type) for a in again.actions.values()} == {a.name: (a.param, a.param_type) for a in dom.actions.values()}
        DomainParser()(dom.pddl_str())
        for p in sorted((root / d / "problems").glob("*.pddl")):
            prob = read_problem(p)
            out = tmp_path / d / "problems" / p.name
            out.write_text(prob.pddl_str(init=[lit.atom for lit in prob.literals if not lit.atom.negated][:1]))  # derived ones never in :init
            back = read_problem(out)
            assert (back.name, back.objects, [str(g) for g in back.goal], back.scene) == (prob.name, prob.objects, [str(g) for g in prob.goal], prob.scene)
            ProblemParser()(prob.pddl_str())

