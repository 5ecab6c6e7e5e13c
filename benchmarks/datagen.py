"""Data-generation throughput: transitions per second with the fast executor.

    python benchmarks/datagen.py [--episodes 40] [--steps 2] [--workers 1 2] [--phases]

Prints one row per (domain, workers): wall time, transitions/s and per core,
and the projected time for a paper-sized set (13,000 transitions).
``--phases`` instead runs the episodes in this process, one after another,
and splits the time among physics (pybullet steps), rendering, the
per-segment point sets and the rest (scene building, ground truth, skills).
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from pathlib import Path

from tamp.data.episode import GenerationConfig, run_episode
from tamp.data.generate import generate
from tamp.cli.common import Parser, nonneg, positive


def phases(domain: str, episodes: int, steps: int, seed: int) -> None:
    """Time ``episodes`` episodes in this process, split by phase (wrapped calls, so a little slower than a run)."""
    import pybullet

    import tamp.data.episode as episode
    import tamp.world.sim as sim

    spent = {"physics": 0.0, "rendering": 0.0, "point sets": 0.0}

    def timed(fn, key):
        def call(*a, **kw):
            t = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                spent[key] += time.perf_counter() - t
        return call

    saved = (pybullet.stepSimulation, sim.render, episode.segment_clouds)
    pybullet.stepSimulation = timed(saved[0], "physics")
    sim.render = timed(saved[1], "rendering")
    episode.segment_clouds = timed(saved[2], "point sets")
    try:
        cfg = GenerationConfig(domain=domain, steps=steps)
        t0, n = time.perf_counter(), 0
        for e in range(episodes):
            rec = run_episode(cfg, seed, e).record
            n += rec.n_steps if rec is not None else 0
        total = time.perf_counter() - t0
    finally:
        pybullet.stepSimulation, sim.render, episode.segment_clouds = saved
    spent["rest"] = total - sum(spent.values())
    split = ", ".join(f"{k} {v / total:.0%} ({1000 * v / max(n, 1):.0f} ms)" for k, v in spent.items())
    print(f"{domain:8} {n} transitions in {total:.1f} s, {n / total:.1f} transitions/s; per transition: {split}")


def main() -> None:
    ap = Parser(prog="benchmarks/datagen.py", description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=positive("--episodes"), default=40)
    ap.add_argument("--steps", type=positive("--steps", 20), default=2)
    ap.add_argument("--workers", type=positive("--workers", 256), nargs="+", default=[1, 2])
    ap.add_argument("--domains", nargs="+", default=["table", "shelf"], choices=["table", "shelf"])
    ap.add_argument("--seed", type=nonneg("--seed"), default=1000)
    ap.add_argument("--phases", action="store_true", help="one process, time split by phase")
    args = ap.parse_args()
    if args.phases:
        for domain in args.domains:
            phases(domain, args.episodes, args.steps, args.seed)
        return
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    print(f"{'domain':8} {'workers':>7} {'episodes':>8} {'transitions':>11} {'wall s':>7} {'trans/s':>8} {'per core':>8} {'13k set':>9}")
    for domain in args.domains:
        for w in args.workers:
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                m = generate(GenerationConfig(domain=domain, steps=args.steps), Path(tmp) / "d", episodes=args.episodes,
                             seed=args.seed, workers=w, shard_size=max(1, args.episodes // (2 * w)))
                dt = time.perf_counter() - t0
            n = m["totals"]["transitions"]
            rate = n / dt
            print(f"{domain:8} {w:7d} {args.episodes:8d} {n:11d} {dt:7.1f} {rate:8.1f} {rate / w:8.1f} {13000 / rate / 60:7.1f} m")


if __name__ == "__main__":
    main()
