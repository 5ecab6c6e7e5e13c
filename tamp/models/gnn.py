"""Graph-net family: eRD-GNN (with the environment head) and RD-GNN (without).

A fully connected graph over segments. Encoder (one round of message passing,
as in RD-GNN): edge e_ij = phi_e(v_i ++ v_j), node v_i = phi_v(v_i ++ mean_j e_ij)
with v_i = E_p(points_i). The latent state is (nodes, edges). Dynamics are MLPs
(no message passing): v_i' = v_i + phi_dv(v_i ++ a ++ [i is target]),
e_ij' = e_ij + phi_de(e_ij ++ a ++ [i is target] ++ [j is target]). The decoder
runs one more graph round, then relations = MLP(e_ij), movable = MLP(v_i).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from tamp.models.common import Latent, LatentModel, ModelConfig, PointEncoder, mlp, pair_mask


@dataclass
class GNNConfig(ModelConfig):
    point_feature: int = 128
    node_dim: int = 128
    edge_dim: int = 128
    hidden: int = 256
    action_dim: int = 64


class GraphRound(nn.Module):
    """One round: edges from node pairs (and previous edges), nodes from the mean of incoming edges."""

    def __init__(self, node_in: int, edge_in: int, node_out: int, edge_out: int, hidden: int) -> None:
        super().__init__()
        self.edge_fn = mlp([2 * node_in + edge_in, hidden, edge_out], final_act=True)
        self.node_fn = mlp([node_in + edge_out, hidden, node_out], final_act=True)

    def forward(self, v: Tensor, e: Tensor | None, mask: Tensor) -> tuple[Tensor, Tensor]:
        # v (B, N, Dv), e (B, N, N, De) or None -> v' (B, N, Dv'), e' (B, N, N, De')
        n = v.shape[1]
        parts = [v[:, :, None].expand(-1, -1, n, -1), v[:, None].expand(-1, n, -1, -1)]
        if e is not None:
            parts.append(e)
        e_new = self.edge_fn(torch.cat(parts, dim=-1))  # (B, N, N, De')
        pm = pair_mask(mask).to(v.dtype)[..., None]  # (B, N, N, 1)
        e_new = e_new * pm
        agg = e_new.sum(2) / pm.sum(2).clamp_min(1.0)  # (B, N, De') mean over real neighbours
        v_new = self.node_fn(torch.cat([v, agg], dim=-1)) * mask[..., None]
        return v_new, e_new


class RelationalGNN(LatentModel):
    segment_keys, pair_keys = ("v",), ("e",)

    def __init__(self, config: GNNConfig) -> None:
        super().__init__()
        self.config = c = config
        self.point_encoder = PointEncoder(c.point_feature, c.points, c.box_features)
        self.encoder = GraphRound(c.point_feature, 0, c.node_dim, c.edge_dim, c.hidden)
        self.action_mlp = nn.ModuleDict({s: mlp([e, 128, c.action_dim]) for s, e in c.skills.items()})
        self.node_dyn = nn.ModuleDict({s: mlp([c.node_dim + c.action_dim + 1, c.hidden, c.hidden, c.node_dim]) for s in c.skills})
        self.edge_dyn = nn.ModuleDict({s: mlp([c.edge_dim + c.action_dim + 2, c.hidden, c.hidden, c.edge_dim]) for s in c.skills})
        for s in c.skills:  # identity dynamics at initialisation
            for net in (self.node_dyn[s], self.edge_dyn[s]):
                nn.init.zeros_(net[-1].weight)
                nn.init.zeros_(net[-1].bias)
        self.decoder = GraphRound(c.node_dim, c.edge_dim, c.node_dim, c.edge_dim, c.hidden)
        self.relation_head = mlp([c.edge_dim, c.hidden // 2, len(c.relations)])
        self.movable_head = mlp([c.node_dim, c.hidden // 2, 1]) if c.movable_head else None
        self.pose_head = mlp([c.node_dim, c.hidden // 2, 9]) if c.pose_head else None

    def encode(self, points: Tensor, mask: Tensor, ids: Tensor) -> Latent:
        f = self.point_encoder(points, mask)  # (B, N, F); graph nets need no segment IDs
        v, e = self.encoder(f, None, mask)
        return {"v": v, "e": e, "mask": mask}

    def _dynamics(self, skill: str, latent: Latent, target: Tensor, action: Tensor) -> Latent:
        v, e, mask = latent["v"], latent["e"], latent["mask"]
        b, n, _ = v.shape
        a = self.action_mlp[skill](action)  # (B, A)
        flag = torch.zeros(b, n, dtype=v.dtype, device=v.device)
        flag[torch.arange(b), target] = 1.0
        dv = self.node_dyn[skill](torch.cat([v, a[:, None].expand(-1, n, -1), flag[..., None]], -1))  # (B, N, Dv)
        fi = flag[:, :, None, None].expand(-1, -1, n, -1)  # (B, N, N, 1) source is target
        fj = flag[:, None, :, None].expand(-1, n, -1, -1)  # (B, N, N, 1) receiver is target
        de = self.edge_dyn[skill](torch.cat([e, a[:, None, None].expand(-1, n, n, -1), fi, fj], -1))  # (B, N, N, De)
        pm = pair_mask(mask).to(v.dtype)[..., None]
        return {"v": (v + dv) * mask[..., None], "e": (e + de) * pm, "mask": mask}

    def _decoded(self, latent: Latent) -> tuple[Tensor, Tensor]:
        return self.decoder(latent["v"], latent["e"], latent["mask"])

    def relation_logits(self, latent: Latent, pairs: Tensor | None = None) -> Tensor:
        _, e = self._decoded(latent)
        if pairs is not None:
            e = e[:, pairs[:, 0], pairs[:, 1]]  # (B, P, De)
        return self.relation_head(e)  # (B, N, N, R) or (B, P, R)

    def movable_logits(self, latent: Latent) -> Tensor | None:
        if self.movable_head is None:
            return None
        v, _ = self._decoded(latent)
        return self.movable_head(v)[..., 0]

    def pose(self, latent: Latent) -> Tensor | None:
        if self.pose_head is None:
            return None
        v, _ = self._decoded(latent)
        return self.pose_head(v)

    def latent_sq_error(self, a: Latent, b: Latent, mask: Tensor) -> Tensor:
        pm = pair_mask(mask).to(a["v"].dtype)
        ev = (((a["v"] - b["v"]) ** 2).mean(-1) * mask).sum(1) / mask.sum(1).clamp_min(1)
        ee = (((a["e"] - b["e"]) ** 2).mean(-1) * pm).sum((1, 2)) / pm.sum((1, 2)).clamp_min(1)
        return ev + ee
