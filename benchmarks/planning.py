"""Planning success and time with execution in simulation, judged by ground truth.

    python benchmarks/planning.py [--domains table shelf] [--trials 20] [--steps 1 3] [--seed 70000]
                                  [--checkpoint NAME] [--samples 200] [--no-prune] [--json OUT]
                                  [--robot [--no-reach] [--max-replans 2]]

Trials are drawn so that every goal is achievable: a seeded scene of the
domain's family (test seeds, never used for training) is run through ``steps``
random skills in simulation, and the goal is up to ``--literals`` (default: one
per step) of the relations that changed, as positive or negated literals
(``left``, ``behind``, ``above``, ``contact``, ``boundary``; converses and
fixture-only literals left out). The planner then starts from the untouched
scene, plans with the learned model, executes with the fast executors, and
success is read from the ground-truth relations.

With ``--robot`` the Franka Panda carries the plan out, closed loop (motion
planned with IK + OMPL before each step, verified after it, replanned on
failure); trials whose goal involves an object outside the arm's documented
workspace (``tamp.motion.placement``) are skipped and counted. ``--no-reach``
plans without reachability (the ablation): execution then finds out.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from tamp.data.episode import GenerationConfig, run_episode
from tamp.observation import perceive
from tamp.motion.execute import PandaArm
from tamp.motion.placement import in_workspace, robot_base
from tamp.motion.reach import MotionContext, Reachability
from tamp.planner import PlanConfig, Planner, execute_plan, execute_with_robot
from tamp.predicates import GroundAtom
from tamp.problem import Literal, Problem, read_domain
from tamp.relations import RELATIONS
from tamp.search.cem import CEMConfig
from tamp.training.checkpoint import load_checkpoint
from tamp.world.sim import World
from tamp.world.spec import SceneSpec

GOAL_RELATIONS = ("left", "behind", "above", "contact", "boundary")


def sample_goal(rec, rng: np.random.Generator, n_literals: int) -> list[GroundAtom]:
    r0, r1 = rec.relations[0].astype(bool), rec.relations[-1].astype(bool)
    names, movable = rec.names, rec.movable
    cands = []
    for k in (RELATIONS.index(r) for r in GOAL_RELATIONS):
        for i, j in zip(*np.nonzero(r0[:, :, k] != r1[:, :, k])):
            if not (movable[i] or movable[j]):
                continue
            if RELATIONS[k] == "contact" and i > j:  # symmetric: one direction
                continue
            cands.append(GroundAtom(RELATIONS[k], (names[i], names[j]), negated=not bool(r1[i, j, k])))
    if not cands:
        return []
    pick = rng.choice(len(cands), size=min(n_literals, len(cands)), replace=False)
    return [cands[int(p)] for p in sorted(pick)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domains", nargs="+", default=["table", "shelf"])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--steps", type=int, nargs="+", default=[1, 3])
    ap.add_argument("--literals", type=int, default=0, help="goal literals per trial (0: one per step)")
    ap.add_argument("--seed", type=int, default=70000)
    ap.add_argument("--checkpoint", default=None, help="default: erdt-<domain>")
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--no-prune", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument("--robot", action="store_true", help="execute with the Panda, closed loop")
    ap.add_argument("--no-reach", action="store_true", help="with --robot: plan without reachability checks")
    ap.add_argument("--max-replans", type=int, default=2)
    ap.add_argument("--verbose", action="store_true", help="with --robot: print each executed step and replan")
    args = ap.parse_args()
    root = Path(__file__).resolve().parent.parent / "domains"
    rows, results = [], []
    for domain in args.domains:
        model, _ = load_checkpoint(args.checkpoint or f"erdt-{domain}")
        planner = Planner(model)
        dom = read_domain(root / domain / "domain.pddl")
        for steps in args.steps:
            cfg = GenerationConfig(domain=domain, steps=steps, carry_out_of_view=False)
            ok, times, lens, skipped = [], [], [], 0
            replans, unreach_exec = [], []
            index = 0
            while len(ok) < args.trials and index < 10 * args.trials:
                seed = args.seed + 1000 * steps
                rec = run_episode(cfg, seed, index).record
                index += 1
                if rec is None:
                    continue
                rng = np.random.default_rng([seed, index])
                goal = sample_goal(rec, rng, args.literals or steps)
                if not goal:
                    skipped += 1
                    continue
                objects = {n: ("movable" if m else "fixture") for n, m in zip(rec.names, rec.movable)}
                prob = Problem(f"{domain}-{steps}-{index}", Path(f"<trial {domain} steps={steps} episode={index - 1}>"), dom, objects,
                               [Literal(a, 0) for a in goal])
                spec = SceneSpec.from_dict(rec.scene)
                world = World(spec)
                reach = exec_reach = None
                try:
                    if args.robot:
                        base = robot_base(spec)
                        involved = {n for a in goal for n in a.args if rec.movable[rec.names.index(n)]}
                        centres = world.poses()[[world.index(n) for n in sorted(involved)], :3]
                        if not in_workspace(base, centres).all():
                            skipped += 1
                            continue
                        arm = PandaArm(world, base)
                        exec_reach = Reachability(base, MotionContext.from_spec(spec), [b for b in spec.bodies if not b.movable], seed=index)
                        reach = None if args.no_reach else exec_reach
                    world.settle()
                    per = perceive(world, k=model.config.points)
                    pc = PlanConfig(seed=index, timeout=args.timeout, max_depth=max(3, steps), prune=not args.no_prune,
                                    cem=CEMConfig(samples=args.samples))
                    try:
                        out = planner.plan(prob, per, pc, reach)
                    except ValueError as exc:  # e.g. a literal that the model already misjudges as fixed
                        print(f"  skip {prob.name}: {exc}", file=sys.stderr)
                        skipped += 1
                        continue
                    if args.robot:
                        ex = execute_with_robot(world, planner, prob, out, pc, exec_reach, arm, args.max_replans,
                                                log_fn=(lambda m: print("    " + m)) if args.verbose else None) if out.result.solved else \
                            {"success": False, "replans": 0, "execution": []}
                    else:
                        ex = execute_plan(world, out, planner.skills)
                finally:
                    if exec_reach is not None:
                        exec_reach.close()
                    world.close()
                ok.append(bool(ex["success"]))
                replans.append(int(ex.get("replans", 0)))
                unreach_exec.append(sum(1 for e in ex.get("execution", []) if not e["executed"]))
                times.append(out.planning_time_s)
                lens.append(len(out.result.steps))
                results.append({"domain": domain, "steps": steps, "episode": index - 1, "goal": [a.pddl_str() for a in goal],
                                "status": out.status, "plan_length": len(out.result.steps), "success": ex["success"],
                                "planning_time_s": out.planning_time_s, "replans": replans[-1], "unreachable_at_execution": unreach_exec[-1]})
                print(f"{domain} steps={steps} trial {len(ok):2d}: {'ok  ' if ok[-1] else 'FAIL'} {out.status:8s} "
                      f"{len(out.result.steps)} step(s) {out.planning_time_s:5.2f} s  {' '.join(a.pddl_str() for a in goal)}", flush=True)
                if out.unreachable is not None:
                    u = out.to_json()["unreachable"]
                    print(f"    unreachable: {u['skill']}({u['object']}) at {u['failed_pose']}: {u['reason']}", flush=True)
            rows.append((domain, steps, len(ok), float(np.mean(ok)) if ok else float("nan"),
                         statistics.median(times) if times else float("nan"), float(np.mean(lens)) if lens else float("nan"), skipped,
                         sum(replans), sum(unreach_exec)))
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
