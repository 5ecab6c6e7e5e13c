"""tamp bench planning: planning success executed in simulation and judged by ground truth.

Sections (each over seeded trials from ``tamp.bench.trials``, goals known to be
achievable, test seeds):

1. by plan length: goals from 1, 2 and 3 random steps, table and shelf;
2. against the number of objects on the table (2 to 7; training saw 2 to 6);
3. against the number of goal literals (1 to 17: the changed relations of a
   2-step episode, filled up with relations the plan must keep);
4. with and without pruning of segments the movable head calls immobile
   (success and planning time, the paper's pruning figure);
5. the Franka Panda executing closed loop: with and without reachability in
   planning (``--no-reach`` ablation: how many steps fail at execution), and
   on goals made by skills the arm can carry out (1 and 3 steps);
6. model against model: ``erdt`` against ``ergnn`` and ``erdt-mlp-dyn``, all
   trained with the f1 benchmark's recipe (``--compare``);
7. long plans and large goals on the task families (``tamp.bench.long``):
   the cost-bounded search beside the exhaustive one, fast executors and the arm.

Sections 1-4 and 6 execute with the skills' fast executors.
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tamp.bench.common import say
from tamp.bench.report import Report, figure, md_table, pct
from tamp.argtypes import nonneg, positive

MODES = {
    "quick": dict(trials=2, steps=(1, 2), objects=(2, 4), per_objects=1, literals=(1, 4), per_literals=1, prune=2, robot=1,
                  arm_steps=(1,), compare=1, domains=("table", "shelf")),
    "full": dict(trials=20, steps=(1, 2, 3), objects=(2, 3, 4, 5, 6, 7), per_objects=10, literals=(1, 2, 4, 8, 12, 17),
                 per_literals=10, prune=20, robot=20, arm_steps=(1, 3), compare=20, domains=("table", "shelf")),
}
GOAL_SOURCES = {"gripper": "floating-gripper skills", "arm": "arm-achievable skills"}
COMPARE_ROWS = ("erdt", "ergnn", "erdt-mlp-dyn")
TRIAL_FIELDS = ("trial", "episode", "goal", "success", "status", "plan_length", "planning_time_s", "replans",
                "unreachable_at_execution", "unreachable")  # each trial's record in the JSON's rows


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=nonneg("--seed"), default=70000, help="base seed of the trials (test seeds)")
    p.add_argument("--samples", type=positive("--samples", 5000), default=200, help="CEM samples per (skill, object) pair and iteration")
    p.add_argument("--compare", nargs="+", default=["runs/bench/f1"], metavar="DIR | NAME=CHECKPOINT",
                   help="models to compare: the output folder of `tamp bench f1` (its erdt, ergnn and erdt-mlp-dyn runs), "
                        "or NAME=CHECKPOINT pairs; skipped when absent")
    p.add_argument("--sections", nargs="+", default=["steps", "objects", "literals", "prune", "reach", "models", "long"],
                   choices=["steps", "objects", "literals", "prune", "reach", "models", "long"])


def _compare_runs(compare: list[str]) -> tuple[dict[str, str], str]:
    """``--compare`` as {row: checkpoint} and a phrase saying where they come from."""
    if all("=" in c for c in compare):
        runs = {c.split("=", 1)[0]: c.split("=", 1)[1] for c in compare}
        return runs, ", ".join(f"{k}: `{v}`" for k, v in runs.items())
    if len(compare) == 1:
        return {r: str(Path(compare[0]) / "runs" / r / "best") for r in COMPARE_ROWS}, \
            f"trained with the f1 benchmark's recipe in `{compare[0]}`"
    raise ValueError(f"--compare {' '.join(compare)}: give one f1 output folder or NAME=CHECKPOINT pairs")


def _median(v: list[float]) -> float:
    return float(statistics.median(v)) if v else float("nan")


def _sweep(planner, domain: str, steps: int, seed: int, n: int, config_kw: dict[str, Any], **trial_kw) -> list[dict[str, Any]]:
    """``n`` trials run to completion (trials skipped by the runner are replaced by the next ones)."""
    from tamp.bench.trials import run_trial, trials
    from tamp.planner import PlanConfig
    from tamp.search.cem import CEMConfig

    robot = trial_kw.pop("robot", False)
    reach = trial_kw.pop("reach", True)
    typed = trial_kw.pop("typed", True)
    samples = config_kw.pop("samples", 200)
    out = []
    for t in trials(domain, steps, seed, **trial_kw):
        if len(out) >= n:
            break
        cfg = PlanConfig(seed=t.index, timeout=30.0, max_depth=max(3, steps), cem=CEMConfig(samples=samples), **config_kw)
        r = run_trial(t, planner, cfg, robot=robot, reach=reach, typed=typed)
        if "skipped" in r:
            continue
        out.append(r)
    return out


def _summary(rs: list[dict[str, Any]]) -> dict[str, Any]:
    return {"trials": len(rs), "success": float(np.mean([r["success"] for r in rs])) if rs else float("nan"),
            "median_time_s": _median([r["planning_time_s"] for r in rs]),
            "mean_length": float(np.mean([r["plan_length"] for r in rs])) if rs else float("nan"),
            "replans": sum(r["replans"] for r in rs), "unreachable_at_execution": sum(r["unreachable_at_execution"] for r in rs),
            "per_trial": [{k: r[k] for k in TRIAL_FIELDS} for r in rs]}  # which trials failed, and how, to rerun them alone


@dataclass
class _Bench:
    """What every section of the planning benchmark shares."""

    args: argparse.Namespace
    m: dict[str, Any]
    rep: Report
    compare: tuple[dict[str, str], str]
    planners: dict[str, Any]
    base: dict[str, Any]
    results: dict[str, Any] = field(default_factory=dict)


def run(args: argparse.Namespace) -> Path:
    from tamp.planner import Planner
    from tamp.training.checkpoint import load_checkpoint

    m = MODES["quick" if args.quick else "full"]
    rep = Report(args.out, "planning", "Planning success, executed in simulation and judged by ground truth", args.quick)
    compare = _compare_runs(args.compare)  # bad --compare fails before any work
    planners = {d: Planner(load_checkpoint(f"erdt-{d}")[0]) for d in m["domains"]}
    b = _Bench(args, m, rep, compare, planners, {"samples": args.samples})
    fig, ax = figure(4, height=3.2, nrows=2)
    for a in ax:
        a.set_ylim(0, 1.05)
    from tamp.bench import long

    sections = {"steps": _section_steps, "objects": _section_objects, "literals": _section_literals,
                "prune": _section_prune, "reach": _section_reach, "models": _section_models, "long": long.section}
    for k, (name, section) in enumerate(sections.items()):
        if name in args.sections:
            section(b, ax[k])
    rep.data.update(b.results)
    return rep.save(fig)


def _section_steps(b: _Bench, ax: Any) -> None:
    """Success by plan length, per domain."""
    rows = []
    for d in b.m["domains"]:
        for s in b.m["steps"]:
            sm = _summary(_sweep(b.planners[d], d, s, b.args.seed, b.m["trials"], dict(b.base)))
            rows.append({"domain": d, "steps": s, **sm})
            say(f"planning: {d} {s}-step: {pct(sm['success'])} of {sm['trials']}")
    b.results["by_steps"] = rows
    b.rep.add("Success by plan length (shipped erdt-table / erdt-shelf, fast executors)", md_table(
        ["domain", "goal from k random steps", "trials", "success", "median planning s", "mean plan length"],
        [[r["domain"], r["steps"], r["trials"], pct(r["success"]), r["median_time_s"], r["mean_length"]] for r in rows]))
    for d in b.m["domains"]:
        rr = [r for r in rows if r["domain"] == d]
        ax.plot([r["steps"] for r in rr], [r["success"] for r in rr], "o-", label=d)
    ax.set(xlabel="goal from k random steps", ylabel="success", title="by plan length")
    ax.legend(fontsize=8)


def _section_objects(b: _Bench, ax: Any) -> None:
    """Success against the number of objects on the table."""
    rows = []
    for k in b.m["objects"]:
        sm = _summary(_sweep(b.planners["table"], "table", 1, b.args.seed + 100 * k, b.m["per_objects"], dict(b.base), objects=(k, k)))
        rows.append({"objects": k, **sm})
        say(f"planning: {k} objects: {pct(sm['success'])}")
    b.results["by_objects"] = rows
    b.rep.add("Success against the number of objects (table, 1-step goals; training saw 2-6)", md_table(
        ["objects", "trials", "success", "median planning s"], [[r["objects"], r["trials"], pct(r["success"]), r["median_time_s"]] for r in rows]))
    ax.plot([r["objects"] for r in rows], [r["success"] for r in rows], "o-")
    ax.set(xlabel="objects on the table", ylabel="success", title="by objects (table, 1 step)")


def _section_literals(b: _Bench, ax: Any) -> None:
    """Success against the number of goal literals."""
    rows = []
    for n_lit in b.m["literals"]:
        sm = _summary(_sweep(b.planners["table"], "table", 2, b.args.seed + 5000 + n_lit, b.m["per_literals"], dict(b.base), literals=n_lit, fill=True))
        rows.append({"literals": n_lit, **sm})
        say(f"planning: {n_lit} literals: {pct(sm['success'])}")
    b.results["by_literals"] = rows
    b.rep.add("Success against the number of goal literals (table, goals from 2 random steps, filled up with kept relations)", md_table(
        ["goal literals", "trials", "success", "median planning s", "mean plan length"],
        [[r["literals"], r["trials"], pct(r["success"]), r["median_time_s"], r["mean_length"]] for r in rows]))
    ax.plot([r["literals"] for r in rows], [r["success"] for r in rows], "o-")
    ax.set(xlabel="goal literals", ylabel="success", title="by goal size (table, 2 steps)")


def _section_prune(b: _Bench, ax: Any) -> None:
    """Success and time with and without pruning the segments predicted immobile."""
    rows = []
    for d in b.m["domains"]:
        for prune in (True, False):
            sm = _summary(_sweep(b.planners[d], d, 1, b.args.seed + 7000, b.m["prune"], {**b.base, "prune": prune}, typed=False))
            rows.append({"domain": d, "prune": prune, **sm})
    b.results["pruning"] = rows
    labels = [f"{r['domain']}\n{'pruned' if r['prune'] else 'kept'}" for r in rows]
    ax.bar(range(len(rows)), [r["success"] for r in rows], color=["tab:blue" if r["prune"] else "tab:gray" for r in rows])
    for k, r in enumerate(rows):
        ax.text(k, 0.03, f"{r['median_time_s']:.2f} s", ha="center", fontsize=7, color="white")
    ax.set_xticks(range(len(rows)), labels, fontsize=8)
    ax.set(ylabel="success", title="immobile pruning (1 step; median s)")
    b.rep.add("Pruning segments predicted immobile (1-step goals; problems leave every object untyped, so only the movable "
            "head tells fixtures from objects)", md_table(
        ["domain", "pruning", "trials", "success", "median planning s"],
        [[r["domain"], "on" if r["prune"] else "off", r["trials"], pct(r["success"]), r["median_time_s"]] for r in rows]))


def _section_reach(b: _Bench, ax: Any) -> None:
    """The Panda in closed loop, with and without reachability in planning."""
    rows = []
    # (goals, steps, reachability): goals from the data's floating-gripper skills, with and without
    # reachability, then goals from skills the arm itself can carry out (``trials(arm=True)``)
    variants = [("gripper", 1, True), ("gripper", 1, False)] + [("arm", s, True) for s in b.m["arm_steps"]]
    for d in b.m["domains"][: 1 if b.args.quick else None]:
        for goals, steps, reach in variants:
            sm = _summary(_sweep(b.planners[d], d, steps, b.args.seed, b.m["robot"], dict(b.base), robot=True, reach=reach,
                                 arm=goals == "arm"))
            rows.append({"domain": d, "goals": goals, "steps": steps, "reach": reach, **sm})
            say(f"planning: {d} arm, {goals} goals, {steps}-step, reach={reach}: {pct(sm['success'])}")
    b.results["reachability"] = rows
    b.rep.add("The Franka Panda executing closed loop: with and without reachability in planning, and goals the arm can "
            "achieve", md_table(
        ["domain", "goals from", "steps", "reachability in planning", "trials", "success", "median planning s",
         "steps unreachable at execution", "replans"],
        [[r["domain"], GOAL_SOURCES[r["goals"]], r["steps"], "on" if r["reach"] else "off (--no-reach)", r["trials"],
          pct(r["success"]), r["median_time_s"], r["unreachable_at_execution"], r["replans"]] for r in rows])
        + "\n\nTrials whose goal involves an object outside the arm's documented workspace are replaced by the next trial. "
        "Goals from floating-gripper skills come from random actions of the gripper the data were made with, many of which "
        "no Panda can perform (objects wider than its hand, hand poses inside a board); arm-achievable goals come from "
        "random actions that passed the same IK and path checks as planning.")
    ax.bar(range(len(rows)), [r["success"] for r in rows], color=[
        "tab:gray" if not r["reach"] else ("tab:green" if r["goals"] == "gripper" else "tab:olive") for r in rows])
    for k, r in enumerate(rows):
        ax.text(k, 0.03, f"{r['unreachable_at_execution']} unr.", ha="center", fontsize=6, color="white", rotation=90)
    ax.set_xticks(range(len(rows)), [f"{r['domain'][:2]} {r['goals'][:3]}\n{r['steps']}s{'' if r['reach'] else ' nr'}"
                                        for r in rows], fontsize=6)
    ax.set(ylabel="success", title="arm, closed loop")


def _section_models(b: _Bench, ax: Any) -> None:
    """Model against model, on the same table trials."""
    from tamp.planner import Planner
    from tamp.training.checkpoint import CheckpointError, load_checkpoint, resolve_checkpoint

    runs, where = b.compare

    missing = []
    for r, path in runs.items():
        try:
            if not (resolve_checkpoint(path) / "config.json").exists():
                missing.append(r)
        except CheckpointError:
            missing.append(r)
    if missing:
        b.rep.add("Model against model", f"Not run: no checkpoint for {', '.join(missing)} ({where}); run `tamp bench f1` first, "
                                       f"or pass `--compare NAME=CHECKPOINT ...`.")
        ax.text(0.5, 0.5, "model vs model: not run", ha="center", transform=ax.transAxes)
    else:
        rows = []
        for r, path in runs.items():
            pl = Planner(load_checkpoint(path)[0])
            for s in (1, 2):
                sm = _summary(_sweep(pl, "table", s, b.args.seed + 9000, b.m["compare"], dict(b.base)))
                rows.append({"model": r, "steps": s, **sm})
                say(f"planning: {r} {s}-step: {pct(sm['success'])}")
        b.results["models"] = rows
        for k, s in enumerate((1, 2)):
            rr = [r for r in rows if r["steps"] == s]
            ax.bar(np.arange(len(rr)) + 0.4 * k - 0.2, [r["success"] for r in rr], 0.4, label=f"{s} step{'s' if s > 1 else ''}")
        ax.set_xticks(range(len(runs)), list(runs), fontsize=8)
        ax.set(ylabel="success", title="model vs model (table)")
        ax.legend(fontsize=8)
        b.rep.add(f"Model against model (table, fast executors; {where})", md_table(
            ["model", "goal from k random steps", "trials", "success", "median planning s"],
            [[r["model"], r["steps"], r["trials"], pct(r["success"]), r["median_time_s"]] for r in rows]))
