"""The reduced run of the long-horizon section behind docs/results.md (4 trials per row), rows written as they finish.

    python benchmarks/long_reduced.py --out runs/long-reduced.json [--trials 4] [--seed 71000] [--families tower sort ...]
        [--searches cost exhaustive] [--weight W] [--keep DIR] [--closed-loop] [--budget N] [--timeout S]
        [--cases reduced|full] [--domains table shelf] [--arm] [--unmet-floor F] [--threshold T] [--confident C]
        [--max-replans R] [--checkpoint DOMAIN=PATH ...]

Families and sizes: towers of 2-5 blocks, lineups of 2-5, sorting 1-5 objects,
swapping 2-5, towers turned upside down (2, 4, 6, 8 blocks in towers of up to 4), and arrangements of 4 objects from 2, 4, 6, 8 random steps
(table) and 2, 4, 6 (shelf); the cost search on every row, the exhaustive one
where the plan has at most 4 steps. Fast executors, 200 CEM samples, a budget
of 200 CEM calls per plan (``--budget``; the same trials on a busy machine as
on an idle one) beside a wall-clock limit of 600 s (``--timeout``; the runs in
docs/results.md before the budget had 60 s and no budget: ``--budget 0
--timeout 60``) (``tamp.bench.long.run_cases``). ``tamp bench planning --sections long``
is the full benchmark (20 trials per row, the arm's rows too).
``--closed-loop`` carries the plans out observing and verifying each step and
replanning (``tamp plan --closed-loop``) instead of open loop. ``--keep DIR``
keeps each finished trial there and reuses it in a rerun with the same
weights and settings (``tamp.bench.long.TrialStore``). ``--cases full`` runs
the full benchmark's rows instead (``tamp.bench.long.CASES``; with ``--keep
OUT/long-trials --trials 20`` its trials are the ones ``tamp bench planning
--sections long --out OUT`` reuses), ``--domains`` a domain's rows only.
``--unmet-floor F``: the cost search's CEM objective counts an unmet goal
literal at no less than F (default 0.1; 0: the plain summed log-probability;
docs/results.md, "The search's objective"). ``--threshold T``: a planned literal
holds above probability T (default 0.5; ``tamp plan --threshold``). ``--confident C``: a plan
ending with a goal literal at or below C is searched again at that threshold (default 0.7; 0: off;
``tamp plan --confident``). ``--max-replans R``: the closed loop's searches after a step that did not hold (default
2; ``tamp plan --max-replans``). ``--no-clearing``: the cost search without its clearing steps (``tamp plan
--no-clearing``), ``--no-frame`` without the step's frame (``tamp plan --no-frame``) and ``--no-preconditions``
without the actions' preconditions (``tamp plan --no-preconditions``), each keyed into each trial. ``--checkpoint shelf=PATH`` (repeatable): plan a domain with a candidate
checkpoint instead of the shipped ``erdt-DOMAIN``; its weights key its kept trials, so a candidate's and the
shipped model's trials can share a ``--keep`` folder. ``--arm``: the arm's rows instead (``tamp.bench.long.ARM_CASES["full"]``, the
cost search, the Franka Panda in closed loop, reachability checked in
planning).
"""

from __future__ import annotations

import time

from pathlib import Path

from tamp.bench.long import ARM_CASES, BUDGET, CASES as FULL_CASES, TIMEOUT, TrialStore, run_cases
from tamp.argtypes import domain_checkpoint
from tamp.cli.common import Parser, nonneg, positive, real
from tamp.io import atomic_write_json
from tamp.training.checkpoint import CheckpointError, resolve_checkpoint

CASES = ([("tower", "table", k, 0) for k in (2, 3, 4, 5)] + [("lineup", "table", k, 0) for k in (2, 3, 4, 5)]
         + [("sort", "shelf", k, 0) for k in (1, 2, 3, 4, 5)] + [("swap", "shelf", k, 0) for k in (2, 3, 4, 5)]
         + [("reverse", "table", k, 0) for k in (2, 4, 6, 8)]
         + [("arrange", "table", 4, k) for k in (2, 4, 6, 8)] + [("arrange", "shelf", 4, k) for k in (2, 4, 6)])


def main() -> None:
    ap = Parser(prog="benchmarks/long_reduced.py", description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="JSON of the rows (rewritten after each row)")
    ap.add_argument("--trials", type=positive("--trials", 1000), default=4)
    ap.add_argument("--seed", type=nonneg("--seed"), default=71000)
    ap.add_argument("--weight", type=real("--weight", 1.0, 20.0), default=None, help="the cost search's heuristic weight (default: the planner's)")
    ap.add_argument("--searches", nargs="+", default=["cost", "exhaustive"], choices=["cost", "exhaustive"])
    ap.add_argument("--families", nargs="+", default=["tower", "lineup", "sort", "swap", "reverse", "arrange"],
                    choices=["tower", "lineup", "sort", "swap", "reverse", "arrange"])
    ap.add_argument("--keep", type=Path, default=None, help="folder of finished trials, reused by a rerun")
    ap.add_argument("--closed-loop", action="store_true", help="the fast executors in closed loop (verify, replan)")
    ap.add_argument("--budget", type=nonneg("--budget"), default=BUDGET, help="CEM calls per plan (0: none, the wall clock only)")
    ap.add_argument("--timeout", type=real("--timeout", 1.0, 3600.0), default=TIMEOUT, help="wall-clock limit per plan (s)")
    ap.add_argument("--cases", choices=["reduced", "full"], default="reduced", help="this script's rows, or the full benchmark's")
    ap.add_argument("--domains", nargs="+", default=["table", "shelf"], choices=["table", "shelf"])
    ap.add_argument("--unmet-floor", type=real("--unmet-floor", 0.0, 0.9), default=None,
                    help="least probability the cost search's CEM counts for an unmet literal (default: the planner's, 0.1)")
    ap.add_argument("--arm", action="store_true", help="the arm's rows (the Panda in closed loop), the cost search")
    ap.add_argument("--threshold", type=real("--threshold", 0.05, 0.95), default=None,
                    help="probability above which a planned literal holds (default: the planner's, 0.5)")
    ap.add_argument("--narrow", type=nonneg("--narrow", 1000), default=None,
                    help="CEM pairs that iterate after the first iteration (default: the planner's; tamp plan --narrow)")
    ap.add_argument("--confident", type=real("--confident", 0.0, 0.99), default=None,
                    help="the refinement's threshold (default: the planner's, 0.7; 0: off; tamp plan --confident)")
    ap.add_argument("--max-replans", type=nonneg("--max-replans", 100), default=None,
                    help="the closed loop's searches after a step that did not hold (default: 2; tamp plan --max-replans)")
    ap.add_argument("--no-clearing", action="store_true", help="the cost search without clearing steps (tamp plan --no-clearing)")
    ap.add_argument("--no-frame", action="store_true", help="every segment's latent stepped, touched or not (tamp plan --no-frame)")
    ap.add_argument("--no-preconditions", action="store_true",
                    help="every skill tried on every segment, whatever the domain's preconditions (tamp plan --no-preconditions)")
    ap.add_argument("--checkpoint", action="append", default=[], metavar="DOMAIN=PATH", type=domain_checkpoint,
                    help="the checkpoint a domain plans with (default: the shipped erdt-DOMAIN); repeatable")
    args = ap.parse_args()
    for domain, path in args.checkpoint:
        try:
            resolve_checkpoint(path)
        except CheckpointError as e:
            ap.error(f"--checkpoint {domain}={path}: {e}")
    settings = {k: v for k, v in (("unmet_floor", args.unmet_floor), ("threshold", args.threshold), ("confident", args.confident),
                                  ("narrow", args.narrow), ("max_replans", args.max_replans),
                                  ("clearing", 0 if args.no_clearing else None), ("frame", 0 if args.no_frame else None),
                                  ("preconditions", 0 if args.no_preconditions else None))
                if v is not None}
    rows, t0 = [], time.time()
    store = TrialStore(args.keep, dict(args.checkpoint))
    cases = ARM_CASES["full"] if args.arm else CASES if args.cases == "reduced" else FULL_CASES["full"]
    for case in (c for c in cases if c[0] in args.families and c[1] in args.domains):
        family, _, objects, steps = case
        short = args.cases == "full" or (steps if family == "arrange" else objects) <= 4  # the full benchmark: both on every row
        searches = ("cost",) if args.arm else tuple(s for s in args.searches if short or s == "cost")
        rows += run_cases([case], args.trials, args.seed, searches, args.arm, 200, weight=args.weight, store=store,
                          closed_loop=args.closed_loop, budget=args.budget or None, timeout=args.timeout,
                          settings=settings) if searches else []
        atomic_write_json(args.out, {"rows": rows, "elapsed_s": time.time() - t0, "args": {**vars(args), "keep": str(args.keep)},
                                     "reused_trials": store.reused, "code_versions": store.versions})
    print(f"wrote {args.out} ({len(rows)} rows, {(time.time() - t0) / 60:.1f} min)")


if __name__ == "__main__":
    main()
