"""Recordings of an execution: camera frames as a GIF, and the scene before and after as PNG."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from tamp.io import atomic_write_bytes


class FrameRecorder:
    """Camera frames every ``every`` simulation steps (for a GIF of the execution)."""

    def __init__(self, world, every: int = 24, limit: int = 400) -> None:
        self.world, self.every, self.limit = world, every, limit
        self.frames: list[np.ndarray] = []
        self._n = 0

    def __call__(self) -> None:
        self._n += 1
        if self._n % self.every == 0 and len(self.frames) < self.limit:
            self.frames.append(self.world.render().rgb[..., :3].copy())

    def save_gif(self, path: str | Path, fps: int = 10) -> None:
        from PIL import Image

        if not self.frames:
            raise ValueError("no frames recorded")
        imgs = [Image.fromarray(f) for f in self.frames]
        buf = io.BytesIO()
        imgs[0].save(buf, format="GIF", save_all=True, append_images=imgs[1:], duration=int(1000 / fps), loop=0)
        atomic_write_bytes(path, buf.getvalue())


def write_record(folder: str | Path, before: np.ndarray, after: np.ndarray, recorder: FrameRecorder) -> list[str]:
    """``before.png``, ``after.png`` and (with frames) ``execution.gif`` in ``folder``; the names written."""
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
