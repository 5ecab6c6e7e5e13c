"""Planner hot path: batched one-step rollouts of one scene through a model's dynamics.

    python benchmarks/rollout_speed.py [--checkpoint erdt-shelf | --model erdt] [--batch 1024] [--segments 6]

Encodes one scene once, then times ``batch`` candidate actions rolled out in
one call (dynamics, then the relation decoder), median of ``--repeats`` runs.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from tamp.models import build_model, model_config
from tamp.training.checkpoint import load_checkpoint


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--model", default="erdt")
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--segments", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.checkpoint:
        model, _ = load_checkpoint(args.checkpoint)
    else:
        model = build_model(model_config(args.model, skills={"push": 5, "pick_place": 5})).eval()
    n, b = args.segments, args.batch
    skills = list(model.config.skills)
    width = max(model.config.skills.values())
    with torch.inference_mode():
        pts = torch.randn(1, n, model.config.points, 3) * 0.03 + torch.randn(1, n, 1, 3) * 0.3
        lat = model.encode(pts, torch.ones(1, n, dtype=torch.bool), torch.arange(n)[None])
        big = {k: v.expand(b, *v.shape[1:]).contiguous() for k, v in lat.items()}
        skill = torch.arange(b) % len(skills)
        target = torch.arange(b) % n
        action = torch.rand(b, width) * 2 - 1
        goal_pairs = torch.tensor([[1, 0], [2, 0], [1, 2]])  # a 3-literal goal's pairs
        times = {"dynamics": [], "+ goal pairs": [], "+ all pairs": []}
        for _ in range(args.repeats + 3):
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
    print(f"{model.config.model}: {b} one-step rollouts of a {n}-segment scene, {torch.get_num_threads()} threads")
    for k, v in times.items():
        print(f"  {k:20s} median {1000 * statistics.median(v[3:]):7.1f} ms")


if __name__ == "__main__":
    main()
