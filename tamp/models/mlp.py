"""Pairwise MLP baseline: relations and dynamics for each pair on its own, no graph, no attention.

z_ij = MLP(f_i ++ f_j) with f = E_p(points); z_ij' = z_ij + MLP(z_ij ++ a ++ [i target] ++ [j target]);
relations = MLP(z_ij); movable from f_i (updated by a per-segment MLP of the action).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from tamp.models.common import Latent, LatentModel, ModelConfig, PointEncoder, mlp, pair_mask


@dataclass
class PairMLPConfig(ModelConfig):
    point_feature: int = 128
    pair_dim: int = 128
    hidden: int = 256
    action_dim: int = 64


class PairwiseMLP(LatentModel):
    segment_keys, pair_keys = ("f",), ("z",)

    def __init__(self, config: PairMLPConfig) -> None:
        super().__init__()
        self.config = c = config
        self.point_encoder = PointEncoder(c.point_feature, c.points, c.box_features)
        self.pair_fn = mlp([2 * c.point_feature, c.hidden, c.pair_dim], final_act=True)
        self.action_mlp = nn.ModuleDict({s: mlp([e, 128, c.action_dim]) for s, e in c.skills.items()})
        self.pair_dyn = nn.ModuleDict({s: mlp([c.pair_dim + c.action_dim + 2, c.hidden, c.pair_dim]) for s in c.skills})
        self.node_dyn = nn.ModuleDict({s: mlp([c.point_feature + c.action_dim + 1, c.hidden, c.point_feature]) for s in c.skills})
        for s in c.skills:
            for net in (self.pair_dyn[s], self.node_dyn[s]):
                nn.init.zeros_(net[-1].weight)
                nn.init.zeros_(net[-1].bias)
        self.relation_head = mlp([c.pair_dim, c.hidden // 2, len(c.relations)])
        self.movable_head = mlp([c.point_feature, c.hidden // 2, 1]) if c.movable_head else None
        self.pose_head = mlp([c.point_feature, c.hidden // 2, 9]) if c.pose_head else None

    def encode(self, points: Tensor, mask: Tensor, ids: Tensor) -> Latent:
        f = self.point_encoder(points, mask)  # (B, N, F)
        n = f.shape[1]
        z = self.pair_fn(torch.cat([f[:, :, None].expand(-1, -1, n, -1), f[:, None].expand(-1, n, -1, -1)], -1))  # (B, N, N, P)
        return {"f": f, "z": z * pair_mask(mask).to(f.dtype)[..., None], "mask": mask}

    def _dynamics(self, skill: str, latent: Latent, target: Tensor, action: Tensor) -> Latent:
        f, z, mask = latent["f"], latent["z"], latent["mask"]
        b, n, _ = f.shape
        a = self.action_mlp[skill](action)  # (B, A)
        flag = torch.zeros(b, n, dtype=f.dtype, device=f.device)
        flag[torch.arange(b), target] = 1.0
        fi = flag[:, :, None, None].expand(-1, -1, n, -1)
        fj = flag[:, None, :, None].expand(-1, n, -1, -1)
        dz = self.pair_dyn[skill](torch.cat([z, a[:, None, None].expand(-1, n, n, -1), fi, fj], -1))  # (B, N, N, P)
        df = self.node_dyn[skill](torch.cat([f, a[:, None].expand(-1, n, -1), flag[..., None]], -1))  # (B, N, F)
        pm = pair_mask(mask).to(f.dtype)[..., None]
        return {"f": (f + df) * mask[..., None], "z": (z + dz) * pm, "mask": mask}

    def relation_logits(self, latent: Latent, pairs: Tensor | None = None) -> Tensor:
        z = latent["z"] if pairs is None else latent["z"][:, pairs[:, 0], pairs[:, 1]]
        return self.relation_head(z)

    def movable_logits(self, latent: Latent) -> Tensor | None:
        return None if self.movable_head is None else self.movable_head(latent["f"])[..., 0]

    def pose(self, latent: Latent) -> Tensor | None:
        return None if self.pose_head is None else self.pose_head(latent["f"])

    def latent_sq_error(self, a: Latent, b: Latent, mask: Tensor) -> Tensor:
        pm = pair_mask(mask).to(a["z"].dtype)
        ef = (((a["f"] - b["f"]) ** 2).mean(-1) * mask).sum(1) / mask.sum(1).clamp_min(1)
        ez = (((a["z"] - b["z"]) ** 2).mean(-1) * pm).sum((1, 2)) / pm.sum((1, 2)).clamp_min(1)
        return ef + ez
