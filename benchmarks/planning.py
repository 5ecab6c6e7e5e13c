"""Planning success and time with execution in simulation, judged by ground truth.

    python benchmarks/planning.py [--domains table shelf] [--trials 20] [--steps 1 3] [--seed 70000]
                                  [--checkpoint NAME] [--samples 200] [--no-prune] [--json OUT]
                                  [--robot [--no-reach] [--max-replans 2] [--arm-goals] [--verbose]]
                                  [--episodes E ...]

Trials are drawn so that every goal is achievable: a seeded scene of the
domain's family (test seeds, never used for training) is run through ``steps``
random skills in simulation, and the goal is up to ``--literals`` (default: one
per step) of the relations that changed, as positive or negated literals
(``left``, ``behind``, ``above``, ``contact``, ``boundary``; converses and
fixture-only literals left out). The planner then starts from the untouched
scene, plans with the learned model, executes with the fast executors, and
success is read from the ground-truth relations. (The trials and their
seeding are ``tamp.bench.trials``'; ``tamp bench planning`` is the full
benchmark with a report; this script prints one table.)

With ``--robot`` the Franka Panda carries the plan out, closed loop (motion
planned with IK + OMPL before each step, verified after it, replanned on
failure); trials whose goal involves an object outside the arm's documented
workspace (``tamp.motion.placement``) are skipped and counted. ``--no-reach``
plans without reachability (the ablation): execution then finds out.
``--arm-goals`` draws the goals from random skills the arm itself can carry
out (``tamp.motion.action_filter.ArmActionFilter``: each drawn action checked with IK +
OMPL paths, redrawn when it fails), so that every goal is one the arm can
achieve, not only the floating gripper. ``--episodes`` runs only the trials
of the episodes named (each trial prints its episode; the JSON's trials carry
it too), drawn from the same stream, so one failure can be rerun alone with
``--verbose``.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from tamp.bench.trials import run_trial, trials
from tamp.cli.common import Parser, add_search_arguments, nonneg, plan_config, positive
from tamp.planner import Planner
from tamp.training.checkpoint import load_checkpoint


def main() -> None:
    ap = Parser(prog="benchmarks/planning.py", description=__doc__.splitlines()[0])
    ap.add_argument("--domains", nargs="+", default=["table", "shelf"], choices=["table", "shelf"])
    ap.add_argument("--trials", type=positive("--trials", 10_000), default=20)
    ap.add_argument("--steps", type=positive("--steps", 20), nargs="+", default=[1, 3])
    ap.add_argument("--literals", type=nonneg("--literals", 100), default=0, help="goal literals per trial (0: one per step)")
    ap.add_argument("--seed", type=nonneg("--seed"), default=70000)
    ap.add_argument("--checkpoint", default=None, help="default: erdt-<domain>")
    add_search_arguments(ap, timeout=30.0)  # --max-depth: the deepest search, raised to each trial's step count
    ap.add_argument("--json", default=None)
    ap.add_argument("--robot", action="store_true", help="execute with the Panda, closed loop")
    ap.add_argument("--no-reach", action="store_true", help="with --robot: plan without reachability checks")
    ap.add_argument("--max-replans", type=nonneg("--max-replans", 50), default=2)
    ap.add_argument("--arm-goals", action="store_true", help="with --robot: only goals the arm's own motions can achieve")
    ap.add_argument("--verbose", action="store_true", help="with --robot: print each executed step and replan")
    ap.add_argument("--episodes", type=nonneg("--episodes"), nargs="+", metavar="E",
                    help="only the trials of these episodes (a JSON row's per_trial 'episode'), to rerun them alone")
    args = ap.parse_args()
    if (args.no_reach or args.arm_goals) and not args.robot:
        ap.error("--no-reach and --arm-goals need --robot")
    rows, results = [], []
    last = max(args.episodes) if args.episodes else 10 * args.trials - 1  # the last episode a trial may come from
    for domain in args.domains:
        model, _ = load_checkpoint(args.checkpoint or f"erdt-{domain}")
        planner = Planner(model)
        for steps in args.steps:
            done: list[dict] = []
            skipped = 0
            for t in trials(domain, steps, args.seed, literals=args.literals, max_episodes=max(10 * args.trials, last + 1), arm=args.arm_goals):
                if len(done) >= args.trials or t.episode > last:
                    break
                if args.episodes and t.episode not in args.episodes:
                    continue
                pc = plan_config(args, seed=t.index, max_depth=max(args.max_depth, steps))
                r = run_trial(t, planner, pc, robot=args.robot, reach=not args.no_reach, max_replans=args.max_replans,
                              log_fn=(lambda m: print("    " + m)) if args.verbose else None)
                if "skipped" in r:
                    skipped += 1
                    continue
                done.append(r)
                results.append(r)
                print(f"{domain} steps={steps} trial {len(done):2d} (episode {t.episode}): {'ok  ' if r['success'] else 'FAIL'} {r['status']:8s} "
                      f"{r['plan_length']} step(s) {r['planning_time_s']:5.2f} s  {' '.join(r['goal'])}", flush=True)
                if r["unreachable"] is not None:
                    u = r["unreachable"]
                    print(f"    unreachable: {u['skill']}({u['object']}) at {u['failed_pose']}: {u['reason']}", flush=True)
            missing = sorted(set(args.episodes or ()) - {r["episode"] for r in done})
            if missing:
                print(f"{domain} steps={steps}: episodes {', '.join(map(str, missing))} gave no trial (no goal drawn, or the "
                      f"goal outside the arm's workspace)", file=sys.stderr)
            rows.append((domain, steps, len(done), float(np.mean([r["success"] for r in done])) if done else float("nan"),
                         statistics.median([r["planning_time_s"] for r in done]) if done else float("nan"),
                         float(np.mean([r["plan_length"] for r in done])) if done else float("nan"), skipped,
                         sum(r["replans"] for r in done), sum(r["unreachable_at_execution"] for r in done)))
    print()
    mode = ("arm, closed loop, " + ("no reachability in planning" if args.no_reach else "reachability in planning")) if args.robot else "fast executors"
    print(f"execution: {mode}")
    print("| domain | goal from k random steps | trials | success (executed, ground truth) | median planning time (s) | mean plan length | goals skipped | replans | steps unreachable at execution |")
    print("|---|---|---|---|---|---|---|---|---|")
    for d, s, n, sr, mt, ml, sk, rp, ue in rows:
        print(f"| {d} | {s} | {n} | {sr:.0%} | {mt:.2f} | {ml:.2f} | {sk} | {rp} | {ue} |")
    if args.json:
        from tamp.io import atomic_write_json

        keys = ("domain", "steps", "trials", "success", "median_time_s", "mean_length", "skipped", "replans", "unreachable_at_execution")
        atomic_write_json(args.json, {"rows": [dict(zip(keys, r)) for r in rows], "trials": results, "args": vars(args)})


if __name__ == "__main__":
    t0 = time.perf_counter()
    main()
    print(f"\n(total {time.perf_counter() - t0:.0f} s)")
