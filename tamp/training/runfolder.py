"""What a training run writes beside its checkpoints: ``metrics.csv``, ``curves.png`` and its data's provenance."""

from __future__ import annotations

import csv
import io
import platform
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tamp.data.generate import load_manifest
from tamp.io import atomic_write_bytes


def data_stats(dirs: list[str]) -> list[dict[str, Any]]:
    out = []
    for d in dirs:
        m = load_manifest(Path(d))
        out.append({
            "path": str(d), "domain": m["domain"], "seed": m["seed"], "episodes": m["totals"]["episodes"],
            "transitions": m["totals"]["transitions"], "steps": m["config"]["steps"], "code_version": m["code_version"],
        })
    return out


def hardware(device: torch.device) -> str:
    if device.type == "cuda":
        return f"{torch.cuda.get_device_name(device)} (CUDA)"
    n = torch.get_num_threads()
    return f"{platform.machine()} CPU, {n} thread{'' if n == 1 else 's'}"


METRIC_COLUMNS = ["epoch", "loss", "detection", "prediction", "latent", "env", "pose", "val_prediction_f1",
                  "val_detection_f1", "val_env_f1", "epoch_s", "transitions_per_s"]


def plot_curves(rows: list[dict[str, Any]], path: Path) -> None:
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


def write_metrics(path: Path, rows: list[dict[str, Any]]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=METRIC_COLUMNS)
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    atomic_write_bytes(path, buf.getvalue().encode())


def read_metrics(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    with open(path) as f:
        return [dict(r, epoch=int(r["epoch"])) for r in csv.DictReader(f)]
