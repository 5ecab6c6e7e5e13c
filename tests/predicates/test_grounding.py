"""Tests of `tamp.predicates.grounding` (predicates/grounding.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from support.planning import LineModel, atom, line_scene
from support.relations import boxes
from tamp.predicates import GroundAtom
from tamp.predicates.grounding import LiteralScorer
from tamp.relations import compute_relations


def test_atoms_print_as_pddl():
    from tamp.predicates import GroundAtom, atoms_from_relations

    b = boxes(((0.0, 0, 0.05), (0.05, 0.05, 0.1)), ((0.2, 0, 0.05), (0.05, 0.05, 0.1)))
    r = compute_relations(b, np.zeros((2, 2), bool))
    atoms = atoms_from_relations(r, ["mug", "box"], movable=np.array([True, False]))
    assert sorted(a.pddl_str() for a in atoms) == ["(left mug box)", "(movable mug)", "(right box mug)"]
    assert GroundAtom("contact", ("mug", "box"), negated=True).pddl_str() == "(not (contact mug box))"


def test_grounding_probabilities_and_negation():
    per, _ = line_scene([0.0, -0.5, 0.5])
    model = LineModel()
    g = LiteralScorer(model, per.names)
    lat = model.encode(torch.from_numpy(per.network_points())[None], None, None)
    goal = g.compile([atom("left", "s1", "s2"), atom("left", "s1", "s2", neg=True), GroundAtom("movable", ("wall",)), GroundAtom("movable", ("s1",))])
    p = g.probabilities(lat, goal)[0].numpy()
    assert p[0] > 0.99 and p[1] < 0.01 and p[2] < 0.01 and p[3] > 0.99
    with pytest.raises(KeyError, match="no segment named 'nope'"):
        g.compile([atom("left", "s1", "nope")])
    facts = dict((a.pddl_str(), v) for a, v in g.all_facts(lat))
    assert facts["(left s1 s2)"] > 0.99 and facts["(right s2 s1)"] > 0.99 and facts["(left s2 s1)"] < 0.01

