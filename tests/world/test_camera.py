"""Tests of `tamp.world.camera` (tamp/world/camera.py)."""

import numpy as np

from tamp.world.camera import CameraModel, sample_camera
from tamp.world.spec import CameraSpec


def test_camera_frame_convention():
    m = CameraModel.from_spec(CameraSpec(eye=(0, 0, 1), target=(1, 0, 1)))
    r = m.T_world_cam[:3, :3]
    assert np.allclose(r[:, 2], [1, 0, 0])  # z forward
    assert np.allclose(r[:, 0], [0, -1, 0])  # x right
    assert np.allclose(r[:, 1], [0, 0, -1])  # y down
    assert np.allclose(m.view_rotation, [[0, -1, 0], [1, 0, 0], [0, 0, 1]])


def test_sample_camera_ranges(rng):
    tgt = np.array([0.6, 0.0, 0.5])
    for domain, view, (el_lo, el_hi) in (("table", "train", (25, 50)), ("shelf", "train", (10, 30)), ("table", "novel", (50, 70))):
        for _ in range(20):
            c = sample_camera(rng, tgt, extent=0.5, domain=domain, viewpoint=view)
            d = np.asarray(c.eye) - np.asarray(c.target)
            el = np.degrees(np.arcsin(d[2] / np.linalg.norm(d)))
            assert el_lo - 0.5 <= el <= el_hi + 0.5
            assert d[0] < 0  # camera on the robot's side of the scene

