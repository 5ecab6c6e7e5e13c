"""Tests of `tamp.perception.pointcloud` (tamp/perception/pointcloud.py)."""

import numpy as np
import pytest

from conftest import cuboid, make_world
from tamp.geometry import quat_to_matrix
from tamp.perception.pointcloud import CARRIED, PADDED, VISIBLE, farthest_point_sample, farthest_point_sample_many, segment_clouds


def test_backprojected_points_lie_on_the_box():
    size = np.array([0.1, 0.06, 0.08])
    w = make_world([cuboid("box", (0.5, 0.05, 0.04), size, yaw=0.4)])
    try:
        w.settle()
        obs = segment_clouds(w.render(), w.camera, w.body_ids, k=128)
        assert obs.flags[0] == VISIBLE and obs.n_visible[0] > 128
        pose = w.poses()[0]
        local = (obs.points_world[0] - pose[:3]) @ quat_to_matrix(pose[3:])  # (K, 3) in the box frame
        outside = np.maximum(np.abs(local) - size / 2, 0).max(axis=1)
        assert outside.max() < 0.01  # within a pixel's footprint of the surface
        # and on the surface, not inside: at least one coordinate at a face
        face = (np.abs(np.abs(local) - size / 2) < 0.01).any(axis=1)
        assert face.mean() > 0.95
        # camera and world frames agree
        back = obs.points_cam[0] @ w.camera.T_world_cam[:3, :3].T + w.camera.T_world_cam[:3, 3]
        assert np.allclose(back, obs.points_world[0], atol=1e-4)
    finally:
        w.close()


def test_fps_is_deterministic_spread_and_repeats_small_sets():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, size=(2000, 3))
    a, b = farthest_point_sample(pts, 64), farthest_point_sample(pts, 64)
    assert np.array_equal(a, b) and len(set(a.tolist())) == 64
    sel = pts[a]
    d = np.linalg.norm(sel[:, None] - sel[None], axis=-1) + np.eye(64) * 10
    rnd = pts[rng.choice(2000, 64, replace=False)]
    dr = np.linalg.norm(rnd[:, None] - rnd[None], axis=-1) + np.eye(64) * 10
    assert d.min() > dr.min()  # better spread than random
    small = farthest_point_sample(pts[:5], 12)
    assert sorted(set(small.tolist())) == [0, 1, 2, 3, 4] and len(small) == 12
    with pytest.raises(ValueError):
        farthest_point_sample(pts[:0], 4)


def _fps_reference(points: np.ndarray, k: int) -> np.ndarray:
    """Farthest-point sampling written plainly, one point at a time."""
    chosen = [int(np.argmax(((points - points.mean(0)) ** 2).sum(1)))]
    dist = ((points - points[chosen[0]]) ** 2).sum(1)
    while len(chosen) < k:
        chosen.append(int(dist.argmax()))
        dist = np.minimum(dist, ((points - points[chosen[-1]]) ** 2).sum(1))
    return np.array(chosen)


def test_fps_of_a_frames_segments_together_equals_each_alone():
    rng = np.random.default_rng(3)
    for _ in range(20):
        clouds = [rng.normal(size=(int(m), 3)) * rng.uniform(0.01, 0.2, 3) + rng.uniform(-1, 1, 3)
                  for m in rng.integers(5, 1100, int(rng.integers(1, 8)))]
        together = farthest_point_sample_many(clouds, 64)
        for c, idx in zip(clouds, together):
            want = _fps_reference(c, 64) if len(c) > 64 else np.resize(np.arange(len(c)), 64)
            assert np.array_equal(idx, want)
    with pytest.raises(ValueError):
        farthest_point_sample_many([clouds[0], clouds[0][:0]], 4)


def test_render_without_the_floor_keeps_every_segment_pixel():
    w = make_world([cuboid("a", (0.5, 0.0, 0.025), (0.05, 0.05, 0.05)), cuboid("b", (0.55, 0.15, 0.04), (0.06, 0.05, 0.08))])
    try:
        w.settle()
        full, bare, again = w.render(), w.render(floor=False), w.render()
        on_segments = np.isin(full.seg, w.body_ids)
        assert on_segments.sum() > 100 and (full.seg == w.floor).sum() > 1000
        assert np.array_equal(bare.seg[on_segments], full.seg[on_segments])
        assert np.array_equal(bare.depth[on_segments], full.depth[on_segments])
        assert not (bare.seg == w.floor).any()  # the floor's pixels are background
        assert np.array_equal(again.rgb, full.rgb)  # and the floor is back as it was, texture and all
    finally:
        w.close()


def test_hidden_segment_is_carried_or_padded():
    w = make_world([cuboid("a", (0.5, 0.0, 0.025), (0.05, 0.05, 0.05)), cuboid("b", (0.5, 0.2, 0.025), (0.05, 0.05, 0.05))])
    try:
        w.settle()
        poses0 = w.poses()
        obs0 = segment_clouds(w.render(), w.camera, w.body_ids, k=64)
        assert list(obs0.flags) == [VISIBLE, VISIBLE]
        # move b far out of view (behind the camera)
        import pybullet as p

        p.resetBasePositionAndOrientation(w.segments[1].body_id, [-3.0, 0.5, 0.025], [0, 0, 0, 1], physicsClientId=w.client)
        poses1 = w.poses()
        frame = w.render()
        carried = segment_clouds(frame, w.camera, w.body_ids, k=64, previous=obs0, previous_poses=poses0, poses=poses1)
        assert carried.flags[1] == CARRIED and carried.n_visible[1] == 0
        shift = poses1[1, :3] - poses0[1, :3]
        assert np.allclose(carried.points_world[1], obs0.points_world[1] + shift, atol=1e-4)
        padded = segment_clouds(frame, w.camera, w.body_ids, k=64)
        assert padded.flags[1] == PADDED and not padded.points_world[1].any()
        assert padded.flags[0] == VISIBLE
    finally:
        w.close()

