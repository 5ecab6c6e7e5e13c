"""Planning from a problem file: perceive, encode, search, and (optionally) execute and judge.

    problem.pddl ──> goal literals ─┐
    scene.yaml ──> World ──> camera ──> Observation ──> E(points) = Z_0
                                    └──> SubgoalSearch(Z_0, goal) ──> plan
    plan ──> tamp.execution (fast executors, or the Panda in closed loop) ──> ground truth ──> success
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from tamp.models.common import LatentModel
from tamp.perception.observation import Geometry, Observation
from tamp.predicates import GroundAtom
from tamp.predicates.grounding import MOVABLE, LiteralScorer
from tamp.predicates.thresholds import MOVABLE_CUTOFF
from tamp.pddl import FIXTURE_TYPE, Problem, ProblemError
from tamp.relations import RELATIONS
from tamp.pddl.formula import atoms
from tamp.search.applicable import applicable, ground_preconditions
from tamp.search.cem import CEMConfig, LatentRollout, operators
from tamp.search.cost import CostSearch
from tamp.search.graph import UNMET_FLOOR, WEIGHT, SearchConfig, SearchResult, SubgoalSearch

log = logging.getLogger(__name__)

SEARCHES = ("cost", "exhaustive")
FALLBACK_DEPTH = 3  # the exhaustive search's depth limit when it backs up the cost search
CONFIDENT = 0.7  # a cost-search plan ending with a goal literal at or below this is searched again with it as the threshold
REFINE_FACTOR, REFINE_MIN = 3, 12  # that search's budget: this many times the first plan's CEM calls, at least REFINE_MIN


@dataclass
class PlanConfig:
    seed: int = 0
    timeout: float = 60.0
    max_depth: int = 8
    threshold: float = 0.5
    hold_threshold: float = 0.8  # a literal no step aimed at (e.g. one believed to hold already) holds only above this
    prune: bool = True  # drop segments the movable head calls immobile
    cem: CEMConfig = field(default_factory=CEMConfig)
    batched: bool = True  # False: CEM rolls candidates out one at a time (the speed benchmark's comparison)
    enabling: bool = True  # with reachability: an unreachable step may first have its obstacle or target moved (search.graph)
    clearing: bool = True  # the cost search may first take an object off one the goal stacks (search.clearing)
    frame: bool = True  # a step changes only the latents of the segments it touches (search.frame); False: the ablation
    preconditions: bool = True  # a pair is tried only where its action's precondition holds (search.applicable); False: ablation
    search: str = "cost"  # "cost": cost-bounded deepening (search.cost); "exhaustive": every subgoal subset per depth (search.graph)
    max_expansions: int | None = None  # a budget of CEM calls (the same plan for a seed on any machine load)
    weight: float = WEIGHT  # the cost search's heuristic weight: f = g + weight * h
    unmet_floor: float = UNMET_FLOOR  # the cost search's CEM: least probability it counts for an unmet literal (0: plain sum)
    confident: float = CONFIDENT  # a plan ending with a goal literal at or below this is refined (_refined); <= threshold: off
    progress: Callable[[dict], None] | None = field(default=None, repr=False, compare=False)  # after each expansion of the cost search

    def __post_init__(self) -> None:
        if self.search not in SEARCHES:
            raise ValueError(f"search {self.search!r}: expected one of {', '.join(SEARCHES)}")


@dataclass
class PlanOutcome:
    problem: Problem
    perceived: Observation
    result: SearchResult
    goal: list[GroundAtom]
    candidates: list[str]  # segments the search may act on
    pruned: list[str]  # segments dropped as predicted immobile
    planning_time_s: float
    execution: dict[str, Any] | None = None
    reach_checked: bool = False
    unreachable: Any = None  # best-scored candidate rejected as unreachable, when the search failed

    @property
    def status(self) -> str:
        if self.result.solved:
            return "solved"
        return "unreachable" if self.unreachable is not None else "no_plan"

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
                 "p_goal": dict(zip(goal, map(float, s.probs))),
                 "reachability": s.reach.to_json() if s.reach is not None else ("not checked" if not self.reach_checked else None),
                 **({"enables": {"skill": s.enables[0], "object": self.perceived.names[s.enables[1]]}} if s.enables else {})}
                for s in self.result.steps
            ],
            "planning_time_s": self.planning_time_s,
            "cem_calls": self.result.cem_calls,
            "candidates": self.candidates,
            "pruned": self.pruned,
            "reachability_checked": self.reach_checked,
        }
        if self.unreachable is not None:
            c = self.unreachable
            out["unreachable"] = {"skill": c.skill, "object": self.perceived.names[c.target], "params": _params(c.skill, c.theta),
                                  **c.reach.to_json()}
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
    def encode(self, perceived: Observation):
        return self.encode_points(perceived.network_points()[None])

    def encode_points(self, pts: np.ndarray):
        """Latent states of B point sets (B, N, K, 3) of one scene, in the network frame."""
        b, n = pts.shape[:2]
        if n > self.model.config.max_segments:
            raise ValueError(f"scene has {n} segments; the model handles at most {self.model.config.max_segments}")
        mask = torch.ones(b, n, dtype=torch.bool)
        ids = torch.arange(n)[None].expand(b, n)  # test-time IDs 0..N-1
        with torch.no_grad():
            return self.model.encode(torch.from_numpy(np.ascontiguousarray(pts, np.float32)), mask, ids)

    def rescore(self, problem: Problem, perceived: Observation, steps: list, frame: bool = True) -> np.ndarray:
        """(len(steps), L) the goal literals' probabilities after each of ``steps`` (search ``Step``s), rolled out from
        ``perceived``, as the search rolls them out (``frame``: ``PlanConfig.frame``): whether the rest of a plan still
        reaches the goal from a new observation."""
        grounding = LiteralScorer(self.model, perceived.names)
        rollout = LatentRollout(self.model, grounding, perceived.frame(), frame=frame)
        ops = operators(self.model, {s.skill: self.skills[s.skill] for s in steps})
        goal = grounding.compile(problem.atoms)
        state, out = self.encode(perceived), []
        geometry = planning_geometry(perceived, grounding.movable_probability(state))
        with torch.no_grad():
            for s in steps:
                theta = np.asarray(s.theta, float)
                nxt, probs = rollout.rollout(state, [(ops[s.skill], s.target)], [theta[None]], goal, geometry=geometry)
                state = rollout.select(nxt, 0)
                geometry = self.skills[s.skill].imagine(geometry, s.target, theta)
                out.append(probs[0].numpy())
        return np.stack(out)

    def plan(self, problem: Problem, perceived: Observation, config: PlanConfig = PlanConfig(), reach=None, simulator=None) -> PlanOutcome:
        """Search a plan; with ``reach`` (a ``tamp.motion.reach.Reachability``) every step is one the arm can carry out.

        ``simulator`` (a ``tamp.search.physics.PhysicsRollout``) swaps the learned
        dynamics for physics in the loop: the same candidates (the model still
        perceives, prunes and proposes) are simulated in pybullet and judged by
        ground truth. It is the speed benchmark's baseline, not a planner to use.
        """
        t0 = time.perf_counter()
        names = perceived.names
        check_problem_against_scene(problem, names)
        grounding = LiteralScorer(self.model, names)
        goal = problem.atoms
        for lit in problem.literals:
            if lit.atom.predicate not in (*RELATIONS, MOVABLE):
                raise ProblemError(f"{problem.path}:{lit.line}: predicate {lit.atom.predicate!r} is not in the model's vocabulary")
        latent = self.encode(perceived)
        compiled = grounding.compile(goal)
        p0 = grounding.probabilities(latent, compiled)[0].numpy()
        _check_fixed_literals(problem, p0, config.threshold)
        ops = operators(self.model, {a: self.skills[a] for a in problem.domain.actions if a in self.skills})
        missing = [a for a in problem.domain.actions if a not in self.skills]
        if missing:
            raise ProblemError(f"{problem.domain.path}: action(s) {missing} have no skill loaded in the planner")
        pm = grounding.movable_probability(latent)
        pairs, cands, pruned = _pairs(problem, names, ops, pm if config.prune else None)
        if config.preconditions:
            ground_preconditions(problem, names, pairs)
            _check_precondition_vocabulary(problem, pairs)
        from tamp.search.cem import ReachConfig

        rc = ReachConfig(reach) if reach is not None else None
        rollout = simulator if simulator is not None else LatentRollout(self.model, grounding, perceived.frame(), batched=config.batched,
                                                                        frame=config.frame)
        if config.preconditions and simulator is None and log.isEnabledFor(logging.INFO):
            _log_inapplicable(rollout, latent, pairs, names)
        geometry = planning_geometry(perceived, pm)
        result = _search(rollout, pairs, config, rc, latent if simulator is None else simulator.capture, goal, geometry)
        out = PlanOutcome(problem, perceived, result, goal, cands, pruned, time.perf_counter() - t0, reach_checked=rc is not None)
        if rc is not None and not result.solved and rc.failures:
            # the model finds steps for the goal, but the arm reaches none of them
            best = max(rc.failures, key=lambda c: c.score)
            if np.all(best.probs > config.threshold):
                out.unreachable = best
        return out


def planning_geometry(perceived: Observation, pm) -> Geometry:
    """The perceived boxes the skills propose from, with the movable head's verdict (``pm``: its probabilities, or None
    for a model without one)."""
    geometry = perceived.geometry()
    if pm is not None:
        geometry.movable = (pm > MOVABLE_CUTOFF).numpy()
    return geometry


def _check_fixed_literals(problem: Problem, p0: np.ndarray, threshold: float) -> None:
    """A goal literal no skill can change (only fixtures involved, or the movable flag) must hold already."""
    for lit, p in zip(problem.literals, p0):
        a = lit.atom
        fixed = a.predicate == MOVABLE or all(problem.domain.is_a(problem.objects.get(x, "segment"), FIXTURE_TYPE) for x in a.args)
        if fixed and p <= threshold:
            raise ProblemError(f"{problem.path}:{lit.line}: goal literal {a} does not hold and needs an immobile segment to move")


def _check_precondition_vocabulary(problem: Problem, pairs: list) -> None:
    """Every atom an action's ground precondition reads must be one the model decodes."""
    for op in {id(op): op for op, _ in pairs}.values():
        for f in (op.applies or {}).values():
            for atom in atoms(f):
                if atom.predicate not in (*RELATIONS, MOVABLE):
                    action = problem.domain.actions[op.skill.name]
                    raise ProblemError(f"{problem.domain.path}:{action.line}: action {action.name!r}: its precondition reads "
                                       f"{atom.predicate!r}, which is not in the model's vocabulary")


def _log_inapplicable(rollout, latent, pairs: list, names: list[str]) -> None:
    """Log (``tamp -v``) the pairs whose action precondition does not hold in the observed state."""
    kept = {(op.skill.name, t) for op, t in applicable(rollout, latent, pairs)}
    dropped: dict[str, list[str]] = {}
    for op, t in pairs:
        if (op.skill.name, t) not in kept:
            dropped.setdefault(op.skill.name, []).append(names[t])
    for skill, objs in dropped.items():
        log.info("precondition of %s does not hold at the start for %s", skill, ", ".join(objs))


def _pairs(problem: Problem, names: list[str], ops: dict, pm) -> tuple[list, list[str], list[str]]:
    """(operator, segment) pairs the search may try, the candidate segments, and those pruned as immobile (``pm``: the
    movable head's probabilities, None when not pruning)."""
    pairs, cands, pruned = [], [], []
    for i, n in enumerate(names):
        typ = problem.objects.get(n, "segment")
        if problem.domain.is_a(typ, FIXTURE_TYPE):
            continue
        if pm is not None and float(pm[i]) <= MOVABLE_CUTOFF:
            pruned.append(n)
            continue
        admissible = [op for a, op in ops.items() if typ == "segment" or problem.domain.is_a(typ, problem.domain.actions[a].param_type)]
        if admissible:
            cands.append(n)
        pairs += [(op, i) for op in admissible]
    return pairs, cands, pruned


def scene_for(problem: Problem, override: str | Path | None):
    from tamp.scenefile import load_scene

    path = Path(override) if override is not None else problem.scene
    if path is None:
        raise ProblemError(f"{problem.path}: names no scene (add '; @scene FILE' or pass --scene FILE)")
    return load_scene(path)



def _search(rollout, pairs, config: PlanConfig, reach_config, root, goal, geometry) -> SearchResult:
    """Run the configured search from ``root`` (a state, or a function making one); a cost-search plan that ends
    doubtful is refined (``_refined``), and the cost search falls back to the exhaustive subgoal search (with enabling
    steps, to ``FALLBACK_DEPTH`` steps) when it ends without a plan."""
    t0 = time.perf_counter()

    def settings(timeout: float, max_depth: int, budget: int | None, threshold: float = config.threshold) -> SearchConfig:
        return SearchConfig(max_depth=max_depth, threshold=threshold, hold_threshold=config.hold_threshold, timeout=timeout,
                            cem=config.cem, reach=reach_config, enable=config.enabling, clear=config.clearing, max_expansions=budget, progress=config.progress,
                            weight=config.weight, unmet_floor=config.unmet_floor)

    state = root() if callable(root) else root
    if config.search == "exhaustive":
        return SubgoalSearch(rollout, pairs, settings(config.timeout, config.max_depth, config.max_expansions), seed=config.seed).plan(
            state, goal, geometry)
    result = CostSearch(rollout, pairs, settings(config.timeout, config.max_depth, config.max_expansions), seed=config.seed).plan(
        state, goal, geometry)
    if result.solved:
        return _refined(result, lambda budget, left: CostSearch(
            rollout, pairs, settings(left, config.max_depth, budget, threshold=config.confident), seed=config.seed).plan(
                root() if callable(root) else root, goal, geometry), config, t0)
    left = config.timeout - (time.perf_counter() - t0)
    budget = None if config.max_expansions is None else config.max_expansions - result.cem_calls
    if result.status != "no_plan" or left <= 0 or (budget is not None and budget <= 0):
        return result
    state = root() if callable(root) else root
    backup = SubgoalSearch(rollout, pairs, settings(left, min(config.max_depth, FALLBACK_DEPTH), budget), seed=config.seed).plan(
        state, goal, geometry)
    backup.cem_calls += result.cem_calls
    backup.time_s = time.perf_counter() - t0
    return backup if backup.solved or len(backup.steps) > len(result.steps) else _merged(result, backup)


def _refined(result: SearchResult, search, config: PlanConfig, t0: float) -> SearchResult:
    """A solved plan that ends with a goal literal at or below ``config.confident``: the cost search once more with that
    as its threshold (``search(budget, seconds left)``), within ``REFINE_FACTOR`` times the CEM calls the plan took (at
    least ``REFINE_MIN``; the budget and timeout left bound it too). Its plan if it finds one, else the first. A literal
    barely over the threshold is a guess near the rule's boundary (a lineup's ``left``); the stricter search finds steps
    the predicates are sure of where there are some, and where there are none (the top of a tall tower) it costs a
    bounded amount of work. A plan of several steps whose doubtful literals are all the last step's own (each unmet
    before it) is kept as it is (``last_steps_own``): every earlier step is sure, and what the last step achieves is as
    sure as the predicates get for that move (the top block of a tall tower, where the stricter search spent its
    whole budget and found nothing). Nor is one whose doubtful literals are each the last step's own or were sure
    after an earlier step (``guessed_earlier``)."""
    if not result.steps or config.confident <= config.threshold or float(np.min(result.steps[-1].probs)) > config.confident:
        return result
    if last_steps_own(result, config) or not guessed_earlier(result, config):
        return result
    budget = max(REFINE_MIN, REFINE_FACTOR * result.cem_calls)
    if config.max_expansions is not None:
        budget = min(budget, config.max_expansions - result.cem_calls)
    left = config.timeout - (time.perf_counter() - t0)
    if budget <= 0 or left <= 0:
        return result
    strict = search(budget, left)
    calls, took = result.cem_calls + strict.cem_calls, time.perf_counter() - t0
    out = strict if strict.solved else result
    out.cem_calls, out.time_s = calls, took
    return out


def last_steps_own(result: SearchResult, config: PlanConfig) -> bool:
    """True for a plan of two or more steps whose goal literals at or below ``config.confident`` after the last step
    were all at or below ``config.threshold`` before it: the doubt is the last step's alone."""
    if len(result.steps) < 2:
        return False
    weak = np.asarray(result.steps[-1].probs) <= config.confident
    return bool(np.all(np.asarray(result.steps[-2].probs)[weak] <= config.threshold))


def guessed_earlier(result: SearchResult, config: PlanConfig) -> bool:
    """True when a goal literal at or below ``config.confident`` after the last step was achieved before it (above
    ``config.threshold``) and never stood above ``config.confident``: a guess near the rule's boundary, which a stricter
    search can replace. A literal the predicates were sure of once and doubt only since later steps were set down
    near it (a crowded board: a block on the upper board at 0.98, then 0.59 once one is placed under it) is no such
    guess: every plan must set those steps down, and the stricter search spent up to 3 times the plan's work finding
    none (docs/results.md). A one-step plan: any literal at or below ``config.confident``."""
    probs = np.asarray([s.probs for s in result.steps], dtype=float)
    weak = probs[-1] <= config.confident
    if len(probs) < 2:
        return bool(weak.any())
    return bool((weak & (probs[-2] > config.threshold) & ~(probs[:-1] > config.confident).any(0)).any())


def _merged(result: SearchResult, backup: SearchResult) -> SearchResult:
    result.cem_calls, result.time_s = backup.cem_calls, backup.time_s
    return result
