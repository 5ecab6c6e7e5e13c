"""eRDTransformer (Huang et al.) and its transformer-family ablations.

    tokens   = E_p(points) ++ Emb(id)                      (B, N, D), D = F + I
    X_t      = TransformerEncoder(tokens, padding mask)    (B, N, D)
    X_{t+1}  = X_t + Dyn_l([X_t ; Emb(id_target) ++ MLP(theta)])[:N]
    relation = MLP(x_i ++ x_j) -> R logits;  movable = MLP(x_i) -> 1 logit

``outline=True`` (needs ``pose_head``) also keeps each segment's observed ground-plane outline in the latent and
adds to the ``boundary`` logit a small MLP of the signed distance of i's predicted centre (the pose head) from j's
outline, j's width, and the pair's ``above`` and ``boundary`` logits (``tamp/models/outline.py`` says why).
``box_rules=True`` adds a box head (each segment's whole view-frame box) and adds to every relation logit a small
MLP of the relation rules' margins on the pair's predicted boxes (``tamp/models/boxes.py`` says why).

``erdt-trans-dec`` adds a transformer before the readout; ``erdt-mlp-dyn``
replaces the dynamics transformer by a per-token MLP (no interaction).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from tamp.models.boxes import RULES, SCALES, head_boxes, margin_features, rule_margins
from tamp.models.common import Latent, LatentModel, ModelConfig, PointEncoder, mlp
from tamp.models.outline import outline_polygon, polygon_width, signed_edge_distance


@dataclass
class ERDTConfig(ModelConfig):
    """Token width is ``point_feature + id_dim``. The authors' release uses 128 + 128
    and a 512-wide feed-forward; our defaults halve the width so that the
    planner's batched rollouts stay within their time budget on a CPU."""

    point_feature: int = 64
    id_dim: int = 64
    heads: int = 2
    encoder_layers: int = 2
    dynamics_layers: int = 2
    ffn: int = 256
    dropout: float = 0.0
    decoder_hidden: int = 128
    dynamics: str = "transformer"  # or "mlp"
    decoder_layers: int = 0  # transformer layers before the readout (erdt-trans-dec)
    outline: bool = False  # decode boundary with the observed outline and the pose head's centre (needs pose_head)
    box_rules: bool = False  # a box head, and every relation corrected by the rules' margins on the predicted boxes

    @property
    def width(self) -> int:
        return self.point_feature + self.id_dim


def _encoder(d: int, heads: int, ffn: int, layers: int, dropout: float) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(d, heads, ffn, dropout=dropout, batch_first=True, norm_first=True)
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


class ERDTransformer(LatentModel):
    segment_keys = ("x",)  # the tokens; an outline never changes

    def __init__(self, config: ERDTConfig) -> None:
        super().__init__()
        self.config = config
        c = config
        d = c.width
        if c.dynamics not in ("transformer", "mlp"):
            raise ValueError(f"dynamics {c.dynamics!r} not 'transformer' or 'mlp'")
        self.point_encoder = PointEncoder(c.point_feature, c.points, c.box_features)
        self.id_embedding = nn.Embedding(c.max_segments, c.id_dim)
        self.encoder = _encoder(d, c.heads, c.ffn, c.encoder_layers, c.dropout)
        self.action_mlp = nn.ModuleDict({s: mlp([e, c.point_feature, c.point_feature]) for s, e in c.skills.items()})
        if c.dynamics == "transformer":
            self.dyn = nn.ModuleDict({s: _encoder(d, c.heads, c.ffn, c.dynamics_layers, c.dropout) for s in c.skills})
            self.dyn_out = nn.ModuleDict({s: nn.Linear(d, d) for s in c.skills})
        else:
            self.dyn = nn.ModuleDict({s: mlp([2 * d + 1, c.ffn, c.ffn, d]) for s in c.skills})
        self.readout = _encoder(d, c.heads, c.ffn, c.decoder_layers, c.dropout) if c.decoder_layers else None
        self.relation_head = mlp([2 * d, c.decoder_hidden, c.decoder_hidden // 2, len(c.relations)])
        self.movable_head = mlp([d, c.decoder_hidden // 2, 1]) if c.movable_head else None
        self.pose_head = mlp([d, c.decoder_hidden // 2, 9]) if c.pose_head else None
        self.outline_head = self._outline_head(c)
        self.box_head, self.box_rule_head = self._box_heads(c)
        for s in c.skills:  # dynamics start as the identity map: X_{t+1} = X_t
            if c.dynamics == "transformer":
                nn.init.zeros_(self.dyn_out[s].weight)
                nn.init.zeros_(self.dyn_out[s].bias)
            else:
                nn.init.zeros_(self.dyn[s][-1].weight)
                nn.init.zeros_(self.dyn[s][-1].bias)

    @staticmethod
    def _outline_head(c: ERDTConfig) -> nn.Module | None:
        """The boundary correction of ``outline``; its last layer starts at zero, so that weights of a model without
        it, loaded with ``tamp train --init``, decode as before until trained."""
        if not c.outline:
            return None
        if not c.pose_head or "boundary" not in c.relations:
            raise ValueError("outline=True needs pose_head=True (the centres) and the relation 'boundary'")
        head = mlp([4, 32, 32, 1])
        nn.init.zeros_(head[-1].weight)
        nn.init.zeros_(head[-1].bias)
        return head

    @staticmethod
    def _box_heads(c: ERDTConfig) -> tuple[nn.Module | None, nn.Module | None]:
        """The box head and the rules' correction of ``box_rules``; the correction's last layer starts at zero, as the
        outline's does."""
        if not c.box_rules:
            return None, None
        missing = [r for r in RULES if r not in c.relations]
        if missing:
            raise ValueError(f"box_rules=True needs the relations {', '.join(missing)}")
        rules = mlp([len(RULES) * len(SCALES) + len(c.relations), 64, 64, len(c.relations)])
        nn.init.zeros_(rules[-1].weight)
        nn.init.zeros_(rules[-1].bias)
        return mlp([c.width, c.decoder_hidden // 2, 6]), rules

    def encode(self, points: Tensor, mask: Tensor, ids: Tensor) -> Latent:
        feat = self.point_encoder(points, mask)  # (B, N, F)
        tokens = torch.cat([feat, self.id_embedding(ids)], dim=-1)  # (B, N, D)
        x = self.encoder(tokens, src_key_padding_mask=~mask)  # (B, N, D)
        x = x * mask[..., None]
        out = {"x": x, "ids": ids, "mask": mask}
        if self.outline_head is not None:
            poly = outline_polygon(points) * mask[..., None, None]  # (B, N, V, 2)
            out["outline"], out["width"] = poly, polygon_width(poly)
        return out

    def _action_token(self, skill: str, latent: Latent, target: Tensor, action: Tensor) -> Tensor:
        tid = latent["ids"].gather(1, target[:, None])[:, 0]  # (B,)
        return torch.cat([self.id_embedding(tid), self.action_mlp[skill](action)], dim=-1)  # (B, D)

    def _dynamics(self, skill: str, latent: Latent, target: Tensor, action: Tensor) -> Latent:
        x, mask = latent["x"], latent["mask"]
        a = self._action_token(skill, latent, target, action)  # (B, D)
        if self.config.dynamics == "transformer":
            seq = torch.cat([x, a[:, None]], dim=1)  # (B, N+1, D)
            pad = torch.cat([~mask, mask.new_zeros(mask.shape[0], 1)], dim=1)  # (B, N+1)
            delta = self.dyn_out[skill](self.dyn[skill](seq, src_key_padding_mask=pad)[:, :-1])  # (B, N, D)
        else:
            n = x.shape[1]
            is_target = torch.zeros_like(mask, dtype=x.dtype)
            is_target[torch.arange(x.shape[0]), target] = 1.0
            inp = torch.cat([x, a[:, None].expand(-1, n, -1), is_target[..., None]], dim=-1)  # (B, N, 2D+1)
            delta = self.dyn[skill](inp)  # (B, N, D)
        return {**latent, "x": (x + delta) * mask[..., None]}  # an outline is carried unchanged

    def _readout(self, latent: Latent) -> Tensor:
        x = latent["x"]
        if self.readout is not None:
            x = self.readout(x, src_key_padding_mask=~latent["mask"])
        return x

    def relation_logits(self, latent: Latent, pairs: Tensor | None = None) -> Tensor:
        x = self._readout(latent)
        if pairs is not None:  # only the asked (i, j): (B, P, R)
            return self._corrected(self.relation_head(torch.cat([x[:, pairs[:, 0]], x[:, pairs[:, 1]]], dim=-1)), x, latent, pairs[:, 0], pairs[:, 1])
        n = x.shape[1]
        both = torch.cat([x[:, :, None].expand(-1, -1, n, -1), x[:, None].expand(-1, n, -1, -1)], dim=-1)  # (B, N, N, 2D)
        logits = self.relation_head(both)  # (B, N, N, R)
        if self.outline_head is None and self.box_head is None:
            return logits
        i = torch.arange(n, device=x.device).repeat_interleave(n)
        j = torch.arange(n, device=x.device).repeat(n)
        flat = self._corrected(logits.reshape(x.shape[0], n * n, -1), x, latent, i, j)
        return flat.reshape(logits.shape)

    def _corrected(self, logits: Tensor, x: Tensor, latent: Latent, i: Tensor, j: Tensor) -> Tensor:
        """logits (B, P, R) of the pairs (i[p], j[p]) with the outline's and the box rules' corrections, where built."""
        if self.outline_head is not None:
            logits = self._with_outline(logits, x, latent, i, j)
        if self.box_head is not None:
            lo, hi = head_boxes(self.box_head(x))  # (B, N, 3) each
            feats = margin_features(rule_margins(lo[:, i], hi[:, i], lo[:, j], hi[:, j]))  # (B, P, 14)
            logits = logits + self.box_rule_head(torch.cat([feats, logits], dim=-1))
        return logits

    def _with_outline(self, logits: Tensor, x: Tensor, latent: Latent, i: Tensor, j: Tensor) -> Tensor:
        """logits (B, P, R) of the pairs (i[p], j[p]) with the outline's correction added to ``boundary``."""
        rel = self.config.relations
        k_above, k_edge = rel.index("above"), rel.index("boundary")
        assert self.pose_head is not None  # outline=True builds it
        # (B, P, 2) network-frame ground-plane positions of the pairs' subjects: the asked ones (the planner's goal
        # pairs) or, for every pair, each segment's once
        centre = (self.pose_head(x[:, i]) if len(i) < x.shape[1] else self.pose_head(x)[:, i])[..., :2]
        gap = signed_edge_distance(centre, latent["outline"][:, j])  # (B, P) m, positive inside j's outline
        feats = torch.stack([(10.0 * gap).clamp(-5.0, 5.0), 10.0 * latent["width"][:, j], logits[..., k_above], logits[..., k_edge]], dim=-1)
        bump = self.outline_head(feats)  # (B, P, 1)
        return torch.cat([logits[..., :k_edge], logits[..., k_edge:k_edge + 1] + bump, logits[..., k_edge + 1:]], dim=-1)

    def movable_logits(self, latent: Latent) -> Tensor | None:
        if self.movable_head is None:
            return None
        return self.movable_head(self._readout(latent))[..., 0]  # (B, N)

    def pose(self, latent: Latent) -> Tensor | None:
        return None if self.pose_head is None else self.pose_head(self._readout(latent))  # (B, N, 9)

    def boxes(self, latent: Latent) -> Tensor | None:
        """(B, N, 2, 3) each segment's predicted network-frame box (lo, hi), or None without ``box_rules``."""
        if self.box_head is None:
            return None
        return torch.stack(head_boxes(self.box_head(self._readout(latent))), dim=-2)

    def latent_sq_error(self, a: Latent, b: Latent, mask: Tensor) -> Tensor:
        err = ((a["x"] - b["x"]) ** 2).mean(-1)  # (B, N)
        return (err * mask).sum(1) / mask.sum(1).clamp_min(1)

