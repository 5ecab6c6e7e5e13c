"""Helpers shared by the benchmarks: datasets made (or resumed) on demand, checkpoints named on the command line."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def ensure_dataset(out: Path, episodes: int, seed: int, workers: int = 2, shard_size: int = 25, **config: Any) -> Path:
    """``out`` as a dataset of ``episodes`` episodes generated with ``seed`` and ``config``; resumed when interrupted.

    A folder that already holds a different dataset is an error (it names what differs).
    """
    from tamp.data.episode import GenerationConfig
    from tamp.data.generate import generate, load_manifest

    cfg = GenerationConfig(**config)
    if (out / "manifest.json").exists():
        m = load_manifest(out)
        if m.get("complete") and m["episodes"] == episodes and m["seed"] == seed and m["config"] == cfg.to_dict():
            return out  # anything else is resumed below, or refused naming what differs
    say(f"generating {out} ({episodes} episodes, {config.get('domain')}, seed {seed})")
    generate(cfg, out, episodes=episodes, seed=seed, workers=workers, shard_size=min(shard_size, max(1, episodes // workers)),
             resume=(out / "manifest.json").exists())
    return out
