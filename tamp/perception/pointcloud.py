"""Segmented partial-view point clouds: one fixed-size point set per segment.

Each segment's visible pixels are back-projected and farthest-point sampled to
K points. A segment with fewer than K but at least ``min_points`` visible
points repeats its points (the geometry is unchanged). One with fewer than
``min_points`` is flagged:

* ``CARRIED`` (training data only): its points from the previous observation
  are moved rigidly with the segment's ground-truth pose change, as in the paper;
* ``PADDED``: otherwise its few points are repeated, or zeros when none is seen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tamp.geometry import pose_matrix, transform_points
from tamp.world.camera import CameraModel, Frame, backproject

VISIBLE, PADDED, CARRIED = 0, 1, 2
FLAG_NAMES = {VISIBLE: "visible", PADDED: "padded", CARRIED: "carried"}
FPS_PRESAMPLE = 1024  # cap on points fed to farthest-point sampling (even-stride subsample)


def farthest_point_sample(points: np.ndarray, k: int) -> np.ndarray:
    """Indices (k,) of k points (M, 3) chosen by farthest-point sampling.

    Deterministic: starts at the point farthest from the centroid. If M < k the
    chosen order is repeated cyclically.
    """
    m = points.shape[0]
    if m == 0:
        raise ValueError("farthest_point_sample needs at least one point")
    if m <= k:
        return np.resize(np.arange(m), k)
    pts = np.asarray(points, dtype=np.float64)
    idx = np.empty(k, dtype=np.int64)
    idx[0] = int(np.argmax(((pts - pts.mean(0)) ** 2).sum(1)))
    dist = ((pts - pts[idx[0]]) ** 2).sum(1)  # (M,)
    for s in range(1, k):
        idx[s] = int(dist.argmax())
        d = pts - pts[idx[s]]  # (M, 3)
        np.minimum(dist, np.einsum("ij,ij->i", d, d), out=dist)
    return idx


@dataclass
class SegmentClouds:
    """Per-segment point sets of one frame.

    points_cam, points_world: (N, K, 3) float32 in camera / world frame (m).
    n_visible: (N,) visible pixel count. flags: (N,) VISIBLE / PADDED / CARRIED.
    """

    points_cam: np.ndarray
    points_world: np.ndarray
    n_visible: np.ndarray
    flags: np.ndarray


def segment_clouds(
    frame: Frame,
    model: CameraModel,
    body_ids: list[int],
    k: int = 128,
    min_points: int = 20,
    previous: SegmentClouds | None = None,
    previous_poses: np.ndarray | None = None,
    poses: np.ndarray | None = None,
) -> SegmentClouds:
    """Build the per-segment point sets of ``frame`` for bodies ``body_ids`` (N,).

    ``previous``/``previous_poses``/``poses`` ((N, 7): box centre xyz + quat)
    enable carrying points of segments that left the view.
    """
    pts_cam, seg = backproject(frame, model)  # (H*W, 3), (H*W,)
    n = len(body_ids)
    out_cam = np.zeros((n, k, 3), dtype=np.float32)
    n_vis = np.zeros(n, dtype=np.int32)
    flags = np.full(n, VISIBLE, dtype=np.uint8)
    t_wc = model.T_world_cam
    t_cw = np.linalg.inv(t_wc)
    for i, bid in enumerate(body_ids):
        mine = pts_cam[seg == bid]  # (M, 3)
        n_vis[i] = mine.shape[0]
        if mine.shape[0] >= min_points:
            if mine.shape[0] > FPS_PRESAMPLE:  # even stride keeps it deterministic
                mine = mine[:: int(np.ceil(mine.shape[0] / FPS_PRESAMPLE))]
            out_cam[i] = mine[farthest_point_sample(mine, k)]
            continue
        if previous is not None and previous_poses is not None and poses is not None:
            move = pose_matrix(poses[i, :3], poses[i, 3:]) @ np.linalg.inv(
                pose_matrix(previous_poses[i, :3], previous_poses[i, 3:])
            )
            moved = transform_points(move, previous.points_world[i].astype(np.float64))
            out_cam[i] = transform_points(t_cw, moved)
            flags[i] = CARRIED
            continue
        flags[i] = PADDED
        if mine.shape[0] > 0:
            out_cam[i] = mine[farthest_point_sample(mine, k)]
    out_world = transform_points(t_wc, out_cam.astype(np.float64)).astype(np.float32)
    out_world[(flags == PADDED) & (n_vis == 0)] = 0.0
    return SegmentClouds(points_cam=out_cam, points_world=out_world, n_visible=n_vis, flags=flags)
