"""Camera back-projection, farthest-point sampling, padding and carrying of hidden segments."""

import numpy as np
import pytest

from conftest import cuboid, make_world
from tamp.geometry import quat_to_matrix
from tamp.world.camera import CameraModel, sample_camera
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


def _heading_error(a, b):
    d = (a - b) % (np.pi / 2)
    return min(d, np.pi / 2 - d)


def test_a_box_seen_on_two_sides_gets_its_own_footprint():
    """Points on two sides of a turned 8.1 x 6.8 cm box (an L, as a camera below its top sees it): the rectangle on the
    L's hull's long side has the same area as the box's own, and the fit picks the box's."""
    from tamp.geometry import footprint_rect

    yaw, a, b = 0.61, 0.081, 0.068
    u, w = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
    corner = np.array([0.6, -0.1]) - 0.5 * a * u - 0.5 * b * w
    t = np.linspace(0.0, 1.0, 40)[:, None]
    pts = np.concatenate([corner + t * a * u, corner + t * b * w]) + np.random.default_rng(0).normal(0, 0.0005, (80, 2))
    angle, su, sw, centre = footprint_rect(pts)
    assert _heading_error(angle, yaw) < np.deg2rad(3)
    assert sorted([su, sw]) == pytest.approx([b, a], abs=0.003)
    assert np.linalg.norm(centre - np.array([0.6, -0.1])) < 0.003
    full = corner + np.random.default_rng(1).uniform(0, 1, (200, 1)) * a * u + np.random.default_rng(2).uniform(0, 1, (200, 1)) * b * w
    angle, su, sw, centre = footprint_rect(full)  # a top face seen whole: the minimum-area rectangle
    assert _heading_error(angle, yaw) < np.deg2rad(3) and su * sw == pytest.approx(a * b, rel=0.1)


def test_the_perceived_footprint_of_a_turned_box_seen_from_below_its_top():
    from conftest import cuboid, make_world
    from tamp.perception.observation import perceive

    yaw = 0.61
    bodies = [cuboid("table", (0.6, 0.0, 0.2), (0.8, 0.8, 0.4), movable=False),
              cuboid("block", (0.6, -0.05, 0.45), (0.081, 0.068, 0.10), yaw=yaw)]
    world = make_world(bodies, eye=(-0.2, 0.3, 0.47), target=(0.6, -0.05, 0.45))  # the camera 3 cm below the block's top
    try:
        world.settle()
        g = perceive(world).geometry()
        k = world.index("block")
        angle, su, sw, centre = g.footprint(k)
        assert _heading_error(angle, yaw) < np.deg2rad(5)
        assert sorted([su, sw]) == pytest.approx([0.068, 0.081], abs=0.008)  # the min-area rectangle: 4.7 x 9.9 cm, turned 50 deg off
        assert np.linalg.norm(centre - world.poses()[k, :2]) < 0.006
        moved = g.copy()
        moved.shift(k, np.array([0.1, 0.0, 0.0]))
        assert moved.footprint(k)[3] == pytest.approx(centre + [0.1, 0.0]) and g.footprint(k)[3] == pytest.approx(centre)
    finally:
        world.close()
