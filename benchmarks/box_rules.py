"""The relation rules on boxes: as seen, as a checkpoint's box head predicts them, and the checkpoint's own decisions.

    python benchmarks/box_rules.py --data data/shelf-test-nc [--checkpoint CKPT] [--out runs/box_rules.json]

Six relations and ``contact`` are rules on boxes (``tamp.relations``; ``contact`` here by the boxes' gap, within
2 mm). Per relation, over every ordered pair of segments the camera both saw, it prints the F1 against the ground
truth of: the rules on the boxes of the observed points (what a decoder that read only the points' extents would
get), and, with ``--checkpoint``, the checkpoint's detection and one-step prediction, and for a model built with
``box_rules`` the rules on its predicted boxes. It also gives the box head's corner error in centimetres along each
axis (median and 90th percentile) for movable objects seen, and after one step. Prints one table; ``--out`` writes
the figures as JSON (to a temporary name, then renamed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from tamp.data.generate import DatasetError
from tamp.io import atomic_write_json
from tamp.models.boxes import RULES
from tamp.relations import RELATIONS, rule_margins
from tamp.training.checkpoint import CheckpointError, load_checkpoint
from tamp.training.data import DataError, load_sequences
from tamp.training.losses import batch_of, flatten_steps, observed
from tamp.training.metrics import F1Accumulator


class Counts:
    """F1 counts per rule (``tamp.training.metrics.F1Accumulator``), and box errors."""

    def __init__(self) -> None:
        self.acc = F1Accumulator(RULES)
        self.err: list[np.ndarray] = []

    def add(self, pred: np.ndarray, truth: np.ndarray, sel: np.ndarray) -> None:
        """pred, truth (..., N, N, 7) bool, sel (..., N, N) bool."""
        self.acc.add(torch.from_numpy(pred), torch.from_numpy(truth), torch.from_numpy(sel))

    def counted(self) -> bool:
        return int(self.acc.decisions.sum()) > 0

    def f1(self) -> dict[str, float]:
        return self.acc.per_relation()

    def box_error_cm(self) -> dict[str, list[float]] | None:
        if not self.err:
            return None
        e = np.abs(np.concatenate(self.err)) * 100.0  # (M, 2, 3)
        return {"median_xyz": np.median(e, axis=(0, 1)).round(2).tolist(), "p90_xyz": np.percentile(e, 90, axis=(0, 1)).round(2).tolist()}


def _rules(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return rule_margins(lo, hi)[..., [RELATIONS.index(r) for r in RULES]] > 0  # (..., N, N, 7)


@torch.no_grad()
def measure(data_dir: str, checkpoint: str | None, batch_size: int = 16) -> dict:
    model = None
    if checkpoint:
        model, _ = load_checkpoint(checkpoint)
        model.eval()
    data = load_sequences([data_dir], skills=None if model is None else model.config.skills)
    cols = [RELATIONS.index(r) for r in RULES]
    out = {name: Counts() for name in ("seen boxes", "detection", "prediction", "rules on predicted boxes (detection)",
                                       "rules on predicted boxes (prediction)")}
    for start in range(0, len(data), batch_size):
        batch = batch_of(data, torch.arange(start, min(start + batch_size, len(data))), torch.device("cpu"))
        pts, mask, b, t1 = flatten_steps(batch)
        n = mask.shape[1]
        seen = observed(pts, mask)
        both = (seen[:, :, None] & seen[:, None, :] & ~torch.eye(n, dtype=torch.bool)).numpy()
        seen = seen.numpy()
        truth = batch["relations"].reshape(b * t1, n, n, -1).numpy()[..., cols] > 0
        p = pts.numpy().astype(np.float64)
        out["seen boxes"].add(_rules(p.min(2), p.max(2)), truth, both)
        if model is None:
            continue
        lat = model.encode(pts, mask, torch.arange(n).expand(b * t1, n))
        out["detection"].add(model.relation_logits(lat).numpy()[..., cols] > 0, truth, both)
        gt = batch["boxes"].reshape(b * t1, n, 2, 3).numpy()
        movable = batch["movable"][:, None].expand(b, t1, n).reshape(b * t1, n).numpy()
        bx = model.boxes(lat)
        if bx is not None:
            bx = bx.numpy()
            out["rules on predicted boxes (detection)"].add(_rules(bx[..., 0, :], bx[..., 1, :]), truth, both)
            out["rules on predicted boxes (detection)"].err.append((bx - gt)[seen & movable])
        # one step from every observation but the last
        cur = {k: v.reshape(b, t1, *v.shape[1:])[:, :-1].reshape(b * (t1 - 1), *v.shape[1:]) for k, v in lat.items()}
        step = lambda key: batch[key].reshape(b * (t1 - 1), *batch[key].shape[2:])  # noqa: E731
        nxt = model.step(cur, step("skill"), step("target"), step("action"))
        after = np.arange(b * t1).reshape(b, t1)[:, 1:].reshape(-1)
        both1, truth1 = both[after], truth[after]
        out["prediction"].add(model.relation_logits(nxt).numpy()[..., cols] > 0, truth1, both1)
        bx1 = model.boxes(nxt)
        if bx1 is not None:
            bx1 = bx1.numpy()
            out["rules on predicted boxes (prediction)"].add(_rules(bx1[..., 0, :], bx1[..., 1, :]), truth1, both1)
            out["rules on predicted boxes (prediction)"].err.append((bx1 - gt[after])[seen[after] & movable[after]])
    return {name: {"f1": c.f1(), "box_error_cm": c.box_error_cm()} for name, c in out.items() if c.counted()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="dataset folder")
    ap.add_argument("--checkpoint", help="checkpoint folder or shipped name")
    ap.add_argument("--out", type=Path, help="write the figures here as JSON")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    try:
        res = measure(args.data, args.checkpoint)
    except (CheckpointError, DataError, DatasetError, OSError) as exc:  # a wrong name or folder: one line, no traceback
        print(f"box_rules.py: error: {exc}", file=sys.stderr)
        return 1
    print(f"{args.checkpoint or 'no checkpoint'} on {args.data}, pairs both seen, F1:")
    print("  " + " " * 40 + " ".join(f"{r:>8s}" for r in RULES))
    for name, r in res.items():
        print(f"  {name:40s}" + " ".join(f"{r['f1'][k]:8.3f}" for k in RULES))
        if r["box_error_cm"]:
            e = r["box_error_cm"]
            print(f"  {'':40s}box corners of movable objects, cm off (x y z): median {e['median_xyz']}, 90th percentile {e['p90_xyz']}")
    if args.out:
        atomic_write_json(args.out, {"data": args.data, "checkpoint": args.checkpoint, **res})
    return 0


if __name__ == "__main__":
    sys.exit(main())
