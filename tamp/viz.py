"""Pictures a person would rather look at than read: the camera view and the segmented cloud."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tamp.io import atomic_write_bytes  # noqa: E402
from tamp.perception.pointcloud import FLAG_NAMES, PADDED  # noqa: E402


def scene_figure(
    rgb: np.ndarray,
    seg: np.ndarray,
    body_ids: list[int],
    names: list[str],
    movable: np.ndarray,
    points_world: np.ndarray,
    flags: np.ndarray,
    title: str,
    path: str | Path,
) -> None:
    """Write a PNG: RGB view with segment labels (left), 3D scatter of the cloud (right).

    rgb (H, W, 3) uint8; seg (H, W) body ids; points_world (N, K, 3); flags (N,).
    """
    colors = _colors(len(names))
    fig = plt.figure(figsize=(13, 5.2))
    ax = fig.add_subplot(1, 2, 1)
    ax.imshow(rgb)
    label_segments(ax, seg, body_ids, names)
    ax.set_title("camera view (RGB, segment labels)")
    ax.axis("off")
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    shown = []
    for i, name in enumerate(names):
        if flags[i] == PADDED and not np.any(points_world[i]):
            continue
        pts = points_world[i]
        marker = "o" if movable[i] else "."
        label = f"{name}{'' if movable[i] else ' (fixed)'}"
        if flags[i] != 0:
            label += f" [{FLAG_NAMES[int(flags[i])]}]"
        ax3.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=4 if movable[i] else 1.5, color=colors[i], marker=marker, label=label)
        shown.append(pts)
    if shown:
        allp = np.concatenate(shown)
        lo, hi = allp.min(0), allp.max(0)
        ax3.set_box_aspect(np.maximum(hi - lo, 1e-3))
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.set_title(f"segmented point cloud, world frame, K={points_world.shape[1]} per segment")
    ax3.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _colors(n: int) -> list:
    cmap = plt.get_cmap("tab20")
    return [cmap(i % 20) for i in range(n)]


def label_segments(ax, seg: np.ndarray, body_ids: list[int], names: list[str]) -> None:
    """Each segment's name at the middle of its pixels in the mask ``seg`` (H, W) of body ids; the view's directions
    below the picture (the relations' left, right and behind are the camera's)."""
    colors = _colors(len(names))
    for i, (bid, name) in enumerate(zip(body_ids, names)):
        vv, uu = np.nonzero(seg == bid)
        if len(uu) == 0:
            continue
        ax.text(float(np.median(uu)), float(np.median(vv)), name, fontsize=7, ha="center", va="center", color="black",
                bbox={"facecolor": colors[i], "alpha": 0.8, "edgecolor": "none", "pad": 1.5})
    ax.text(0.5, -0.03, "<- left      (behind: away from the camera)      right ->", transform=ax.transAxes, ha="center",
            va="top", fontsize=7, color="dimgray")


def plan_figure(before: np.ndarray, after: np.ndarray | None, title: str, plan_lines: list[str], goal_lines: list[str], path: str | Path,
                labels: tuple | None = None) -> None:
    """Write a PNG: the camera before the plan, after its execution (when run), and the plan as text.

    ``labels``: (mask before, mask after or None, body ids, names) to name every segment on the pictures."""
    n = 2 if after is None else 3
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n, 4.6), gridspec_kw={"width_ratios": [1] * (n - 1) + [0.9]})
    axes[0].imshow(before)
    axes[0].set_title("before")
    if after is not None:
        axes[1].imshow(after)
        axes[1].set_title("after execution")
    if labels is not None:
        seg_before, seg_after, body_ids, names = labels
        label_segments(axes[0], seg_before, body_ids, names)
        if after is not None and seg_after is not None:
            label_segments(axes[1], seg_after, body_ids, names)
    for ax in axes[: n - 1]:
        ax.axis("off")
    txt = axes[-1]
    txt.axis("off")
    body = ["plan:"] + (plan_lines or ["(empty)"]) + ["", "goal literals:"] + goal_lines
    txt.text(0.0, 1.0, "\n".join(body), va="top", ha="left", family="monospace", fontsize=8, transform=txt.transAxes)
    fig.suptitle(title)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
