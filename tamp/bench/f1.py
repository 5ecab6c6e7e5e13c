"""tamp bench f1: every model row trained with one recipe on the same data, F1 on the same held-out data, beside the paper.

Rows: the registry's families (``erdt``, ``erdt-trans-dec``, ``erdt-mlp-dyn``,
``ergnn``, ``rdgnn``, ``mlp``) plus ``erdt-pose`` (the pose-regression head and
loss) and ``erdt-no-latent`` (without the latent consistency loss). The data
are the table domain's: training episodes from seed 100 (the first episodes of
the shipped checkpoint's training set) and test episodes from seed 9100 with
``--no-carry`` (the shipped test set). Runs go to ``<out>/runs/<row>`` and are
resumed, so an interrupted benchmark continues where it stopped.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from tamp.bench.common import ensure_dataset, say
from tamp.bench.report import Report, figure, md_table
from tamp.argtypes import positive

# row -> (registry model, TrainConfig overrides)
ROWS: dict[str, tuple[str, dict[str, Any]]] = {
    "erdt": ("erdt", {}),
    "erdt-trans-dec": ("erdt-trans-dec", {}),
    "erdt-mlp-dyn": ("erdt-mlp-dyn", {}),
    "ergnn": ("ergnn", {}),
    "rdgnn": ("rdgnn", {}),
    "mlp": ("mlp", {}),
    "erdt-pose": ("erdt", {"pose_loss": True}),
    "erdt-no-latent": ("erdt", {"latent_weight": 0.0}),
}

# The paper's environment-aware table (prediction, detection, env); MLP and the no-latent-loss row
# exist only in its inter-object table (marked), the pose-supervised variant not at all.
PAPER: dict[str, tuple[float | None, float | None, float | None, str]] = {
    "erdt": (0.917, 0.959, 1.000, ""),
    "erdt-trans-dec": (0.846, 0.950, 1.000, ""),
    "erdt-mlp-dyn": (0.472, 0.957, 1.000, ""),
    "ergnn": (0.790, 0.950, 1.000, ""),
    "rdgnn": (0.795, 0.961, None, ""),
    "mlp": (0.678, 0.971, None, "inter-object table"),
    "erdt-pose": (None, None, None, ""),
    "erdt-no-latent": (0.693, 0.977, None, "inter-object table, RD-GNN w/o latent loss"),
}

RECIPES = {  # mode -> (train episodes, test episodes, epochs); full: the shipped checkpoint's data size and epochs
    "quick": (12, 4, 1),
    "full": (2000, 200, 30),
}
PLATEAU_GAIN = 0.005  # validation prediction F1 the last fifth of the epochs may still add for a row to count as plateaued


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rows", nargs="+", default=list(ROWS), choices=list(ROWS), help="model rows to train and evaluate")
    p.add_argument("--train", type=Path, default=None, help="training dataset (default: generated into OUT/data/train)")
    p.add_argument("--test", type=Path, default=None, help="test dataset (default: generated into OUT/data/test)")
    p.add_argument("--epochs", type=positive("--epochs", 10_000), default=None, help="override the mode's epochs")
    p.add_argument("--workers", type=positive("--workers", 256), default=2, help="data-generation workers")


def _trained(run: Path, cfg) -> bool:
    """True when ``run`` already holds ``cfg`` trained to its last epoch; a run of other settings is an error."""
    saved = run / "train_config.json"
    if saved.exists():
        from tamp.training.train import TrainConfig

        old = TrainConfig(**json.loads(saved.read_text()))
        if old.comparable() != cfg.comparable():
            diff = sorted(k for k, v in old.comparable().items() if cfg.comparable()[k] != v)
            raise ValueError(f"{run}: holds a run with other settings ({', '.join(diff)}); use another --out")
    state = run / "last" / "train_state.json"
    return state.exists() and json.loads(state.read_text()).get("next_epoch", 0) > cfg.epochs


def run(args: argparse.Namespace) -> Path:
    from tamp.data.generate import load_manifest

    mode = "quick" if args.quick else "full"
    n_train, n_test, epochs = RECIPES[mode]
    epochs = args.epochs or epochs
    out = Path(args.out)
    rep = Report(out, "f1", "Relation F1 of every model row (table domain, one recipe)", args.quick)
    for given in (args.train, args.test):  # a wrong path fails before anything is generated or trained
        if given is not None:
            load_manifest(Path(given))
    train_dir = args.train or ensure_dataset(out / "data" / "train", n_train, 100, workers=args.workers, domain="table", steps=3)
    test_dir = args.test or ensure_dataset(out / "data" / "test", n_test, 9100, workers=args.workers, domain="table", steps=3,
                                           carry_out_of_view=False)
    recipe = dict(batch_size=16, lr=1e-3, lr_schedule="cosine", seed=0, val_fraction=0.1)
    results = [_row(row, out, train_dir, test_dir, epochs, recipe) for row in args.rows]
    _report(rep, results, train_dir, test_dir, epochs, recipe)
    rep.data["rows"] = results
    return rep.save(_figure(results, mode))


def _row(row: str, out: Path, train_dir: Path, test_dir: Path, epochs: int, recipe: dict[str, Any]) -> dict[str, Any]:
    """Train one row (or reuse its finished run) and evaluate its best checkpoint on the test data."""
    from tamp.training.checkpoint import load_checkpoint
    from tamp.training.data import load_sequences
    from tamp.training.train import TrainConfig, evaluate, train

    model_name, extra = ROWS[row]
    cfg = TrainConfig(data=[str(train_dir)], model=model_name, epochs=epochs, **recipe, **extra)
    run_dir = out / "runs" / row
    t0 = time.perf_counter()
    if not _trained(run_dir, cfg):
        say(f"f1: training {row} ({epochs} epochs) into {run_dir}")
        train(cfg, run_dir, resume=(run_dir / "train_config.json").exists())
    state = json.loads((run_dir / "last" / "train_state.json").read_text())
    which = "best" if (run_dir / "best").exists() else "last"
    model, _ = load_checkpoint(run_dir / which)
    data = load_sequences([str(test_dir)], skills=model.config.skills, max_segments=model.config.max_segments)
    m = evaluate(model, data)
    say(f"f1: {row}: prediction {m['prediction_f1']:.3f}, detection {m['detection_f1']:.3f}")
    return {"row": row, "model": model_name, "train": {k: v for k, v in cfg.__dict__.items() if k != "data"},
            "train_time_s": float(state.get("elapsed_s", time.perf_counter() - t0)), **plateau(run_dir / "metrics.csv"),
            "checkpoint": str(run_dir / which), **{k: m[k] for k in ("prediction_f1", "detection_f1", "env_f1", "per_relation")},
            "test_transitions": m["transitions"]}


def plateau(metrics_csv: Path) -> dict[str, Any]:
    """The validation prediction F1 curve of a run (``metrics.csv``), and whether it has plateaued: the best of its last
    fifth of epochs (at least 3) beats the best before them by under ``PLATEAU_GAIN``. ``late_gain`` is None for a run
    too short to tell (fewer than 6 epochs), which never counts as plateaued."""
    import csv

    with open(metrics_csv, newline="") as f:
        curve = [float(r["val_prediction_f1"]) for r in csv.DictReader(f) if r.get("val_prediction_f1") not in (None, "")]
    w = max(3, len(curve) // 5)
    gain = max(curve[-w:]) - max(curve[:-w]) if len(curve) >= 2 * w else None
    return {"val_curve": curve, "late_gain": gain, "plateaued": gain is not None and gain < PLATEAU_GAIN}


def _report(rep: Report, results: list[dict[str, Any]], train_dir: Path, test_dir: Path, epochs: int, recipe: dict[str, Any]) -> None:
    tm = json.loads((Path(train_dir) / "manifest.json").read_text())
    rep.add("Recipe", f"""
Training data `{train_dir}`: {tm['totals']['episodes']} episodes, {tm['totals']['transitions']} transitions, seed {tm['seed']}.
Test data `{test_dir}` (generated with a seed never used for training, `--no-carry`): {results[0]['test_transitions'] if results else 0} transitions.
Every row: {epochs} epochs, batch {recipe['batch_size']}, Adam lr {recipe['lr']} ({recipe['lr_schedule']}), seed {recipe['seed']},
validation split {recipe['val_fraction']} of episodes; the checkpoint with the best validation score is evaluated.
The first shipped `erdt-table` was trained on 6,000 transitions for 30 epochs (its model card); the full recipe matches that budget.
Training wall time of all rows: {sum(r['train_time_s'] for r in results) / 60:.0f} min (each run's own record; runs finished earlier are
reused, not retrained, so this command's run time can be shorter).""")
    rows = []
    for r in results:
        pp, pd, pe, note = PAPER[r["row"]]
        gain = "n/a" if r["late_gain"] is None else f"{r['late_gain']:+.3f} ({'plateaued' if r['plateaued'] else 'still rising'})"
        rows.append([r["row"], r["prediction_f1"], r["detection_f1"], r["env_f1"], pp, pd, pe, note, f"{r['train_time_s']:.0f}", gain])
    rep.add("F1 on held-out data", md_table(
        ["row", "prediction F1", "detection F1", "movable (env) F1", "paper prediction", "paper detection", "paper env", "paper source",
         "train s", "last fifth's val gain"], rows) + "\n\nn/a: the row has no movable head, or the paper has no such row. The last column: "
        f"what the best validation prediction F1 of the last fifth of the epochs adds to the best before them; under {PLATEAU_GAIN} "
        "counts as plateaued (the curves are the plot's right panel).")
    if results:
        rels = list(results[0]["per_relation"])
        rep.add("Prediction F1 per relation", md_table(["row", *rels], [[r["row"], *[r["per_relation"][k]["prediction"] for k in rels]]
                                                                        for r in results]))
    ranked = sorted(results, key=lambda r: -r["prediction_f1"])
    if ranked:
        base = {r["row"]: r["prediction_f1"] for r in results}
        order = " > ".join(f"{r['row']} ({r['prediction_f1']:.3f})" for r in ranked)
        others = [k for k in ("ergnn", "rdgnn", "erdt-mlp-dyn") if k in base]
        text = f"Prediction F1, best first: {order}."
        if "erdt" in base and others:
            paper_ok = all(base["erdt"] > base[k] for k in others)
            text += f"\n\nThe paper's ordering (erdt above {', '.join(others)}) {'holds' if paper_ok else 'does not hold'} here."
        rep.add("Ordering", text)


def _figure(results: list[dict[str, Any]], mode: str) -> Any:
    import numpy as np

    fig, (ax, cx) = figure(2, width=6.0, height=3.6)
    x = np.arange(len(results))
    w = 0.2
    for k, (key, label) in enumerate((("prediction_f1", "prediction"), ("detection_f1", "detection"))):
        ax.bar(x + (k - 1) * w, [r[key] for r in results], w, label=f"ours: {label}")
    paper_pred = [PAPER[r["row"]][0] for r in results]
    ax.bar(x + w, [v if v is not None else 0 for v in paper_pred], w, label="paper: prediction", color="lightgray", edgecolor="gray")
    ax.set_xticks(x, [r["row"] for r in results], rotation=30, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("F1")
    ax.set_title(f"F1 on {results[0]['test_transitions'] if results else 0} held-out transitions ({mode} recipe)")
    ax.legend(fontsize=8, loc="lower left")
    for r in results:
        cx.plot(np.arange(1, len(r["val_curve"]) + 1), r["val_curve"], marker=".", label=r["row"])
    cx.set_xlabel("epoch")
    cx.set_ylabel("validation prediction F1")
    cx.set_title("validation curves")
    cx.legend(fontsize=7, loc="lower right")
    return fig
