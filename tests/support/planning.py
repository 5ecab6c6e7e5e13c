"""A one-dimensional test world: the Slide skill, LineModel (exact relations along a line) and a search over it."""

from __future__ import annotations

import numpy as np
import torch

from tamp.models.common import LatentModel, ModelConfig
from tamp.perception.observation import Observation
from tamp.predicates import GroundAtom
from tamp.predicates.grounding import LiteralScorer
from tamp.relations import RELATIONS
from tamp.search.cem import LatentRollout, Operator
from tamp.search.graph import SearchConfig, SubgoalSearch
from tamp.skills.base import Param, Skill, SkillOutcome

LEFT, RIGHT = RELATIONS.index("left"), RELATIONS.index("right")


def _pairs(n: int, pairs):
    """The ordered pairs a stub's relation_logits scores, and whether they are all of them (logits then (B, N, N, R))."""
    return (torch.cartesian_prod(torch.arange(n), torch.arange(n)), True) if pairs is None else (pairs, False)


class Slide(Skill):
    """Put the target at position x on a line (stub skill; never executed here)."""

    name = "slide"
    params = (Param("x", "m", -1.0, 1.0, "new position"),)

    def sample(self, world, target, rng):
        return self.uniform(rng)

    def execute(self, world, target, theta):
        return SkillOutcome(False, "stub")


class LineModel(LatentModel):
    """Latent = each segment's position on a line; left(a, b) iff x_a < x_b - 0.1 (sharp sigmoid)."""

    def __init__(self, immobile=(0,)) -> None:
        super().__init__()
        self.config = ModelConfig(model="line", skills={"slide": 1})
        self.immobile = set(immobile)
        self.steps = 0

    def encode(self, points, mask, ids):
        return {"x": points[..., 0].mean(-1)}  # (B, N)

    def _dynamics(self, skill, latent, target, action):
        self.steps += 1
        x = latent["x"].clone()
        x[torch.arange(x.shape[0]), target] = action[:, 0]  # encoding of x in [-1, 1] is x itself
        return {"x": x}

    def relation_logits(self, latent, pairs=None):
        x = latent["x"]
        b, n = x.shape
        pairs, full = _pairs(n, pairs)
        xi, xj = x[:, pairs[:, 0]], x[:, pairs[:, 1]]  # (B, P)
        out = torch.full((b, len(pairs), len(RELATIONS)), -20.0)
        out[..., LEFT] = 60.0 * (xj - xi - 0.1)
        out[..., RIGHT] = 60.0 * (xi - xj - 0.1)
        return out.reshape(b, n, n, -1) if full else out

    def movable_logits(self, latent):
        n = latent["x"].shape[1]
        return torch.tensor([-10.0 if i in self.immobile else 10.0 for i in range(n)]).expand(latent["x"].shape[0], n)


def line_scene(xs):
    """Observation scene with segments at line positions xs (identity view, origin 0)."""
    names = ["wall"] + [f"s{i}" for i in range(1, len(xs))]
    pts = np.zeros((len(xs), 4, 3), np.float32)
    pts[:, :, 0] = np.asarray(xs, np.float32)[:, None]
    pts[:, :, 1] = [-0.01, 0.01, -0.01, 0.01]
    pts -= pts.reshape(-1, 3).mean(0)  # make the centroid the origin
    return Observation(names, pts, np.zeros(len(xs), np.uint8), np.eye(3)), pts[:, 0, 0]


def searcher(model, names, config=SearchConfig(), prune=True):
    g = LiteralScorer(model, names)
    op = Operator(Slide(), 0, 1)
    pairs = [(op, i) for i in range(len(names)) if not (prune and i in model.immobile)]
    return SubgoalSearch(LatentRollout(model, g, (np.eye(3), np.zeros(3))), pairs, config, seed=0), g


def atom(rel, a, b, neg=False):
    return GroundAtom(rel, (a, b), neg)



class StackModel(LatentModel):
    """Latent = each segment's support (0: the table, segment 0); ``slide``'s x picks the segment to set the target
    on (x in [-1, 1] spread over the segments). A block can go onto a clear top only, and whatever rested on a moved
    block drops to the table (an arm cannot carry a stack); with ``carry``, it rides along instead, as with
    pick-and-place, and a block cannot go onto what rides on it. ``start``: each segment's support at the start
    (default: all on the table). above(a, b) and contact(a, b) iff a rests on b."""

    def __init__(self, n: int, carry: bool = False, start=None) -> None:
        super().__init__()
        self.config = ModelConfig(model="stack", skills={"slide": 1})
        self.n, self.immobile, self.carry = n, {0}, carry
        self.start = torch.zeros(n) if start is None else torch.tensor(start, dtype=torch.float32)

    def encode(self, points, mask, ids):
        return {"s": self.start.expand(points.shape[0], self.n).clone()}

    def onto(self, x: torch.Tensor) -> torch.Tensor:
        return torch.round((x.clamp(-1, 1) + 1) / 2 * (self.n - 1)).long()

    def riding(self, s: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """(B, N) bool: the target and everything resting on it, directly or higher up."""
        idx = torch.arange(self.n)[None]
        on = idx == target[:, None]
        for _ in range(self.n):
            on = (idx == target[:, None]) | on.gather(1, s.long())
        return on

    def _dynamics(self, skill, latent, target, action):
        s = latent["s"].clone()
        rows = torch.arange(s.shape[0])
        j = self.onto(action[:, 0])
        ok = (j != target) & ((j == 0) | ~(s == j[:, None].float()).any(1))  # onto the table or a clear top
        if self.carry:
            ok &= ~self.riding(s, target)[rows, j]
        else:
            s[(s == target[:, None].float()) & ok[:, None]] = 0.0  # what rested on the moved block drops
        s[rows[ok], target[ok]] = j[ok].float()
        return {"s": s}

    def relation_logits(self, latent, pairs=None):
        s = latent["s"]
        b, n = s.shape
        pairs, full = _pairs(n, pairs)
        on = s[:, pairs[:, 0]] == pairs[:, 1].float()  # (B, P)
        out = torch.full((b, len(pairs), len(RELATIONS)), -20.0)
        for rel in ("above", "contact"):
            out[..., RELATIONS.index(rel)] = torch.where(on, 20.0, -20.0)
        return out.reshape(b, n, n, -1) if full else out

    def movable_logits(self, latent):
        n = latent["s"].shape[1]
        return torch.tensor([-10.0] + [10.0] * (n - 1)).expand(latent["s"].shape[0], n)
