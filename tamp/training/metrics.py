"""F1 scores the way the paper's tables report them.

prediction: relations after each action, decoded from the dynamics' rollout of
the encoded pre-action observation, against the post-action ground truth.
detection: relations decoded from the encoded observation itself, at every
observed step. env: the movable head, positive class = environment (fixed)
segment. The headline numbers pool every (pair, relation) decision (micro F1);
``*_macro`` averages the per-relation F1s. Threshold 0.5.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import Tensor


def f1(tp: int, fp: int, fn: int) -> float:
    """F1; 1.0 when there is nothing to find and nothing was claimed."""
    denom = 2 * tp + fp + fn
    return 1.0 if denom == 0 else 2 * tp / denom


@dataclass
class F1Accumulator:
    """Counts per relation (R,) for one kind of score, summed over batches."""

    relations: tuple[str, ...]
    tp: Tensor = field(init=False)
    fp: Tensor = field(init=False)
    fn: Tensor = field(init=False)
    decisions: Tensor = field(init=False)  # (R,) every decision counted, true negatives included

    def __post_init__(self) -> None:
        r = len(self.relations)
        self.tp, self.fp, self.fn, self.decisions = (torch.zeros(r, dtype=torch.long) for _ in range(4))

    def add(self, logits: Tensor, truth: Tensor, pair_valid: Tensor) -> None:
        # logits, truth (..., N, N, R); pair_valid (..., N, N), or (..., N, N, R) to choose decisions one by one
        if pair_valid.dim() == truth.dim():
            pred, tru = (logits > 0) & pair_valid, truth.bool() & pair_valid
            self.tp += (pred & tru).flatten(0, -2).sum(0)
            self.fp += (pred & ~tru).flatten(0, -2).sum(0)
            self.fn += (~pred & tru).flatten(0, -2).sum(0)
            self.decisions += pair_valid.flatten(0, -2).sum(0)
            return
        pred = (logits > 0)[pair_valid]  # (P, R)
        tru = truth.bool()[pair_valid]
        self.decisions += pred.shape[0]
        self.tp += (pred & tru).sum(0)
        self.fp += (pred & ~tru).sum(0)
        self.fn += (~pred & tru).sum(0)

    def error_rate(self) -> float:
        """Wrong decisions (false positives and negatives) per decision; NaN when there were none."""
        n = int(self.decisions.sum())
        return float("nan") if n == 0 else int(self.fp.sum() + self.fn.sum()) / n

    def micro(self) -> float:
        return f1(int(self.tp.sum()), int(self.fp.sum()), int(self.fn.sum()))

    def per_relation(self) -> dict[str, float]:
        return {r: f1(int(self.tp[k]), int(self.fp[k]), int(self.fn[k])) for k, r in enumerate(self.relations)}

    def macro(self) -> float:
        v = list(self.per_relation().values())
        return sum(v) / len(v)
