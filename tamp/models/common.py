"""Building blocks every model family shares: the point encoder, MLPs, latent helpers.

Shapes: B scenes, N segments (padded), K points per segment, D latent width,
R relations. A latent state is a dict of tensors whose first dim is B, so the
planner and the trainer can index, stack and scatter it without knowing the
family.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

import torch
from torch import Tensor, nn

from tamp.relations import RELATIONS

Latent = dict[str, Tensor]


def mlp(sizes: list[int], final_act: bool = False) -> nn.Sequential:
    """Linear layers with ReLU between them (and after the last when ``final_act``)."""
    layers: list[nn.Module] = []
    for k in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[k], sizes[k + 1]))
        if k < len(sizes) - 2 or final_act:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class PointConvSA(nn.Module):
    """A PointConv-style set-abstraction level with density re-weighting.

    Centroids are the first ``npoint`` input points (inputs are farthest-point
    ordered, so any prefix is itself a farthest-point subset); ``npoint=None``
    groups all points and, as in PointConv's group-all level, feeds their
    absolute coordinates (the segment's place in the scene) to the weight net. Each neighbourhood's features are
    weighted by an inverse-density scale (Gaussian kernel, ``bandwidth`` m) and
    by a weight net of relative coordinates, then mixed by a linear layer.
    """

    def __init__(self, npoint: int | None, nsample: int, in_ch: int, out_ch: int, bandwidth: float, weight_ch: int = 16) -> None:
        super().__init__()
        self.npoint, self.nsample, self.bandwidth = npoint, nsample, bandwidth
        self.weight_net = mlp([3, 8, weight_ch], final_act=True)
        self.density_net = nn.Sequential(mlp([1, 8, 1]), nn.Sigmoid())
        self.linear = nn.Linear((in_ch + 3) * weight_ch, out_ch)
        self.norm = nn.LayerNorm(out_ch)

    def forward(self, xyz: Tensor, feats: Tensor, near: Neighbours | None = None) -> tuple[Tensor, Tensor]:
        """xyz (M, P, 3), feats (M, P, C) -> new_xyz (M, S, 3), new_feats (M, S, out).

        ``near``: the points' nearest neighbours, already found (``neighbours``, at
        least ``nsample`` of them); the encoder finds them once for its two local levels.
        """
        m, p, _ = xyz.shape
        if self.npoint is None:
            new_xyz = xyz.mean(1, keepdim=True)  # (M, 1, 3)
            idx = torch.arange(p, device=xyz.device).expand(m, 1, p)  # (M, 1, P)
            density = torch.exp(-square_distances(xyz) / (2 * self.bandwidth**2)).mean(-1)  # (M, P)
        else:
            dist2, nearest = near if near is not None else neighbours(xyz, self.nsample)
            # Gaussian kernel density from each point's own neighbourhood (m^-3 up to a constant)
            density = torch.exp(-dist2[..., : self.nsample] / (2 * self.bandwidth**2)).mean(-1)  # (M, P)
            new_xyz = xyz[:, : self.npoint]  # (M, S, 3)
            idx = nearest[:, : self.npoint, : self.nsample]  # (M, S, ns)
        s, ns = idx.shape[1], idx.shape[2]
        rows = (idx + torch.arange(m, device=xyz.device)[:, None, None] * p).reshape(-1)  # (M*S*ns,) rows of the flattened sets

        def grouped(t: Tensor) -> Tensor:  # (M, P, C) -> (M, S, ns, C): each centroid's neighbours
            return t.reshape(m * p, -1).index_select(0, rows).reshape(m, s, ns, -1)

        g_xyz = grouped(xyz)  # coordinates carry no gradient
        if self.npoint is not None:  # local levels see offsets; the last level keeps absolute positions
            g_xyz = g_xyz - new_xyz[:, :, None]
        inv = grouped(1.0 / density.clamp_min(1e-6)[..., None])  # (M, S, ns, 1)
        scale = self.density_net(inv / inv.amax(dim=2, keepdim=True))  # (M, S, ns, 1)
        w = self.weight_net(g_xyz) * scale  # (M, S, ns, Cw): density folded into the weights
        # [offsets ; features]^T w, with the features' rows looked up together with the absolute coordinates
        # (one lookup, one product); the centroid's share of the offsets is taken off after the linear layer
        out = grouped(torch.cat([xyz, feats], dim=-1)).transpose(-1, -2) @ w  # (M, S, 3 + C, Cw)
        out = self.linear(out.reshape(m, s, -1))  # (M, S, out)
        if self.npoint is not None:
            cw = w.shape[-1]
            centre = (new_xyz[..., None] * w.sum(2)[:, :, None]).reshape(m, s, 3 * cw)  # (M, S, 3*Cw): c (sum_k w_k)^T
            out = out - centre @ self.linear.weight[:, : 3 * cw].T
        out = torch.relu(self.norm(out))  # (M, S, out)
        return new_xyz, out


Neighbours = tuple[Tensor, Tensor]  # squared distances and indices (M, P, k) of each point's k nearest, nearest first


def square_distances(xyz: Tensor) -> Tensor:
    """(M, P, 3) -> (M, P, P) squared distances between every two points of each set."""
    sq = (xyz * xyz).sum(-1)  # (M, P)
    return (sq[:, :, None] + sq[:, None, :] - 2.0 * xyz @ xyz.transpose(1, 2)).clamp_min(0.0)


def neighbours(xyz: Tensor, k: int) -> Neighbours:
    """Each point's ``k`` nearest points of its own set (itself included), nearest first."""
    near = square_distances(xyz).topk(k, dim=-1, largest=False)
    return near.values, near.indices


class PointEncoder(nn.Module):
    """E_p: three set-abstraction levels, K points -> one feature per segment.

    Levels (points / neighbours / channels / bandwidth m): K/8/32/0.1 ->
    K/2/16/64/0.2 -> all/128/0.4, the layout of the authors' release. The first
    level keeps all K points as centroids, so both local levels group the same
    points: their nearest neighbours are found once (this is most of the cost
    of a training step otherwise).
    """

    def __init__(self, out_ch: int = 128, k: int = 128, box_features: bool = True) -> None:
        super().__init__()
        self.sa1 = PointConvSA(k, 8, 3, 32, 0.1)
        self.sa2 = PointConvSA(max(k // 2, 8), 16, 32, 64, 0.2)
        self.sa3 = PointConvSA(None, 0, 64, out_ch, 0.4)
        # Our addition: the observed points' centroid and extent, which the relation rules are made of.
        self.box_mlp = mlp([9, out_ch, out_ch]) if box_features else None
        self.out_ch = out_ch

    def forward(self, points: Tensor, mask: Tensor) -> Tensor:
        # points (B, N, K, 3), mask (B, N) -> (B, N, out_ch), zeros at padding
        b, n, k, _ = points.shape
        valid = points[mask]  # (M, K, 3) only real segments
        # a segment seen identically in several frames (a board, an object nothing touched) is encoded once
        sets, again = torch.unique(valid.reshape(valid.shape[0], -1), dim=0, return_inverse=True)
        sets = sets.reshape(-1, k, 3)  # (U, K, 3)
        near = neighbours(sets, min(max(self.sa1.nsample, self.sa2.nsample), k)) if self.sa1.npoint == k else None
        xyz, f = self.sa1(sets, sets, near)
        xyz, f = self.sa2(xyz, f, near)  # sa1 kept every point, in order: the same neighbourhoods
        _, f = self.sa3(xyz, f)  # (U, 1, out)
        f = f[again, 0]  # (M, out)
        if self.box_mlp is not None:
            stats = torch.cat([valid.mean(1), valid.amin(1), valid.amax(1)], dim=-1)  # (M, 9)
            f = f + self.box_mlp(stats)
        out = points.new_zeros(b, n, self.out_ch)
        out[mask] = f
        return out


@dataclass
class ModelConfig:
    """Fields every model family has; families extend it. Saved with the weights."""

    model: str = "erdt"
    relations: tuple[str, ...] = RELATIONS
    skills: dict[str, int] = field(default_factory=dict)  # skill name -> action encoding width
    points: int = 128
    max_segments: int = 16
    movable_head: bool = True
    pose_head: bool = False
    box_features: bool = True  # add centroid/min/max of the observed points to E_p (off: the paper's E_p)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["relations"] = list(self.relations)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ModelConfig":
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"{cls.__name__}: unknown config keys {sorted(unknown)}")
        d = dict(d)
        if "relations" in d:
            d["relations"] = tuple(d["relations"])
        return cls(**d)


class LatentModel(nn.Module):
    """Interface of every family: encode, step (per-skill dynamics), decode.

    Subclasses implement ``encode``, ``_dynamics``, ``relation_logits``,
    ``movable_logits``, ``pose`` and ``latent_sq_error``.
    """

    config: ModelConfig

    def encode(self, points: Tensor, mask: Tensor, ids: Tensor) -> Latent:
        """points (B, N, K, 3) view frame, mask (B, N) bool, ids (B, N) long -> latent."""
        raise NotImplementedError

    def _dynamics(self, skill: str, latent: Latent, target: Tensor, action: Tensor) -> Latent:
        raise NotImplementedError

    def relation_logits(self, latent: Latent, pairs: Tensor | None = None) -> Tensor:
        """(B, N, N, R) logits; [b, i, j, k] is relation k of (segment i, segment j).

        With ``pairs`` (P, 2) of (i, j) indices: only those, (B, P, R).
        """
        raise NotImplementedError

    def movable_logits(self, latent: Latent) -> Tensor | None:
        """(B, N) logits, or None for families without the environment head."""
        raise NotImplementedError

    def pose(self, latent: Latent) -> Tensor | None:
        """(B, N, 9) position + 6D rotation, or None without a pose head."""
        return None

    def boxes(self, latent: Latent) -> Tensor | None:
        """(B, N, 2, 3) network-frame boxes (lo, hi), or None without a box head."""
        return None

    def latent_sq_error(self, a: Latent, b: Latent, mask: Tensor) -> Tensor:
        """(B,) mean squared difference over real segments (and their pairs)."""
        raise NotImplementedError

    # the latent's per-segment and per-pair entries (B, N, ...) and (B, N, N, ...), for ``hold``
    segment_keys: tuple[str, ...] = ()
    pair_keys: tuple[str, ...] = ()

    def hold(self, before: Latent, after: Latent, kept: Tensor) -> Latent:
        """``after`` with the segments ``kept`` (B, N) bool as they were ``before``: their entries, and those of the
        pairs of two kept segments (the frame of a step, ``tamp.search.frame``). A family that names no
        ``segment_keys`` keeps nothing."""
        out = dict(after)
        for k in self.segment_keys:
            out[k] = torch.where(kept.reshape(*kept.shape, *[1] * (after[k].dim() - 2)), before[k], after[k])
        both = kept[:, :, None] & kept[:, None, :]  # (B, N, N)
        for k in self.pair_keys:
            out[k] = torch.where(both.reshape(*both.shape, *[1] * (after[k].dim() - 3)), before[k], after[k])
        return out

    def step(self, latent: Latent, skill_index: Tensor, target: Tensor, action: Tensor) -> Latent:
        """One skill per scene: skill_index (B,) into config.skills order, target (B,), action (B, E_max)."""
        names = list(self.config.skills)
        out: Latent | None = None
        for s, name in enumerate(names):
            sel = (skill_index == s).nonzero(as_tuple=True)[0]
            if sel.numel() == 0:
                continue
            part = self._dynamics(name, latent_index(latent, sel), target[sel], action[sel, : self.config.skills[name]])
            if out is None:
                out = {k: v.clone() for k, v in latent.items()}
            for k, v in part.items():
                out[k][sel] = v
        if out is None:
            raise ValueError("step() got an empty batch")
        return out


def latent_index(latent: Latent, idx: Tensor) -> Latent:
    return {k: v[idx] for k, v in latent.items()}


def latent_cat(latents: list[Latent]) -> Latent:
    return {k: torch.cat([lt[k] for lt in latents]) for k in latents[0]}


def pair_mask(mask: Tensor) -> Tensor:
    """(B, N) -> (B, N, N): both segments real and i != j."""
    n = mask.shape[1]
    eye = torch.eye(n, dtype=torch.bool, device=mask.device)
    return mask[:, :, None] & mask[:, None, :] & ~eye

