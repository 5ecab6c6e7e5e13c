"""tamp bench generalisation: the domains' checkpoints on variations of their scenes.

Each domain's checkpoint (the shipped ``erdt-table`` / ``erdt-shelf``, or
``--checkpoint DOMAIN=PATH``) is tested, per variation, on

- F1 (prediction, detection, movable) over a freshly generated ``--no-carry``
  test set (seed 9300 + variation number, never used for training), and
- planning success of 1-step goals executed with the fast executors
  (trials as in ``tamp bench planning``, generated with the same variation).

Variations: the reference (the default scenes, new seed), ``pybullet_data``
meshes instead of cuboids, novel camera viewpoints, 7-8 objects on tables;
shelves with 4, 6 and 7 boards. Which of them a checkpoint saw in training
its model card says (``data``); 7 boards no shipped checkpoint has seen, so it
stays the out-of-distribution row.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from tamp.bench.common import ensure_dataset, say
from tamp.bench.report import Report, figure, md_table, pct
from tamp.argtypes import domain_checkpoint, nonneg, positive

# name -> (domain, generation config overrides)
VARIATIONS: dict[str, tuple[str, dict[str, Any]]] = {
    "table (reference)": ("table", {}),
    "table, meshes": ("table", {"shapes": "mesh"}),
    "table, novel viewpoint": ("table", {"viewpoint": "novel"}),
    "table, 7-8 objects": ("table", {"objects": (7, 8)}),
    "shelf (reference)": ("shelf", {}),
    "shelf, meshes": ("shelf", {"shapes": "mesh"}),
    "shelf, novel viewpoint": ("shelf", {"viewpoint": "novel"}),
    "shelf, 4 boards": ("shelf", {"n_boards": 4}),
    "shelf, 6 boards": ("shelf", {"n_boards": 6}),
    "shelf, 7 boards": ("shelf", {"n_boards": 7}),
}
MODES = {"quick": dict(episodes=3, trials=1), "full": dict(episodes=150, trials=20)}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--variations", nargs="+", default=None, metavar="NAME",
                   help=f"subset of the variations (default: all): {'; '.join(VARIATIONS)}")
    p.add_argument("--seed", type=nonneg("--seed"), default=75000, help="base seed of the planning trials (test seeds)")
    p.add_argument("--workers", type=positive("--workers", 256), default=2, help="data-generation workers")
    p.add_argument("--checkpoint", action="append", default=[], metavar="DOMAIN=PATH", type=domain_checkpoint,
                   help="the checkpoint of a domain (default: the shipped erdt-DOMAIN); repeatable")


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in name).strip("-").replace("--", "-")


def run(args: argparse.Namespace) -> Path:
    from tamp.bench.trials import run_trial, trials
    from tamp.planner import PlanConfig, Planner
    from tamp.training.checkpoint import load_checkpoint
    from tamp.training.data import load_sequences
    from tamp.training.train import evaluate

    m = MODES["quick" if args.quick else "full"]
    names = args.variations or list(VARIATIONS)
    bad = [n for n in names if n not in VARIATIONS]
    if bad:
        raise KeyError(f"unknown variation(s) {bad}; known: {'; '.join(VARIATIONS)}")
    out = Path(args.out)
    chosen = {**{d: f"erdt-{d}" for d in ("table", "shelf")}, **dict(args.checkpoint)}
    rep = Report(out, "generalisation", f"Generalisation of the {'given' if args.checkpoint else 'shipped'} models", args.quick)
    models = {d: load_checkpoint(chosen[d])[0] for d in sorted({VARIATIONS[n][0] for n in names})}
    rows = []
    for name in names:
        domain, gen = VARIATIONS[name]
        seed = 9300 + list(VARIATIONS).index(name)
        ds = ensure_dataset(out / "data" / _slug(name), m["episodes"], seed, workers=args.workers, domain=domain, steps=2,
                            carry_out_of_view=False, **gen)
        model = models[domain]
        data = load_sequences([str(ds)], skills=model.config.skills, max_segments=model.config.max_segments)
        f = evaluate(model, data)
        planner = Planner(model)
        ok, segs = [], []
        for t in trials(domain, 1, args.seed + 100 * list(VARIATIONS).index(name), generation={k: v for k, v in gen.items() if k != "objects"},
                        objects=gen.get("objects")):
            if len(ok) >= m["trials"]:
                break
            r = run_trial(t, planner, PlanConfig(seed=t.index, timeout=30.0))
            if "skipped" in r:
                continue
            ok.append(r["success"])
            segs.append(len(t.record.names))
        row = {"variation": name, "domain": domain, "data": str(ds), "transitions": f["transitions"], "prediction_f1": f["prediction_f1"],
               "detection_f1": f["detection_f1"], "env_f1": f["env_f1"], "planning_trials": len(ok),
               "planning_success": float(np.mean(ok)) if ok else float("nan"), "segments": float(np.mean(segs)) if segs else float("nan")}
        rows.append(row)
        say(f"generalisation: {name}: prediction {row['prediction_f1']:.3f}, detection {row['detection_f1']:.3f}, "
            f"planning {pct(row['planning_success'])} of {len(ok)}")
    rep.add(f"Per variation: {', '.join(f'`{chosen[d]}` ({d})' for d in models)}", md_table(
        ["variation", "test transitions", "prediction F1", "detection F1", "movable F1", "planning trials", "1-step success"],
        [[r["variation"], r["transitions"], r["prediction_f1"], r["detection_f1"], r["env_f1"], r["planning_trials"], pct(r["planning_success"])]
         for r in rows]) + "\n\nThe reference rows are the training distribution with a new seed; the others change one thing each. "
        "Pooled F1 also depends on each set's mix of relations (more objects add many easy left/right pairs, meshes are rarely "
        "stacked), so a variation can score above its reference; the planning column is the end-to-end measure.")
    rep.data["rows"] = rows
    fig, ax = figure(2, width=5.5)
    x = np.arange(len(rows))
    ax[0].bar(x - 0.2, [r["prediction_f1"] for r in rows], 0.4, label="prediction F1")
    ax[0].bar(x + 0.2, [r["detection_f1"] for r in rows], 0.4, label="detection F1")
    ax[1].bar(x, [r["planning_success"] for r in rows], 0.6, color="tab:green")
    for a, title in ((ax[0], "relation F1"), (ax[1], "1-step planning success")):
        a.set_xticks(x, [r["variation"] for r in rows], rotation=40, ha="right", fontsize=8)
        a.set_ylim(0, 1.05)
        a.set_title(title)
    ax[0].legend(fontsize=8, loc="lower left")
    return rep.save(fig)
