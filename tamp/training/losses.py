"""The paper's training losses.

Losses for a batch of sequences Z_0..Z_T with actions A_0..A_{T-1}, summed:

* detection: relation BCE (every ordered pair of real segments) and movable BCE
  on X_t = E(E_p(Z_t)) for every observed t;
* latent consistency: mean squared error between the rollout
  delta(...delta(X_t, A_t)..., A_{t+j-1}) and X_{t+j}, for every start t and
  horizon j (weight ``latent_weight``; off for the ablation), over the
  segments the camera saw at t+j (in ``--no-carry`` data a hidden segment's
  encoding says only that it is hidden, so it is no target for the rollout);
* prediction: relation and movable BCE decoded from every rolled-out latent;
* pose (``pose_loss``): squared error of the pose head (view-frame position
  and 6D rotation) on observed and rolled-out latents; for a model with ``outline``, whose ``boundary`` reads the
  pose head's centres, also their smooth-L1 error in centimetres (weight ``CENTRE_WEIGHT``), since a squared
  error in metres barely pulls at the centimetres that decide ``boundary``; for a model with a box head
  (``box_rules``), its boxes' smooth-L1 error in centimetres against the ground truth's (weight ``BOX_WEIGHT``),
  counted in the same term.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from tamp.models import LatentModel
from tamp.models.common import latent_index, pair_mask
from tamp.training.data import SequenceData


CENTRE_WEIGHT = 0.1
CENTIMETRE = 0.01  # m
BOX_WEIGHT = 0.1


def _bce(logits: Tensor, target: Tensor) -> Tensor:
    if logits.numel() == 0:
        return logits.sum() * 0.0
    return F.binary_cross_entropy_with_logits(logits, target.float())


def flatten_steps(batch: dict[str, Tensor]) -> tuple[Tensor, Tensor, int, int]:
    b, t1, n = batch["points"].shape[:3]
    mask = batch["mask"][:, None].expand(b, t1, n).reshape(b * t1, n)  # (B*T1, N)
    return batch["points"].reshape(b * t1, n, *batch["points"].shape[3:]), mask, b, t1


def observed(points: Tensor, mask: Tensor) -> Tensor:
    """(B, N) real segments the camera saw: a segment it saw nothing of has all-zero points (B, N, K, 3)."""
    return mask & (points.abs().sum((-1, -2)) > 0)


def compute_losses(model: LatentModel, batch: dict[str, Tensor], ids: Tensor, latent_weight: float, pose_weight: float) -> dict[str, Tensor]:
    """Loss terms of one batch (see the module docstring); ``total`` is their weighted sum."""
    pts, mask, b, t1 = flatten_steps(batch)
    seen = observed(pts, mask)  # (B*T1, N)
    t = t1 - 1
    n = mask.shape[1]
    flat_ids = ids[:, None].expand(b, t1, n).reshape(b * t1, n)
    lat = model.encode(pts, mask, flat_ids)
    rel = batch["relations"].reshape(b * t1, n, n, -1)  # (B*T1, N, N, R)
    movable = batch["movable"][:, None].expand(b, t1, n).reshape(b * t1, n)
    pose = batch["pose"].reshape(b * t1, n, -1)
    boxes = batch["boxes"].reshape(b * t1, n, 2, 3) if "boxes" in batch else None
    out: dict[str, Tensor] = {}

    def decode_terms(latent: Any, idx: Tensor, m: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        pm = pair_mask(m)
        r = _bce(model.relation_logits(latent)[pm], rel[idx][pm])
        mv = model.movable_logits(latent)
        e = _bce(mv[m], movable[idx][m]) if mv is not None else r * 0.0
        ph = model.pose(latent)
        p = ((ph - pose[idx]) ** 2).mean(-1)[m].mean() if ph is not None else r * 0.0
        if ph is not None and getattr(model.config, "outline", False):
            p = p + CENTRE_WEIGHT * F.smooth_l1_loss(ph[..., :3][m] / CENTIMETRE, pose[idx][..., :3][m] / CENTIMETRE)
        bx = model.boxes(latent)
        if bx is not None and boxes is not None:
            p = p + BOX_WEIGHT * F.smooth_l1_loss(bx[m] / CENTIMETRE, boxes[idx][m] / CENTIMETRE)
        return r, e, p

    all_idx = torch.arange(b * t1, device=mask.device)
    out["detection"], out["env"], out["pose"] = decode_terms(lat, all_idx, mask)
    cur_b = torch.arange(b, device=mask.device).repeat_interleave(t)  # starts (b, s) with s < T
    cur_s = torch.arange(t, device=mask.device).repeat(b)
    cur = latent_index(lat, cur_b * t1 + cur_s)
    lat_terms, pred_terms, env_terms, pose_terms = [], [], [], []
    for j in range(1, t + 1):
        a = cur_s + j - 1  # index of the action applied now
        cur = model.step(cur, batch["skill"][cur_b, a], batch["target"][cur_b, a], batch["action"][cur_b, a])
        goal = cur_b * t1 + cur_s + j
        m = batch["mask"][cur_b]
        # no consistency target for a segment the camera did not see (--no-carry data): its encoding says "hidden", not where it is
        lat_terms.append(model.latent_sq_error(cur, latent_index(lat, goal), seen[goal]).mean())
        r, e, p = decode_terms(cur, goal, m)
        pred_terms.append(r)
        env_terms.append(e)
        pose_terms.append(p)
        keep = cur_s + j + 1 <= t
        cur, cur_b, cur_s = latent_index(cur, keep.nonzero(as_tuple=True)[0]), cur_b[keep], cur_s[keep]
    out["latent"] = torch.stack(lat_terms).mean()
    out["prediction"] = torch.stack(pred_terms).mean()
    out["env"] = out["env"] + torch.stack(env_terms).mean()
    out["pose"] = out["pose"] + torch.stack(pose_terms).mean()
    out["total"] = out["detection"] + out["prediction"] + out["env"] + latent_weight * out["latent"] + pose_weight * out["pose"]
    return out


class LossModule(nn.Module):
    """The model plus its loss in ``forward``, so DistributedDataParallel can wrap it."""

    def __init__(self, model: LatentModel, latent_weight: float, pose_weight: float) -> None:
        super().__init__()
        self.model = model
        self.latent_weight, self.pose_weight = latent_weight, pose_weight

    def forward(self, batch: dict[str, Tensor], ids: Tensor) -> dict[str, Tensor]:
        return compute_losses(self.model, batch, ids, self.latent_weight, self.pose_weight)


def batch_of(data: SequenceData, idx: Tensor, device: torch.device) -> dict[str, Tensor]:
    sub = data.subset(idx)
    return {
        "points": sub.points.to(device), "mask": sub.mask.to(device), "relations": sub.relations.to(device),
        "movable": sub.movable.to(device), "skill": sub.skill.to(device), "target": sub.target.to(device),
        "action": sub.action.to(device), "pose": sub.pose.to(device),
        **({} if sub.boxes is None else {"boxes": sub.boxes.to(device)}),
    }


def random_ids(b: int, n: int, max_segments: int, gen: torch.Generator) -> Tensor:
    """(B, N) distinct segment IDs per scene drawn from range(max_segments)."""
    return torch.rand(b, max_segments, generator=gen).argsort(-1)[:, :n]
