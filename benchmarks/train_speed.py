"""Training throughput: transitions per second of the training step (loss, backward, Adam) on real data.

    python benchmarks/train_speed.py --data DIR [DIR ...] [--batches 20] [--batch-size 16] [--set KEY=VALUE ...]

Loads the datasets as ``tamp train`` does, builds the model the data and the
``--set`` overrides make, and times ``--batches`` batches of ``--batch-size``
sequences (the first two are warm-up and not counted), in a fixed order from
``--seed``. Prints the throughput and the per-batch losses, so two code versions
can be compared on the same data: the losses must agree, the throughput may not.
"""

from __future__ import annotations

import json
import time

import torch

from tamp.cli.common import Parser, nonneg, positive
from tamp.data.generate import DatasetError
from tamp.models import build_model, model_config
from tamp.training.data import load_sequences
from tamp.training.losses import LossModule, batch_of, random_ids


def main() -> None:
    ap = Parser(prog="benchmarks/train_speed.py", description=__doc__.splitlines()[0])
    ap.add_argument("--data", nargs="+", required=True, help="dataset folder(s)")
    ap.add_argument("--model", default="erdt")
    ap.add_argument("--batches", type=positive("--batches", 100_000), default=20)
    ap.add_argument("--batch-size", type=positive("--batch-size", 4096), default=16)
    ap.add_argument("--seed", type=nonneg("--seed"), default=0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="model hyperparameter (JSON value)")
    args = ap.parse_args()
    overrides = {}
    for kv in args.set:
        key, eq, value = kv.partition("=")
        try:
            overrides[key] = json.loads(value) if eq else ap.error(f"--set {kv!r}: expected KEY=VALUE")
        except json.JSONDecodeError:
            ap.error(f"--set {kv!r}: the value is not JSON")
    torch.manual_seed(args.seed)
    try:
        data = load_sequences(args.data)
        cfg = model_config(args.model, skills=data.skills, points=int(data.points.shape[3]), **overrides)
    except (DatasetError, OSError, ValueError) as exc:
        ap.error(str(exc).splitlines()[0])
    model = build_model(cfg)
    net = LossModule(model, 1.0, 1.0)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(args.seed)
    order = torch.randperm(len(data.mask), generator=torch.Generator().manual_seed(args.seed))
    warm = 2
    batches = [order[i * args.batch_size : (i + 1) * args.batch_size] for i in range(args.batches + warm)]
    if len(batches[-1]) < args.batch_size:
        ap.error(f"--batches {args.batches} of {args.batch_size}: the data hold {len(data.mask)} sequences")
    losses, t0 = [], 0.0
    for k, idx in enumerate(batches):
        if k == warm:
            t0 = time.perf_counter()
        parts = net(batch_of(data, idx, torch.device("cpu")), random_ids(len(idx), data.mask.shape[1], cfg.max_segments, gen))
        opt.zero_grad(set_to_none=True)
        parts["total"].backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        losses.append(round(float(parts["total"].detach()), 4))
    dt = time.perf_counter() - t0
    tps = args.batches * args.batch_size * data.steps / dt
    print(f"{tps:.1f} transitions/s ({args.batches} batches of {args.batch_size} sequences of {data.steps} steps, "
          f"up to {data.mask.shape[1]} segments, {torch.get_num_threads()} threads, {dt:.1f} s)")
    print("losses:", " ".join(f"{v:.4f}" for v in losses))


if __name__ == "__main__":
    main()
