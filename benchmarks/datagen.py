"""Data-generation throughput: transitions per second with the fast executor.

    python benchmarks/datagen.py [--episodes 40] [--steps 2] [--workers 1 2]

Prints one row per (domain, workers): wall time, transitions/s and per core,
and the projected time for a paper-sized set (13,000 transitions).
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from pathlib import Path

from tamp.data.episode import GenerationConfig
from tamp.data.generate import generate
from tamp.cli.common import Parser, nonneg, positive


def main() -> None:
    ap = Parser(prog="benchmarks/datagen.py", description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=positive("--episodes"), default=40)
    ap.add_argument("--steps", type=positive("--steps", 20), default=2)
    ap.add_argument("--workers", type=positive("--workers", 256), nargs="+", default=[1, 2])
    ap.add_argument("--domains", nargs="+", default=["table", "shelf"], choices=["table", "shelf"])
    ap.add_argument("--seed", type=nonneg("--seed"), default=1000)
    args = ap.parse_args()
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
