"""HDF5 shards: a fixed range of episodes per file, readable without unpickling.

Layout of ``shard_XXXXX.h5`` (format ``latent-tamp-shard`` version 1)::

    /                      attrs: format, format_version, domain, shard_index,
                                  episode_start, episode_stop, seed, transitions,
                                  rejected (JSON), config (JSON), code_version
    /episode_000012/       attrs: index, seed, attempt, scene (JSON), relations (JSON)
        names, kinds       (N,) str
        movable            (N,) bool
        points_cam         (T+1, N, K, 3) float32, camera frame (x right, y down, z forward), m
        points_world       (T+1, N, K, 3) float32, world frame, m
        n_visible          (T+1, N) int32   visible pixels per segment
        point_flags        (T+1, N) uint8   0 visible, 1 padded, 2 carried from the previous step
        poses              (T+1, N, 7) float32  box centre xyz (m) + quaternion xyzw
        obb                (T+1, N, 10) float32 centre, half extents, quaternion (world)
        boxes              (T+1, N, 2, 3) float32 view-frame box min and max corners
        relations          (T+1, N, N, 8) uint8, order in the ``relations`` attr
        action_skill       (T,) str
        action_target      (T,) int32  segment index
        action_params      (T, 8) float32  skill parameters, NaN padded
        action_ok          (T,) bool
        camera_K (3, 3), camera_T_world_cam (4, 4), view_rotation (3, 3)
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any, Iterator

import h5py
import numpy as np

from tamp.data.episode import EpisodeRecord
from tamp.relations import RELATIONS

FORMAT = "latent-tamp-shard"
FORMAT_VERSION = 1
ARRAYS = (
    "movable", "points_cam", "points_world", "n_visible", "point_flags", "poses", "obb", "boxes",
    "relations", "action_target", "action_params", "action_ok", "camera_K", "camera_T_world_cam",
    "view_rotation",
)
STRINGS = ("names", "kinds", "action_skill")
COMPRESSED = {"points_cam", "points_world", "relations"}


def shard_name(index: int) -> str:
    return f"shard_{index:05d}.h5"


def episode_key(index: int) -> str:
    return f"episode_{index:06d}"


def shard_bytes(records: list[EpisodeRecord], attrs: dict[str, Any]) -> bytes:
    """Serialise episodes into the bytes of one HDF5 shard."""
    buf = io.BytesIO()
    with h5py.File(buf, "w", track_order=True) as f:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        for k, v in attrs.items():
            f.attrs[k] = json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) else v
        for r in records:
            g = f.create_group(episode_key(r.index))
            g.attrs["index"] = r.index
            g.attrs["seed"] = r.seed
            g.attrs["attempt"] = r.attempt
            g.attrs["scene"] = json.dumps(r.scene, sort_keys=True)
            g.attrs["relations"] = json.dumps(list(RELATIONS))
            for name in STRINGS:
                g.create_dataset(name, data=np.array(getattr(r, name), dtype=h5py.string_dtype()), track_times=False)
            for name in ARRAYS:
                data = np.asarray(getattr(r, name))
                kw = {"compression": "gzip", "compression_opts": 4} if name in COMPRESSED else {}
                g.create_dataset(name, data=data, track_times=False, **kw)
    return buf.getvalue()


def read_episode(g: h5py.Group) -> EpisodeRecord:
    kw: dict[str, Any] = {name: g[name][()] for name in ARRAYS}
    for name in STRINGS:
        kw[name] = [s.decode() if isinstance(s, bytes) else str(s) for s in g[name][()]]
    return EpisodeRecord(
        index=int(g.attrs["index"]), seed=int(g.attrs["seed"]), attempt=int(g.attrs["attempt"]),
        scene=json.loads(g.attrs["scene"]), **kw,
    )


def iter_shard(path: str | Path) -> Iterator[EpisodeRecord]:
    """Episodes of one shard, in episode order."""
    with h5py.File(path, "r") as f:
        for key in sorted(k for k in f.keys() if k.startswith("episode_")):
            yield read_episode(f[key])


def shard_attrs(path: str | Path) -> dict[str, Any]:
    with h5py.File(path, "r") as f:
        out = {}
        for k, v in f.attrs.items():
            if isinstance(v, bytes):
                v = v.decode()
            if isinstance(v, np.generic):
                v = v.item()
            if k in ("rejected", "config", "failed_episodes") and isinstance(v, str):  # written as JSON (shard_bytes)
                v = json.loads(v)
            out[k] = v
        return out


def check_shard(path: str | Path) -> list[str]:
    """Problems found in a shard (empty when it is sound)."""
    path = Path(path)
    problems: list[str] = []
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        return [f"cannot be opened as HDF5 ({exc.__class__.__name__}: {str(exc).splitlines()[0]}); truncated or corrupt"]
    try:
        if f.attrs.get("format") != FORMAT:
            problems.append(f"format attribute is {f.attrs.get('format')!r}, expected {FORMAT!r}")
            return problems
        if int(f.attrs.get("format_version", -1)) != FORMAT_VERSION:
            problems.append(f"format_version {f.attrs.get('format_version')} unsupported (expected {FORMAT_VERSION})")
            return problems
        start, stop = int(f.attrs["episode_start"]), int(f.attrs["episode_stop"])
        keys = sorted(k for k in f.keys() if k.startswith("episode_"))
        transitions = 0
        for key in keys:
            problems += [f"{key}: {msg}" for msg in _check_episode(f[key])]
            if "action_skill" in f[key]:
                transitions += int(f[key]["action_skill"].shape[0])
            idx = int(f[key].attrs.get("index", -1))
            if not (start <= idx < stop):
                problems.append(f"{key}: episode index {idx} outside the shard's range [{start}, {stop})")
        if transitions != int(f.attrs.get("transitions", -1)):
            problems.append(f"holds {transitions} transitions but its header says {f.attrs.get('transitions')}")
    except (OSError, KeyError, ValueError) as exc:
        problems.append(f"unreadable content ({exc.__class__.__name__}: {exc})")
    finally:
        f.close()
    return problems


def _check_episode(g: h5py.Group) -> list[str]:
    missing = [n for n in ARRAYS + STRINGS if n not in g]
    if missing:
        return [f"missing datasets {missing}"]
    n = g["names"].shape[0]
    t = g["action_skill"].shape[0]
    k = g["points_cam"].shape[2] if g["points_cam"].ndim == 4 else -1
    expect = {
        "points_cam": (t + 1, n, k, 3), "points_world": (t + 1, n, k, 3), "n_visible": (t + 1, n),
        "point_flags": (t + 1, n), "poses": (t + 1, n, 7), "obb": (t + 1, n, 10),
        "boxes": (t + 1, n, 2, 3), "relations": (t + 1, n, n, len(RELATIONS)), "movable": (n,),
        "kinds": (n,), "action_target": (t,), "action_ok": (t,),
    }
    out = []
    for name, shape in expect.items():
        if g[name].shape != shape:
            out.append(f"{name} has shape {g[name].shape}, expected {shape}")
    if out:
        return out
    for name in ("points_cam", "points_world", "poses", "obb", "boxes"):
        if not np.all(np.isfinite(g[name][()])):
            out.append(f"{name} holds non-finite values")
    rel = g["relations"][()]
    if rel.max(initial=0) > 1:
        out.append("relations hold values other than 0/1")
    if np.any(rel[:, np.arange(n), np.arange(n), :]):
        out.append("relations hold a segment related to itself")
    tgt = g["action_target"][()]
    if np.any((tgt < 0) | (tgt >= n)):
        out.append("action_target indexes a segment that does not exist")
    elif not np.all(g["movable"][()][tgt]):
        out.append("an action targets an immovable segment")
    return out
