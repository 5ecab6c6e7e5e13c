"""The ``tamp`` command line. Library code logs; only this module prints."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path
from typing import NoReturn, Sequence

from rich.console import Console
from rich.logging import RichHandler
from rich.table import Table

from tamp import __version__

console = Console()
if not console.is_terminal:  # logs and pipes: wide tables rather than wrapped cells
    console = Console(width=160)
err_console = Console(stderr=True)


class _LineProgress:
    """Progress for logs and pipes: a plain line now and then instead of a live bar."""

    def __init__(self, every_s: float = 20.0) -> None:
        self.every_s = every_s
        self.tasks: dict[int, dict] = {}
        self.last = 0.0

    def __enter__(self) -> "_LineProgress":
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is None:  # on an error, the error line is all the user sees
            for t in self.tasks.values():
                self._emit(t)

    def add_task(self, description: str, total: float | None = None, **fields: object) -> int:
        self.tasks[len(self.tasks)] = {"description": description, "total": total, "completed": 0, "t0": time.perf_counter(), **fields}
        return len(self.tasks) - 1

    def update(self, task: int, advance: float = 0, completed: float | None = None, description: str | None = None, **fields: object) -> None:
        t = self.tasks[task]
        changed = description is not None and description.split(" loss")[0] != t["description"].split(" loss")[0]
        if changed:
            self._emit(t)
        t["completed"] = completed if completed is not None else t["completed"] + advance
        if description is not None:
            t["description"] = description
        t.update(fields)
        if time.perf_counter() - self.last >= self.every_s:
            self._emit(t)

    def _emit(self, t: dict) -> None:
        self.last = time.perf_counter()
        extra = ", ".join(f"{k} {v:.1f}" if isinstance(v, float) else f"{k} {v}" for k, v in t.items() if k not in ("description", "total", "completed", "t0"))
        total = "" if t["total"] is None else f"/{t['total']:g}"
        print(f"{t['description']}: {t['completed']:g}{total}{', ' + extra if extra else ''} ({time.perf_counter() - t['t0']:.0f} s)", file=sys.stderr, flush=True)


def _progress(unit: str, *fields: str):
    """A rich progress bar on a terminal, plain periodic lines otherwise."""
    if not err_console.is_terminal:
        return _LineProgress()
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn(unit), *(TextColumn(f) for f in fields),
                    TimeElapsedColumn(), TimeRemainingColumn(), console=err_console)


def _error_line(message: str) -> None:
    """One plain line on stderr (never wrapped, so scripts and people can grep it)."""
    print(f"tamp: error: {message}", file=sys.stderr, flush=True)


MAX_TIMEOUT_S = 86400.0  # a day: the longest --timeout or --path-budget taken


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit code 1."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 1, as every bad input
        _error_line(f"{message} (see {self.prog} --help)")
        sys.exit(1)


MAX_COUNT = 10**7  # the largest count any flag takes (episodes, epochs, checks): past it, a typo


def _int_at_least(name: str, minimum: int, maximum: int = MAX_COUNT):
    """argparse type: an integer in [``minimum``, ``maximum``], with an error naming the flag and the bound."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text[:40]!r}") from None
        if v < minimum:
            what = "non-negative" if minimum == 0 else f"at least {minimum}"
            raise argparse.ArgumentTypeError(f"{name} must be {what}, got {v}")
        if v > maximum:
            raise argparse.ArgumentTypeError(f"{name} must be at most {maximum}, got {v}")
        return v

    return parse


def _positive(name: str, maximum: int = MAX_COUNT):
    return _int_at_least(name, 1, maximum)


def _nonneg(name: str, maximum: int = 2**31 - 1):
    return _int_at_least(name, 0, maximum)


def _real(name: str, lo: float | None = None, hi: float | None = None, lo_open: bool = False, hi_open: bool = False):
    """argparse type: a finite float within the bounds (NaN and infinities refused), the bound in the message."""
    from tamp.inputs import InputError, finite_number

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text[:40]!r}") from None
        try:
            return finite_number(value, name, lo, hi, lo_open=lo_open, hi_open=hi_open)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


def _csv(text: str) -> tuple[str, ...]:
    items = tuple(t.strip() for t in text.split(",") if t.strip())
    if not items:
        raise argparse.ArgumentTypeError("expected a comma-separated list")
    return items


def _range(name: str):
    def parse(text: str) -> tuple[int, int]:
        try:
            lo, _, hi = text.partition("-")
            lo_i = int(lo)
            hi_i = int(hi) if hi else lo_i
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} {text!r}: expected MIN-MAX or N, e.g. 7-8") from None
        if not (1 <= lo_i <= hi_i):
            raise argparse.ArgumentTypeError(f"{name} {text!r}: need 1 <= MIN <= MAX")
        return lo_i, hi_i

    return parse


def _image(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--image expects WIDTHxHEIGHT such as 320x240, got {text!r}") from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"--image {text}: at least 16x16")
    return w, h


def _add_scene_family(p: argparse.ArgumentParser) -> None:
    p.add_argument("--domain", choices=("table", "shelf"), required=True)
    p.add_argument("--viewpoint", choices=("train", "novel"), default="train", help="camera pose range (see docs/data.md)")
    p.add_argument("--shapes", choices=("cuboid", "mesh", "mixed"), default="cuboid", help="object shapes: cuboids, pybullet_data meshes, or both")
    p.add_argument("--table-shapes", type=_csv, default=("rect",), help="table top outlines to draw from: rect,round,hex")
    p.add_argument("--boards", type=_positive("--boards", 12), default=2, help="shelf boards (2 in training, 3-6 for tests)")
    p.add_argument("--varied-boards", action="store_true", help="draw each board spacing independently (varied heights)")
    p.add_argument("--objects", type=_range("--objects"), default=None, metavar="MIN-MAX",
                   help="movable objects per scene, e.g. 7-8 (default: table 2-6, shelf 3-6, as in training)")
    p.add_argument("--image", type=_image, default=(320, 240), help="camera resolution WIDTHxHEIGHT")
    p.add_argument("--points", type=_positive("--points", 4096), default=128, help="points per segment K")
    p.add_argument("--min-points", type=_positive("--min-points"), default=20, help="fewer visible points than this flags a segment")
    p.add_argument("--skills", type=_csv, default=("push", "pick_place"), help="skills to draw from, comma separated")
    p.add_argument("--steps", type=_positive("--steps", 100), default=2, help="skills per episode")
    p.add_argument("--no-carry", action="store_true", help="do not carry points of segments that left the view (test data)")
    p.add_argument("--arm-actions", action="store_true",
                   help="only actions the Franka Panda could carry out (IK + OMPL paths; redrawn otherwise; slower)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="tamp", description="Task and motion planning with learned relational predicates.")
    parser.add_argument("--version", action="version", version=f"latent-tamp {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    g = sub.add_parser("generate", help="generate a dataset of random skill sequences")
    _add_scene_family(g)
    g.add_argument("--episodes", type=_positive("--episodes"), required=True)
    g.add_argument("--workers", type=_positive("--workers", 1024), default=1, help="worker processes (or Ray tasks in flight)")
    g.add_argument("--seed", type=_nonneg("--seed"), required=True)
    g.add_argument("--out", type=Path, required=True, help="dataset folder")
    g.add_argument("--shard-size", type=_positive("--shard-size"), default=10, help="episodes per HDF5 shard")
    g.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    g.add_argument("--ray", metavar="ADDRESS", default=None, help="run shards on a Ray cluster ('local' starts one here)")
    g.set_defaults(func=cmd_generate)

    d = sub.add_parser("data", help="inspect or check a dataset")
    dsub = d.add_subparsers(dest="data_command", metavar="SUBCOMMAND", parser_class=_Parser)
    dsub.required = True
    di = dsub.add_parser("info", help="counts per relation, skill and object count")
    di.add_argument("dir", type=Path)
    di.add_argument("--json", action="store_true", help="print JSON instead of tables")
    di.set_defaults(func=cmd_data_info)
    dc = dsub.add_parser("check", help="validate every shard; names any bad one")
    dc.add_argument("dir", type=Path)
    dc.set_defaults(func=cmd_data_check)

    t = sub.add_parser("train", help="train a model on one or more datasets")
    t.add_argument("--data", type=Path, nargs="+", required=True, help="dataset folder(s)")
    t.add_argument("--model", default="erdt", help="model row: erdt, erdt-trans-dec, erdt-mlp-dyn, ergnn, rdgnn, mlp")
    t.add_argument("--epochs", type=_positive("--epochs", 100000), required=True)
    t.add_argument("--out", type=Path, required=True, help="run folder (runs/NAME)")
    t.add_argument("--resume", action="store_true", help="continue the run in --out")
    t.add_argument("--init", metavar="CHECKPOINT", default=None,
                   help="start from these weights (a checkpoint folder or shipped name) to fine-tune; the model flags must build the same model")
    t.add_argument("--batch-size", type=_positive("--batch-size", 65536), default=16)
    t.add_argument("--lr", type=_real("--lr", 0.0, 1.0, lo_open=True), default=3e-4)
    t.add_argument("--lr-schedule", choices=("cosine", "constant"), default="cosine",
                   help="cosine: decay to 5%% of --lr over the epochs (resume with more epochs stretches it)")
    t.add_argument("--seed", type=_nonneg("--seed"), default=0)
    t.add_argument("--val-fraction", type=_real("--val-fraction", 0.0, 0.9), default=0.1, help="share of episodes held out for validation")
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

    s = sub.add_parser("scene", help="render one scene: RGB with labels beside the segmented cloud")
    _add_scene_family(s)
    s.add_argument("--seed", type=_nonneg("--seed"), default=0)
    s.add_argument("--episode", type=_nonneg("--episode"), default=0, help="episode index of a run with --seed")
    s.add_argument("--png", type=Path, default=None, help="write the picture here")
    s.add_argument("--gui", action="store_true", help="open the pybullet GUI (needs a display)")
    s.set_defaults(func=cmd_scene)

    pl = sub.add_parser("plan", help="plan a goal conjunction from a PDDL problem (exit 0 solved, 2 no plan or unreachable, 1 bad input)")
    _add_problem_args(pl)
    pl.add_argument("--timeout", type=_real("--timeout", 0.0, MAX_TIMEOUT_S, lo_open=True), default=60.0,
                    help="seconds; returns the best partial plan when reached")
    pl.add_argument("--max-depth", type=_positive("--max-depth", 20), default=3, help="longest plan tried (iterative deepening)")
    pl.add_argument("--samples", type=_positive("--samples", 5000), default=200, help="CEM samples per (skill, segment) and iteration")
    pl.add_argument("--iterations", type=_positive("--iterations", 50), default=2, help="CEM iterations")
    pl.add_argument("--elites", type=_positive("--elites", 1000), default=3, help="CEM elites per (skill, segment)")
    pl.add_argument("--threshold", type=_real("--threshold", 0.0, 1.0, True, True), default=0.5,
                    help="a literal holds when its probability exceeds this")
    pl.add_argument("--hold-threshold", type=_real("--hold-threshold", 0.0, 1.0, True, True), default=0.8,
                    help="a literal no step aimed at (e.g. one the scene is believed to satisfy already) holds only above this")
    pl.add_argument("--no-prune", action="store_true", help="keep segments the movable head calls immobile (ablation)")
    pl.add_argument("--execute", action="store_true", help="run the plan in simulation and judge it by ground truth")
    pl.add_argument("--json", type=Path, default=None, help="write the plan and its probabilities here")
    pl.add_argument("--png", type=Path, default=None, help="picture: camera before (and after --execute) with the plan")
    pl.add_argument("--no-reach", action="store_true", help="skip the arm's reachability checks (IK + OMPL) inside CEM (ablation)")
    pl.add_argument("--no-enabling", action="store_true",
                    help="no enabling steps: never move an obstacle, or reposition a target, first to make a step reachable (ablation)")
    pl.add_argument("--reach-mode", choices=("reject", "penalise"), default="reject",
                    help="unreachable candidates are rejected, or penalised and kept as a last resort")
    pl.add_argument("--path-checks", type=_positive("--path-checks"), default=None,
                    help="collision checks of motion planning per candidate, all its paths (default: "
                         "tamp.motion.reach.PATH_CHECKS, 6000); the same seed gives the same verdicts on any machine load")
    pl.add_argument("--path-budget", type=_real("--path-budget", 0.0, MAX_TIMEOUT_S, lo_open=True), default=None,
                    help="wall-clock seconds of motion planning per candidate, the safety net behind --path-checks "
                         "(default: tamp.motion.reach.PATH_BUDGET_S, 5)")
    pl.add_argument("--robot", action="store_true", help="execute with the Franka Panda, closed loop (implies --execute)")
    pl.add_argument("--max-replans", type=_nonneg("--max-replans", 50), default=2, help="with --robot: replans after a failed step")
    pl.add_argument("--record", default=None, metavar="DIR", help="with --robot: write before.png, after.png and execution.gif here")
    pl.set_defaults(func=cmd_plan)

    b = sub.add_parser("bench", help="benchmarks that reproduce the paper's evaluation: Markdown table + PNG per question")
    bsub = b.add_subparsers(dest="bench_command", metavar="BENCHMARK", parser_class=_Parser)
    bsub.required = True
    from tamp.bench import BENCHMARKS, module

    for name, doc in BENCHMARKS.items():
        bp = bsub.add_parser(name, help=doc)
        bp.add_argument("--quick", action="store_true", help="small counts, a few minutes (a smoke test, not a result)")
        bp.add_argument("--out", type=Path, default=None, help=f"output folder (default: runs/bench/{name}, or runs/bench/{name}-quick)")
        module(name).add_arguments(bp)
        bp.set_defaults(func=cmd_bench)

    gr = sub.add_parser("ground", help="print the perceived state as PDDL :init facts with their probabilities")
    _add_problem_args(gr)
    gr.add_argument("--min-p", type=_real("--min-p", 0.0, 1.0), default=0.5, help="print facts at least this probable")
    gr.set_defaults(func=cmd_ground)
    return parser


def _add_problem_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("problem", type=Path, help="problem file (domains/<name>/problems/*.pddl)")
    p.add_argument("--domain-file", type=Path, default=None, help="domain.pddl (default: next to the problem or one folder up)")
    p.add_argument("--checkpoint", default=None, help="checkpoint folder or shipped name (default: the domain's @checkpoint)")
    p.add_argument("--scene", type=Path, default=None, help="scene file overriding the problem's @scene")
    p.add_argument("--observation", type=Path, default=None, help="recorded segmented cloud (.npz, or .ply/.pcd with open3d)")
    p.add_argument("--save-observation", type=Path, default=None, help="write what the camera saw as .npz")
    p.add_argument("--seed", type=_nonneg("--seed"), default=0)
    p.add_argument("--any-domain", action="store_true",
                   help="use a checkpoint trained on another domain than the scene's (refused without it)")


def _config(args: argparse.Namespace):
    from tamp.data.episode import GenerationConfig

    cfg = GenerationConfig(
        domain=args.domain, steps=args.steps, skills=tuple(args.skills), points_per_segment=args.points,
        min_points=args.min_points, carry_out_of_view=not args.no_carry, arm_actions=args.arm_actions, viewpoint=args.viewpoint,
        shapes=args.shapes, table_shapes=tuple(args.table_shapes), n_boards=args.boards,
        varied_boards=args.varied_boards, objects=args.objects, image_width=args.image[0], image_height=args.image[1],
    )
    try:
        cfg.validate()
    except (ValueError, KeyError) as exc:
        raise UsageError(str(exc).strip("'\"")) from None
    return cfg


def cmd_generate(args: argparse.Namespace) -> int:
    from tamp.data.generate import generate

    cfg = _config(args)
    _check_outputs(out=args.out)
    t0 = time.perf_counter()
    counts = {"transitions": 0}
    with _progress("episodes", "{task.fields[transitions]} transitions, {task.fields[rate]:.1f}/s") as bar:
        task = bar.add_task(f"generate {cfg.domain}", total=args.episodes, transitions=0, rate=0.0)

        def progress(episodes: int, transitions: int) -> None:
            counts["transitions"] += transitions
            rate = counts["transitions"] / max(time.perf_counter() - t0, 1e-9)
            bar.update(task, advance=episodes, transitions=counts["transitions"], rate=rate)

        manifest = generate(
            cfg, args.out, episodes=args.episodes, seed=args.seed, workers=args.workers,
            shard_size=args.shard_size, resume=args.resume, ray_address=args.ray, progress=progress,
        )
    dt = time.perf_counter() - t0
    tot = manifest["totals"]
    rej = sum(tot["rejected_attempts"].values())
    print(
        f"wrote {tot['episodes']} episodes, {tot['transitions']} transitions in {tot['shards_done']} shards "
        f"to {args.out} in {dt:.1f} s ({tot['transitions'] / max(dt, 1e-9):.1f} transitions/s); "
        f"{rej} rejected attempts {tot['rejected_attempts'] or ''}".rstrip()
    )
    if tot["failed_episodes"]:
        console.print(f"[yellow]episodes with every attempt rejected: {tot['failed_episodes']}[/]")
    return 0


def cmd_data_info(args: argparse.Namespace) -> int:
    from tamp.data.dataset import dataset_info

    info = dataset_info(args.dir)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    console.print(
        f"[bold]{info['path']}[/]: domain {info['domain']}, {info['episodes']} episodes, "
        f"{info['transitions']} transitions{'' if info['complete'] else ' [yellow](incomplete)[/]'}, seed {info['seed']}",
        highlight=False,
    )
    t = Table(title="relations over ordered segment pairs, all observations")
    for col in ("relation", "true", "false", "true %", "changes in % of transitions"):
        t.add_column(col, justify="right" if col != "relation" else "left")
    n_tr = max(info["transitions"], 1)
    for name, c in info["relations"].items():
        total = c["true"] + c["false"]
        t.add_row(name, str(c["true"]), str(c["false"]), f"{100.0 * c['true'] / max(total, 1):.1f}",
                  f"{100.0 * info['changed'][name] / n_tr:.0f}")
    console.print(t)
    console.print(f"{100.0 * info['transitions_with_change'] / n_tr:.0f}% of transitions change at least one relation", highlight=False)
    for title, key, col in (("skills", "skills", "skill"), ("transitions by movable objects", "objects", "objects")):
        t = Table(title=title)
        t.add_column(col)
        t.add_column("transitions", justify="right")
        for k, v in info[key].items():
            t.add_row(str(k), str(v))
        console.print(t)
    console.print(f"point sets: {info['point_flags']}; movable segments: {info['movable']}; rejected attempts: {info['rejected_attempts']}", highlight=False)
    return 0


def cmd_data_check(args: argparse.Namespace) -> int:
    from tamp.data.dataset import check_dataset

    problems, n = check_dataset(args.dir)
    if problems:
        for msg in problems:
            print(f"bad: {msg}", file=sys.stderr)
        print(f"tamp: error: {len(problems)} problem(s) in {args.dir}", file=sys.stderr)
        return 1
    print(f"ok: {n} shards in {args.dir} are sound")
    return 0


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
    _check_outputs(out=args.out)
    cfg = TrainConfig(
        data=[str(d) for d in args.data], model=args.model, epochs=args.epochs, batch_size=args.batch_size,
        lr=args.lr, lr_schedule=args.lr_schedule, seed=args.seed, val_fraction=args.val_fraction, latent_weight=0.0 if args.no_latent_loss else 1.0,
        pose_loss=args.pose_loss, device=args.device, model_overrides=_overrides(args.overrides), init=args.init,
    )
    with _progress("batches") as bar:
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

    _check_outputs(json=args.json)
    results = []
    for c in args.checkpoint:
        model, meta = load_checkpoint(c)
        data = load_sequences([str(d) for d in args.data], skills=model.config.skills, max_segments=model.config.max_segments)
        m = evaluate(model, data)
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
    if args.json is not None:
        atomic_write_json(args.json, {"data": [str(d) for d in args.data], "models": results})
        print(f"wrote {args.json}")
    return 0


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


def cmd_scene(args: argparse.Namespace) -> int:
    from tamp.data.episode import run_episode
    from tamp.predicates import atoms_from_relations
    from tamp.relations import RELATIONS
    from tamp.viz import scene_figure
    from tamp.world.sim import World
    from tamp.world.spec import SceneSpec

    cfg = _config(args)
    if args.png is None and not args.gui:
        raise UsageError("nothing to do: give --png FILE and/or --gui")
    _check_outputs(png=args.png)
    res = run_episode(cfg, args.seed, args.episode)
    if res.record is None:
        raise UsageError(f"episode {args.episode} of seed {args.seed}: every attempt was rejected ({dict(res.rejected)})")
    rec = res.record
    world = World(SceneSpec.from_dict(rec.scene), gui=args.gui)
    try:
        world.settle()
        frame = world.render()
        t = Table(title=f"{cfg.domain} scene, seed {args.seed}, episode {args.episode} (attempt {rec.attempt})")
        for col in ("segment", "kind", "movable", "visible px", "points"):
            t.add_column(col)
        from tamp.perception.pointcloud import FLAG_NAMES

        for i, name in enumerate(rec.names):
            t.add_row(name, rec.kinds[i], "yes" if rec.movable[i] else "no", str(rec.n_visible[0, i]), FLAG_NAMES[int(rec.point_flags[0, i])])
        console.print(t)
        atoms = atoms_from_relations(rec.relations[0], rec.names)
        rt = Table(title="ground-truth relations that hold: (relation a b)")
        rt.add_column("relation")
        rt.add_column("(a, b) pairs")
        for rel in RELATIONS:
            pairs = [" ".join(a.args) for a in atoms if a.predicate == rel]
            rt.add_row(rel, ", ".join(pairs) if pairs else "-")
        console.print(rt)
        if args.png is not None:
            scene_figure(
                frame.rgb, frame.seg, world.body_ids, rec.names, rec.movable, rec.points_world[0],
                rec.point_flags[0], f"{cfg.domain}, seed {args.seed}, episode {args.episode}, viewpoint {cfg.viewpoint}",
                args.png,
            )
            console.print(f"wrote {args.png}", highlight=False)
        if args.gui:
            console.print("GUI open; press Ctrl-C to close")
            try:
                while True:
                    time.sleep(0.1)
            except KeyboardInterrupt:
                pass
    finally:
        world.close()
    return 0


def _check_outputs(**paths) -> None:
    """Every file or folder the command will write, checked before any work (``record``: a folder)."""
    from tamp.inputs import output_file, output_folder

    for flag, path in paths.items():
        if path is None:
            continue
        name = "--" + flag.replace("_", "-")
        (output_folder if flag in ("record", "out") else output_file)(path, name)


def _open_session(args: argparse.Namespace, robot: bool = False, reach: bool = False):
    """The planning session of ``tamp plan`` / ``tamp ground`` (tamp.session), after the output paths are checked."""
    from tamp.session import PlanningSession

    if args.save_observation is not None:
        _check_outputs(save_observation=args.save_observation)
    session = PlanningSession.open(args.problem, domain_file=args.domain_file, checkpoint=args.checkpoint, scene=args.scene,
                                   observation=args.observation, any_domain=args.any_domain, robot=robot, reach=reach, seed=args.seed,
                                   path_budget=getattr(args, "path_budget", None), path_checks=getattr(args, "path_checks", None))
    if args.save_observation is not None:
        session.perceived.save(args.save_observation)
    return session


def _plan_config(args: argparse.Namespace):
    from tamp.planner import PlanConfig
    from tamp.search.cem import CEMConfig

    return PlanConfig(seed=args.seed, timeout=args.timeout, max_depth=args.max_depth, threshold=args.threshold,
                      hold_threshold=args.hold_threshold, prune=not args.no_prune,
                      cem=CEMConfig(samples=args.samples, iterations=args.iterations, elites=args.elites),
                      reach_mode=args.reach_mode, enabling=not args.no_enabling)


def cmd_plan(args: argparse.Namespace) -> int:
    if args.robot and not args.execute:
        args.execute = True  # --robot means: execute with the arm
    if args.record is not None and not args.robot:
        raise UsageError("--record needs --robot (it films the arm's execution)")
    if args.observation is not None and (args.png is not None or args.execute):
        raise UsageError(f"{'--png' if args.png is not None else '--execute'} needs a simulated scene (not --observation)")
    _check_outputs(json=args.json, png=args.png, record=args.record)
    cfg = _plan_config(args)
    with _open_session(args, robot=args.robot, reach=not args.no_reach) as session:
        before = session.world.render().rgb if (args.png is not None or args.record is not None) else None
        out, after = _plan_and_execute(args, session, cfg, before)
    res = out.to_json()
    res["checkpoint"] = str(session.checkpoint)
    res["seed"] = args.seed
    _report_plan(args, res)
    if args.png is not None:
        _plan_png(args, res, before, after, session.problem)
    if args.json is not None:
        from tamp.io import atomic_write_json

        atomic_write_json(args.json, res)
        print(f"wrote {args.json}")
    ok = res["status"] == "solved" and (not args.execute or res.get("success", False))
    return 0 if ok else 2


def _plan_and_execute(args: argparse.Namespace, session, cfg, before):
    """(outcome with its execution report, the camera's picture after execution or None)."""
    from tamp.execution import FrameRecorder, write_record

    out = session.plan(cfg)
    if args.robot:
        _print_plan(out.to_json())
    if not args.execute:
        return out, None
    rec = FrameRecorder(session.world) if args.record is not None else None
    if session.arm is not None:
        session.arm.on_step = rec
    if out.result.solved:
        out.execution = session.execute(out, cfg, args.max_replans, log_fn=lambda m: console.print(m, highlight=False))
    elif not args.robot:
        return out, None
    after = session.world.render().rgb
    if rec is not None:
        written = write_record(args.record, before, after, rec)
        print(f"wrote {Path(args.record)}/{', '.join(written)}")
    return out, after


def _report_plan(args: argparse.Namespace, res: dict) -> None:
    if args.robot:
        if "success" in res:
            console.print(f"execution: {res['executed_steps']} step(s), {res['replans']} replan(s); goal "
                          f"{'achieved' if res['success'] else 'NOT achieved'} (ground truth)", highlight=False)
    else:
        _print_plan(res)
    if res["status"] == "unreachable":
        u = res["unreachable"]
        console.print(f"unreachable: {u['skill']}({u['object']}) fails at pose {u['failed_pose']} "
                      f"{[round(v, 3) for v in u['position'] or []]}: {u['reason']}", highlight=False)


def _plan_png(args: argparse.Namespace, res: dict, before, after, problem) -> None:
    from tamp.viz import plan_figure

    def arm(st) -> str:
        r = st.get("reachability")
        return "" if not isinstance(r, dict) else ("  [arm: reachable]" if r["ok"] else f"  [arm: unreachable at {r['failed_pose']}]")

    plan_lines = [f"{k}. {st['skill']}({st['object']}){arm(st)}" for k, st in enumerate(res["plan"], 1)]
    if res.get("replans"):
        plan_lines.append(f"{res['replans']} replan(s) during execution")
    last = res["plan"][-1]["p_goal"] if res["plan"] else res["p_goal_initial"]
    goal_lines = [f"{g}  p={last[g]:.2f}" + (f"  true={'yes' if res['true_relations'][g] else 'no'}" if "true_relations" in res else "")
                  for g in res["goal"]]
    status = res["status"] + (f", {'achieved' if res.get('success') else 'not achieved'}" if "success" in res else "")
    plan_figure(before, after, f"{problem.path.name}: {status}", plan_lines, goal_lines, args.png)
    print(f"wrote {args.png}")


def _print_plan(res: dict) -> None:
    goal = res["goal"]
    head = {"solved": "solved", "no_plan": "no plan", "unreachable": "unreachable"}[res["status"]]
    extra = "" if res["search_status"] in ("solved", "no_plan") else f" ({res['search_status']}: best partial plan shown)"
    console.print(f"[bold]{head}[/bold]{extra}: {len(res['plan'])} step(s) in {res['planning_time_s']:.2f} s "
                  f"({res['cem_calls']} CEM calls; candidates {', '.join(res['candidates']) or 'none'}"
                  f"{'; pruned as immobile ' + ', '.join(res['pruned']) if res['pruned'] else ''})", highlight=False)
    if res["plan"]:
        t = Table(title="plan")
        for col in ("step", "skill", "object", "parameters", "arm"):
            t.add_column(col)
        for k, st in enumerate(res["plan"], 1):
            r = st.get("reachability")
            verdict = r if isinstance(r, str) else ("reachable (IK + paths)" if r and r["ok"] else f"UNREACHABLE {r['failed_pose']}: {r['reason']}" if r else "-")
            why = f" (makes {st['enables']['skill']}({st['enables']['object']}) reachable)" if st.get("enables") else ""
            t.add_row(str(k), st["skill"], st["object"] + why, ", ".join(f"{n}={v:.3f}" for n, v in st["params"].items()), verdict)
        console.print(t)
    t = Table(title="goal literals: predicted probability (learned predicates)")
    t.add_column("literal")
    t.add_column("initial", justify="right")
    for k in range(len(res["plan"])):
        t.add_column(f"after {k + 1}", justify="right")
    if "true_relations" in res:
        t.add_column("true after execution", justify="right")
    for g in goal:
        row = [g, f"{res['p_goal_initial'][g]:.2f}"] + [f"{st['p_goal'][g]:.2f}" for st in res["plan"]]
        if "true_relations" in res:
            row.append("yes" if res["true_relations"][g] else "no")
        t.add_row(*row)
    console.print(t)
    if "success" in res:
        console.print(f"execution: {res['executed_steps']} step(s); goal {'achieved' if res['success'] else 'NOT achieved'} (ground truth)", highlight=False)


def cmd_ground(args: argparse.Namespace) -> int:
    from tamp.predicates.grounding import Grounding

    with _open_session(args) as session:
        latent = session.planner.encode(session.perceived)
    facts = Grounding(session.model, session.perceived.names).all_facts(latent)
    kept = sorted((f for f in facts if f[1] >= args.min_p), key=lambda f: (f[0].predicate, f[0].args))
    print(f"; perceived state of {session.problem.path} with {session.checkpoint.name}: {len(kept)} of {len(facts)} facts with p >= {args.min_p}")
    print("(:init")
    for atom, p in kept:
        print(f"  {atom.pddl_str():<48} ; p = {p:.3f}")
    print(")")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from tamp.bench import module

    if args.out is None:  # quick runs never land on (or reuse) a full-mode report
        args.out = Path("runs") / "bench" / (args.bench_command + ("-quick" if args.quick else ""))
    _check_outputs(out=args.out)
    md = module(args.bench_command).run(args)
    print(f"wrote {md} and {md.with_suffix('.png')}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(message)s", handlers=[RichHandler(console=err_console, show_path=False)])
    from tamp.data.generate import DatasetError

    try:
        return int(args.func(args))
    except (UsageError, DatasetError, FileNotFoundError, ValueError, KeyError, RuntimeError, OSError) as exc:
        msg = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
        _error_line(_one_line(msg))
        return 1
    except KeyboardInterrupt:
        err_console.print("interrupted; completed shards are kept (rerun with --resume)")
        return 130
    except MemoryError:
        _error_line("out of memory")
        return 1
    except Exception as exc:  # noqa: BLE001 - a bug, not bad input: one line, the traceback only with -v
        if args.verbose:
            raise
        _error_line(_one_line(f"internal error ({type(exc).__name__}: {exc}); rerun with -v for the traceback and please report it"))
        return 3


ERROR_CHARS = 300  # an error line is cut to this many characters


def _one_line(msg: str) -> str:
    flat = " ".join(msg.split())
    return flat if len(flat) <= ERROR_CHARS else flat[: ERROR_CHARS - 3] + "..."


def run() -> None:
    """Console-script entry point.

    Exits with ``os._exit`` after flushing Python's streams: pybullet (and
    OMPL's bindings) write messages from C buffers at interpreter exit that
    are not part of the command's output.
    """
    import os

    try:
        code = main()
    except SystemExit as exc:  # argparse --help / --version
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)

