"""What every command shares: the consoles, progress, one-line errors, argument types with their bounds, output checks."""

from __future__ import annotations

import argparse
import copy
import sys
import time
from typing import NoReturn

from rich.console import Console

from tamp.argtypes import MAX_TIMEOUT_S, nonneg, positive, real  # noqa: F401  (the CLI's flag types, re-exported)

console = Console()
if not console.is_terminal:  # logs and pipes: wide tables rather than wrapped cells
    console = Console(width=160)
err_console = Console(stderr=True)


class LineProgress:
    """Progress for logs and pipes: a plain line now and then instead of a live bar."""

    def __init__(self, every_s: float = 20.0) -> None:
        self.every_s = every_s
        self.tasks: dict[int, dict] = {}
        self.last = 0.0

    def __enter__(self) -> "LineProgress":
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


def progress_bar(unit: str, *fields: str):
    """A rich progress bar on a terminal, plain periodic lines otherwise."""
    if not err_console.is_terminal:
        return LineProgress()
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn(unit), *(TextColumn(f) for f in fields),
                    TimeElapsedColumn(), TimeRemainingColumn(), console=err_console)


def error_line(message: str) -> None:
    """One plain line on stderr (never wrapped, so scripts and people can grep it)."""
    print(f"tamp: error: {message}", file=sys.stderr, flush=True)




class UsageError(Exception):
    """Bad input from the user: printed as one line, exit code 1."""


class _DefaultsFormatter(argparse.HelpFormatter):
    """``--help`` names each option's default, unless its help already says it or there is none (a switch, unset, empty)."""

    @staticmethod
    def _shown(action: argparse.Action) -> bool:
        d = action.default
        if not action.option_strings or d is None or isinstance(d, bool) or d == argparse.SUPPRESS:
            return False
        return not (isinstance(d, (list, tuple, dict)) and not d)

    def _format_action(self, action: argparse.Action) -> str:
        if action.help is None and self._shown(action):  # an option with no help text still shows its default
            action = copy.copy(action)
            action.help = "(default: %(default)s)"
        return super()._format_action(action)

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.help == argparse.SUPPRESS or "default" in (action.help or "") or not self._shown(action):
            return action.help
        return f"{action.help} (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:  # one line, exit 1, as every bad input
        error_line(f"{message} (see {self.prog} --help)")
        sys.exit(1)


def csv_list(text: str) -> tuple[str, ...]:
    items = tuple(t.strip() for t in text.split(",") if t.strip())
    if not items:
        raise argparse.ArgumentTypeError("expected a comma-separated list")
    return items


def count_range(name: str):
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


def image_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--image expects WIDTHxHEIGHT such as 320x240, got {text!r}") from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"--image {text}: at least 16x16")
    return w, h


def check_outputs(**paths) -> None:
    """Every file or folder the command will write, checked before any work (``record``: a folder)."""
    from tamp.inputs import output_file, output_folder

    for flag, path in paths.items():
        if path is None:
            continue
        name = "--" + flag.replace("_", "-")
        (output_folder if flag in ("record", "out") else output_file)(path, name)


ERROR_CHARS = 300  # an error line is cut to this many characters


def one_line(msg: str) -> str:
    flat = " ".join(msg.split())
    return flat if len(flat) <= ERROR_CHARS else flat[: ERROR_CHARS - 3] + "..."


def add_search_arguments(p: argparse.ArgumentParser, timeout: float = 60.0) -> None:
    """The search's flags, with their validators: ``tamp plan`` and the planning benchmarks share them."""
    from tamp.planner import CONFIDENT
    from tamp.search.cem import CEMConfig
    from tamp.search.graph import WEIGHT

    p.add_argument("--timeout", type=real("--timeout", 0.0, MAX_TIMEOUT_S, lo_open=True), default=timeout,
                   help="seconds; returns the best partial plan when reached")
    p.add_argument("--max-depth", type=positive("--max-depth", 20), default=8, help="longest plan tried (default: %(default)s)")
    p.add_argument("--search", choices=["cost", "exhaustive"], default="cost",
                   help="cost: deepen a bound on steps taken + the predicates' estimate of steps left (IDA*), backed up by the "
                        "exhaustive search to 3 steps; exhaustive: every subgoal subset at each plan length (the ablation; "
                        "give it a small --max-depth)")
    p.add_argument("--max-expansions", type=positive("--max-expansions"), default=None,
                   help="a budget of CEM calls, beside --timeout: the same plan for a seed on any machine load")
    p.add_argument("--weight", type=real("--weight", 1.0, 20.0), default=WEIGHT,
                   help="the cost search's heuristic weight, f = steps + weight * estimated steps left: 1 finds the shortest "
                        "plans (IDA*); more dives deeper first, with fewer CEM calls and plans possibly longer")
    p.add_argument("--samples", type=positive("--samples", 5000), default=200, help="CEM samples per (skill, segment) and iteration")
    p.add_argument("--iterations", type=positive("--iterations", 50), default=2, help="CEM iterations")
    p.add_argument("--elites", type=positive("--elites", 1000), default=3, help="CEM elites per (skill, segment)")
    p.add_argument("--narrow", type=nonneg("--narrow", 1000), default=CEMConfig.narrow,
                   help="CEM: after its first iteration only this many (skill, segment) pairs, the best-scored, iterate on; "
                        "0: every pair (default: %(default)s)")
    p.add_argument("--threshold", type=real("--threshold", 0.0, 1.0, True, True), default=0.5,
                   help="a literal holds when its probability exceeds this")
    p.add_argument("--hold-threshold", type=real("--hold-threshold", 0.0, 1.0, True, True), default=0.8,
                   help="a literal no step aimed at (e.g. one the scene is believed to satisfy already) holds only above this")
    p.add_argument("--confident", type=real("--confident", 0.0, 1.0, False, True), default=CONFIDENT,
                   help="the cost search: a plan ending with a goal literal at or below this is searched again with it as the "
                        "threshold, within 3 times its CEM calls, and the surer plan kept if found; at most --threshold turns "
                        "it off (default: %(default)s)")
    p.add_argument("--no-prune", action="store_true", help="keep segments the movable head calls immobile (ablation)")
    p.add_argument("--no-clearing", action="store_true",
                   help="no clearing steps: the cost search never first takes an object off one the goal stacks (ablation)")
    p.add_argument("--no-frame", action="store_true",
                   help="a step may change the latent of every segment, not only of those it touches (ablation; "
                        "docs/planning.md, 'The frame of a step')")
    p.add_argument("--no-preconditions", action="store_true",
                   help="try every skill on every segment, whatever the domain's action preconditions say (ablation; "
                        "docs/planning.md, 'Domain files')")
    p.add_argument("--no-enabling", action="store_true",
                   help="no enabling steps: never move an obstacle, or reposition a target, first to make a step reachable (ablation)")


def plan_config(args: argparse.Namespace, **override):
    """The PlanConfig of the flags ``add_search_arguments`` added (``override``: seed, max_depth, ...)."""
    from tamp.planner import PlanConfig
    from tamp.search.cem import CEMConfig

    fields = dict(seed=getattr(args, "seed", 0), timeout=args.timeout, max_depth=args.max_depth, threshold=args.threshold,
                  hold_threshold=args.hold_threshold, prune=not args.no_prune,
                  cem=CEMConfig(samples=args.samples, iterations=args.iterations, elites=args.elites, narrow=args.narrow),
                  enabling=not args.no_enabling, clearing=not args.no_clearing, frame=not args.no_frame,
                  preconditions=not args.no_preconditions,
                  search=args.search, max_expansions=args.max_expansions, weight=args.weight,
                  confident=args.confident)
    return PlanConfig(**{**fields, **override})
