"""Prediction, detection and movable F1 of a model on sequences."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from tamp.models import LatentModel
from tamp.models.common import latent_index, pair_mask
from tamp.training.data import SequenceData
from tamp.training.losses import flatten_steps, batch_of, observed
from tamp.training.metrics import F1Accumulator, f1


@torch.no_grad()
def evaluate(model: LatentModel, data: SequenceData, batch_size: int = 32, device: str | torch.device = "cpu") -> dict[str, Any]:
    """Prediction, detection and environment F1 on ``data`` (IDs 0..N-1, as at test time)."""
    model.eval()
    device = torch.device(device)
    pred = F1Accumulator(data.relation_names)
    det = F1Accumulator(data.relation_names)
    det_seen = F1Accumulator(data.relation_names)  # only segments with points in that observation
    pairs_all = pairs_seen = 0
    env = [0, 0, 0]
    has_env = True
    for start in range(0, len(data), batch_size):
        batch = batch_of(data, torch.arange(start, min(start + batch_size, len(data))), device)
        pts, mask, b, t1 = flatten_steps(batch)
        n = mask.shape[1]
        ids = torch.arange(n, device=device).expand(b * t1, n)
        lat = model.encode(pts, mask, ids)
        rel = batch["relations"].reshape(b * t1, n, n, -1)
        rl = model.relation_logits(lat).cpu()
        det.add(rl, rel.cpu(), pair_mask(mask).cpu())
        seen = observed(pts, mask)  # (B*T1, N)
        det_seen.add(rl, rel.cpu(), pair_mask(seen).cpu())
        pairs_all += int(pair_mask(mask).sum())
        pairs_seen += int(pair_mask(seen).sum())
        mv = model.movable_logits(lat)
        if mv is None:
            has_env = False
        else:
            movable = batch["movable"][:, None].expand(b, t1, n).reshape(b * t1, n)
            fixed_pred, fixed_true = (mv <= 0)[mask], (~movable)[mask]
            env[0] += int((fixed_pred & fixed_true).sum())
            env[1] += int((fixed_pred & ~fixed_true).sum())
            env[2] += int((~fixed_pred & fixed_true).sum())
        t = t1 - 1
        sb = torch.arange(b, device=device).repeat_interleave(t)
        ss = torch.arange(t, device=device).repeat(b)
        nxt = model.step(latent_index(lat, sb * t1 + ss), batch["skill"][sb, ss], batch["target"][sb, ss], batch["action"][sb, ss])
        pred.add(model.relation_logits(nxt).cpu(), rel[sb * t1 + ss + 1].cpu(), pair_mask(batch["mask"][sb]).cpu())
    pp, dd = pred.per_relation(), det.per_relation()
    return {
        "prediction_f1": pred.micro(), "detection_f1": det.micro(), "detection_f1_observed": det_seen.micro(),
        "observed_pair_fraction": pairs_seen / max(pairs_all, 1),
        "prediction_f1_macro": pred.macro(), "detection_f1_macro": det.macro(),
        "env_f1": f1(*env) if has_env else None,
        "per_relation": {r: {"prediction": pp[r], "detection": dd[r]} for r in data.relation_names},
        "transitions": len(data) * data.steps, "observations": len(data) * (data.steps + 1),
    }


MARGIN_BANDS = ((0.0, 0.01), (0.01, 0.03), (0.03, 0.10), (0.10, float("inf")))  # m
MARGIN_NAMES = ("under 1 cm", "1-3 cm", "3-10 cm", "10 cm or more")


def _encoded(model: LatentModel, data: SequenceData, batch_size: int):
    """Per batch of sequences (IDs 0..N-1): its first sequence's index, the batch, its observations flattened over steps
    (points, mask), B, T+1, their encodings and relations (B*T1, N, N, R)."""
    for start in range(0, len(data), batch_size):
        batch = batch_of(data, torch.arange(start, min(start + batch_size, len(data))), torch.device("cpu"))
        pts, mask, b, t1 = flatten_steps(batch)
        n = mask.shape[1]
        yield start, batch, pts, mask, b, t1, model.encode(pts, mask, torch.arange(n).expand(b * t1, n)), batch["relations"].reshape(b * t1, n, n, -1)


def _report(groups: dict[str, F1Accumulator], order: list[str]) -> dict[str, Any]:
    return {name: {"pairs": int(groups[name].tp.sum() + groups[name].fn.sum()), "decisions": int(groups[name].decisions.sum()),
                   "error_rate": groups[name].error_rate(), "f1": groups[name].micro(), "per_relation": groups[name].per_relation()}
            for name in order}


@torch.no_grad()
def breakdown(model: LatentModel, data: SequenceData, batch_size: int = 32) -> dict[str, Any]:
    """Where the detection errors are: F1 per relation for pairs whose segments the camera both saw, those of them with a
    segment seen by fewer than K points (occluded, at the image border or small), pairs with a hidden one
    (``--no-carry`` data: no points), per scene size (segments in the scene), per distance of the pair from the
    ground-truth rule's decision boundary (``tamp.relations.rule_margins``; pairs both seen, every relation but
    ``boundary``), and for pairs of an object on top of another movable one with a fixture (the top of a stack
    against the table or the board under the stack)."""
    from tamp.relations import RELATION_INDEX, rule_margins

    model.eval()
    groups: dict[str, F1Accumulator] = {}

    def acc(name: str) -> F1Accumulator:
        return groups.setdefault(name, F1Accumulator(data.relation_names))

    for start, batch, pts, mask, b, t1, lat, rel in _encoded(model, data, batch_size):
        n = mask.shape[1]
        logits = model.relation_logits(lat)
        seen = observed(pts, mask)
        # fewer visible points than K (occluded, cut by the image border, or small): the sampler repeated them, so the
        # first point comes again
        few = seen & (pts[:, :, 1:] == pts[:, :, :1]).all(-1).any(-1)
        both = pair_mask(seen)
        acc("pairs both seen").add(logits, rel, both)
        acc("pairs both seen, one with few points").add(logits, rel, both & (few[:, :, None] | few[:, None, :]))
        acc("pairs with a hidden segment").add(logits, rel, pair_mask(mask) & ~both)
        if data.boxes is not None:
            bx = data.boxes[start:start + batch_size].reshape(b * t1, n, 2, 3).numpy()
            margin = torch.from_numpy(np.abs(rule_margins(bx[:, :, 0], bx[:, :, 1])))  # (B*T1, N, N, R), NaN: no margin
            for (lo, hi), name in zip(MARGIN_BANDS, MARGIN_NAMES):
                acc(f"pairs both seen, {name} from the rule's boundary").add(logits, rel, both[..., None] & (margin >= lo) & (margin < hi))
        above, contact = rel[..., RELATION_INDEX["above"]].bool(), rel[..., RELATION_INDEX["contact"]].bool()
        movable = batch["movable"][:, None].expand(b, t1, n).reshape(b * t1, n)
        stacked = (above & contact & movable[:, None, :]).any(-1)  # (B*T1, N): rests on a movable object
        acc("pairs of a stacked object and a fixture").add(logits, rel, pair_mask(mask) & stacked[:, :, None] & ~movable[:, None, :])
        sizes = mask.sum(1)
        for k in sizes.unique().tolist():
            rows = sizes == k
            acc(f"scenes of {k} segments").add(logits[rows], rel[rows], pair_mask(mask[rows]))
    return _report(groups, sorted(groups, key=lambda g: (g.startswith("scenes"), int(g.split()[2]) if g.startswith("scenes") else 0)))


@torch.no_grad()
def prediction_breakdown(model: LatentModel, data: SequenceData, batch_size: int = 32) -> dict[str, Any]:
    """Where the one-step prediction errors are: F1 of the predicted relations for the pairs with the moved object and for
    the others, per skill; among the others, the decisions the step changed (knock-ons: an object pushed along, a stack
    top falling) and, as a reference, the others decoded from the state before the step (no change predicted); and the
    pairs with a segment hidden before or after the step."""
    model.eval()
    groups: dict[str, F1Accumulator] = {}

    def acc(name: str) -> F1Accumulator:
        return groups.setdefault(name, F1Accumulator(data.relation_names))

    names = list(model.config.skills)
    for _, batch, pts, mask, b, t1, lat, rel in _encoded(model, data, batch_size):
        seen = observed(pts, mask)
        sb, ss = torch.arange(b).repeat_interleave(t1 - 1), torch.arange(t1 - 1).repeat(b)
        cur, nxt_i = sb * t1 + ss, sb * t1 + ss + 1
        target, skill = batch["target"][sb, ss], batch["skill"][sb, ss]
        before = latent_index(lat, cur)
        logits = model.relation_logits(model.step(before, skill, target, batch["action"][sb, ss]))
        truth, pm = rel[nxt_i], pair_mask(batch["mask"][sb])
        moved = torch.zeros_like(pm[..., 0])
        moved[torch.arange(len(target)), target] = True
        with_moved = pm & (moved[:, :, None] | moved[:, None, :])
        others = pm & ~with_moved
        acc("pairs with the moved object").add(logits, truth, with_moved)
        acc("other pairs").add(logits, truth, others)
        acc("other pairs, the step changed the relation").add(logits, truth, others[..., None] & (rel[cur] != truth))
        acc("other pairs, no change predicted (the state before)").add(model.relation_logits(before), truth, others)
        for k, name in enumerate(names):
            sk = (skill == k)[:, None, None]
            acc(f"{name}: pairs with the moved object").add(logits, truth, with_moved & sk)
            acc(f"{name}: other pairs").add(logits, truth, others & sk)
        acc("pairs with a segment hidden before the step").add(logits, truth, pm & ~pair_mask(seen[cur]))
        acc("pairs seen before, with a segment hidden after").add(logits, truth, pm & pair_mask(seen[cur]) & ~pair_mask(seen[nxt_i]))
    return _report(groups, list(groups))
