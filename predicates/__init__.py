"""Predicates: relation literals over scene segments, printable as PDDL.

This package holds the symbolic side of the learned predicates. Ground-truth
relation tensors (``tamp.relations``) and, in the planner, the learned
decoders' probabilities become :class:`GroundAtom` values here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tamp.relations import RELATIONS


@dataclass(frozen=True, order=True)
class GroundAtom:
    """A relation applied to named segments, e.g. ``(above block_0 table)``; ``negated`` for ``(not ...)``."""

    predicate: str
    args: tuple[str, ...]
    negated: bool = False

    def pddl_str(self) -> str:
        core = f"({self.predicate} {' '.join(self.args)})"
        return f"(not {core})" if self.negated else core

    def __str__(self) -> str:
        return self.pddl_str()


def atoms_from_relations(relations: np.ndarray, names: list[str], movable: np.ndarray | None = None) -> list[GroundAtom]:
    """True atoms of a relation tensor (N, N, R), plus ``(movable x)`` atoms when given (N,)."""
    i, j, k = np.nonzero(np.asarray(relations, dtype=bool))
    atoms = [GroundAtom(RELATIONS[kk], (names[ii], names[jj])) for ii, jj, kk in zip(i, j, k)]
    if movable is not None:
        atoms += [GroundAtom("movable", (names[n],)) for n in np.nonzero(movable)[0]]
    return atoms
