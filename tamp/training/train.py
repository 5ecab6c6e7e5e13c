"""Training with the paper's losses (``tamp.training.losses``: detection, latent consistency, prediction, pose) into a run folder.

A run folder holds ``train_config.json``, ``metrics.csv``, ``curves.png``,
``last/`` (a checkpoint plus optimizer and loop state, written every epoch and
on interrupt) and ``best/`` (the best validation score so far).
"""

from __future__ import annotations

import json
import math
import logging
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from torch import nn

from tamp.io import atomic_write_json
from tamp.models import LatentModel, build_model, model_config
from tamp.training.checkpoint import CONFIG, CheckpointError, load_checkpoint, load_training_state, resolve_checkpoint, save_checkpoint
from tamp.training.data import load_sequences, split_by_episode
from tamp.training.evaluation import evaluate
from tamp.training.losses import LossModule, batch_of, random_ids
from tamp.training.runfolder import data_stats, hardware, plot_curves, read_metrics, write_metrics

__all__ = ["TrainConfig", "TrainingError", "epoch_lr", "evaluate", "train"]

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
    add_skill: str | None = None  # with init: train only this new skill's dynamics, everything else frozen (training/add_skill.py)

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
        fixed = sorted({"skills", "points", "relations", "pose_head"} & set(self.model_overrides))
        if fixed:
            raise ValueError(f"--set {', '.join(fixed)}: taken from the data (pose_head: --pose-loss), not set by hand")
        model_config(self.model, **self.model_overrides)  # an unknown --set key or model name fails before the data are read
        if self.model_overrides.get("outline") and not self.pose_loss:
            raise ValueError("--set outline=true needs --pose-loss: its boundary reads the pose head's centres")
        if self.add_skill and not self.init:
            raise ValueError(f"--add-skill {self.add_skill} needs --init CHECKPOINT: the model the skill is added to")
        if self.add_skill and self.model_overrides:
            raise ValueError("--add-skill keeps the checkpoint's architecture; leave out --set")

    def comparable(self) -> dict[str, Any]:
        """Everything that must match to resume (all but the epoch count and device)."""
        d = asdict(self)
        d.pop("epochs")
        d.pop("device")
        return d


def train(cfg: TrainConfig, out: str | Path, resume: bool = False, progress: Callable[[str, int, int], None] | None = None) -> dict[str, Any]:
    """Train (or resume) into the run folder ``out``; returns the final validation metrics.

    Under ``torchrun`` (WORLD_SIZE > 1) it trains data-parallel: every rank
    takes its share of each epoch's batches; rank 0 evaluates and writes.
    """
    cfg.validate()
    return _Trainer(cfg, Path(out), progress).run(resume)


def _distributed() -> Any:
    import torch.distributed as dist

    return dist


class _Trainer:
    """One training run: the model, optimizer and data, the epoch loop, and what each epoch writes."""

    def __init__(self, cfg: TrainConfig, out: Path, progress: Callable[[str, int, int], None] | None) -> None:
        self.cfg, self.out, self.progress = cfg, out, progress
        self.world = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        use_cuda = cfg.device == "cuda" or (cfg.device == "auto" and torch.cuda.is_available())
        if cfg.device == "cuda" and not torch.cuda.is_available():
            raise TrainingError("--device cuda, but CUDA is not available")
        if self.world > 1:
            _distributed().init_process_group("nccl" if use_cuda else "gloo")
        self.device = torch.device(f"cuda:{int(os.environ.get('LOCAL_RANK', '0'))}" if use_cuda else "cpu")
        torch.manual_seed(cfg.seed)
        self.added: dict[str, Any] | None = None
        if cfg.add_skill:
            from tamp.training.add_skill import model_with_skill

            self.model, skills, self.added = model_with_skill(cfg.init, cfg.add_skill, _data_skills(cfg.data), self.device)
            self.data = load_sequences(cfg.data, skills=skills, max_segments=self.model.config.max_segments)
            self.mcfg = self.model.config
        else:
            self.data = load_sequences(cfg.data)
            self.mcfg = model_config(cfg.model, skills=self.data.skills, points=int(self.data.points.shape[3]), pose_head=cfg.pose_loss,
                                     **cfg.model_overrides)
            self.model = build_model(self.mcfg).to(self.device)
        self.train_idx, self.val_idx = split_by_episode(self.data, cfg.val_fraction, cfg.seed)
        if len(self.train_idx) == 0:
            raise TrainingError("no training sequences after the validation split")
        self.optimizer = torch.optim.Adam([q for q in self.model.parameters() if q.requires_grad], lr=cfg.lr)
        self.last, self.best_dir = out / "last", out / "best"
        self.start_epoch, self.best, self.rows, self.elapsed = 1, -1.0, [], 0.0
        self.metrics: dict[str, Any] = {}

    def _restore(self, resume: bool) -> dict[str, Any] | None:
        """Load the last epoch's state (``resume``) or the ``--init`` weights; returns where the weights came from."""
        cfg, out, last = self.cfg, self.out, self.last
        init_meta: dict[str, Any] | None = None
        if resume and (last / "train_state.json").exists():
            saved = json.loads((out / "train_config.json").read_text())
            saved.setdefault("lr_schedule", "constant")  # runs from before learning-rate schedules
            saved_cfg = TrainConfig(**saved)
            if saved_cfg.comparable() != cfg.comparable():
                diff = {k: (v, cfg.comparable()[k]) for k, v in saved_cfg.comparable().items() if cfg.comparable()[k] != v}
                raise TrainingError(f"{out}: --resume with other settings {diff}; use the original flags or a new --out")
            loaded, _ = load_checkpoint(last, cfg.model, device=str(self.device))
            self.model.load_state_dict(loaded.state_dict())
            state = load_training_state(last, self.optimizer)
            self.start_epoch, self.best, self.elapsed = state["next_epoch"], state["best"], state["elapsed_s"]
            self.rows = read_metrics(out / "metrics.csv")[: self.start_epoch - 1]
        elif (last / CONFIG).exists() and not resume:
            raise TrainingError(f"{out} already holds a run; pass --resume to continue it or choose another --out")
        else:
            init_meta = self.added if self.added is not None else _load_init(cfg, self.model, self.device)
        if cfg.init and init_meta is None:  # resumed: the first epoch recorded where the weights came from
            init_meta = json.loads((last / CONFIG).read_text()).get("init")
        return init_meta

    def run(self, resume: bool) -> dict[str, Any]:
        cfg, out = self.cfg, self.out
        init_meta = self._restore(resume)
        if self.world > 1:  # every rank has looked at --out before rank 0 writes into it
            _distributed().barrier()
        self.net: nn.Module = LossModule(self.model, cfg.latent_weight if cfg.latent_weight else 0.0, cfg.pose_weight)
        if self.world > 1:
            from torch.nn.parallel import DistributedDataParallel

            self.net = DistributedDataParallel(self.net, find_unused_parameters=True)
        self.extra_base = {"data": data_stats(cfg.data), "train": asdict(cfg), "hardware": hardware(self.device), "world_size": self.world}
        if init_meta is not None:
            self.extra_base["init"] = init_meta
        epoch = self.start_epoch
        fresh = not out.exists()
        if self.rank == 0:
            out.mkdir(parents=True, exist_ok=True)
            atomic_write_json(out / "train_config.json", asdict(cfg))
        try:
            for epoch in range(self.start_epoch, cfg.epochs + 1):
                sums, n_batches, dt = self._epoch(epoch)
                self.elapsed += dt
                if self.rank == 0:
                    self._record(epoch, sums, n_batches, dt)
                if self.world > 1:
                    _distributed().barrier()
        except KeyboardInterrupt:
            if self.rank == 0:
                extra = dict(self.extra_base, epoch=epoch - 1, metrics=self.metrics, training_time_s=self.elapsed, interrupted=True)
                _save(self.last, self.model, self.optimizer, extra, {"next_epoch": epoch, "best": self.best, "elapsed_s": self.elapsed})
            raise
        except Exception:
            if self.rank == 0 and not (self.last / CONFIG).exists():  # failed before its first checkpoint: leave no run behind
                (out / "train_config.json").unlink(missing_ok=True)
                if fresh and not any(out.iterdir()):
                    out.rmdir()
            raise
        finally:
            if self.world > 1 and _distributed().is_initialized():
                _distributed().destroy_process_group()
        return self.metrics

    def _epoch(self, epoch: int) -> tuple[dict[str, float], int, float]:
        """One pass over this rank's share of the training batches; returns the summed loss terms, the batch count and the time."""
        cfg, data = self.cfg, self.data
        t0 = time.perf_counter()
        for group in self.optimizer.param_groups:
            group["lr"] = epoch_lr(cfg, epoch)
        self.model.train()
        order = self.train_idx[torch.from_numpy(np.random.default_rng([cfg.seed, epoch]).permutation(len(self.train_idx)))]
        batches = [order[i : i + cfg.batch_size] for i in range(0, len(order), cfg.batch_size)]
        if self.world > 1:
            batches = batches[: len(batches) // self.world * self.world][self.rank :: self.world]
        gen = torch.Generator().manual_seed(cfg.seed * 100_003 + epoch)
        sums: dict[str, float] = {}
        for k, idx in enumerate(batches):
            batch = batch_of(data, idx, self.device)
            ids = random_ids(len(idx), data.mask.shape[1], self.mcfg.max_segments, gen).to(self.device)
            parts = self.net(batch, ids)
            loss = parts["total"]
            if not torch.isfinite(loss):
                raise TrainingError(
                    f"non-finite loss ({float(loss.detach())}) at epoch {epoch}, batch {k}; stopped. "
                    f"The last good checkpoint is {self.last if self.last.exists() else 'none (first epoch)'}"
                )
            if loss.requires_grad:  # adding a skill, a batch without its steps trains nothing
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.grad_clip:
                    torch.nn.utils.clip_grad_norm_(self.model.parameters(), cfg.grad_clip)
                self.optimizer.step()
            for name, v in parts.items():
                sums[name] = sums.get(name, 0.0) + float(v.detach())
            if self.progress is not None and self.rank == 0:
                self.progress(f"epoch {epoch}/{cfg.epochs} loss {sums['total'] / (k + 1):.3f}", k + 1, len(batches))
        return sums, len(batches), time.perf_counter() - t0

    def _record(self, epoch: int, sums: dict[str, float], n_batches: int, dt: float) -> None:
        """Validate, append the epoch's row to metrics.csv and curves.png, save ``last/`` and, when better, ``best/``."""
        cfg, data = self.cfg, self.data
        metrics = evaluate(self.model, data.subset(self.val_idx), device=self.device) if len(self.val_idx) else {}
        self.metrics = metrics
        nb = max(n_batches, 1)
        row = {
            "epoch": epoch, "loss": sums.get("total", 0) / nb, **{k: sums.get(k, 0) / nb for k in ("detection", "prediction", "latent", "env", "pose")},
            "val_prediction_f1": metrics.get("prediction_f1", ""), "val_detection_f1": metrics.get("detection_f1", ""),
            "val_env_f1": metrics.get("env_f1", "") if metrics.get("env_f1") is not None else "",
            "epoch_s": dt, "transitions_per_s": n_batches * cfg.batch_size * self.world * data.steps / max(dt, 1e-9),
        }
        self.rows.append(row)
        write_metrics(self.out / "metrics.csv", self.rows)
        plot_curves(self.rows, self.out / "curves.png")
        extra = dict(self.extra_base, epoch=epoch, metrics=metrics, training_time_s=self.elapsed)
        score = (metrics.get("prediction_f1", 0) or 0) + (metrics.get("detection_f1", 0) or 0)
        _save(self.last, self.model, self.optimizer, extra, {"next_epoch": epoch + 1, "best": max(self.best, score), "elapsed_s": self.elapsed})
        if score > self.best:
            self.best = score
            save_checkpoint(self.best_dir, self.model, extra)
        log.info("epoch %d: loss %.4f, val prediction F1 %s", epoch, row["loss"], metrics.get("prediction_f1"))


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
    added = [k for k in diff if k in ADDED_HEADS and want.get(k) is True and not have.get(k)]
    diff = [k for k in diff if k not in added]
    if diff:
        shown = ", ".join(f"{k}={have.get(k)!r} there, {want.get(k)!r} here" for k in diff[:4])
        raise TrainingError(f"--init {cfg.init}: the model differs from the one these flags build ({shown}); pass the checkpoint's --set values")
    missing, unexpected = model.load_state_dict(loaded.state_dict(), strict=not added)
    new = tuple(ADDED_HEADS[k] for k in added)
    if unexpected or any(not key.startswith(new) for key in missing):
        raise TrainingError(f"--init {cfg.init}: weights do not fit the model ({(unexpected or missing)[:3]})")
    keep = ("code_version", "data", "train", "epoch", "training_time_s", "hardware", "init")
    out = {"checkpoint": str(resolve_checkpoint(cfg.init)), **{k: meta[k] for k in keep if k in meta}}
    return {**out, "added_heads": added} if added else out


# heads that ``--set NAME=true`` may add to an ``--init`` checkpoint built without them: they start untrained (the
# outline's correction at zero, so the loaded model decodes as before) and train with the rest
ADDED_HEADS = {"pose_head": "pose_head.", "outline": "outline_head.", "box_rules": "box_"}


def _data_skills(dirs: list[str]) -> dict[str, int]:
    """The skills the datasets' manifests name, with their encoding widths, in the order found."""
    from tamp.data.generate import load_manifest
    from tamp.skills.registry import get_skill

    out: dict[str, int] = {}
    for d in dirs:
        for s in load_manifest(Path(d))["config"]["skills"]:
            out.setdefault(s, get_skill(s).encoding_dim)
    return out


def epoch_lr(cfg: TrainConfig, epoch: int) -> float:
    """Learning rate of epoch 1..E: constant, or cosine from lr down to lr_min_fraction * lr."""
    if cfg.lr_schedule == "constant":
        return cfg.lr
    f = cfg.lr_min_fraction
    return cfg.lr * (f + (1.0 - f) * 0.5 * (1.0 + math.cos(math.pi * (epoch - 1) / max(cfg.epochs - 1, 1))))


def _save(path: Path, model: LatentModel, optimizer: torch.optim.Optimizer, extra: dict[str, Any], state: dict[str, Any]) -> None:
    save_checkpoint(path, model, extra, optimizer=optimizer, train_state=state)
