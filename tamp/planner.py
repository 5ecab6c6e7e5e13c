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
from tamp.search.cem import CEMConfig, LatentRollout, operators
from tamp.search.graph import SearchConfig, SearchResult, SubgoalSearch, held_above

log = logging.getLogger(__name__)


@dataclass
class PlanConfig:
    seed: int = 0
    timeout: float = 60.0
    max_depth: int = 3
    threshold: float = 0.5
    hold_threshold: float = 0.8  # a literal no step aimed at (e.g. one believed to hold already) holds only above this
    prune: bool = True  # drop segments the movable head calls immobile
    cem: CEMConfig = field(default_factory=CEMConfig)
    reach_mode: str = "reject"  # with a Reachability checker: "reject" or "penalise" unreachable candidates
    batched: bool = True  # False: CEM rolls candidates out one at a time (the speed benchmark's comparison)
    enabling: bool = True  # with reachability: an unreachable step may first have its obstacle or target moved (search.graph)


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
    def encode(self, perceived: Perceived):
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

    def plan(self, problem: Problem, perceived: Perceived, config: PlanConfig = PlanConfig(), reach=None, simulator=None) -> PlanOutcome:
        """Search a plan; with ``reach`` (a ``tamp.motion.reach.Reachability``) every step is one the arm can carry out.

        ``simulator`` (a ``tamp.search.physics.PhysicsRollout``) swaps the learned
        dynamics for physics in the loop: the same candidates (the model still
        perceives, prunes and proposes) are simulated in pybullet and judged by
        ground truth. It is the speed benchmark's baseline, not a planner to use.
        """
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
        from tamp.search.cem import ReachConfig

        if config.reach_mode not in ("reject", "penalise"):
            raise ValueError(f"reach mode {config.reach_mode!r} is not 'reject' or 'penalise'")
        rc = ReachConfig(reach, config.reach_mode) if reach is not None else None
        rollout = simulator if simulator is not None else LatentRollout(self.model, grounding, perceived.frame(), batched=config.batched)
        search = SubgoalSearch(
            rollout, pairs,
            SearchConfig(max_depth=config.max_depth, threshold=config.threshold, hold_threshold=config.hold_threshold, timeout=config.timeout, cem=config.cem, reach=rc,
                         enable=config.enabling),
            seed=config.seed,
        )
        geometry = perceived.geometry()
        if pm is not None:
            geometry.movable = (pm > 0.5).numpy()
        result = search.plan(latent if simulator is None else simulator.capture(), goal, geometry)
        out = PlanOutcome(problem, perceived, result, goal, cands, pruned, time.perf_counter() - t0, reach_checked=rc is not None)
        if rc is not None and not result.solved and rc.failures:
            # the model finds steps for the goal, but the arm reaches none of them
            best = max(rc.failures, key=lambda c: c.score)
            if np.all(best.probs > config.threshold):
                out.unreachable = best
        return out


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
        if not world.segments[s.target].movable:  # only possible when the problem leaves fixtures untyped and pruning is off
            executed += 1
            failures.append({"step": executed, "skill": s.skill, "reason": f"target {world.names[s.target]!r} is a fixture"})
            break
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
        import io

        from PIL import Image

        from tamp.io import atomic_write_bytes

        if not self.frames:
            raise ValueError("no frames recorded")
        imgs = [Image.fromarray(f) for f in self.frames]
        buf = io.BytesIO()
        imgs[0].save(buf, format="GIF", save_all=True, append_images=imgs[1:], duration=int(1000 / fps), loop=0)
        atomic_write_bytes(path, buf.getvalue())


# The closed loop verifies a step on the mean of this many encodings of the observation (tamp.planner.observed_probabilities).
# On the shelf's 1-step arm-achievable goals (40 trials) 8 won one trial and lost none against 1; 3 steps (20): the same.
VERIFY_SAMPLES = 8
VERIFY_JITTER = 0.002  # m: standard deviation of the noise added to the resampled points


def observed_probabilities(planner, grounding, perceived, compiled, samples: int = VERIFY_SAMPLES, seed: int = 0) -> np.ndarray:
    """(L,) goal-literal probabilities of an observation, averaged over ``samples`` encodings of it.

    The first encoding is of the points as observed; each other one resamples
    every segment's points (with replacement) and jitters them by
    ``VERIFY_JITTER``, so a literal the classifier decides on the noise of one
    point sample (a probability near 0.5) is judged on several. Seeded by
    ``seed``; unseen segments stay empty.
    """
    if samples <= 1:
        return grounding.probabilities(planner.encode(perceived), compiled)[0].numpy()
    pts = perceived.network_points()  # (N, K, 3)
    rng = np.random.default_rng([seed, len(pts)])
    n, k, _ = pts.shape
    seen = np.abs(pts).reshape(n, -1).sum(1) > 0
    batch = [pts]
    for _ in range(samples - 1):
        idx = rng.integers(0, k, size=(n, k))
        aug = np.take_along_axis(pts, idx[..., None], axis=1) + rng.normal(0.0, VERIFY_JITTER, pts.shape).astype(np.float32)
        aug[~seen] = 0.0
        batch.append(aug.astype(np.float32))
    return grounding.probabilities(planner.encode_points(np.stack(batch)), compiled).mean(0).numpy()


def execute_with_robot(world, planner: "Planner", problem: Problem, outcome: PlanOutcome, config: PlanConfig,
                       reach, arm, max_replans: int = 2, log_fn=None) -> dict[str, Any]:
    """Run the plan with the Panda, closed loop.

    Before each step the scene is observed again and the step's motion is
    planned against it (IK + OMPL); the arm carries it out; the scene is
    observed once more and the step verified with the learned predicates
    (the literals the plan expected to hold after it) and, for the record, with
    ground truth. A step the arm cannot reach or whose subgoal does not hold
    triggers a replan from the new observation, at most ``max_replans`` times.
    The goal counts as achieved by the rule the planner applies to an
    observation: every literal above the hold threshold (``config.hold_threshold``);
    the loop then stops, even with steps left. A plan carried out to its end
    whose goal is observed with a literal at or below the planning threshold
    is replanned; with every literal above it, but not all above the hold
    threshold, the loop stops: on the shelf's 3-step arm goals such a replan's
    step undid a goal that held in two of the four trials where one ran, and
    won none (docs/motion.md).
    """
    from tamp.observation import perceive

    say = log_fn or (lambda msg: None)
    grounding = Grounding(planner.model, world.names)
    compiled = grounding.compile(outcome.goal)
    goal_str = [a.pddl_str() for a in outcome.goal]
    steps = list(outcome.result.steps)
    perceived = outcome.perceived
    report: list[dict[str, Any]] = []
    replans, executed = 0, 0
    replan_log: list[dict[str, Any]] = []
    latent = planner.encode(perceived)  # of the latest observation
    done_at = held_above(config)  # the goal is achieved by the rule the planner applies to an observation

    def replan(reason: str) -> bool:
        nonlocal steps, replans
        if replans >= max_replans:
            say(f"replan needed ({reason}) but --max-replans {max_replans} is spent")
            return False
        replans += 1
        say(f"replanning ({reason}), attempt {replans} of {max_replans}")
        current = planner.plan(problem, perceived, config, reach)
        replan_log.append({"after_step": executed, "reason": reason, "status": current.status,
                           "plan": [{"skill": s.skill, "object": perceived.names[s.target]} for s in current.result.steps]})
        steps = list(current.result.steps) if current.result.solved else []
        say(f"replan: {current.status}, {len(steps)} step(s)")
        return current.result.solved

    while steps:
        s = steps.pop(0)
        name = world.names[s.target]
        geometry = perceived.geometry()
        pm = grounding.movable_probability(latent)
        if pm is not None:
            geometry.movable = (pm > 0.5).numpy()
        verdict = reach.check(planner.skills[s.skill], geometry, s.target, s.theta, paths=True)
        entry: dict[str, Any] = {"step": executed + 1, "skill": s.skill, "object": name, "reachability": verdict.to_json()}
        if not verdict.ok:
            entry["executed"] = False
            report.append(entry)
            say(f"step {s.skill}({name}): unreachable at {verdict.failed_pose} ({verdict.reason})")
            if replan(f"{s.skill}({name}) unreachable at {verdict.failed_pose}"):
                continue
            break
        if verdict.stage == "unchecked":
            raise ValueError(f"skill {s.skill} names no key poses; the robot cannot carry it out (run without --robot)")
        run = arm.run(verdict, world.segments[s.target].body_id)
        if not run["ok"]:  # for the record: where the camera put the object, and where it was
            run["perceived_centre"] = [round(float(v), 4) for v in 0.5 * (geometry.lo[s.target] + geometry.hi[s.target])]
            run["true_centre"] = [round(float(v), 4) for v in world.poses()[s.target, :3]]
        world.settle()
        executed += 1
        perceived = perceive(world)
        latent = planner.encode(perceived)
        probs = observed_probabilities(planner, grounding, perceived, compiled, seed=executed)
        expect = [k for k, p in enumerate(s.probs) if p > config.threshold]
        ok_learned = all(probs[k] > config.threshold for k in expect)
        truth = true_literals(world, outcome.goal)
        entry.update(executed=True, motion=run, expected=[goal_str[k] for k in expect],
                     learned={g: float(p) for g, p in zip(goal_str, probs)}, truth=truth, verified=bool(ok_learned and run["ok"]))
        report.append(entry)
        say(f"step {executed} {s.skill}({name}): {'ok' if run['ok'] else run['reason'] + ' ' + str({k: v for k, v in run.items() if k not in ('ok', 'reason')})}; subgoal "
            f"{'holds' if ok_learned else 'does NOT hold'} (learned; goal literals planned "
            f"{', '.join(f'{p:.2f}' for p in s.probs)}, observed {', '.join(f'{p:.2f}' for p in probs)}), "
            f"goal literals true: {sum(truth.values())}/{len(truth)}")
        if all(probs > done_at):
            break
        if not (ok_learned and run["ok"]):
            if not replan(f"step {executed} {'subgoal not verified' if run['ok'] else run['reason']}"):
                break
        elif not steps:
            if np.all(probs > config.threshold):
                # the goal is likely as observed, not verified: a further step gambles it (see the docstring)
                say(f"plan carried out; every goal literal observed above {config.threshold}, not all above {done_at}: stopping")
                break
            if not replan(f"plan carried out, goal not verified (a literal at or below {config.threshold})"):
                break
    truth = true_literals(world, outcome.goal)
    final = grounding.probabilities(latent, compiled)[0].numpy() if executed else outcome.result.initial_probs
    return {
        "success": bool(all(truth.values())),
        "true_relations": truth,
        "learned_relations": {g: float(p) for g, p in zip(goal_str, final)},
        "executed_steps": executed,
        "replans": replans,
        "replan_log": replan_log,
        "execution": report,
        "execution_failures": [{"step": e["step"], "skill": e["skill"], "reason": "unreachable" if not e["executed"] else e["motion"]["reason"] or "not verified"}
                               for e in report if not e.get("verified", False)],
    }
