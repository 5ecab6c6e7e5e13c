"""One-step prediction F1 with and without the frame of a step, on recorded transitions.

    python benchmarks/frame_f1.py CHECKPOINT DATA [DATA ...] [--margin 0.03]

The planner's frame (``tamp.search.frame``) keeps the latent of every segment
a step does not touch. This asks whether the decoders read such latents as
well as stepped ones: each recorded transition is rolled out once, and its
relations are decoded twice. The first decoding uses every segment stepped.
The second keeps the untouched segments' latents from before the step. The
touched set here comes from the ground-truth boxes before and after the step:
the segments that moved (more than 5 mm, or the target), and the movable
segments within ``--margin`` of a moved box's start or end. The planner can
only imagine these. The F1 is printed over all pairs, over the pairs of two
untouched segments, and over the rest, per relation.
"""

from __future__ import annotations

import argparse
import sys

import torch

from tamp.argtypes import real
from tamp.data.generate import DatasetError
from tamp.models.common import latent_index, pair_mask
from tamp.training.checkpoint import CheckpointError, load_checkpoint
from tamp.training.data import DataError, load_sequences
from tamp.training.losses import batch_of, flatten_steps
from tamp.training.metrics import F1Accumulator

MOVED = 0.005  # m: a box that moved more than this between the observations moved


def touched_from_boxes(boxes: torch.Tensor, steps: torch.Tensor, seq: torch.Tensor, target: torch.Tensor,
                       movable: torch.Tensor, margin: float) -> torch.Tensor:
    """(M, N) bool: per transition (sequence ``seq``, step ``steps``), the segments that moved and the movable ones
    within ``margin`` of a moved box where it was or where it ended. ``boxes`` (S, T+1, N, 2, 3)."""
    lo0, hi0 = boxes[seq, steps, :, 0], boxes[seq, steps, :, 1]  # (M, N, 3)
    lo1, hi1 = boxes[seq, steps + 1, :, 0], boxes[seq, steps + 1, :, 1]
    moved = ((lo1 - lo0).abs().amax(-1) > MOVED) | ((hi1 - hi0).abs().amax(-1) > MOVED)  # (M, N)
    moved[torch.arange(len(seq)), target] = True
    out = moved.clone()
    for lo, hi in ((lo0, hi0), (lo1, hi1)):
        a, b = lo - margin, hi + margin  # (M, N, 3) each moved box, grown
        meets = ((a[:, :, None] <= hi0[:, None]) & (b[:, :, None] >= lo0[:, None])).all(-1)  # (M, N moved, N other)
        out |= (meets & moved[:, :, None]).any(1)
    return out & (movable | moved)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("data", nargs="+", help="dataset folders (tamp generate)")
    ap.add_argument("--margin", type=real("--margin", 0.0, 0.5), default=0.03, help="m (default: the planner's, 0.03)")
    args = ap.parse_args(argv)
    try:
        model, _ = load_checkpoint(args.checkpoint)
        data = load_sequences(args.data, skills=dict(model.config.skills), max_segments=model.config.max_segments)
    except (CheckpointError, DataError, DatasetError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    if data.boxes is None:
        print(f"error: {args.data[0]}: the data hold no ground-truth boxes (regenerate with tamp generate)", file=sys.stderr)
        return 1
    model.eval()
    rows = {k: {"stepped": F1Accumulator(data.relation_names), "framed": F1Accumulator(data.relation_names)}
            for k in ("all pairs", "untouched pairs", "touched pairs")}
    with torch.no_grad():
        for start in range(0, len(data), 32):
            batch = batch_of(data, torch.arange(start, min(start + 32, len(data))), torch.device("cpu"))
            pts, mask, b, t1 = flatten_steps(batch)
            n = mask.shape[1]
            lat = model.encode(pts, mask, torch.arange(n).expand(b * t1, n))
            rel = batch["relations"].reshape(b * t1, n, n, -1)
            seq, steps = torch.arange(b).repeat_interleave(t1 - 1), torch.arange(t1 - 1).repeat(b)
            before = latent_index(lat, seq * t1 + steps)
            target = batch["target"][seq, steps]
            after = model.step(before, batch["skill"][seq, steps], target, batch["action"][seq, steps])
            touched = touched_from_boxes(batch["boxes"], steps, seq, target, batch["movable"][seq], args.margin)
            framed = model.hold(before, after, ~touched)
            truth, pairs = rel[seq * t1 + steps + 1], pair_mask(batch["mask"][seq])
            untouched = pairs & ~touched[:, :, None] & ~touched[:, None, :]
            logits = {"stepped": model.relation_logits(after), "framed": model.relation_logits(framed)}
            for row, sel in (("all pairs", pairs), ("untouched pairs", untouched), ("touched pairs", pairs & ~untouched)):
                for k, lg in logits.items():
                    rows[row][k].add(lg, truth, sel)
    print(f"{args.checkpoint} on {', '.join(args.data)}: {len(data) * data.steps} transitions, margin {args.margin} m")
    print(f"{'pairs':16s} {'latents':8s} {'F1':>6s}  " + " ".join(f"{r:>8s}" for r in data.relation_names))
    for row, accs in rows.items():
        for k, acc in accs.items():
            per = acc.per_relation()
            print(f"{row:16s} {k:8s} {acc.micro():6.4f}  " + " ".join(f"{per[r]:8.3f}" for r in data.relation_names))
    return 0


if __name__ == "__main__":
    sys.exit(main())
