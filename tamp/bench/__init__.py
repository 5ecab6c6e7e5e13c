"""Benchmarks that answer one question each, as ``tamp bench NAME [--quick] [--out DIR]``.

Each writes ``<out>/<name>.md`` (tables with the command and the hardware),
``<out>/<name>.png`` and ``<out>/<name>.json``; ``docs/results.md`` collects
the full-mode results.
"""

from __future__ import annotations

import importlib
from types import ModuleType

BENCHMARKS = {
    "f1": "every model row trained with one recipe: prediction, detection and movable F1 beside the paper",
    "planning": "planning success executed in simulation: by steps, objects, goal size, pruning, reachability, model",
    "generalisation": "shipped models on novel shapes, shelves with 4 and 6 boards, novel viewpoints, more objects",
    "speed": "time ratios: latent vs physics-in-the-loop planner, batched vs one-at-a-time CEM, scaling, throughput",
}


def module(name: str) -> ModuleType:
    if name not in BENCHMARKS:
        raise KeyError(f"unknown benchmark {name!r}; known: {', '.join(BENCHMARKS)}")
    return importlib.import_module(f"tamp.bench.{name}")
