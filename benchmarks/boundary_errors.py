"""Where a checkpoint's ``boundary`` detection errors are (docs/results.md, "Where the boundary errors are").

    python benchmarks/boundary_errors.py --checkpoint erdt-table --data data/table-test-nc [--out runs/boundary.json]

For every observed pair (object a, fixture b) with ``above(a, b)`` true, it compares the checkpoint's detection of
``boundary(a, b)`` with the truth, grouped by how far a's true centre is from the rule's 10 cm line
(``tamp.relations.BOUNDARY_EDGE_DISTANCE``) and by how far the outline of b's observed points
(``tamp.models.outline.outline_polygon``) puts b's edge from where it is. It also applies the rule itself to the
observed outline with a's true centre: what a decoder that read the outline exactly and knew the centres would get.
Prints one table; ``--out`` writes the figures as JSON (to a temporary name, then renamed).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np
import torch

from tamp.data.dataset import iter_episodes
from tamp.data.generate import DatasetError
from tamp.geometry import point_polygon_edge_distance, quat_to_matrix
from tamp.models.outline import outline_polygon
from tamp.relations import BOUNDARY_EDGE_DISTANCE, RELATION_INDEX
from tamp.training.checkpoint import CheckpointError, load_checkpoint
from tamp.training.data import DataError, load_sequences
from tamp.training.losses import batch_of, flatten_steps

LINE_BANDS = ((0.0, 0.01), (0.01, 0.03), (0.03, 0.06), (0.06, float("inf")))  # m from the 10 cm line
OUTLINE_BANDS = ((-float("inf"), -0.05), (-0.05, -0.02), (-0.02, 0.02), (0.02, float("inf")))  # m, seen minus true


def _footprint(obb: np.ndarray) -> np.ndarray:
    """(4, 2) world corners of an oriented box (centre, half extents, quaternion)."""
    c, h, q = obb[:3], obb[3:6], obb[6:]
    corners = np.array([[sx * h[0], sy * h[1], 0.0] for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    return (corners @ quat_to_matrix(q.astype(np.float64)).T + c)[:, :2]


def pair_rows(checkpoint: str, data_dir: str) -> np.ndarray:
    """(P, 4): a's true distance from b's edge, the same from b's observed outline, truth, detection logit."""
    model, _ = load_checkpoint(checkpoint)
    model.eval()
    data = load_sequences([data_dir], skills=model.config.skills)
    k_above, k_edge = RELATION_INDEX["above"], RELATION_INDEX["boundary"]
    rows = []
    episodes = list(iter_episodes(data_dir))
    if any(ep.n_steps != data.steps for ep in episodes):
        raise SystemExit(f"{data_dir}: episodes of different lengths; this diagnostic reads one window per episode")
    with torch.no_grad():
        for s, ep in enumerate(episodes):
            pts, mask, b, t1 = flatten_steps(batch_of(data, torch.tensor([s]), torch.device("cpu")))
            n = mask.shape[1]
            logit = model.relation_logits(model.encode(pts, mask, torch.arange(n).expand(b * t1, n)))[..., k_edge].numpy()
            seen = outline_polygon(torch.from_numpy(ep.points_world.astype(np.float32))).numpy()  # (T+1, M, V, 2) world xy
            for t in range(t1):
                for j in np.flatnonzero(~ep.movable):
                    if ep.n_visible[t, j] == 0:
                        continue
                    true = _footprint(ep.obb[t, j])
                    for i in np.flatnonzero(ep.movable):
                        if not ep.relations[t, i, j, k_above]:
                            continue
                        centre = ep.obb[t, i, None, :2].astype(np.float64)
                        rows.append((point_polygon_edge_distance(centre, true)[0], point_polygon_edge_distance(centre, seen[t, j])[0],
                                     ep.relations[t, i, j, k_edge], logit[t, i, j]))
    return np.asarray(rows, dtype=np.float64)


def _f1(pred: np.ndarray, truth: np.ndarray) -> float:
    tp = int((pred & truth).sum())
    return 2 * tp / max(2 * tp + int((pred & ~truth).sum()) + int((~pred & truth).sum()), 1)


def summary(rows: np.ndarray) -> dict:
    d_true, d_seen, truth, pred = rows[:, 0], rows[:, 1], rows[:, 2] > 0, rows[:, 3] > 0
    wrong = pred != truth

    def band(sel: np.ndarray) -> dict:
        return {"pairs": int(sel.sum()), "errors": int(wrong[sel].sum()), "error_rate": float(wrong[sel].mean()) if sel.any() else None}

    line = np.abs(d_true - BOUNDARY_EDGE_DISTANCE)
    off = d_seen - d_true
    rule = d_seen < BOUNDARY_EDGE_DISTANCE
    return {"pairs": len(rows), "positives": int(truth.sum()), "errors": int(wrong.sum()), "f1": _f1(pred, truth),
            "by_distance_from_line": {f"{lo:g}-{hi:g} m": band((line >= lo) & (line < hi)) for lo, hi in LINE_BANDS},
            "by_outline_offset": {f"{lo:g}-{hi:g} m": band((off >= lo) & (off < hi)) for lo, hi in OUTLINE_BANDS},
            "rule_on_seen_outline": {"errors": int((rule != truth).sum()), "f1": _f1(rule, truth)}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True, help="checkpoint folder or shipped name")
    ap.add_argument("--data", required=True, help="dataset folder (episodes of one length)")
    ap.add_argument("--out", type=Path, help="write the figures here as JSON")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    try:
        rows = pair_rows(args.checkpoint, args.data)
    except (CheckpointError, DataError, DatasetError, OSError) as exc:  # a wrong name or folder: one line, no traceback
        print(f"boundary_errors.py: error: {exc}", file=sys.stderr)
        return 1
    res = {"checkpoint": args.checkpoint, "data": args.data, **summary(rows)}
    print(f"{args.checkpoint} on {args.data}: {res['pairs']} pairs of an object above a fixture, {res['positives']} boundary, "
          f"{res['errors']} detection errors, F1 {res['f1']:.3f}")
    for title, key in (("from the 10 cm line", "by_distance_from_line"), ("seen outline's edge minus true", "by_outline_offset")):
        for name, b in res[key].items():
            rate = "-" if b["error_rate"] is None else f"{b['error_rate']:.3f}"
            print(f"  {title} {name}: {b['pairs']} pairs, {b['errors']} errors ({rate})")
    r = res["rule_on_seen_outline"]
    print(f"  the rule on the seen outline with the true centres: {r['errors']} errors, F1 {r['f1']:.3f}")
    if args.out:
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(json.dumps(res, indent=1))
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
