"""Planner hot path: batched one-step rollouts of one scene through a model's dynamics.

    python benchmarks/rollout_speed.py [--checkpoint erdt-shelf | --model erdt] [--batch 1024] [--segments 6]

Encodes one scene once, then times ``batch`` candidate actions rolled out in
one call (dynamics, then the relation decoder), median of ``--repeats`` runs.
"""

from __future__ import annotations


import torch

from tamp.bench.speed import rollout_times
from tamp.models import build_model, model_config
from tamp.training.checkpoint import load_checkpoint
from tamp.cli.common import Parser, nonneg, positive


def main() -> None:
    ap = Parser(prog="benchmarks/rollout_speed.py", description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--model", default="erdt")
    ap.add_argument("--batch", type=positive("--batch", 1 << 20), default=1024)
    ap.add_argument("--segments", type=positive("--segments", 64), default=6)
    ap.add_argument("--repeats", type=positive("--repeats", 10_000), default=20)
    ap.add_argument("--threads", type=nonneg("--threads", 1024), default=0, help="torch threads (0: torch's default)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.checkpoint:
        model, _ = load_checkpoint(args.checkpoint)
    else:
        model = build_model(model_config(args.model, skills={"push": 5, "pick_place": 5})).eval()
    times = rollout_times(model, args.segments, args.batch, args.repeats)
    print(f"{model.config.model}: {args.batch} one-step rollouts of a {args.segments}-segment scene, {torch.get_num_threads()} threads")
    for k, v in times.items():
        print(f"  {k:20s} median {1000 * v:7.1f} ms")


if __name__ == "__main__":
    main()
