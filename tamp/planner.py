"""Planning from a problem file: perceive, encode, search, and (optionally) execute and judge.

    problem.pddl ──> goal literals ─┐
    scene.yaml ──> World ──> camera ──> Perceived ──> E(points) = Z_0
                                    └──> SubgoalSearch(Z_0, goal) ──> plan
    plan ──> skills' executors in pybullet ──> ground-truth relations ──> success
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tamp.models.common import LatentModel
from tamp.observation import Perceived
from tamp.predicates import GroundAtom
from tamp.predicates.grounding import MOVABLE, Grounding
from tamp.problem import FIXTURE_TYPE, Problem, ProblemError
from tamp.relations import RELATIONS
from tamp.search.cem import CEMConfig, operators
from tamp.search.graph import SearchConfig, SearchResult, SubgoalSearch

log = logging.getLogger(__name__)


@dataclass
class PlanConfig:
    seed: int = 0
    timeout: float = 60.0
    max_depth: int = 3
    threshold: float = 0.5
    prune: bool = True  # drop segments the movable head calls immobile
    cem: CEMConfig = field(default_factory=CEMConfig)


@dataclass
class PlanOutcome:
    problem: Problem
    perceived: Perceived
    result: SearchResult
    goal: list[GroundAtom]
    candidates: list[str]  # segments the search may act on
    pruned: list[str]  # segments dropped as predicted immobile
    planning_time_s: float
    execution: dict[str, Any] | None = None

    @property
    def status(self) -> str:
        return "solved" if self.result.solved else "no_plan"

    def to_json(self) -> dict[str, Any]:
        goal = [a.pddl_str() for a in self.goal]
        out: dict[str, Any] = {
            "problem": str(self.problem.path),
            "status": self.status,
            "search_status": self.result.status,
            "goal": goal,
            "p_goal_initial": dict(zip(goal, map(float, self.result.initial_probs))),
            "plan": [
                {"skill": s.skill, "object": self.perceived.names[s.target], "params": _params(s.skill, s.theta),
                 "p_goal": dict(zip(goal, map(float, s.probs)))}
                for s in self.result.steps
            ],
            "planning_time_s": self.planning_time_s,
            "cem_calls": self.result.cem_calls,
            "candidates": self.candidates,
            "pruned": self.pruned,
        }
        if self.execution is not None:
            out.update(self.execution)
        return out


def _params(skill: str, theta: np.ndarray) -> dict[str, float]:
    from tamp.skills.registry import get_skill

    return {q.name: float(v) for q, v in zip(get_skill(skill).params, theta)}


def check_problem_against_scene(problem: Problem, names: list[str], movable: list[bool] | None = None) -> None:
    """Problem objects must be scene segments, with a type that fits the scene's movable flags."""
    p = problem.path
    index = {n: i for i, n in enumerate(names)}
    for obj, typ in problem.objects.items():
        if obj not in index:
            raise ProblemError(f"{p}: object {obj!r} is not a segment of the scene (segments: {', '.join(names)})")
        if movable is not None:
            if problem.domain.is_a(typ, "movable") and not movable[index[obj]]:
                raise ProblemError(f"{p}: object {obj!r} is declared movable but is a fixture in the scene")
            if problem.domain.is_a(typ, FIXTURE_TYPE) and movable[index[obj]]:
                raise ProblemError(f"{p}: object {obj!r} is declared a fixture but is movable in the scene")


class Planner:
    """The learned model plus the skills: plans goal conjunctions on perceived scenes."""

    def __init__(self, model: LatentModel, skills: dict[str, Any] | None = None) -> None:
        from tamp.skills.registry import get_skill

        self.model = model
        self.skills = skills if skills is not None else {s: get_skill(s) for s in model.config.skills}

    @torch.no_grad()
    def encode(self, perceived: Perceived):
        pts = torch.from_numpy(perceived.network_points())[None]  # (1, N, K, 3)
        n = len(perceived.names)
        if n > self.model.config.max_segments:
            raise ValueError(f"scene has {n} segments; the model handles at most {self.model.config.max_segments}")
        mask = torch.ones(1, n, dtype=torch.bool)
        ids = torch.arange(n)[None]  # test-time IDs 0..N-1
        return self.model.encode(pts, mask, ids)

    def plan(self, problem: Problem, perceived: Perceived, config: PlanConfig = PlanConfig()) -> PlanOutcome:
        t0 = time.perf_counter()
        torch.manual_seed(config.seed)
        names = perceived.names
        check_problem_against_scene(problem, names)
        grounding = Grounding(self.model, names)
        goal = problem.atoms
        for lit in problem.goal:
            if lit.atom.predicate not in (*RELATIONS, MOVABLE):
                raise ProblemError(f"{problem.path}:{lit.line}: predicate {lit.atom.predicate!r} is not in the model's vocabulary")
        latent = self.encode(perceived)
        compiled = grounding.compile(goal)
        p0 = grounding.probabilities(latent, compiled)[0].numpy()
        # literals no skill can change: only fixtures involved (or the movable flag itself)
        for lit, p in zip(problem.goal, p0):
            a = lit.atom
            fixed = a.predicate == MOVABLE or all(problem.domain.is_a(problem.objects.get(x, "segment"), FIXTURE_TYPE) for x in a.args)
            if fixed and p <= config.threshold:
                raise ProblemError(f"{problem.path}:{lit.line}: goal literal {a} does not hold and needs an immobile segment to move")
        ops = operators(self.model, {a: self.skills[a] for a in problem.domain.actions if a in self.skills})
        missing = [a for a in problem.domain.actions if a not in self.skills]
        if missing:
            raise ProblemError(f"{problem.domain.path}: action(s) {missing} have no skill loaded in the planner")
        pm = grounding.movable_probability(latent)
        pairs, cands, pruned = [], [], []
        for i, n in enumerate(names):
            typ = problem.objects.get(n, "segment")
            if problem.domain.is_a(typ, FIXTURE_TYPE):
                continue
            if config.prune and pm is not None and float(pm[i]) <= 0.5:
                pruned.append(n)
                continue
            admissible = [op for a, op in ops.items() if typ == "segment" or problem.domain.is_a(typ, problem.domain.actions[a].param_type)]
            if admissible:
                cands.append(n)
            pairs += [(op, i) for op in admissible]
        search = SubgoalSearch(
            self.model, grounding, pairs, perceived.frame(),
            SearchConfig(max_depth=config.max_depth, threshold=config.threshold, timeout=config.timeout, cem=config.cem),
            seed=config.seed,
        )
        geometry = perceived.geometry()
        if pm is not None:
            geometry.movable = (pm > 0.5).numpy()
        result = search.plan(latent, goal, geometry)
        return PlanOutcome(problem, perceived, result, goal, cands, pruned, time.perf_counter() - t0)


def true_literals(world, goal: list[GroundAtom]) -> dict[str, bool]:
    """Ground truth of each goal literal in the simulator's current state."""
    rel = world.relations()
    idx = {n: i for i, n in enumerate(world.names)}
    out = {}
    for a in goal:
        if a.predicate == MOVABLE:
            v = bool(world.movable[idx[a.args[0]]])
        else:
            v = bool(rel[idx[a.args[0]], idx[a.args[1]], RELATIONS.index(a.predicate)])
        out[a.pddl_str()] = v != a.negated
    return out


def execute_plan(world, outcome: PlanOutcome, skills: dict[str, Any]) -> dict[str, Any]:
    """Run the plan with the skills' fast executors; judge the goal by ground truth."""
    executed = 0
    failures = []
    for s in outcome.result.steps:
        res = skills[s.skill].execute(world, s.target, s.theta)
        world.settle()
        executed += 1
        if not res.ok:
            failures.append({"step": executed, "skill": s.skill, "reason": res.reason})
            break
    truth = true_literals(world, outcome.goal)
    return {
        "success": bool(outcome.result.solved and not failures and all(truth.values())),
        "true_relations": truth,
        "executed_steps": executed,
        "execution_failures": failures,
    }


def scene_for(problem: Problem, override: str | Path | None):
    from tamp.scenefile import load_scene

    path = Path(override) if override is not None else problem.scene
    if path is None:
        raise ProblemError(f"{problem.path}: names no scene (add '; @scene FILE' or pass --scene FILE)")
    return load_scene(path)
