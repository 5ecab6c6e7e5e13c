"""Reading a dataset folder: its manifest, its shards, summary counts and integrity checks."""

from __future__ import annotations

import hashlib
from collections import Counter
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from tamp.data.episode import EpisodeRecord
from tamp.data.generate import MANIFEST, DatasetError, load_manifest
from tamp.data.shards import check_shard, iter_shard
from tamp.perception.pointcloud import FLAG_NAMES
from tamp.relations import RELATIONS


def iter_episodes(root: str | Path) -> Iterator[EpisodeRecord]:
    """Every episode of a dataset, shard by shard, in episode order.

    A listed shard that is missing, not HDF5, empty, or holds non-finite
    points raises ``DatasetError`` naming it (``tamp data check`` says more).
    """
    root = Path(root)
    manifest = load_manifest(root)
    shards = manifest.get("shards", [])
    if not isinstance(shards, list):
        raise DatasetError(f"{root / MANIFEST}: 'shards' must be a list")
    for entry in shards:
        yield from _checked_shard(root, entry)


def _checked_shard(root: Path, entry: Any) -> Iterator[EpisodeRecord]:
    from tamp.inputs import MAX_OBSERVATION_BYTES, InputError, regular_file

    if not isinstance(entry, dict) or not isinstance(entry.get("file"), str) or "/" in entry["file"] or ".." in entry["file"]:
        raise DatasetError(f"{root / MANIFEST}: bad shard entry {str(entry)[:60]}")
    path = root / entry["file"]
    try:
        regular_file(path, "dataset shard", MAX_OBSERVATION_BYTES)
    except InputError as exc:
        raise DatasetError(f"{exc} (listed in {root / MANIFEST}; run tamp data check {root})") from None
    n = 0
    try:
        for ep in iter_shard(path):
            if not np.all(np.isfinite(ep.points_world)):
                raise DatasetError(f"{path}: episode {ep.index} holds NaN or infinite points; regenerate the shard")
            n += 1
            yield ep
    except (OSError, KeyError, ValueError, TypeError) as exc:
        if isinstance(exc, DatasetError):
            raise
        first = str(exc).splitlines()[0][:100] if str(exc) else ""
        raise DatasetError(f"{path}: unreadable shard ({type(exc).__name__}: {first}); run tamp data check {root}") from None
    if n == 0 and int(entry.get("episodes", 1) or 0) != 0:
        raise DatasetError(f"{path}: shard holds no episodes; run tamp data check {root}")


def dataset_info(root: str | Path) -> dict[str, Any]:
    """Counts over a dataset: transitions, relation classes, skills, objects, point flags.

    ``relations[name]`` counts ordered pairs (i != j) over every observation.
    ``objects`` counts transitions by the number of movable objects in the scene.
    ``changed[name]`` counts transitions in which the relation flips for some pair.
    """
    root = Path(root)
    manifest = load_manifest(root)
    rel_true = np.zeros(len(RELATIONS), dtype=np.int64)
    rel_total = 0
    changed = np.zeros(len(RELATIONS), dtype=np.int64)
    any_change = 0
    skills: Counter = Counter()
    objects: Counter = Counter()
    segments: Counter = Counter()
    flags: Counter = Counter()
    movable: Counter = Counter()
    episodes = transitions = 0
    for ep in iter_episodes(root):
        episodes += 1
        transitions += ep.n_steps
        n = len(ep.names)
        off = ~np.eye(n, dtype=bool)
        rel = ep.relations.astype(bool)[:, off, :]  # (T+1, N*(N-1), R)
        rel_true += rel.sum(axis=(0, 1))
        flips = rel[1:] != rel[:-1]  # (T, pairs, R)
        changed += flips.any(axis=1).sum(axis=0)
        any_change += int(flips.any(axis=(1, 2)).sum())
        rel_total += rel.shape[0] * rel.shape[1]
        skills.update(ep.action_skill)
        objects[int(ep.movable.sum())] += ep.n_steps
        segments[n] += ep.n_steps
        for code, name in FLAG_NAMES.items():
            flags[name] += int((ep.point_flags == code).sum())
        movable["true"] += int(ep.movable.sum())
        movable["false"] += int((~ep.movable).sum())
    return {
        "path": str(root),
        "domain": manifest.get("domain"),
        "complete": bool(manifest.get("complete")),
        "episodes": episodes,
        "transitions": transitions,
        "relations": {
            name: {"true": int(rel_true[k]), "false": int(rel_total - rel_true[k])}
            for k, name in enumerate(RELATIONS)
        },
        "changed": {name: int(changed[k]) for k, name in enumerate(RELATIONS)},
        "transitions_with_change": any_change,
        "skills": dict(sorted(skills.items())),
        "objects": {str(k): v for k, v in sorted(objects.items())},
        "segments": {str(k): v for k, v in sorted(segments.items())},
        "movable": dict(movable),
        "point_flags": dict(flags),
        "rejected_attempts": manifest.get("totals", {}).get("rejected_attempts", {}),
        "seed": manifest.get("seed"),
        "code_version": manifest.get("code_version"),
    }


def check_dataset(root: str | Path) -> tuple[list[str], int]:
    """(problems, shards checked). Each problem names its file."""
    root = Path(root)
    try:
        manifest = load_manifest(root)
    except DatasetError as exc:
        return [str(exc)], 0
    problems: list[str] = []
    listed = {e["file"] for e in manifest.get("shards", [])}
    for entry in manifest.get("shards", []):
        path = root / entry["file"]
        if not path.exists():
            problems.append(f"{path}: listed in {MANIFEST} but missing")
            continue
        data = path.read_bytes()
        if len(data) != entry.get("bytes") or hashlib.sha256(data).hexdigest() != entry.get("sha256"):
            problems.append(f"{path}: size or sha256 differs from {MANIFEST} (truncated or modified)")
        problems += [f"{path}: {msg}" for msg in check_shard(path)]
    for path in sorted(root.glob("shard_*.h5")):
        if path.name not in listed:
            problems.append(f"{path}: not listed in {MANIFEST} (left over from another run?)")
    if not manifest.get("complete"):
        totals = manifest.get("totals", {})
        problems.append(
            f"{root / MANIFEST}: dataset incomplete ({totals.get('shards_done', 0)} of "
            f"{totals.get('shards_planned', '?')} shards); run tamp generate again with --resume"
        )
    return problems, len(listed)
