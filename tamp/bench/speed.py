"""tamp bench speed: time ratios measured in one run.

1. The batched latent planner against the physics-in-the-loop planner
   (``tamp.search.physics``): the same subgoal search and CEM with the same
   number of candidates, but every candidate simulated in pybullet and judged
   by ground truth. Both plans are executed in the same seeded scenes and
   judged by ground truth. Reported: time per plan and success of each.
2. Batched CEM (all candidates in one dynamics call) against one candidate at
   a time (same candidates, same search, the default 200 samples).
3. Planning time against the number of objects and the plan length.
4. Throughput: 1,024 one-step rollouts of a 6-segment scene (the hot path),
   training (transitions/s) and data generation (transitions/s).

Timings are wall-clock on whatever runs it; run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from tamp.bench.common import say
from tamp.bench.report import Report, figure, md_table, pct
from tamp.argtypes import nonneg

MODES = {
    "quick": dict(phys_trials={1: 2}, samples=8, seq_trials=1, seq_samples=20, objects=(2, 5), per_objects=1,
                  scale_steps=(1, 2), per_steps=1, gen_episodes=4),
    "full": dict(phys_trials={1: 10, 2: 5}, samples=64, seq_trials=5, seq_samples=200, objects=(2, 3, 4, 5, 6, 7), per_objects=5,
                 scale_steps=(1, 2, 3), per_steps=5, gen_episodes=40),
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", default="erdt-table", help="the latent planner's model (table domain)")
    p.add_argument("--seed", type=nonneg("--seed"), default=90000, help="base seed of the trials (test seeds)")


def _mean(v: list[float]) -> float:
    return float(np.mean(v)) if v else float("nan")


def _median(v: list[float]) -> float:
    return float(statistics.median(v)) if v else float("nan")


def run(args: argparse.Namespace) -> Path:
    from tamp.planner import Planner
    from tamp.training.checkpoint import load_checkpoint

    m = MODES["quick" if args.quick else "full"]
    rep = Report(args.out, "speed", "Speed: latent planner vs physics in the loop, batching, scaling, throughput", args.quick)
    model, _ = load_checkpoint(args.checkpoint)
    planner = Planner(model)
    data: dict[str, Any] = {}
    _latent_vs_physics(args, m, planner, rep, data)
    _batched_vs_sequential(args, m, planner, rep, data)
    _scaling(args, m, planner, rep, data)
    _throughput_section(model, m, rep, data)
    rep.data.update(data)
    return rep.save(_figure(m, data))


def _latent_vs_physics(args: argparse.Namespace, m: dict[str, Any], planner: Any, rep: Report, data: dict[str, Any]) -> None:
    """Section 1: the latent planner against physics in the loop, with equal candidates."""
    from tamp.bench.trials import run_trial, trials
    from tamp.planner import PlanConfig
    from tamp.search.cem import CEMConfig

    rows, per_trial = [], []
    for steps, n_trials in m["phys_trials"].items():
        lat_t, phy_t, lat_ok, phy_ok, sims = [], [], [], [], []
        for t in itertools.islice(trials("table", steps, args.seed), n_trials):
            cfg = PlanConfig(seed=t.index, timeout=600.0, max_depth=max(3, steps), cem=CEMConfig(samples=m["samples"]))
            a = run_trial(t, planner, cfg)
            b = run_trial(t, planner, cfg, physics=True)
            lat_t.append(a["planning_time_s"]), phy_t.append(b["planning_time_s"])
            lat_ok.append(a["success"]), phy_ok.append(b["success"]), sims.append(b["simulated_candidates"])
            per_trial.append({"trial": t.name, "latent": a, "physics": b})
            say(f"speed: {t.name}: latent {a['planning_time_s']:.2f} s {'ok' if a['success'] else 'FAIL'}, "
                f"physics {b['planning_time_s']:.1f} s {'ok' if b['success'] else 'FAIL'} ({b['simulated_candidates']} simulated)")
        rows.append({"steps": steps, "trials": len(lat_t), "latent_s": _mean(lat_t), "physics_s": _mean(phy_t),
                     "ratio": _mean(phy_t) / _mean(lat_t) if lat_t else float("nan"),
                     "median_ratio": _median([p / q for p, q in zip(phy_t, lat_t)]),
                     "latent_success": _mean(lat_ok), "physics_success": _mean(phy_ok), "simulated": _mean(sims)})
    data["latent_vs_physics"] = {"rows": rows, "trials": per_trial, "samples": m["samples"]}
    all_l = [x["latent"]["planning_time_s"] for x in per_trial]
    all_p = [x["physics"]["planning_time_s"] for x in per_trial]
    ok_l = _mean([x["latent"]["success"] for x in per_trial])
    ok_p = _mean([x["physics"]["success"] for x in per_trial])
    ratio = _mean(all_p) / _mean(all_l) if all_l else float("nan")
    verdict = (f"Over all {len(per_trial)} trials the latent planner is **{ratio:.0f}x** faster per plan (target: at least 50x) with success "
               f"{pct(ok_l)} against {pct(ok_p)} (target: within 10 points): "
               f"{'both targets met' if ratio >= 50 and ok_l >= ok_p - 0.10 else 'not met'}.")
    rep.add("Latent planner vs physics in the loop (equal candidates)", f"""
Both planners run the same subgoal search with the same CEM ({m['samples']} samples per (skill, object) pair and iteration, 2
iterations, 3 elites), seeded alike; the physics planner simulates every candidate in a copy of the true scene (pybullet, fast
executors, ground-truth relations), the latent planner rolls them out through `{args.checkpoint}` in one batched call per
iteration. Both plans are executed in the same table scenes with the fast executors and judged by ground truth.

{md_table(["goal from k random steps", "trials", "latent s/plan", "physics s/plan", "ratio (mean times)", "median per-trial ratio",
           "latent success", "physics success", "candidates simulated per plan"],
          [[r["steps"], r["trials"], r["latent_s"], f"{r['physics_s']:.2f}", f"{r['ratio']:.0f}x", f"{r['median_ratio']:.0f}x",
            pct(r["latent_success"]), pct(r["physics_success"]), f"{r['simulated']:.0f}"] for r in rows])}

{verdict}""")
    data["ratio"], data["latent_success"], data["physics_success"] = ratio, ok_l, ok_p


def _batched_vs_sequential(args: argparse.Namespace, m: dict[str, Any], planner: Any, rep: Report, data: dict[str, Any]) -> None:
    """Section 2: batched CEM against one candidate at a time."""
    from tamp.bench.trials import run_trial, trials
    from tamp.planner import PlanConfig
    from tamp.search.cem import CEMConfig

    bt, st, same = [], [], []
    for t in itertools.islice(trials("table", 1, args.seed + 5), m["seq_trials"]):
        cfg = PlanConfig(seed=t.index, timeout=600.0, cem=CEMConfig(samples=m["seq_samples"]))
        a = run_trial(t, planner, cfg)
        b = run_trial(t, planner, PlanConfig(**{**cfg.__dict__, "batched": False}))
        bt.append(a["planning_time_s"]), st.append(b["planning_time_s"]), same.append(a["success"] == b["success"])
        say(f"speed: {t.name}: batched {a['planning_time_s']:.2f} s, one at a time {b['planning_time_s']:.2f} s")
    data["batched_vs_sequential"] = {"batched_s": bt, "sequential_s": st, "samples": m["seq_samples"]}
    rep.add("Batched vs one-candidate-at-a-time CEM", f"""
The same search and candidates ({m['seq_samples']} samples per pair and iteration), the dynamics and decoder called once per
iteration on all candidates, or once per candidate.

{md_table(["trials", "batched s/plan", "one at a time s/plan", "ratio", "same outcome"],
          [[len(bt), _mean(bt), _mean(st), f"{_mean(st) / _mean(bt):.0f}x" if bt else "n/a", f"{sum(same)}/{len(same)}"]])}""")


def _scaling(args: argparse.Namespace, m: dict[str, Any], planner: Any, rep: Report, data: dict[str, Any]) -> None:
    """Section 3: planning time against the number of objects and the plan length."""
    from tamp.bench.trials import run_trial, trials
    from tamp.planner import PlanConfig

    obj_rows = []
    for k in m["objects"]:
        ts, ok = [], []
        for t in itertools.islice(trials("table", 1, args.seed + 10 * k, objects=(k, k)), m["per_objects"]):
            r = run_trial(t, planner, PlanConfig(seed=t.index, timeout=60.0))
            ts.append(r["planning_time_s"]), ok.append(r["success"])
        obj_rows.append([k, len(ts), _median(ts), pct(_mean(ok))])
    step_rows = []
    for s in m["scale_steps"]:
        ts, lens, ok = [], [], []
        for t in itertools.islice(trials("table", s, args.seed + 7), m["per_steps"]):
            r = run_trial(t, planner, PlanConfig(seed=t.index, timeout=60.0, max_depth=max(3, s)))
            ts.append(r["planning_time_s"]), lens.append(r["plan_length"]), ok.append(r["success"])
        step_rows.append([s, len(ts), _median(ts), _mean(lens), pct(_mean(ok))])
    data["time_vs_objects"], data["time_vs_steps"] = obj_rows, step_rows
    rep.add("Planning time against objects and plan length (latent planner, 200 samples)",
            md_table(["objects on the table", "trials", "median planning s", "success"], obj_rows) + "\n\n"
            + md_table(["goal from k random steps", "trials", "median planning s", "mean plan length", "success"], step_rows))


def _throughput_section(model: Any, m: dict[str, Any], rep: Report, data: dict[str, Any]) -> None:
    """Section 4: rollouts, training and data generation per second."""
    import torch

    tput = _throughput(model, m)
    data["throughput"] = tput
    rep.add("Throughput", md_table(["what", "figure"], [
        ["1,024 one-step rollouts of a 6-segment scene + goal decoding (median)", f"{tput['rollout_ms']:.1f} ms (target < 50 ms)"],
        ["training (erdt, batch 16, CPU threads as above)", f"{tput['train_tps']:.1f} transitions/s"],
        ["data generation, 1 worker", f"{tput['gen_tps'][1]:.1f} transitions/s"],
        ["data generation, 2 workers", f"{tput['gen_tps'][2]:.1f} transitions/s"],
    ]) + f"\n\nTorch threads: {torch.get_num_threads()}.")


def _figure(m: dict[str, Any], data: dict[str, Any]) -> Any:
    rows = data["latent_vs_physics"]["rows"]
    bt, st = data["batched_vs_sequential"]["batched_s"], data["batched_vs_sequential"]["sequential_s"]
    obj_rows, step_rows = data["time_vs_objects"], data["time_vs_steps"]
    fig, ax = figure(4, width=4.0)
    x = np.arange(len(rows))
    ax[0].bar(x - 0.2, [r["latent_s"] for r in rows], 0.4, label="latent (batched)")
    ax[0].bar(x + 0.2, [r["physics_s"] for r in rows], 0.4, label="physics in the loop")
    ax[0].set_yscale("log")
    ax[0].set_xticks(x, [f"{r['steps']}-step: {r['ratio']:.0f}x\nsuccess {pct(r['latent_success'])} / {pct(r['physics_success'])}" for r in rows],
                     fontsize=8)
    ax[0].set(ylabel="s per plan (log)", title=f"equal candidates ({m['samples']} samples)")
    ax[0].set_ylim(top=20 * max([r["physics_s"] for r in rows] + [1e-3]))
    ax[0].legend(fontsize=8, loc="upper left")
    ax[1].bar([0, 1], [_mean(bt), _mean(st)], color=["tab:blue", "tab:gray"])
    ax[1].set_xticks([0, 1], ["batched", "one at a time"])
    ax[1].set(ylabel="s per plan", title=f"CEM, {m['seq_samples']} samples")
    ax[2].plot([r[0] for r in obj_rows], [r[2] for r in obj_rows], "o-")
    ax[2].set(xlabel="objects on the table", ylabel="median planning s", title="time vs objects (1 step)")
    ax[3].plot([r[0] for r in step_rows], [r[2] for r in step_rows], "o-")
    ax[3].set(xlabel="goal from k random steps", ylabel="median planning s", title="time vs plan length")
    for a in ax[2:]:
        a.set_ylim(bottom=0)
    return fig


def rollout_times(model, segments: int = 6, batch: int = 1024, repeats: int = 10) -> dict[str, float]:
    """Median seconds of ``batch`` one-step rollouts of one ``segments``-segment scene (3 warm-up runs first):
    the dynamics alone, plus decoding a 3-literal goal's pairs, plus decoding every pair."""
    import torch

    n, b = segments, batch
    width = max(model.config.skills.values())
    times: dict[str, list[float]] = {"dynamics": [], "+ goal pairs": [], "+ all pairs": []}
    with torch.inference_mode():
        pts = torch.randn(1, n, model.config.points, 3) * 0.03 + torch.randn(1, n, 1, 3) * 0.3
        lat = model.encode(pts, torch.ones(1, n, dtype=torch.bool), torch.arange(n)[None])
        big = {k: v.expand(b, *v.shape[1:]).contiguous() for k, v in lat.items()}
        skill, target, action = torch.arange(b) % len(model.config.skills), torch.arange(b) % n, torch.rand(b, width) * 2 - 1
        goal_pairs = torch.tensor([[1, 0], [2, 0], [1, 2]])  # a 3-literal goal's pairs
        for _ in range(repeats + 3):
            t0 = time.perf_counter()
            nxt = model.step(big, skill, target, action)
            t1 = time.perf_counter()
            model.relation_logits(nxt, goal_pairs)
            t2 = time.perf_counter()
            model.relation_logits(nxt)
            t3 = time.perf_counter()
            times["dynamics"].append(t1 - t0)
            times["+ goal pairs"].append(t2 - t0)
            times["+ all pairs"].append(t1 - t0 + t3 - t2)
    return {k: statistics.median(v[3:]) for k, v in times.items()}


def _throughput(model, m: dict[str, Any]) -> dict[str, Any]:
    from tamp.data.episode import GenerationConfig
    from tamp.data.generate import generate
    from tamp.training.train import TrainConfig, train

    out: dict[str, Any] = {"rollout_ms": 1000 * rollout_times(model)["+ goal pairs"], "gen_tps": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for w in (1, 2):
            t0 = time.perf_counter()
            man = generate(GenerationConfig(domain="table", steps=2), Path(tmp) / f"g{w}", episodes=m["gen_episodes"], seed=1234,
                           workers=w, shard_size=max(1, m["gen_episodes"] // (2 * w)))
            out["gen_tps"][w] = man["totals"]["transitions"] / (time.perf_counter() - t0)
        data = Path(tmp) / "g2"
        run = Path(tmp) / "run"
        train(TrainConfig(data=[str(data)], model="erdt", epochs=1, batch_size=16, lr=1e-3, seed=0, val_fraction=0.0), run)
        rows = (run / "metrics.csv").read_text().splitlines()
        header, last = rows[0].split(","), rows[-1].split(",")
        out["train_tps"] = float(last[header.index("transitions_per_s")])
    return out
