"""Datasets as padded tensors for the models.

The network's frame: the gravity-aligned camera ("view") frame of each
episode (x right, y away from the camera, z up; see ``tamp.relations``),
translated so that the centroid of the first observation's points is the
origin. Points, pose labels and skill parameters are all expressed in it, so a
model never sees world coordinates and transfers across viewpoints.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from tamp.data.dataset import iter_episodes
from tamp.data.episode import EpisodeRecord
from tamp.data.generate import load_manifest
from tamp.geometry import quat_to_matrix
from tamp.perception.pointcloud import PADDED
from tamp.relations import RELATIONS
from tamp.skills.registry import get_skill

log = logging.getLogger(__name__)


class DataError(ValueError):
    """The data cannot feed this model (missing skill, other vocabulary, too many segments)."""


@dataclass
class SequenceData:
    """S sequences of T steps with N (padded) segments and K points.

    points (S, T+1, N, K, 3) float32; mask (S, N) bool; relations (S, T+1, N, N, R) uint8;
    movable (S, N) bool; skill (S, T) long (index into ``skills``); target (S, T) long;
    action (S, T, E) float32 encodings; pose (S, T+1, N, 9) float32 (view-frame position + 6D rotation);
    episode (S,) long global episode number (for splits).
    """

    points: Tensor
    mask: Tensor
    relations: Tensor
    movable: Tensor
    skill: Tensor
    target: Tensor
    action: Tensor
    pose: Tensor
    episode: Tensor
    skills: dict[str, int]
    relation_names: tuple[str, ...]
    sources: list[str]
    boxes: Tensor | None = None  # (S, T+1, N, 2, 3) the ground truth's boxes (m) in the network frame

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def steps(self) -> int:
        return int(self.skill.shape[1])

    def subset(self, idx: Tensor) -> "SequenceData":
        return SequenceData(
            self.points[idx], self.mask[idx], self.relations[idx], self.movable[idx], self.skill[idx],
            self.target[idx], self.action[idx], self.pose[idx], self.episode[idx], self.skills,
            self.relation_names, self.sources, None if self.boxes is None else self.boxes[idx],
        )


def episode_frame(ep: EpisodeRecord) -> tuple[np.ndarray, np.ndarray]:
    """(rotation (3, 3), origin (3,)) of the network frame of one episode."""
    rot = ep.view_rotation.astype(np.float64)
    ok = ep.point_flags[0] != PADDED
    pts = ep.points_world[0][ok].reshape(-1, 3) if ok.any() else ep.points_world[0].reshape(-1, 3)
    return rot, pts.mean(0)


def _six_d(quat: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """(..., 4) world quaternions -> (..., 6) first two columns of the view-frame rotation."""
    r = rot @ quat_to_matrix(quat)  # (..., 3, 3)
    return np.concatenate([r[..., :, 0], r[..., :, 1]], axis=-1)


def load_sequences(dirs: list[str | Path], skills: dict[str, int] | None = None, max_segments: int = 16) -> SequenceData:
    """Read dataset folders into one SequenceData.

    ``skills`` fixes the skill order and encoding widths (a model's); by default
    they come from the data in the order found. Sequences have the step count
    of the shortest episodes, T: a longer episode is cut into consecutive
    windows of T steps (a 6-step episode gives two 3-step sequences, the second
    starting from its fourth observation; steps left over are not used), and
    its windows share its episode id, so a validation split keeps them together.
    Raises DataError naming what does not fit.
    """
    episodes, found_skills = _read_episodes(dirs)
    if skills is None:
        skills = found_skills
    missing = sorted(set(found_skills) - set(skills))
    if missing:
        raise DataError(f"data uses skill(s) {missing} that the model lacks (model skills: {sorted(skills)})")
    t, n, k = _common_shape(episodes, max_segments)
    windows = [(src, ep, start) for src, ep in episodes for start in range(0, ep.n_steps - t + 1, t)]
    s_count = len(windows)
    arrays = {
        "points": np.zeros((s_count, t + 1, n, k, 3), np.float32), "mask": np.zeros((s_count, n), bool),
        "relations": np.zeros((s_count, t + 1, n, n, len(RELATIONS)), np.uint8), "movable": np.zeros((s_count, n), bool),
        "skill": np.zeros((s_count, t), np.int64), "target": np.zeros((s_count, t), np.int64),
        "action": np.zeros((s_count, t, max(skills.values())), np.float32), "pose": np.zeros((s_count, t + 1, n, 9), np.float32),
        "episode": np.zeros(s_count, np.int64), "boxes": np.zeros((s_count, t + 1, n, 2, 3), np.float32),
    }
    skill_objs = {name: get_skill(name) for name in skills}
    for s, (src, ep, start) in enumerate(windows):
        _fill(arrays, s, ep, skills, skill_objs, start, t)
        arrays["episode"][s] = ep.index + 1_000_000 * src  # unique across folders; an episode's windows share it
    a = {key: torch.from_numpy(v) for key, v in arrays.items()}
    return SequenceData(
        a["points"], a["mask"], a["relations"], a["movable"], a["skill"], a["target"], a["action"], a["pose"],
        a["episode"], dict(skills), RELATIONS, [str(d) for d in dirs], a["boxes"],
    )


def _read_episodes(dirs: list[str | Path]) -> tuple[list[tuple[int, EpisodeRecord]], dict[str, int]]:
    """Every episode of the folders with its folder's index, and the skills they use with their encoding widths."""
    episodes: list[tuple[int, EpisodeRecord]] = []
    found_skills: dict[str, int] = {}
    for di, d in enumerate(dirs):
        m = load_manifest(Path(d))
        if m.get("relations") != list(RELATIONS):
            raise DataError(f"{d}: relation vocabulary {m.get('relations')} differs from {list(RELATIONS)}")
        for s in m["config"]["skills"]:
            found_skills.setdefault(s, get_skill(s).encoding_dim)
        episodes += [(di, ep) for ep in iter_episodes(d)]
    if not episodes:
        raise DataError(f"no episodes in {', '.join(map(str, dirs))}")
    return episodes, found_skills


def _common_shape(episodes: list[tuple[int, EpisodeRecord]], max_segments: int) -> tuple[int, int, int]:
    """(steps of the shortest episodes, segments, points per segment), padded to the largest scene."""
    steps = min(ep.n_steps for _, ep in episodes)
    if steps < 1:
        raise DataError("an episode has no steps")
    n = max(len(ep.names) for _, ep in episodes)
    if n > max_segments:
        raise DataError(f"scenes have up to {n} segments, more than the model's max_segments={max_segments}")
    k = episodes[0][1].points_world.shape[2]
    if any(ep.points_world.shape[2] != k for _, ep in episodes):
        raise DataError("datasets use different points per segment")
    return steps, n, k


def _fill(a: dict[str, np.ndarray], s: int, ep: EpisodeRecord, skills: dict[str, int], skill_objs: dict[str, Any],
          start: int = 0, steps: int | None = None) -> None:
    """Write steps ``start .. start + steps`` of episode ``ep`` (all by default) into row ``s`` of the arrays, in its
    network frame (the episode's, whichever window)."""
    steps = ep.n_steps - start if steps is None else steps
    obs = slice(start, start + steps + 1)
    rot, origin = episode_frame(ep)
    m = len(ep.names)
    pts = a["points"]
    pts[s, :, :m] = (ep.points_world[obs].astype(np.float64) - origin) @ rot.T
    padded = ep.point_flags[obs] == PADDED
    pts[s, :, :m][padded & (ep.n_visible[obs] == 0)] = 0.0
    a["mask"][s, :m] = True
    a["relations"][s, :, :m, :m] = ep.relations[obs]
    a["movable"][s, :m] = ep.movable
    a["boxes"][s, :, :m] = ep.boxes[obs].astype(np.float64) - origin @ rot.T  # view-frame boxes, shifted as the points are
    a["pose"][s, :, :m, :3] = (ep.poses[obs, :, :3].astype(np.float64) - origin) @ rot.T
    a["pose"][s, :, :m, 3:] = _six_d(ep.poses[obs, :, 3:].astype(np.float64), rot)
    order = {name: i for i, name in enumerate(skills)}
    for k in range(steps):
        step = start + k
        name = ep.action_skill[step]
        a["skill"][s, k] = order[name]
        a["target"][s, k] = ep.action_target[step]
        obj = skill_objs[name]
        theta = ep.action_params[step, : obj.dim].astype(np.float64)
        a["action"][s, k, : skills[name]] = obj.encode(obj.to_frame(theta, rot, origin))


def split_by_episode(data: SequenceData, val_fraction: float, seed: int) -> tuple[Tensor, Tensor]:
    """Train and validation indices; whole episodes go to one side (seeded)."""
    rng = np.random.default_rng(seed)
    eps = np.unique(data.episode.numpy())
    rng.shuffle(eps)
    n_val = int(round(len(eps) * val_fraction))
    if val_fraction > 0 and n_val == 0 and len(eps) > 1:
        n_val = 1
    val_eps = set(eps[:n_val].tolist())
    is_val = np.array([e in val_eps for e in data.episode.numpy()])
    return torch.from_numpy(np.nonzero(~is_val)[0]), torch.from_numpy(np.nonzero(is_val)[0])
