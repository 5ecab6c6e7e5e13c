"""Training with the paper's losses, evaluation, and the run folder.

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
  and 6D rotation) on observed and rolled-out latents.

A run folder holds ``train_config.json``, ``metrics.csv``, ``curves.png``,
``last/`` (a checkpoint plus optimizer and loop state, written every epoch and
on interrupt) and ``best/`` (the best validation score so far).
"""

from __future__ import annotations

import csv
import io
import json
import math
import logging
import os
import platform
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from tamp.data.generate import load_manifest
from tamp.io import atomic_write_bytes, atomic_write_json
from tamp.models import LatentModel, build_model, model_config
from tamp.models.common import latent_index, pair_mask
from tamp.training.checkpoint import CONFIG, CheckpointError, load_checkpoint, load_training_state, resolve_checkpoint, save_checkpoint
from tamp.training.data import SequenceData, load_sequences, split_by_episode
from tamp.training.metrics import F1Accumulator, f1

log = logging.getLogger(__name__)


class TrainingError(RuntimeError):
    pass


@dataclass
class TrainConfig:
    data: list[str]
    model: str = "erdt"
    epochs: int = 10
    batch_size: int = 16
    lr: float = 3e-4
    lr_schedule: str = "cosine"  # "cosine": decays to lr_min_fraction * lr over the epochs; "constant"
    lr_min_fraction: float = 0.05
    seed: int = 0
    val_fraction: float = 0.1
    latent_weight: float = 1.0
    pose_loss: bool = False
    pose_weight: float = 1.0
    grad_clip: float = 1.0
    device: str = "auto"
    model_overrides: dict[str, Any] = field(default_factory=dict)
    init: str | None = None  # start from these weights (a checkpoint folder or shipped name): fine-tuning

    def validate(self) -> None:
        if self.epochs < 1:
            raise ValueError(f"epochs={self.epochs}: need at least 1")
        if self.batch_size < 1:
            raise ValueError(f"batch_size={self.batch_size}: need at least 1")
        if not (self.lr > 0):
            raise ValueError(f"lr={self.lr}: must be positive")
        if self.lr_schedule not in ("cosine", "constant"):
            raise ValueError(f"lr_schedule {self.lr_schedule!r} not 'cosine' or 'constant'")
        if not (0.0 <= self.val_fraction < 1.0):
            raise ValueError(f"val_fraction={self.val_fraction}: expected [0, 1)")
        if self.device not in ("auto", "cpu", "cuda"):
            raise ValueError(f"device {self.device!r} not auto, cpu or cuda")

    def comparable(self) -> dict[str, Any]:
        """Everything that must match to resume (all but the epoch count and device)."""
        d = asdict(self)
        d.pop("epochs")
        d.pop("device")
        return d


def _bce(logits: Tensor, target: Tensor) -> Tensor:
    if logits.numel() == 0:
        return logits.sum() * 0.0
    return F.binary_cross_entropy_with_logits(logits, target.float())


def _flat(batch: dict[str, Tensor]) -> tuple[Tensor, Tensor, int, int]:
    b, t1, n = batch["points"].shape[:3]
    mask = batch["mask"][:, None].expand(b, t1, n).reshape(b * t1, n)  # (B*T1, N)
    return batch["points"].reshape(b * t1, n, *batch["points"].shape[3:]), mask, b, t1


def observed(points: Tensor, mask: Tensor) -> Tensor:
    """(B, N) real segments the camera saw: a segment it saw nothing of has all-zero points (B, N, K, 3)."""
    return mask & (points.abs().sum((-1, -2)) > 0)


def compute_losses(model: LatentModel, batch: dict[str, Tensor], ids: Tensor, latent_weight: float, pose_weight: float) -> dict[str, Tensor]:
    """Loss terms of one batch (see the module docstring); ``total`` is their weighted sum."""
    pts, mask, b, t1 = _flat(batch)
    seen = observed(pts, mask)  # (B*T1, N)
    t = t1 - 1
    n = mask.shape[1]
    flat_ids = ids[:, None].expand(b, t1, n).reshape(b * t1, n)
    lat = model.encode(pts, mask, flat_ids)
    rel = batch["relations"].reshape(b * t1, n, n, -1)  # (B*T1, N, N, R)
    movable = batch["movable"][:, None].expand(b, t1, n).reshape(b * t1, n)
    pose = batch["pose"].reshape(b * t1, n, -1)
    out: dict[str, Tensor] = {}

    def decode_terms(latent: Any, idx: Tensor, m: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        pm = pair_mask(m)
        r = _bce(model.relation_logits(latent)[pm], rel[idx][pm])
        mv = model.movable_logits(latent)
        e = _bce(mv[m], movable[idx][m]) if mv is not None else r * 0.0
        ph = model.pose(latent)
        p = ((ph - pose[idx]) ** 2).mean(-1)[m].mean() if ph is not None else r * 0.0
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
    }


def random_ids(b: int, n: int, max_segments: int, gen: torch.Generator) -> Tensor:
    """(B, N) distinct segment IDs per scene drawn from range(max_segments)."""
    return torch.rand(b, max_segments, generator=gen).argsort(-1)[:, :n]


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
        pts, mask, b, t1 = _flat(batch)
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


def _data_stats(dirs: list[str]) -> list[dict[str, Any]]:
    out = []
    for d in dirs:
        m = load_manifest(Path(d))
        out.append({
            "path": str(d), "domain": m["domain"], "seed": m["seed"], "episodes": m["totals"]["episodes"],
            "transitions": m["totals"]["transitions"], "steps": m["config"]["steps"], "code_version": m["code_version"],
        })
    return out


def _hardware(device: torch.device) -> str:
    if device.type == "cuda":
        return f"{torch.cuda.get_device_name(device)} (CUDA)"
    return f"{platform.machine()} CPU, {torch.get_num_threads()} threads"


METRIC_COLUMNS = ["epoch", "loss", "detection", "prediction", "latent", "env", "pose", "val_prediction_f1",
                  "val_detection_f1", "val_env_f1", "epoch_s", "transitions_per_s"]


def _plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = [r["epoch"] for r in rows]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for k in ("loss", "detection", "prediction", "latent", "env"):
        ax[0].plot(ep, [float(r[k]) for r in rows], label=k, marker="o", ms=3)
    ax[0].set_yscale("log")
    ax[0].set_xlabel("epoch")
    ax[0].set_title("training losses")
    ax[0].legend(fontsize=8)
    for k in ("val_prediction_f1", "val_detection_f1", "val_env_f1"):
        vals = [float(r[k]) if r[k] not in ("", None) else np.nan for r in rows]
        ax[1].plot(ep, vals, label=k.replace("val_", ""), marker="o", ms=3)
    ax[1].set_ylim(0, 1.02)
    ax[1].set_xlabel("epoch")
    ax[1].set_title("validation F1")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def train(cfg: TrainConfig, out: str | Path, resume: bool = False, progress: Callable[[str, int, int], None] | None = None) -> dict[str, Any]:
    """Train (or resume) into the run folder ``out``; returns the final validation metrics.

    Under ``torchrun`` (WORLD_SIZE > 1) it trains data-parallel: every rank
    takes its share of each epoch's batches; rank 0 evaluates and writes.
    """
    cfg.validate()
    out = Path(out)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    use_cuda = cfg.device == "cuda" or (cfg.device == "auto" and torch.cuda.is_available())
    if cfg.device == "cuda" and not torch.cuda.is_available():
        raise TrainingError("--device cuda, but CUDA is not available")
    if world > 1:
        import torch.distributed as dist

        dist.init_process_group("nccl" if use_cuda else "gloo")
    device = torch.device(f"cuda:{int(os.environ.get('LOCAL_RANK', '0'))}" if use_cuda else "cpu")
    torch.manual_seed(cfg.seed)

    data = load_sequences(cfg.data)
    train_idx, val_idx = split_by_episode(data, cfg.val_fraction, cfg.seed)
    if len(train_idx) == 0:
        raise TrainingError("no training sequences after the validation split")
    mcfg = model_config(cfg.model, skills=data.skills, points=int(data.points.shape[3]), pose_head=cfg.pose_loss, **cfg.model_overrides)
    model = build_model(mcfg).to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    start_epoch, best, rows, elapsed = 1, -1.0, [], 0.0
    init_meta: dict[str, Any] | None = None
    last, best_dir = out / "last", out / "best"

    if resume and (last / "train_state.json").exists():
        saved = json.loads((out / "train_config.json").read_text())
        saved.setdefault("lr_schedule", "constant")  # runs from before learning-rate schedules
        saved_cfg = TrainConfig(**saved)
        if saved_cfg.comparable() != cfg.comparable():
            diff = {k: (v, cfg.comparable()[k]) for k, v in saved_cfg.comparable().items() if cfg.comparable()[k] != v}
            raise TrainingError(f"{out}: --resume with other settings {diff}; use the original flags or a new --out")
        loaded, _ = load_checkpoint(last, cfg.model, device=str(device))
        model.load_state_dict(loaded.state_dict())
        state = load_training_state(last, optimizer)
        start_epoch, best, elapsed = state["next_epoch"], state["best"], state["elapsed_s"]
        rows = _read_rows(out / "metrics.csv")[: start_epoch - 1]
    elif (last / CONFIG).exists() and not resume:
        raise TrainingError(f"{out} already holds a run; pass --resume to continue it or choose another --out")
    else:
        init_meta = _load_init(cfg, model, device)
    if cfg.init and init_meta is None:  # resumed: the first epoch recorded where the weights came from
        init_meta = json.loads((last / CONFIG).read_text()).get("init")
    if world > 1:  # every rank has looked at --out before rank 0 writes into it
        import torch.distributed as dist

        dist.barrier()
    net: nn.Module = LossModule(model, cfg.latent_weight if cfg.latent_weight else 0.0, cfg.pose_weight)
    if world > 1:
        from torch.nn.parallel import DistributedDataParallel

        net = DistributedDataParallel(net, find_unused_parameters=True)
    stats = _data_stats(cfg.data)
    extra_base = {"data": stats, "train": asdict(cfg), "hardware": _hardware(device), "world_size": world}
    if init_meta is not None:
        extra_base["init"] = init_meta
    metrics: dict[str, Any] = {}
    epoch = start_epoch
    fresh = not out.exists()
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(out / "train_config.json", asdict(cfg))
    try:
        for epoch in range(start_epoch, cfg.epochs + 1):
            t0 = time.perf_counter()
            for group in optimizer.param_groups:
                group["lr"] = epoch_lr(cfg, epoch)
            model.train()
            order = train_idx[torch.from_numpy(np.random.default_rng([cfg.seed, epoch]).permutation(len(train_idx)))]
            batches = [order[i : i + cfg.batch_size] for i in range(0, len(order), cfg.batch_size)]
            if world > 1:
                batches = batches[: len(batches) // world * world][rank::world]
            gen = torch.Generator().manual_seed(cfg.seed * 100_003 + epoch)
            sums: dict[str, float] = {}
            for k, idx in enumerate(batches):
                batch = batch_of(data, idx, device)
                ids = random_ids(len(idx), data.mask.shape[1], mcfg.max_segments, gen).to(device)
                parts = net(batch, ids)
                loss = parts["total"]
                if not torch.isfinite(loss):
                    raise TrainingError(
                        f"non-finite loss ({float(loss.detach())}) at epoch {epoch}, batch {k}; stopped. "
                        f"The last good checkpoint is {last if last.exists() else 'none (first epoch)'}"
                    )
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.grad_clip:
                    torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                optimizer.step()
                for name, v in parts.items():
                    sums[name] = sums.get(name, 0.0) + float(v.detach())
                if progress is not None and rank == 0:
                    progress(f"epoch {epoch}/{cfg.epochs} loss {sums['total'] / (k + 1):.3f}", k + 1, len(batches))
            dt = time.perf_counter() - t0
            elapsed += dt
            if rank == 0:
                metrics = evaluate(model, data.subset(val_idx), device=device) if len(val_idx) else {}
                nb = max(len(batches), 1)
                row = {
                    "epoch": epoch, "loss": sums.get("total", 0) / nb, **{k: sums.get(k, 0) / nb for k in ("detection", "prediction", "latent", "env", "pose")},
                    "val_prediction_f1": metrics.get("prediction_f1", ""), "val_detection_f1": metrics.get("detection_f1", ""),
                    "val_env_f1": metrics.get("env_f1", "") if metrics.get("env_f1") is not None else "",
                    "epoch_s": dt, "transitions_per_s": len(batches) * cfg.batch_size * world * data.steps / max(dt, 1e-9),
                }
                rows.append(row)
                _write_rows(out / "metrics.csv", rows)
                _plot(rows, out / "curves.png")
                extra = dict(extra_base, epoch=epoch, metrics=metrics, training_time_s=elapsed)
                score = (metrics.get("prediction_f1", 0) or 0) + (metrics.get("detection_f1", 0) or 0)
                _save(last, model, optimizer, extra, {"next_epoch": epoch + 1, "best": max(best, score), "elapsed_s": elapsed})
                if score > best:
                    best = score
                    save_checkpoint(best_dir, model, extra)
                log.info("epoch %d: loss %.4f, val prediction F1 %s", epoch, row["loss"], metrics.get("prediction_f1"))
            if world > 1:
                import torch.distributed as dist

                dist.barrier()
    except KeyboardInterrupt:
        if rank == 0:
            extra = dict(extra_base, epoch=epoch - 1, metrics=metrics, training_time_s=elapsed, interrupted=True)
            _save(last, model, optimizer, extra, {"next_epoch": epoch, "best": best, "elapsed_s": elapsed})
        raise
    except Exception:
        if rank == 0 and not (last / CONFIG).exists():  # failed before its first checkpoint: leave no run behind
            (out / "train_config.json").unlink(missing_ok=True)
            if fresh and not any(out.iterdir()):
                out.rmdir()
        raise
    finally:
        if world > 1:
            import torch.distributed as dist

            if dist.is_initialized():
                dist.destroy_process_group()
    return metrics


def _load_init(cfg: TrainConfig, model: LatentModel, device: torch.device) -> dict[str, Any] | None:
    """Copy the weights of ``cfg.init`` into ``model``; returns where they came from, for the run's config."""
    if not cfg.init:
        return None
    try:
        loaded, meta = load_checkpoint(cfg.init, cfg.model, device=str(device))
    except CheckpointError as exc:
        raise TrainingError(f"--init: {exc}") from None
    want, have = model.config.to_dict(), loaded.config.to_dict()
    diff = sorted(k for k in set(want) | set(have) if want.get(k) != have.get(k))
    if diff:
        shown = ", ".join(f"{k}={have.get(k)!r} there, {want.get(k)!r} here" for k in diff[:4])
        raise TrainingError(f"--init {cfg.init}: the model differs from the one these flags build ({shown}); pass the checkpoint's --set values")
    model.load_state_dict(loaded.state_dict())
    keep = ("code_version", "data", "train", "epoch", "training_time_s", "hardware", "init")
    return {"checkpoint": str(resolve_checkpoint(cfg.init)), **{k: meta[k] for k in keep if k in meta}}


def epoch_lr(cfg: TrainConfig, epoch: int) -> float:
    """Learning rate of epoch 1..E: constant, or cosine from lr down to lr_min_fraction * lr."""
    if cfg.lr_schedule == "constant":
        return cfg.lr
    f = cfg.lr_min_fraction
    return cfg.lr * (f + (1.0 - f) * 0.5 * (1.0 + math.cos(math.pi * (epoch - 1) / max(cfg.epochs - 1, 1))))


def _save(path: Path, model: LatentModel, optimizer: torch.optim.Optimizer, extra: dict[str, Any], state: dict[str, Any]) -> None:
    save_checkpoint(path, model, extra, optimizer=optimizer, train_state=state)


def _write_rows(path: Path, rows: list[dict[str, Any]]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=METRIC_COLUMNS)
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    atomic_write_bytes(path, buf.getvalue().encode())


def _read_rows(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    with open(path) as f:
        return [dict(r, epoch=int(r["epoch"])) for r in csv.DictReader(f)]
