"""Resumable, parallel dataset generation into HDF5 shards with a JSON manifest.

Shard ``i`` holds episodes ``[i * shard_size, (i + 1) * shard_size)``. A worker
(a local process, or a Ray task) builds a whole shard in memory and returns its
bytes; the driver writes them under a temporary name and renames, so a killed
run leaves only complete shards. ``resume=True`` keeps every sound shard and
regenerates the rest; since an episode depends only on (seed, index, config),
a resumed dataset equals an uninterrupted one.
"""

from __future__ import annotations

import hashlib
import logging
import multiprocessing as mp
import signal
import time
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from tamp.data.episode import GenerationConfig, run_episode
from tamp.data.shards import check_shard, shard_attrs, shard_bytes, shard_name
from tamp.io import atomic_write_bytes, atomic_write_json
from tamp.relations import RELATIONS
from tamp.skills.registry import get_skill
from tamp.version import code_version

log = logging.getLogger(__name__)

MANIFEST = "manifest.json"
DATASET_FORMAT = "latent-tamp-dataset"
DATASET_FORMAT_VERSION = 1
SEEDING = "episode e, attempt a draws from numpy default_rng(SeedSequence(seed, spawn_key=(e, a)))"

ProgressFn = Callable[[int, int], None]  # (episodes finished, transitions finished) increments


class DatasetError(Exception):
    """A user-facing problem with a dataset folder or a generation request."""


@dataclass(frozen=True)
class ShardJob:
    index: int
    start: int
    stop: int


def plan_shards(episodes: int, shard_size: int) -> list[ShardJob]:
    return [
        ShardJob(i, s, min(s + shard_size, episodes))
        for i, s in enumerate(range(0, episodes, shard_size))
    ]


def build_shard(cfg_dict: dict[str, Any], seed: int, job: ShardJob, version: str, queue: Any = None) -> tuple[bytes, dict[str, Any]]:
    """Generate the episodes of one shard; returns (shard bytes, stats)."""
    cfg = GenerationConfig.from_dict(cfg_dict)
    records = []
    rejected: Counter = Counter()
    failed = []
    for e in range(job.start, job.stop):
        res = run_episode(cfg, seed, e)
        rejected.update(res.rejected)
        if res.record is None:
            failed.append(e)
        else:
            records.append(res.record)
        if queue is not None:
            queue.put((1, res.record.n_steps if res.record else 0))
    transitions = sum(r.n_steps for r in records)
    attrs = {
        "domain": cfg.domain, "shard_index": job.index, "episode_start": job.start,
        "episode_stop": job.stop, "seed": seed, "transitions": transitions,
        "episodes": len(records), "failed_episodes": failed, "rejected": dict(rejected),
        "config": cfg_dict, "code_version": version,
    }
    data = shard_bytes(records, attrs)
    return data, {
        "episodes": len(records), "transitions": transitions, "rejected": dict(rejected),
        "failed_episodes": failed,
    }


def _worker_init() -> None:
    # Die with the driver: a SIGKILLed run must not leave workers behind.
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _manifest_base(cfg: GenerationConfig, episodes: int, seed: int, shard_size: int) -> dict[str, Any]:
    return {
        "format": DATASET_FORMAT,
        "format_version": DATASET_FORMAT_VERSION,
        "code_version": code_version(),
        "domain": cfg.domain,
        "episodes": episodes,
        "seed": seed,
        "shard_size": shard_size,
        "seeding": SEEDING,
        "config": cfg.to_dict(),
        "relations": list(RELATIONS),
        "skills": {s: get_skill(s).describe() for s in cfg.skills},
    }


def load_manifest(out: Path) -> dict[str, Any]:
    from tamp.inputs import InputError, read_json_object

    path = out / MANIFEST
    if not out.is_dir():
        raise DatasetError(f"{out}: no such dataset folder (no {MANIFEST})")
    try:
        m = read_json_object(path, "dataset manifest", missing=f"{out}: no {MANIFEST}; not a latent-tamp dataset folder")
    except InputError as exc:
        raise DatasetError(str(exc)) from None
    if m.get("format") != DATASET_FORMAT:
        raise DatasetError(f"{path}: format {str(m.get('format'))[:40]!r} is not {DATASET_FORMAT!r}")
    return m


def _compare(old: dict[str, Any], new: dict[str, Any], path: Path) -> None:
    for key in ("domain", "episodes", "seed", "shard_size", "config"):
        if old.get(key) != new.get(key):
            if key == "config":
                diff = sorted(k for k in set(old["config"]) | set(new["config"]) if old["config"].get(k) != new["config"].get(k))
                detail = ", ".join(f"{k}: {old['config'].get(k)!r} -> {new['config'].get(k)!r}" for k in diff)
            else:
                detail = f"{old.get(key)!r} -> {new.get(key)!r}"
            raise DatasetError(f"{path}: --resume with different settings ({key}: {detail}); use the original flags or a new --out")


def generate(
    cfg: GenerationConfig,
    out: str | Path,
    episodes: int,
    seed: int,
    workers: int = 1,
    shard_size: int = 10,
    resume: bool = False,
    ray_address: str | None = None,
    progress: ProgressFn | None = None,
) -> dict[str, Any]:
    """Generate (or resume) a dataset in ``out``; returns the final manifest."""
    cfg.validate()
    _check_counts(episodes=episodes, workers=workers, shard_size=shard_size)
    if seed < 0:
        raise DatasetError(f"--seed {seed}: must be non-negative")
    out = Path(out)
    base = _manifest_base(cfg, episodes, seed, shard_size)
    created = _prepare_folder(out, base, resume)
    jobs = plan_shards(episodes, shard_size)
    done = _shards_done(out, jobs, seed)
    if progress is not None and done:
        progress(sum(d["episodes"] + len(d["failed_episodes"]) for d in done.values()), sum(d["transitions"] for d in done.values()))
    manifest = dict(base, created_utc=created)
    _write_manifest(out, manifest, len(jobs), done)
    pending = [j for j in jobs if j.index not in done]
    if not pending:
        return manifest

    def finish(job: ShardJob, data: bytes, stats: dict[str, Any]) -> None:
        atomic_write_bytes(out / shard_name(job.index), data)
        done[job.index] = _entry(job, data, stats)
        _write_manifest(out, manifest, len(jobs), done)

    cfg_dict, version = cfg.to_dict(), code_version()
    if ray_address is not None:
        _run_ray(pending, cfg_dict, seed, version, workers, ray_address, finish, progress)
    elif workers == 1:
        for job in pending:
            data, stats = build_shard(cfg_dict, seed, job, version, _CallbackQueue(progress))
            finish(job, data, stats)
    else:
        _run_pool(pending, cfg_dict, seed, version, workers, finish, progress)
    return manifest


def _check_counts(**counts: int) -> None:
    for name, value in counts.items():
        if value < 1:
            raise DatasetError(f"--{name.replace('_', '-')} {value}: need at least 1")


def _prepare_folder(out: Path, base: dict[str, Any], resume: bool) -> str:
    """Check that ``out`` is new or (with ``resume``) holds this same dataset; remove this generator's half-written files.

    Returns the dataset's creation time.
    """
    created = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    if (out / MANIFEST).exists():
        if not resume:
            raise DatasetError(f"{out} already holds a dataset ({MANIFEST}); pass --resume to continue it or choose another --out")
        old = load_manifest(out)
        _compare(old, base, out / MANIFEST)
        created = old.get("created_utc", created)
    elif out.exists() and any(not p.name.lstrip(".").startswith("shard_") for p in out.iterdir()):
        raise DatasetError(f"{out} exists, holds no dataset and is not empty; choose another --out")
    elif out.exists() and any(out.iterdir()) and not resume:
        raise DatasetError(f"{out} holds shards but no {MANIFEST}; pass --resume to continue it or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    for pattern in ("shard_*.h5.tmp", ".shard_*.tmp", f".{MANIFEST}.*.tmp"):  # this generator's own half-written files (a killed run)
        for tmp in out.glob(pattern):
            tmp.unlink()
    return created


def _shards_done(out: Path, jobs: list[ShardJob], seed: int) -> dict[int, dict[str, Any]]:
    """Manifest entries of the shards already written whole, with this seed and range; others are deleted."""
    done: dict[int, dict[str, Any]] = {}
    for job in jobs:
        path = out / shard_name(job.index)
        if not path.exists():
            continue
        problems = check_shard(path)
        attrs = shard_attrs(path) if not problems else {}
        if problems or attrs.get("seed") != seed or attrs.get("episode_start") != job.start or attrs.get("episode_stop") != job.stop:
            log.warning("%s: regenerating (%s)", path.name, problems[0] if problems else "different range or seed")
            path.unlink()
            continue
        done[job.index] = _entry(job, path.read_bytes(), {
            "episodes": int(attrs["episodes"]), "transitions": int(attrs["transitions"]),
            "rejected": attrs.get("rejected", {}), "failed_episodes": list(attrs.get("failed_episodes", [])),
        })
    return done


def _write_manifest(out: Path, manifest: dict[str, Any], planned: int, done: dict[int, dict[str, Any]]) -> None:
    """Update ``manifest`` with the shards done and their totals, and write it atomically."""
    shards = [done[i] for i in sorted(done)]
    rejected: Counter = Counter()
    for s in shards:
        rejected.update(s["rejected"])
    manifest.update(
        updated_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        shards=shards,
        totals={
            "shards_planned": planned, "shards_done": len(shards),
            "episodes": sum(s["episodes"] for s in shards),
            "transitions": sum(s["transitions"] for s in shards),
            "failed_episodes": sorted(e for s in shards for e in s["failed_episodes"]),
            "rejected_attempts": dict(sorted(rejected.items())),
        },
        complete=len(done) == planned,
    )
    atomic_write_json(out / MANIFEST, manifest)


def _entry(job: ShardJob, data: bytes, stats: dict[str, Any]) -> dict[str, Any]:
    return {
        "file": shard_name(job.index), "index": job.index, "episode_range": [job.start, job.stop],
        "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest(), **stats,
    }


class _CallbackQueue:
    """Queue-like adapter so in-process runs report progress like workers do."""

    def __init__(self, fn: ProgressFn | None) -> None:
        self.fn = fn

    def put(self, item: tuple[int, int]) -> None:
        if self.fn is not None:
            self.fn(*item)


def _drain(queue: Any, progress: ProgressFn | None) -> None:
    import queue as q

    while True:
        try:
            item = queue.get_nowait()
        except q.Empty:
            return
        if progress is not None:
            progress(*item)


def _run_pool(pending, cfg_dict, seed, version, workers, finish, progress) -> None:
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager:
        queue = manager.Queue()
        with ProcessPoolExecutor(max_workers=min(workers, len(pending)), mp_context=ctx, initializer=_worker_init) as pool:
            futures = {pool.submit(build_shard, cfg_dict, seed, job, version, queue): job for job in pending}
            try:
                while futures:
                    ready, _ = wait(futures, timeout=0.2, return_when=FIRST_COMPLETED)
                    _drain(queue, progress)
                    for fut in ready:
                        job = futures.pop(fut)
                        data, stats = fut.result()
                        finish(job, data, stats)
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
            _drain(queue, progress)


def _run_ray(pending, cfg_dict, seed, version, workers, address, finish, progress) -> None:
    try:
        import ray
    except ImportError:
        raise DatasetError("--ray needs Ray: pip install 'latent-tamp[cluster]'") from None
    started = False
    if not ray.is_initialized():
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False)
        else:
            ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
        started = True
    try:
        task = ray.remote(num_cpus=1)(build_shard)
        refs = {task.remote(cfg_dict, seed, job, version): job for job in pending}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                job = refs.pop(ref)
                data, stats = ray.get(ref)
                finish(job, data, stats)
                if progress is not None:
                    progress(stats["episodes"] + len(stats["failed_episodes"]), stats["transitions"])
    finally:
        if started:
            ray.shutdown()
