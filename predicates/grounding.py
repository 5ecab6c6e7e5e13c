"""Learned predicates: the decoders as probabilities of ground literals on a latent state.

``LiteralScorer`` compiles a list of literals over named segments once (which
relation of which ordered pair, or which segment's movable flag, negated or
not) and then scores any batch of latent states in one decoder call on just
the pairs the literals mention:

    p(lit | Z) = sigmoid(D_r(z_i, z_j)[rel])        (rel a b)
               = sigmoid(D_m(z_i))                    (movable a)
    p(not lit | Z) = 1 - p(lit | Z)

The goal score of a conjunction is the sum of its literals' log-probabilities
(the log-likelihood that all of them hold); a conjunction counts as satisfied
when every literal's probability exceeds the threshold (0.5 by default).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from tamp.models.common import Latent, LatentModel
from tamp.predicates import GroundAtom

MOVABLE = "movable"


@dataclass
class CompiledGoal:
    atoms: list[GroundAtom]
    pairs: Tensor  # (P, 2) long: distinct ordered pairs the relation literals use
    pair_of: Tensor  # (L,) long: index into pairs (-1 for movable literals)
    rel_of: Tensor  # (L,) long: relation index (-1 for movable literals)
    seg_of: Tensor  # (L,) long: segment of a movable literal (-1 otherwise)
    negated: Tensor  # (L,) bool


class LiteralScorer:
    """Literal probabilities from a model's decoders for one scene's segment names."""

    def __init__(self, model: LatentModel, names: list[str]) -> None:
        self.model = model
        self.names = list(names)
        self.index = {n: i for i, n in enumerate(self.names)}
        self.relations = list(model.config.relations)

    def predicates(self) -> list[str]:
        return self.relations + ([MOVABLE] if self.model.config.movable_head else [])

    def compile(self, atoms: list[GroundAtom]) -> CompiledGoal:
        """Resolve names and predicates once; unknown ones raise KeyError naming them."""
        pairs: dict[tuple[int, int], int] = {}
        pair_of, rel_of, seg_of = [], [], []
        for a in atoms:
            for arg in a.args:
                if arg not in self.index:
                    raise KeyError(f"literal {a}: no segment named {arg!r} in the scene (segments: {', '.join(self.names)})")
            if a.predicate == MOVABLE:
                if not self.model.config.movable_head:
                    raise KeyError(f"literal {a}: model {self.model.config.model!r} has no movable head")
                if len(a.args) != 1:
                    raise KeyError(f"literal {a}: movable takes one argument")
                pair_of.append(-1), rel_of.append(-1), seg_of.append(self.index[a.args[0]])
                continue
            if a.predicate not in self.relations:
                raise KeyError(f"literal {a}: predicate {a.predicate!r} is not in the model's vocabulary {self.relations + [MOVABLE]}")
            if len(a.args) != 2:
                raise KeyError(f"literal {a}: relations take two arguments")
            ij = (self.index[a.args[0]], self.index[a.args[1]])
            pair_of.append(pairs.setdefault(ij, len(pairs)))
            rel_of.append(self.relations.index(a.predicate))
            seg_of.append(-1)
        long = lambda v: torch.tensor(v, dtype=torch.long)  # noqa: E731
        pair_t = torch.tensor(list(pairs), dtype=torch.long).reshape(-1, 2)  # (P, 2)
        return CompiledGoal(list(atoms), pair_t, long(pair_of), long(rel_of), long(seg_of),
                            torch.tensor([a.negated for a in atoms], dtype=torch.bool))

    @torch.no_grad()
    def probabilities(self, latent: Latent, goal: CompiledGoal) -> Tensor:
        """(B, L) probability that each literal holds in each latent state."""
        b = next(iter(latent.values())).shape[0]
        logits = torch.zeros(b, len(goal.atoms))
        rel = goal.rel_of >= 0
        if rel.any():
            pl = self.model.relation_logits(latent, pairs=goal.pairs)  # (B, P, R)
            logits[:, rel] = pl[:, goal.pair_of[rel], goal.rel_of[rel]]  # (B, L_rel)
        if (~rel).any():
            ml = self.model.movable_logits(latent)  # (B, N)
            logits[:, ~rel] = ml[:, goal.seg_of[~rel]]
        p = torch.sigmoid(logits)
        return torch.where(goal.negated, 1.0 - p, p)

    @staticmethod
    def score(probs: Tensor) -> Tensor:
        """(B, L) literal probabilities -> (B,) log-probability that all hold."""
        return probs.clamp_min(1e-6).log().sum(-1)

    @torch.no_grad()
    def all_facts(self, latent: Latent) -> list[tuple[GroundAtom, float]]:
        """Every positive ground atom of the vocabulary with its probability (scene 0 of the batch)."""
        n = len(self.names)
        rel = torch.sigmoid(self.model.relation_logits(latent))[0]  # (N, N, R)
        out = []
        for i in range(n):
            for j in range(n):
                if i == j:
                    continue
                for k, r in enumerate(self.relations):
                    out.append((GroundAtom(r, (self.names[i], self.names[j])), float(rel[i, j, k])))
        ml = self.model.movable_logits(latent)
        if ml is not None:
            pm = torch.sigmoid(ml)[0]
            out += [(GroundAtom(MOVABLE, (self.names[i],)), float(pm[i])) for i in range(n)]
        return out

    @torch.no_grad()
    def movable_probability(self, latent: Latent) -> Tensor | None:
        ml = self.model.movable_logits(latent)
        return None if ml is None else torch.sigmoid(ml)[0]
