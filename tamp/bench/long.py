"""``tamp bench planning --sections long``: long plans and large goals, on the task families (``tamp.families``).

Per family and size, seeded instances (test seeds) are written as problems,
planned from their scene files with the shipped checkpoint of the domain and
carried out, judged by ground truth: with the cost-bounded search (the
default) and with the exhaustive one (``--search exhaustive``, its depth
limit the instance's plan length), with the fast executors open loop, the
cost search also with the fast executors in closed loop (each step observed,
verified and replanned), and (``arm``) with the Franka Panda in closed loop.
The rows give success, the median planning time and the mean plan length
against the family's minimal plan length; arranged scenes (``arrange``) give
the goal sizes of up to 20 literals. Finished trials are kept and reused
(``TrialStore``).
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from tamp.bench.common import say
from tamp.bench.report import md_table, pct

# (family, domain, objects, arrange's random steps) per mode
CASES = {
    "quick": [("tower", "table", 3, 0), ("sort", "shelf", 2, 0), ("arrange", "table", 4, 2)],
    "full": [("tower", "table", k, 0) for k in (2, 3, 4, 5, 6)] + [("lineup", "table", k, 0) for k in (2, 3, 4, 5)]
            + [("sort", "shelf", k, 0) for k in (1, 2, 3, 4, 5)] + [("swap", "shelf", k, 0) for k in (2, 3, 4, 5, 6, 7, 8)]
            + [("reverse", "table", k, 0) for k in (2, 3, 4, 5, 6, 7, 8)]
            + [("arrange", d, 4, k) for d in ("table", "shelf") for k in (2, 4, 6, 8)],
}
TRIALS = {"quick": 1, "full": 20}
BUDGET = 200  # CEM calls per plan (about a minute alone on 2 cores at 5 steps): the same trials on a busy machine
TIMEOUT = 600.0  # s: the wall-clock limit beside the budget, a safety net only
# planner settings a run may change from the defaults, each keyed into its trials (and their file names by the tag)
# (max_replans: the closed loop's searches after a step that did not hold, ``tamp plan --max-replans``)
PLAN_SETTINGS = {"unmet_floor": "f", "threshold": "t", "confident": "c", "narrow": "n", "max_replans": "r",
                 "clearing": "k", "frame": "F", "preconditions": "P"}  # narrow: CEMConfig's; the switches: 0 for the ablations
SWITCHES = ("clearing", "frame", "preconditions")  # settings that are on or off
ARM_CASES = {"quick": [], "full": [("sort", "shelf", k, 0) for k in (4, 5)] + [("swap", "shelf", 4, 0), ("tower", "table", 4, 0)]
             + [("arrange", "table", 4, k) for k in (4, 6)]}


def family_trial(inst, folder: Path, search: str, seed: int, robot: bool = False, samples: int = 200, timeout: float = TIMEOUT,
                 weight: float | None = None, closed_loop: bool = False, budget: int | None = BUDGET,
                 settings: dict[str, float] | None = None, checkpoint: str | None = None) -> dict[str, Any]:
    """Write the instance, plan it from its scene file and carry the plan out (the fast executors open loop, or
    ``closed_loop``, or the Panda with ``robot``, closed loop); the trial's record. ``settings``: planner settings
    other than the defaults (``PLAN_SETTINGS``: ``PlanConfig`` fields); ``checkpoint``: other weights than the
    domain's default."""
    from tamp.pddl.reader import shipped_domain_file
    from tamp.families import write
    from tamp.planner import PlanConfig
    from tamp.search.cem import CEMConfig
    from tamp.session import PlanningSession

    unknown = sorted(set(settings or {}) - set(PLAN_SETTINGS))
    if unknown:
        raise ValueError(f"planner setting {unknown[0]!r} is not one of {', '.join(PLAN_SETTINGS)}")
    write([inst], folder, shipped_domain_file(inst.domain))
    depth = 8 if search == "cost" else max(1, inst.min_steps)
    cfg = PlanConfig(seed=seed, timeout=timeout, max_depth=depth, search=search, cem=CEMConfig(samples=samples),
                     max_expansions=budget)
    if weight is not None:
        cfg.weight = weight
    settings = dict(settings or {})
    loop = {"max_replans": int(settings.pop("max_replans"))} if "max_replans" in settings else {}  # else the session's default
    for name, value in settings.items():
        setattr(cfg.cem if name == "narrow" else cfg, name, bool(value) if name in SWITCHES else value)
    with PlanningSession.open(folder / "problems" / f"{inst.name}.pddl", checkpoint=checkpoint, robot=robot,
                              reach=robot, seed=seed) as session:
        t0 = time.perf_counter()
        out = session.plan(cfg)
        res = out.to_json()
        if out.result.solved:
            res.update(session.execute(out, cfg, closed_loop=closed_loop, **loop))
        elapsed = time.perf_counter() - t0
    return {"instance": inst.name, "family": inst.family, "objects": inst.objects, "min_steps": inst.min_steps,
            "exact": inst.exact, "literals": len(inst.goal), "search": search, "robot": robot,
            "closed_loop": robot or closed_loop, "replans": res.get("replans", 0), "status": res["status"],
            "success": bool(res.get("success", False)), "plan_length": len(res["plan"]), "planning_time_s": res["planning_time_s"],
            "cem_calls": res["cem_calls"], "plan_and_execute_s": round(elapsed, 2),  # the closed loop's replans included
            "false_after": sorted(g for g, ok in res.get("true_relations", {}).items() if not ok),  # by ground truth, for diagnosis
            "first_mispredicted": res.get("first_mispredicted")}  # open loop: the first step after which a belief did not hold


def _row(rs: list[dict[str, Any]]) -> dict[str, Any]:
    return {"trials": len(rs), "success": float(np.mean([r["success"] for r in rs])) if rs else float("nan"),
            "median_time_s": float(statistics.median([r["planning_time_s"] for r in rs])) if rs else float("nan"),
            "mean_length": float(np.mean([r["plan_length"] for r in rs])) if rs else float("nan"),
            "median_cem_calls": float(statistics.median([r["cem_calls"] for r in rs])) if rs else float("nan")}


class TrialStore:
    """Finished trials kept as one JSON file each under ``folder``, so an interrupted run continues where it stopped.

    A trial is reused when everything that decides it is the same: the instance, the search and its settings, the
    executor, the weights of the domain's checkpoint and the shipped domain file (their SHA-256). The code version that ran it is
    recorded with it and reported (``versions``), not compared: a run assembled over several sessions says which
    code versions made it. ``folder=None`` keeps nothing. ``checkpoints`` ({"shelf": PATH}) plans a domain with
    another checkpoint than its shipped ``erdt-DOMAIN`` (a candidate, measured before it is shipped).
    """

    def __init__(self, folder: Path | None, checkpoints: dict[str, str] | None = None) -> None:
        self.folder = folder
        self.checkpoints = dict(checkpoints or {})
        self.reused = 0
        self.versions: dict[str, int] = {}
        self._weights: dict[str, str] = {}
        self._domain_files: dict[str, str] = {}

    def checkpoint(self, domain: str) -> str:
        return self.checkpoints.get(domain, f"erdt-{domain}")

    def weights(self, domain: str) -> str:
        if domain not in self._weights:
            import hashlib

            from tamp.training.checkpoint import resolve_checkpoint

            data = (resolve_checkpoint(self.checkpoint(domain)) / "model.safetensors").read_bytes()
            self._weights[domain] = hashlib.sha256(data).hexdigest()[:16]
        return self._weights[domain]

    def domain_file(self, domain: str) -> str:
        """The SHA-256 of the shipped domain file (its actions' preconditions decide trials too)."""
        if domain not in self._domain_files:
            import hashlib

            from tamp.pddl.reader import shipped_domain_file

            self._domain_files[domain] = hashlib.sha256(shipped_domain_file(domain).read_bytes()).hexdigest()[:16]
        return self._domain_files[domain]

    def run(self, key: dict[str, Any], trial) -> dict[str, Any]:
        """The stored record of ``key``, or ``trial()``'s, stored (written whole or not at all)."""
        from tamp.version import code_version

        key = {**key, "weights": self.weights(key["domain"]), "domain_file": self.domain_file(key["domain"])}
        path = None
        if self.folder is not None:
            name = "-".join(str(key[k]) for k in ("instance", "search", "samples", "weight", "timeout", "weights"))
            name += f"-b{key['budget']}" if "budget" in key else ""
            name += "".join(f"-{tag}{key[k]}" for k, tag in PLAN_SETTINGS.items() if k in key)
            loop = "-arm" if key["robot"] else "-closed" if key.get("closed_loop") else ""
            path = self.folder / f"{name}{loop}.json"
            if path.exists():
                try:
                    stored = json.loads(path.read_text())
                except (OSError, ValueError):
                    stored = {}
                if stored.get("key") == key:
                    self.reused += 1
                    self.versions[stored["code_version"]] = self.versions.get(stored["code_version"], 0) + 1
                    return stored["record"]
        record = trial()
        version = code_version()
        self.versions[version] = self.versions.get(version, 0) + 1
        if path is not None:
            from tamp.io import atomic_write_json

            self.folder.mkdir(parents=True, exist_ok=True)
            atomic_write_json(path, {"key": key, "code_version": version, "record": record})
        return record


def run_cases(cases, n: int, seed: int, searches: tuple[str, ...], robot: bool, samples: int, weight: float | None = None,
              store: TrialStore | None = None, timeout: float = TIMEOUT, closed_loop: bool = False,
              budget: int | None = BUDGET, settings: dict[str, float] | None = None) -> list[dict[str, Any]]:
    from tamp.families import make
    from tamp.search.graph import WEIGHT

    store = store or TrialStore(None)
    rows = []
    with tempfile.TemporaryDirectory(prefix="tamp-long-") as tmp:
        for family, domain, objects, steps in cases:
            insts = [make(family, domain, objects, seed + k, steps=steps or 3) for k in range(n)]
            for search in searches:
                rs = [store.run({"instance": i.name, "family": family, "domain": domain, "objects": objects, "steps": steps,
                                 "seed": seed + k, "search": search, "robot": robot, "samples": samples, "weight": weight or WEIGHT,
                                 "timeout": timeout, **({"closed_loop": True} if closed_loop and not robot else {}),
                                 **({"budget": budget} if budget is not None else {}),
                                 **(settings or {})},
                                lambda i=i, k=k, search=search: family_trial(i, Path(tmp) / f"{i.name}-{search}", search, seed + k, robot=robot,
                                                              samples=samples, timeout=timeout, weight=weight,
                                                              closed_loop=closed_loop, budget=budget, settings=settings,
                                                              checkpoint=store.checkpoints.get(domain)))
                      for k, i in enumerate(insts)]
                row = {"family": family, "domain": domain, "objects": objects, "min_steps": insts[0].min_steps,
                       "exact": insts[0].exact, "literals": float(np.mean([len(i.goal) for i in insts])), "search": search,
                       "robot": robot, "closed_loop": robot or closed_loop, **_row(rs), "per_trial": rs}
                rows.append(row)
                how = ", arm" if robot else ", closed loop" if closed_loop else ""
                say(f"planning long: {family} {objects} ({domain}{how}) {search}: {pct(row['success'])} of "
                    f"{row['trials']}, median {row['median_time_s']:.2f} s")
    return rows


def section(b, ax) -> None:
    """The long-horizon section of the planning benchmark (the module docstring)."""
    mode = "quick" if b.args.quick else "full"
    store = TrialStore(Path(b.args.out) / "long-trials")
    rows = run_cases(CASES[mode], TRIALS[mode], b.args.seed, ("cost", "exhaustive"), False, b.base["samples"], store=store)
    rows += run_cases(CASES[mode], TRIALS[mode], b.args.seed, ("cost",), False, b.base["samples"], store=store, closed_loop=True)
    rows += run_cases(ARM_CASES[mode], TRIALS[mode], b.args.seed, ("cost",), True, b.base["samples"], store=store)
    b.results["long"] = rows
    b.results["long_trials"] = {"reused": store.reused, "code_versions": store.versions}
    b.rep.add("Long plans and large goals (task families, `tamp problems`)", md_table(
        ["family", "domain", "objects", "plan length", "goal literals", "search", "executor", "trials", "success",
         "median planning s", "median CEM calls", "mean plan length"],
        [[r["family"], r["domain"], r["objects"], r["min_steps"] if r["exact"] else f"<= {r['min_steps']}", f"{r['literals']:.0f}",
          r["search"], "Panda, closed loop" if r["robot"] else "fast, closed loop" if r["closed_loop"] else "fast", r["trials"], pct(r["success"]), r["median_time_s"], r["median_cem_calls"],
          r["mean_length"]] for r in rows])
        + "\n\nPlan length: the family's minimal number of steps (arrange: the random steps that made the goal, an upper "
          "bound). Success: the goal holds by ground truth after execution. The exhaustive search's depth limit is the "
          f"instance's plan length; the cost search's is 8. Each plan has a budget of {BUDGET} CEM calls (the closed "
          f"loop: each of its searches), so the trials are the same on a busy machine, and a wall-clock limit of "
          f"{TIMEOUT:.0f} s. Finished trials are kept in `long-trials/` of the output "
          "folder and reused by a rerun with the same weights and settings; this report's trials came from code "
          + ", ".join(f"{v} ({n})" for v, n in sorted(store.versions.items())) + ".")
    for search, style in (("cost", "o-"), ("exhaustive", "s--")):
        rr = sorted((r for r in rows if r["search"] == search and not r["closed_loop"]), key=lambda r: r["min_steps"])
        by = {}
        for r in rr:
            by.setdefault(r["min_steps"], []).append(r["median_time_s"])
        ax.plot(list(by), [float(np.median(v)) for v in by.values()], style, label=search)
    ax.set_yscale("log")
    ax.set(xlabel="minimal plan length (steps)", ylabel="median planning s (log)", title="planning time vs plan length")
    ax.legend(fontsize=8)
