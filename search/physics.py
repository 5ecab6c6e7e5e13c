"""Physics in the loop: the baseline the latent planner is measured against.

``PhysicsRollout`` has the interface of ``tamp.search.cem.LatentRollout``, so
the same subgoal search and the same CEM (same proposals, same samples, same
elites) run on it, but every candidate is *simulated*: the planning copy of
the world is put back into the node's state, the skill's fast executor
carries the candidate out, the world settles, and the subgoal literals are
read from the ground-truth relations. It is privileged (it sees the true
scene) and slow (one physics rollout per candidate, one after the other);
``tamp bench speed`` reports both the time ratio and the success of the two.

A state is a ``World.snapshot()`` array (N, 7); a batch of states is (B, N, 7).
Literal "probabilities" are 1 - eps when the literal holds and eps when not
(or when the skill could not be carried out), so the search's threshold and
log-probability score work unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from tamp.predicates import GroundAtom
from tamp.predicates.grounding import MOVABLE
from tamp.relations import RELATIONS
from tamp.world.sim import SimulationFault, World

EPS = 1e-3


@dataclass
class PhysicsGoal:
    atoms: list[GroundAtom]
    rel: np.ndarray  # (L,) relation index, -1 for a movable literal
    i: np.ndarray  # (L,) first segment (world index)
    j: np.ndarray  # (L,) second segment (world index; -1 for movable)
    negated: np.ndarray  # (L,) bool


class PhysicsRollout:
    """Every candidate simulated in ``world`` (a planning copy of the scene, never the one executed in).

    ``names`` are the segment names in the order the planner indexes them (the
    perceived scene's); they are matched to the world's segments by name.
    """

    def __init__(self, world: World, names: list[str]) -> None:
        self.world = world
        self.names = list(names)
        self.to_world = np.array([world.index(n) for n in self.names])  # planner index -> world index
        self.simulated = 0  # candidates simulated so far

    def capture(self) -> np.ndarray:
        """The world's current state as a batch of one (1, N, 7)."""
        return self.world.snapshot()[None]

    def compile(self, atoms: list[GroundAtom]) -> PhysicsGoal:
        idx = {n: k for k, n in enumerate(self.names)}
        rel, i, j = [], [], []
        for a in atoms:
            for x in a.args:
                if x not in idx:
                    raise KeyError(f"literal {a}: no segment named {x!r} in the scene (segments: {', '.join(self.names)})")
            if a.predicate == MOVABLE:
                rel.append(-1), i.append(self.to_world[idx[a.args[0]]]), j.append(-1)
            elif a.predicate in RELATIONS:
                rel.append(RELATIONS.index(a.predicate)), i.append(self.to_world[idx[a.args[0]]]), j.append(self.to_world[idx[a.args[1]]])
            else:
                raise KeyError(f"literal {a}: predicate {a.predicate!r} is not in {RELATIONS + (MOVABLE,)}")
        return PhysicsGoal(list(atoms), np.array(rel, int), np.array(i, int), np.array(j, int), np.array([a.negated for a in atoms], bool))

    def _truth(self, goal: PhysicsGoal) -> np.ndarray:
        """(L,) probability-like truth of each literal in the world's current state."""
        r = self.world.relations()
        mov = self.world.movable
        val = np.where(goal.rel >= 0, r[goal.i, np.maximum(goal.j, 0), np.maximum(goal.rel, 0)], mov[goal.i])
        val = val.astype(bool) != goal.negated
        return np.where(val, 1.0 - EPS, EPS)

    def probabilities(self, states: np.ndarray, goal: PhysicsGoal) -> torch.Tensor:
        out = []
        for s in states:
            self.world.restore(s)
            out.append(self._truth(goal))
        return torch.tensor(np.array(out), dtype=torch.float32).reshape(len(states), len(goal.atoms))

    def select(self, states: np.ndarray, m: int) -> np.ndarray:
        return states[m:m + 1]

    def rollout(self, state: np.ndarray, pairs, thetas: list[np.ndarray], goal: PhysicsGoal, geometry=None):
        """Simulate every candidate from ``state`` (1, N, 7): next states (M, N, 7), probabilities (M, L)."""
        nxt, probs = [], []
        fail = np.full(len(goal.atoms), EPS)
        for p, (op, t) in enumerate(pairs):
            for theta in thetas[p]:
                self.world.restore(state[0])
                self.simulated += 1
                try:
                    ok = op.skill.execute(self.world, int(self.to_world[t]), theta).ok
                    self.world.settle()
                except SimulationFault:
                    ok = False
                nxt.append(self.world.snapshot())
                probs.append(self._truth(goal) if ok else fail)
        self.world.restore(state[0])
        return np.stack(nxt), torch.tensor(np.array(probs), dtype=torch.float32)
