"""Tests of `tamp.perception.pointcloud` (tamp/perception/pointcloud.py)."""

import numpy as np
import pytest

from conftest import cuboid, make_world
from tamp.geometry import quat_to_matrix
from tamp.perception.pointcloud import CARRIED, PADDED, VISIBLE, farthest_point_sample, segment_clouds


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

