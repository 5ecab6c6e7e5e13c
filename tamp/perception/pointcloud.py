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
    return farthest_point_sample_many([points], k)[0]


def farthest_point_sample_many(clouds: list[np.ndarray], k: int) -> list[np.ndarray]:
    """``farthest_point_sample`` of each cloud (M_i, 3), all in one loop over the k picks.

    A frame's segments are sampled together: the clouds are padded to the
    largest (padding is never picked) and kept as three coordinate planes, so
    each pick is a few whole-array operations in float64.
    """
    if any(c.shape[0] == 0 for c in clouds):
        raise ValueError("farthest_point_sample needs at least one point")
    out: list[np.ndarray | None] = [None] * len(clouds)
    big = [i for i, c in enumerate(clouds) if c.shape[0] > k]
    for i, c in enumerate(clouds):
        if c.shape[0] <= k:
            out[i] = np.resize(np.arange(c.shape[0]), k)
    if not big:
        return out  # type: ignore[return-value]
    m = max(clouds[i].shape[0] for i in big)
    planes = np.zeros((3, len(big), m))  # x, y, z, each (B, M)
    valid = np.zeros((len(big), m), dtype=bool)
    for r, i in enumerate(big):
        planes[:, r, : clouds[i].shape[0]] = np.asarray(clouds[i], dtype=np.float64).T
        valid[r, : clouds[i].shape[0]] = True
    rows = np.arange(len(big))
    acc, tmp = np.empty((len(big), m)), np.empty((len(big), m))

    def square_distances(to: np.ndarray) -> np.ndarray:  # (B, 3) -> (B, M), into acc
        np.subtract(planes[0], to[:, 0:1], out=acc)
        np.multiply(acc, acc, out=acc)
        for a in (1, 2):
            np.subtract(planes[a], to[:, a : a + 1], out=tmp)
            np.multiply(tmp, tmp, out=tmp)
            np.add(acc, tmp, out=acc)
        return acc

    idx = np.empty((len(big), k), dtype=np.int64)
    centres = np.stack([np.asarray(clouds[i], dtype=np.float64).mean(0) for i in big])
    idx[:, 0] = np.where(valid, square_distances(centres), -np.inf).argmax(1)
    dist = np.where(valid, square_distances(planes[:, rows, idx[:, 0]].T), -np.inf)
    for s in range(1, k):
        idx[:, s] = dist.argmax(1)
        np.minimum(dist, square_distances(planes[:, rows, idx[:, s]].T), out=dist)
    for r, i in enumerate(big):
        out[i] = idx[r]
    return out  # type: ignore[return-value]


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
    seen: dict[int, np.ndarray] = {}  # segment -> its visible points, presampled
    for i, bid in enumerate(body_ids):
        mine = pts_cam[seg == bid]  # (M, 3)
        n_vis[i] = mine.shape[0]
        if mine.shape[0] >= min_points:
            if mine.shape[0] > FPS_PRESAMPLE:  # even stride keeps it deterministic
                mine = mine[:: int(np.ceil(mine.shape[0] / FPS_PRESAMPLE))]
            seen[i] = mine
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
    for i, idx in zip(seen, farthest_point_sample_many(list(seen.values()), k)):
        out_cam[i] = seen[i][idx]
    out_world = transform_points(t_wc, out_cam.astype(np.float64)).astype(np.float32)
    out_world[(flags == PADDED) & (n_vis == 0)] = 0.0
    return SegmentClouds(points_cam=out_cam, points_world=out_world, n_visible=n_vis, flags=flags)
