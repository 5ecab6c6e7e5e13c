"""Model commands: ``tamp train``, ``tamp eval``, ``tamp ship``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rich.table import Table

from tamp.cli.common import UsageError, check_outputs, console, nonneg, positive, progress_bar, real


def add_parsers(sub) -> None:
    """The train, eval and ship subcommands."""
    t = sub.add_parser("train", help="train a model on one or more datasets")
    t.add_argument("--data", type=Path, nargs="+", required=True, help="dataset folder(s)")
    t.add_argument("--model", default="erdt", help="model row: erdt, erdt-trans-dec, erdt-mlp-dyn, ergnn, rdgnn, mlp")
    t.add_argument("--epochs", type=positive("--epochs", 100000), required=True)
    t.add_argument("--out", type=Path, required=True, help="run folder (runs/NAME)")
    t.add_argument("--resume", action="store_true", help="continue the run in --out")
    t.add_argument("--init", metavar="CHECKPOINT", default=None,
                   help="start from these weights (a checkpoint folder or shipped name) to fine-tune; the model flags must build the same model")
    t.add_argument("--add-skill", metavar="NAME", default=None,
                   help="with --init: add this skill (its data in --data) to the checkpoint's model, training only its dynamics "
                        "on the frozen encoder, decoders and other skills (docs/skills.md)")
    t.add_argument("--batch-size", type=positive("--batch-size", 65536), default=16)
    t.add_argument("--lr", type=real("--lr", 0.0, 1.0, lo_open=True), default=3e-4)
    t.add_argument("--lr-schedule", choices=("cosine", "constant"), default="cosine",
                   help="cosine: decay to 5%% of --lr over the epochs (resume with more epochs stretches it)")
    t.add_argument("--seed", type=nonneg("--seed"), default=0)
    t.add_argument("--val-fraction", type=real("--val-fraction", 0.0, 0.9), default=0.1, help="share of episodes held out for validation")
    t.add_argument("--pose-loss", action="store_true", help="add the pose-regression head and loss")
    t.add_argument("--no-latent-loss", action="store_true", help="drop the latent consistency loss (ablation)")
    t.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    t.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="model hyperparameter override, e.g. --set ffn=256 (JSON values)")
    t.set_defaults(func=cmd_train)

    e = sub.add_parser("eval", help="prediction, detection and environment F1 of checkpoints on a dataset")
    e.add_argument("--checkpoint", nargs="+", required=True, help="checkpoint folder(s) or shipped name(s)")
    e.add_argument("--data", type=Path, nargs="+", required=True)
    e.add_argument("--json", type=Path, default=None, help="also write the results here")
    e.add_argument("--breakdown", action="store_true",
                   help="also F1 per relation by group: detection for pairs both seen, with few points or a hidden segment, by distance from the rule's decision boundary, stacked objects against fixtures, and per scene size; one-step prediction for the moved object's pairs and the others, per skill, the knock-ons a step caused, and hidden segments")
    e.set_defaults(func=cmd_eval)

    sp = sub.add_parser("ship", help="copy a run's checkpoint to checkpoints/NAME with a model card from a test evaluation")
    sp.add_argument("run", type=Path, help="run folder (runs/NAME)")
    sp.add_argument("--name", required=True, help="shipped name, e.g. erdt-shelf")
    sp.add_argument("--test", type=Path, nargs="+", required=True, help="held-out test dataset(s)")
    sp.add_argument("--which", choices=("best", "last"), default="best")
    sp.add_argument("--dest", type=Path, default=Path("checkpoints"))
    sp.add_argument("--notes", type=Path, default=None, help="Markdown file appended to the model card under Notes")
    sp.add_argument("--force", action="store_true", help="replace a checkpoint of the same name (never done without it)")
    sp.set_defaults(func=cmd_ship)


def _overrides(items: list[str]) -> dict:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UsageError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def cmd_train(args: argparse.Namespace) -> int:
    from tamp.models import MODELS
    from tamp.training.train import TrainConfig, train

    if args.model not in MODELS:
        raise UsageError(f"unknown model {args.model[:40]!r}; known models: {', '.join(MODELS)}")
    check_outputs(out=args.out)
    cfg = TrainConfig(
        data=[str(d) for d in args.data], model=args.model, epochs=args.epochs, batch_size=args.batch_size,
        lr=args.lr, lr_schedule=args.lr_schedule, seed=args.seed, val_fraction=args.val_fraction, latent_weight=0.0 if args.no_latent_loss else 1.0,
        pose_loss=args.pose_loss, device=args.device, model_overrides=_overrides(args.overrides), init=args.init, add_skill=args.add_skill,
    )
    with progress_bar("batches") as bar:
        task = bar.add_task("loading data", total=None)

        def progress(desc: str, done: int, total: int) -> None:
            bar.update(task, description=desc, completed=done, total=total)

        metrics = train(cfg, args.out, resume=args.resume, progress=progress)
    if metrics:
        env = metrics["env_f1"]
        print(f"validation: prediction F1 {metrics['prediction_f1']:.3f}, detection F1 {metrics['detection_f1']:.3f}, "
              f"env F1 {'n/a' if env is None else f'{env:.3f}'}; checkpoints in {args.out}/last and {args.out}/best")
    else:
        print(f"trained without a validation split; checkpoint in {args.out}/last")
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from tamp.io import atomic_write_json
    from tamp.training.checkpoint import load_checkpoint
    from tamp.training.data import load_sequences
    from tamp.training.train import evaluate

    check_outputs(json=args.json)
    results = []
    for c in args.checkpoint:
        model, meta = load_checkpoint(c)
        data = load_sequences([str(d) for d in args.data], skills=model.config.skills, max_segments=model.config.max_segments)
        m = evaluate(model, data)
        if args.breakdown:
            from tamp.training.evaluation import breakdown, prediction_breakdown

            m["breakdown"] = breakdown(model, data)
            m["prediction_breakdown"] = prediction_breakdown(model, data)
        results.append({"checkpoint": str(c), "model": meta["model"]["model"], **m})
    t = Table(title=f"F1 on {', '.join(map(str, args.data))} ({results[0]['transitions']} transitions)")
    t.add_column("metric")
    for r in results:
        t.add_column(f"{r['checkpoint']}\n({r['model']})", justify="right")
    fmt = lambda v: "n/a" if v is None else f"{v:.3f}"  # noqa: E731
    for key, label in (("prediction_f1", "prediction F1"), ("detection_f1", "detection F1"),
                       ("detection_f1_observed", "detection F1 (observed segments)"), ("env_f1", "env detection F1"),
                       ("prediction_f1_macro", "prediction F1 (macro)"), ("detection_f1_macro", "detection F1 (macro)")):
        t.add_row(label, *[fmt(r[key]) for r in results])
    for rel in results[0]["per_relation"]:
        t.add_row(f"  {rel}: prediction / detection", *[f"{r['per_relation'][rel]['prediction']:.3f} / {r['per_relation'][rel]['detection']:.3f}" for r in results])
    console.print(t)
    for r in results if args.breakdown else []:
        _print_breakdown(r)
    if args.json is not None:
        atomic_write_json(args.json, {"data": [str(d) for d in args.data], "models": results})
        print(f"wrote {args.json}")
    return 0


def _print_breakdown(r: dict) -> None:
    for key, what in (("breakdown", "detection"), ("prediction_breakdown", "one-step prediction")):
        _print_groups(r[key], f"{what} F1 by group: {r['checkpoint']}")


def _print_groups(groups: dict, title: str) -> None:
    rels = list(next(iter(groups.values()))["per_relation"])
    t = Table(title=title)
    for col in ("group", "positive decisions", "errors", "F1", *rels):
        t.add_column(col, justify="left" if col == "group" else "right")
    for name, g in groups.items():
        t.add_row(name, str(g["pairs"]), f"{100 * g['error_rate']:.1f}%", f"{g['f1']:.3f}", *[f"{g['per_relation'][k]:.3f}" for k in rels])
    console.print(t)


def cmd_ship(args: argparse.Namespace) -> int:
    from tamp.training.ship import ship

    from tamp.inputs import read_text
    from tamp.training.ship import check_destination

    check_destination(args.name, args.dest, args.force)  # before the evaluation's minutes of work
    notes = read_text(args.notes, "notes file") if args.notes is not None else ""
    m = ship(args.run, args.name, [str(t) for t in args.test], dest_root=args.dest, which=args.which, notes=notes, force=args.force)
    env = "n/a" if m["env_f1"] is None else f"{m['env_f1']:.3f}"
    print(f"shipped {args.dest / args.name}: test prediction F1 {m['prediction_f1']:.3f}, detection F1 {m['detection_f1']:.3f}, env F1 {env}")
    return 0
