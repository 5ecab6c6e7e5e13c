"""Planning commands: ``tamp plan`` and ``tamp ground``, on a PlanningSession (tamp.session)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.table import Table

from tamp.cli.common import MAX_TIMEOUT_S, UsageError, add_search_arguments, check_outputs, console, nonneg, plan_config, positive, real


def add_parsers(sub) -> None:
    """The plan and ground subcommands."""
    pl = sub.add_parser("plan", help="plan a goal conjunction from a PDDL problem (exit 0 solved, 2 no plan or unreachable, 1 bad input)")
    _add_problem_args(pl)
    add_search_arguments(pl)
    pl.add_argument("--execute", action="store_true", help="run the plan in simulation and judge it by ground truth")
    pl.add_argument("--json", type=Path, default=None, help="write the plan and its probabilities here")
    pl.add_argument("--png", type=Path, default=None, help="picture: camera before (and after --execute) with the plan")
    pl.add_argument("--no-reach", action="store_true", help="skip the arm's reachability checks (IK + OMPL) inside CEM (ablation)")
    pl.add_argument("--path-checks", type=positive("--path-checks"), default=None,
                    help="collision checks of motion planning per candidate, all its paths (default: "
                         "tamp.motion.reach.PATH_CHECKS, 6000); the same seed gives the same verdicts on any machine load")
    pl.add_argument("--path-budget", type=real("--path-budget", 0.0, MAX_TIMEOUT_S, lo_open=True), default=None,
                    help="wall-clock seconds of motion planning per candidate, the safety net behind --path-checks "
                         "(default: tamp.motion.reach.PATH_BUDGET_S, 5)")
    pl.add_argument("--robot", action="store_true", help="execute with the Franka Panda, closed loop (implies --execute)")
    pl.add_argument("--closed-loop", action="store_true",
                    help="execute with the fast executors, observing and verifying each step and replanning when one "
                         "failed, as --robot does (implies --execute)")
    pl.add_argument("--max-replans", type=nonneg("--max-replans", 50), default=2,
                    help="with --robot or --closed-loop: replans after a failed step")
    pl.add_argument("--record", default=None, metavar="DIR", help="with --robot: write before.png, after.png and execution.gif here")
    pl.add_argument("--gui", action="store_true", help="watch planning and execution in the pybullet GUI (needs a display; checked first)")
    pl.set_defaults(func=cmd_plan)

    gr = sub.add_parser("ground", help="print the problem as PDDL with the perceived state as its :init (facts with their probabilities)")
    _add_problem_args(gr)
    gr.add_argument("--min-p", type=real("--min-p", 0.0, 1.0), default=None,
                    help="facts at least this probable (default: the planner's own truth threshold for a literal no step aimed "
                         "at, --hold-threshold, 0.8)")
    gr.add_argument("--hold-threshold", type=real("--hold-threshold", 0.0, 1.0, True, True), default=0.8,
                    help="the planner's threshold for an observed literal to hold (the default --min-p)")
    gr.add_argument("--problem", type=Path, default=None, dest="problem_out", metavar="OUT.pddl",
                    help="write the complete problem (with the perceived :init) here instead of printing it")
    gr.add_argument("--json", type=Path, default=None, help="write every fact with its probability here")
    gr.set_defaults(func=cmd_ground)


def _add_problem_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("problem", type=Path, help="problem file (domains/<name>/problems/*.pddl)")
    p.add_argument("--domain-file", type=Path, default=None, help="domain.pddl (default: next to the problem or one folder up)")
    p.add_argument("--checkpoint", default=None, help="checkpoint folder or shipped name (default: the domain's @checkpoint)")
    p.add_argument("--scene", type=Path, default=None, help="scene file overriding the problem's @scene")
    p.add_argument("--observation", type=Path, default=None, help="recorded segmented cloud (.npz, or .ply/.pcd with open3d)")
    p.add_argument("--save-observation", type=Path, default=None, help="write what the camera saw as .npz")
    p.add_argument("--seed", type=nonneg("--seed"), default=0)
    p.add_argument("--any-domain", action="store_true",
                   help="use a checkpoint trained on another domain than the scene's (refused without it)")


def _open_session(args: argparse.Namespace, robot: bool = False, reach: bool = False):
    """The planning session of ``tamp plan`` / ``tamp ground`` (tamp.session), after the output paths are checked."""
    from tamp.session import PlanningSession

    if args.save_observation is not None:
        check_outputs(save_observation=args.save_observation)
    session = PlanningSession.open(args.problem, domain_file=args.domain_file, checkpoint=args.checkpoint, scene=args.scene,
                                   observation=args.observation, any_domain=args.any_domain, robot=robot, reach=reach, seed=args.seed,
                                   path_budget=getattr(args, "path_budget", None), path_checks=getattr(args, "path_checks", None),
                                   gui=getattr(args, "gui", False))
    if args.save_observation is not None:
        session.perceived.save(args.save_observation)
    return session


def cmd_plan(args: argparse.Namespace) -> int:
    if (args.robot or args.closed_loop) and not args.execute:
        args.execute = True  # --robot means: execute with the arm; --closed-loop: execute, observing each step
    if args.record is not None and not args.robot:
        raise UsageError("--record needs --robot (it films the arm's execution)")
    if args.gui and args.observation is not None:
        raise UsageError("--gui shows the simulated scene; a recorded --observation has none")
    if args.observation is not None and (args.png is not None or args.execute):
        raise UsageError(f"{'--png' if args.png is not None else '--execute'} needs a simulated scene (not --observation)")
    check_outputs(json=args.json, png=args.png, record=args.record)
    cfg = plan_config(args)
    with _open_session(args, robot=args.robot, reach=not args.no_reach) as session:
        before = session.world.render() if (args.png is not None or args.record is not None) else None
        from tamp.execution.recording import both_views

        out, after = _plan_and_execute(args, session, cfg, both_views(session.world, before) if before is not None else None)
        segments = (list(session.world.body_ids), list(session.world.names)) if session.world is not None else None
    res = out.to_json()
    if res["status"] != "solved":  # what the best partial plan leaves undone, as the model predicts it
        last = res["plan"][-1]["p_goal"] if res["plan"] else res["p_goal_initial"]
        res["unmet"] = [g for g in res["goal"] if last[g] <= args.threshold]
    res["checkpoint"] = str(session.checkpoint)
    res["seed"] = args.seed
    res["search"] = {"search": cfg.search, "weight": cfg.weight, "max_depth": cfg.max_depth, "samples": cfg.cem.samples}  # to rerun it
    _report_plan(args, res)
    if args.png is not None:
        _plan_png(args, res, before, after, session.problem, segments)
    if args.json is not None:
        from tamp.io import atomic_write_json

        atomic_write_json(args.json, res)
        print(f"wrote {args.json}")
    ok = res["status"] == "solved" and (not args.execute or res.get("success", False))
    return 0 if ok else 2


def _plan_and_execute(args: argparse.Namespace, session, cfg, before):
    """(outcome with its execution report, the camera's picture after execution or None)."""
    from tamp.execution import FrameRecorder, write_record

    with _SearchStatus() as progress:
        cfg.progress = progress
        out = session.plan(cfg)
    if args.robot or args.closed_loop:
        _print_plan(out.to_json())
    if not args.execute:
        return out, None
    rec = FrameRecorder(session.world) if args.record is not None else None
    if session.arm is not None:
        session.arm.on_step = rec
    if out.result.solved:
        out.execution = session.execute(out, cfg, args.max_replans, log_fn=lambda m: console.print(m, highlight=False),
                                        closed_loop=args.closed_loop)
    elif not args.robot:
        return out, None
    after = session.world.render()
    if rec is not None:
        from tamp.execution.recording import both_views

        written = write_record(args.record, before, both_views(session.world, after), rec)
        print(f"wrote {Path(args.record)}/{', '.join(written)}")
    return out, after


class _SearchStatus:
    """A status line on stderr while the search runs (a terminal only): depth, bound, expansions, the best node so far."""

    def __enter__(self):
        from tamp.cli.common import err_console

        self.status = err_console.status("searching", spinner="dots") if err_console.is_terminal else None
        if self.status is not None:
            self.status.__enter__()
        return self

    def __call__(self, p: dict) -> None:
        if self.status is not None:
            self.status.update(f"searching: depth {p['depth']}, bound {p['bound']:.2f}, {p['expansions']} CEM calls, best "
                               f"{p['best_satisfied']}/{p['literals']} literals (p(goal) {p['best_p_goal']:.2f}), {p['time_s']:.1f} s")

    def __exit__(self, *exc) -> None:
        if self.status is not None:
            self.status.__exit__(*exc)


def _report_plan(args: argparse.Namespace, res: dict) -> None:
    if args.robot or args.closed_loop:
        if "success" in res:
            console.print(f"execution: {res['executed_steps']} step(s), {res['replans']} replan(s); goal "
                          f"{'achieved' if res['success'] else 'NOT achieved'} (ground truth)", highlight=False)
    else:
        _print_plan(res, args.threshold)
    if res.get("unmet"):
        console.print(f"unmet after the {'best partial ' if res['plan'] else ''}plan: {' '.join(res['unmet'])}", highlight=False)
    if res["status"] == "unreachable":
        u = res["unreachable"]
        console.print(f"unreachable: {u['skill']}({u['object']}) fails at pose {u['failed_pose']} "
                      f"{[round(v, 3) for v in u['position'] or []]}: {u['reason']}", highlight=False)


def _plan_png(args: argparse.Namespace, res: dict, before, after, problem, segments) -> None:
    """plan.png: the camera's frames before and after (``Frame``s, segments named on them) beside the plan."""
    from tamp.viz import plan_figure

    def arm(st) -> str:
        r = st.get("reachability")
        return "" if not isinstance(r, dict) else ("  [arm: reachable]" if r["ok"] else f"  [arm: unreachable at {r['failed_pose']}]")

    if "execution" in res:  # --robot or --closed-loop: what was carried out, replans included, rather than the first plan
        plan_lines = _executed_lines(res)
    else:
        plan_lines = [f"{k}. {st['skill']}({st['object']}){arm(st)}" for k, st in enumerate(res["plan"], 1)]
    last = res["plan"][-1]["p_goal"] if res["plan"] else res["p_goal_initial"]
    goal_lines = [f"{g}  p={last[g]:.2f}" + (f"  true={'yes' if res['true_relations'][g] else 'no'}" if "true_relations" in res else "")
                  for g in res["goal"]]
    status = res["status"] + (f", {'achieved' if res.get('success') else 'not achieved'}" if "success" in res else "")
    labels = (before.seg, after.seg if after is not None else None, *segments) if segments else None
    plan_figure(before.rgb, after.rgb if after is not None else None, f"{problem.path.name}: {status}", plan_lines, goal_lines, args.png,
                labels=labels)
    print(f"wrote {args.png}")


def _executed_lines(res: dict) -> list[str]:
    """The closed loop's steps in the order they ran, each with its parameters and outcome, and each replan where it came."""
    import textwrap

    from tamp.skills.registry import get_skill

    def listed(steps: list[dict]) -> str:
        return ", ".join(f"{st['skill']}({st['object']})" for st in steps) or "nothing"

    lines = [f"first plan: {listed(res['plan'])}"]
    for k, e in enumerate(res["execution"], 1):
        names = [q.name for q in get_skill(e["skill"]).params]
        params = " ".join(f"{n}={v:.2f}" for n, v in zip(names, e["params"]))
        if not e.get("executed"):
            outcome = f"not run: unreachable at {e['reachability'].get('failed_pose')}"
        else:
            outcome = "verified" if e.get("verified") else f"not verified{': ' + e['motion']['reason'] if e['motion'].get('reason') else ''}"
        lines += [f"{e['step']}. {e['skill']}({e['object']}) {params}", f"   {outcome}"]
        for r in res.get("replan_log", []):
            if r.get("after_attempts") == k:
                lines.append(f"   replan ({r['reason']}): {r['status']}, then {listed(r['plan'])}")
    return [w for line in lines for w in textwrap.wrap(line, 62, subsequent_indent="      ")]


def _print_plan(res: dict, threshold: float = 0.5) -> None:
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
    after, marked = res.get("true_after_steps", []), False
    for g in goal:
        off = [k < len(after) and (st["p_goal"][g] > threshold) != after[k][g] for k, st in enumerate(res["plan"])]
        marked = marked or any(off)
        cells = [f"[red]{st['p_goal'][g]:.2f} ✗[/red]" if w else f"{st['p_goal'][g]:.2f}" for st, w in zip(res["plan"], off)]
        row = [g, f"{res['p_goal_initial'][g]:.2f}", *cells]
        if "true_relations" in res:
            row.append("yes" if res["true_relations"][g] else "no")
        t.add_row(*row)
    console.print(t)
    if marked:
        console.print(f"(✗: the belief disagrees with ground truth after that step, at threshold {threshold:g})", highlight=False)
    if "success" in res:
        console.print(f"execution: {res['executed_steps']} step(s); goal {'achieved' if res['success'] else 'NOT achieved'} (ground truth)", highlight=False)
    wrong = res.get("first_mispredicted")
    if wrong:
        lits = ", ".join(f"{g} at {p:.2f}" for g, p in wrong["literals"].items())
        console.print(f"first belief that did not hold: after step {wrong['step']}, {wrong['skill']}({wrong['object']}): {lits}", highlight=False)


def cmd_ground(args: argparse.Namespace) -> int:
    """The problem as PDDL with the perceived state as its ``(:init ...)``: facts at least ``--min-p`` probable."""
    import dataclasses

    from tamp.predicates.grounding import LiteralScorer

    from tamp.io import atomic_write_bytes, atomic_write_json

    check_outputs(problem=args.problem_out, json=args.json)
    min_p = args.hold_threshold if args.min_p is None else args.min_p
    with _open_session(args) as session:
        latent = session.planner.encode(session.perceived)
    names = session.perceived.names
    facts = LiteralScorer(session.model, names).all_facts(latent)
    kept = sorted((f for f in facts if f[1] >= min_p), key=lambda f: (f[0].predicate, f[0].args))
    problem = session.problem
    objects = {**problem.objects, **{n: "segment" for n in names if n not in problem.objects}}  # every segment a fact names
    grounded = dataclasses.replace(problem, objects=objects)
    head = f"; perceived state of {problem.path} with {session.checkpoint.name}: {len(kept)} of {len(facts)} facts with p >= {min_p}\n"
    text = head + grounded.pddl_str(init=[a for a, _ in kept], comments={a: f"p = {p:.3f}" for a, p in kept})
    if args.json is not None:
        atomic_write_json(args.json, {"problem": str(problem.path), "checkpoint": str(session.checkpoint), "min_p": min_p,
                                      "facts": [{"fact": a.pddl_str(), "p": round(float(pr), 6)} for a, pr in facts]})
        print(f"wrote {args.json}")
    if args.problem_out is not None:
        atomic_write_bytes(args.problem_out, text.encode())
        print(f"wrote {args.problem_out}")
    elif args.json is None:
        print(text, end="")
    return 0
