"""Recordings of an execution: camera frames as a GIF, and the scene before and after as PNG."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from tamp.io import atomic_write_bytes


def labelled(world, frame) -> np.ndarray:
    """The frame's RGB (H, W, 3) with every segment's name written at the middle of its pixels."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(np.ascontiguousarray(frame.rgb[..., :3]))
    draw = ImageDraw.Draw(img)
    for bid, name in zip(world.body_ids, world.names):
        vv, uu = np.nonzero(frame.seg == bid)
        if len(uu):
            x, y = float(np.median(uu)), float(np.median(vv))
            box = draw.textbbox((x, y), name, anchor="mm")
            draw.rectangle((box[0] - 2, box[1] - 1, box[2] + 2, box[3] + 1), fill=(255, 255, 255))
            draw.text((x, y), name, fill=(0, 0, 0), anchor="mm")
    return np.asarray(img)


def observer_camera(world):
    """A 640x480 camera that sees the robot and the scene: the robot camera's view of its target turned 50 degrees about
    the vertical, further back and higher, looking over the arm (which stands in front of the robot's camera) into
    the scene's open side."""
    from tamp.world.spec import CameraSpec

    cam = world.spec.camera
    target = np.asarray(cam.target, float)
    back = np.asarray(cam.eye, float)[:2] - target[:2]
    c, s = np.cos(np.deg2rad(50.0)), np.sin(np.deg2rad(50.0))
    side = np.array([c * back[0] - s * back[1], s * back[0] + c * back[1]]) * 1.5
    eye = (float(target[0] + side[0]), float(target[1] + side[1]), float(target[2] + 0.8))
    return CameraSpec(eye=eye, target=tuple(float(v) for v in target), fov_deg=60.0, width=640, height=480)


def both_views(world, own_frame=None) -> np.ndarray:
    """(480, 1280, 3): the observer's view beside the robot camera's (``own_frame`` when already rendered; scaled to
    640x480), segments named on both."""
    from PIL import Image

    side = labelled(world, world.render(observer_camera(world)))
    own = Image.fromarray(labelled(world, own_frame if own_frame is not None else world.render())).resize((640, 480), Image.NEAREST)
    return np.concatenate([side, np.asarray(own)], axis=1)


class FrameRecorder:
    """Frames every ``every`` simulation steps for a GIF of the execution: the observer's view beside the robot
    camera's (``both_views``), each segment named on them."""

    def __init__(self, world, every: int = 24, limit: int = 400) -> None:
        self.world, self.every, self.limit = world, every, limit
        self.frames: list[np.ndarray] = []
        self._n = 0

    def __call__(self) -> None:
        self._n += 1
        if self._n % self.every == 0 and len(self.frames) < self.limit:
            self.frames.append(both_views(self.world))

    def save_gif(self, path: str | Path, fps: int = 10) -> None:
        from PIL import Image

        if not self.frames:
            raise ValueError("no frames recorded")
        imgs = [Image.fromarray(f) for f in self.frames]
        buf = io.BytesIO()
        imgs[0].save(buf, format="GIF", save_all=True, append_images=imgs[1:], duration=int(1000 / fps), loop=0)
        atomic_write_bytes(path, buf.getvalue())


def write_record(folder: str | Path, before: np.ndarray, after: np.ndarray, recorder: FrameRecorder) -> list[str]:
    """``before.png``, ``after.png`` (RGB arrays, labelled or not) and (with frames) ``execution.gif`` in ``folder``; the names written."""
    from PIL import Image

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, img in (("before.png", before), ("after.png", after)):
        buf = io.BytesIO()
        Image.fromarray(img[..., :3]).save(buf, format="PNG")
        atomic_write_bytes(out / name, buf.getvalue())
        written.append(name)
    if recorder.frames:
        recorder.save_gif(out / "execution.gif")
        written.append("execution.gif")
    return written
