"""Camera back-projection, farthest-point sampling, padding and carrying of hidden segments."""

import numpy as np
import pytest

from conftest import cuboid, make_world
from tamp.geometry import quat_to_matrix
from tamp.perception.camera import CameraModel, sample_camera
from tamp.perception.pointcloud import CARRIED, PADDED, VISIBLE, farthest_point_sample, segment_clouds
from tamp.world.spec import CameraSpec


def test_camera_frame_convention():
    m = CameraModel.from_spec(CameraSpec(eye=(0, 0, 1), target=(1, 0, 1)))
    r = m.T_world_cam[:3, :3]
    assert np.allclose(r[:, 2], [1, 0, 0])  # z forward
    assert np.allclose(r[:, 0], [0, -1, 0])  # x right
    assert np.allclose(r[:, 1], [0, 0, -1])  # y down
    assert np.allclose(m.view_rotation, [[0, -1, 0], [1, 0, 0], [0, 0, 1]])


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


def test_sample_camera_ranges(rng):
    tgt = np.array([0.6, 0.0, 0.5])
    for domain, view, (el_lo, el_hi) in (("table", "train", (25, 50)), ("shelf", "train", (10, 30)), ("table", "novel", (50, 70))):
        for _ in range(20):
            c = sample_camera(rng, tgt, extent=0.5, domain=domain, viewpoint=view)
            d = np.asarray(c.eye) - np.asarray(c.target)
            el = np.degrees(np.arcsin(d[2] / np.linalg.norm(d)))
            assert el_lo - 0.5 <= el <= el_hi + 0.5
            assert d[0] < 0  # camera on the robot's side of the scene
