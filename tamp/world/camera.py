"""One RGB-D camera with a segmentation mask, rendered by pybullet's TinyRenderer.

Camera frame convention (OpenCV): x right, y down, z forward, metres.

Viewpoint ranges, measured around the scene centre from the robot's side
(azimuth 0: the camera stands between the robot and the scene, looking +x),
per domain:

======  ========  ===================  ===============
domain  name      azimuth (deg)        elevation (deg)
======  ========  ===================  ===============
table   train     U(-35, 35)           U(25, 50)
table   novel     +-U(40, 75)          U(50, 70)
shelf   train     U(-30, 30)           U(10, 30)
shelf   novel     +-U(35, 60)          U(20, 35)
======  ========  ===================  ===============

The distance is ``fit * U(1.0, 1.25) + 0.2`` m with ``fit = extent /
tan(fov / 2)`` and ``extent`` the scene's half size, so the whole table or
shelf is in view; the look-at point is jittered by +-3 cm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from tamp.world.spec import CameraSpec

VIEWPOINTS = {
    "table": {
        "train": {"azimuth": (-35.0, 35.0), "elevation": (25.0, 50.0), "mirror": False},
        "novel": {"azimuth": (40.0, 75.0), "elevation": (50.0, 70.0), "mirror": True},
    },
    "shelf": {
        "train": {"azimuth": (-30.0, 30.0), "elevation": (10.0, 30.0), "mirror": False},
        "novel": {"azimuth": (35.0, 60.0), "elevation": (20.0, 35.0), "mirror": True},
    },
}
VIEWPOINT_NAMES = ("train", "novel")


def sample_camera(
    rng: np.random.Generator,
    target: np.ndarray,
    extent: float,
    domain: str,
    viewpoint: str = "train",
    fov_deg: float = 55.0,
    width: int = 320,
    height: int = 240,
) -> CameraSpec:
    """Draw a camera pose looking at ``target`` (3,) from the ``viewpoint`` range."""
    rng_def = VIEWPOINTS[domain][viewpoint]
    az = np.deg2rad(rng.uniform(*rng_def["azimuth"]))
    if rng_def["mirror"] and rng.random() < 0.5:
        az = -az
    el = np.deg2rad(rng.uniform(*rng_def["elevation"]))
    fit = extent / np.tan(np.deg2rad(fov_deg) / 2.0)
    dist = float(np.clip(fit * rng.uniform(1.0, 1.25) + 0.2, 0.6, 4.0))
    tgt = np.asarray(target, float) + rng.uniform(-0.03, 0.03, size=3)
    # Direction from target to eye: towards -x (robot side), rotated by azimuth, raised by elevation.
    d = np.array([-np.cos(el) * np.cos(az), -np.cos(el) * np.sin(az), np.sin(el)])
    eye = tgt + dist * d
    return CameraSpec(
        eye=tuple(float(v) for v in eye), target=tuple(float(v) for v in tgt),
        fov_deg=fov_deg, width=width, height=height,
    )


@dataclass(frozen=True)
class CameraModel:
    """Derived matrices of a camera: intrinsics K (3, 3), pose T_world_cam (4, 4)."""

    spec: CameraSpec
    K: np.ndarray
    T_world_cam: np.ndarray
    view_rotation: np.ndarray  # (3, 3) rows: view-frame x, y, z axes in world coordinates

    @staticmethod
    def from_spec(spec: CameraSpec) -> "CameraModel":
        eye = np.asarray(spec.eye, float)
        fwd = np.asarray(spec.target, float) - eye
        fwd /= np.linalg.norm(fwd)
        up = np.asarray(spec.up, float)
        right = np.cross(fwd, up)
        if np.linalg.norm(right) < 1e-6:
            raise ValueError("camera looks straight along its up vector")
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        t = np.eye(4)
        t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = right, down, fwd, eye
        f = 0.5 * spec.height / np.tan(np.deg2rad(spec.fov_deg) / 2.0)
        k = np.array([[f, 0.0, spec.width / 2.0], [0.0, f, spec.height / 2.0], [0.0, 0.0, 1.0]])
        fwd_h = np.array([fwd[0], fwd[1], 0.0])
        if np.linalg.norm(fwd_h) < 1e-6:  # looking straight down: use the image's up direction
            fwd_h = -np.array([down[0], down[1], 0.0])
        fwd_h /= np.linalg.norm(fwd_h)
        z = np.array([0.0, 0.0, 1.0])
        x_v = np.cross(fwd_h, z)
        view = np.stack([x_v, fwd_h, z])
        return CameraModel(spec=spec, K=k, T_world_cam=t, view_rotation=view)


@dataclass(frozen=True)
class Frame:
    """One rendered frame: rgb (H, W, 3) uint8, depth (H, W) metres, seg (H, W) body ids (-1 none)."""

    rgb: np.ndarray
    depth: np.ndarray
    seg: np.ndarray


def render(client: int, spec: CameraSpec) -> Frame:
    """Render RGB, metric depth and the body-id mask with the TinyRenderer (no display needed)."""
    view = p.computeViewMatrix(spec.eye, spec.target, spec.up)
    proj = p.computeProjectionMatrixFOV(spec.fov_deg, spec.width / spec.height, spec.near, spec.far)
    w, h, rgb, depth, seg = p.getCameraImage(
        spec.width, spec.height, view, proj, renderer=p.ER_TINY_RENDERER,
        physicsClientId=client,
    )
    rgb = np.asarray(rgb, dtype=np.uint8).reshape(h, w, 4)[..., :3]
    zbuf = np.asarray(depth, dtype=np.float64).reshape(h, w)
    # OpenGL depth buffer -> metric depth along the optical axis.
    depth_m = spec.far * spec.near / (spec.far - (spec.far - spec.near) * zbuf)
    seg = np.asarray(seg, dtype=np.int64).reshape(h, w)
    seg = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)
    return Frame(rgb=rgb, depth=depth_m, seg=seg)


def backproject(frame: Frame, model: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """Pixel grid -> camera-frame points (H*W, 3) and their segment ids (H*W,)."""
    h, w = frame.depth.shape
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)  # (H, W) pixel centres
    z = frame.depth
    x = (u - model.K[0, 2]) / model.K[0, 0] * z
    y = (v - model.K[1, 2]) / model.K[1, 1] * z
    pts = np.stack([x, y, z], axis=-1).reshape(-1, 3)  # (H*W, 3)
    return pts, frame.seg.reshape(-1)
