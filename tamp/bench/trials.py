"""Seeded planning trials whose goals are known to be achievable, and one function that runs a trial.

A trial's scene is drawn from the domain's family with a test seed (never used
for training); ``steps`` random skills are run on it in simulation, and the
goal is made of relations that this changed (positive or negated literals over
``left``, ``behind``, ``above``, ``contact``, ``boundary``; converses and
fixture-only literals left out). Asked for more literals than changed, the goal
is filled up with relations that hold after the random steps and did before
(the paper's "more relations specified in the goal", up to fully constrained).
The planner then starts from the untouched scene.

Seeding: trial ``index`` of (domain, steps) with base seed ``seed`` is episode
``index`` of ``run_episode(config, seed + 1000 * steps)``; its goal draws from
``default_rng([seed + 1000 * steps, index + 1])``; the plan from ``PlanConfig(seed=index + 1)``.
"""

from __future__ import annotations

import functools
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from tamp.pddl.reader import shipped_domain_file
from tamp.predicates import GroundAtom
from tamp.relations import RELATIONS

GOAL_RELATIONS = ("left", "behind", "above", "contact", "boundary")


@dataclass
class Trial:
    domain: str
    steps: int
    index: int  # 1-based trial index within its (domain, steps, seed) stream
    episode: int
    goal: list[GroundAtom]
    record: Any = field(repr=False)  # tamp.data.episode.EpisodeRecord

    @property
    def name(self) -> str:
        return f"{self.domain}-{self.steps}-{self.index}"

    @property
    def n_objects(self) -> int:
        return int(np.sum(self.record.movable))


def goal_candidates(rec, changed: bool) -> list[GroundAtom]:
    """Literals over movable-involving pairs that changed (``changed``) or held throughout (not ``changed``)."""
    r0, r1 = rec.relations[0].astype(bool), rec.relations[-1].astype(bool)
    names, movable = rec.names, rec.movable
    out = []
    for k in (RELATIONS.index(r) for r in GOAL_RELATIONS):
        sel = (r0[:, :, k] != r1[:, :, k]) if changed else (r0[:, :, k] == r1[:, :, k])
        for i, j in zip(*np.nonzero(sel)):
            if i == j or not (movable[i] or movable[j]):
                continue
            if RELATIONS[k] == "contact" and i > j:  # symmetric: one direction
                continue
            out.append(GroundAtom(RELATIONS[k], (names[i], names[j]), negated=not bool(r1[i, j, k])))
    return out


def sample_goal(rec, rng: np.random.Generator, n_literals: int, fill: bool = False) -> list[GroundAtom]:
    """``n_literals`` goal literals: changed relations first, then (with ``fill``) unchanged ones."""
    cands = goal_candidates(rec, changed=True)
    if not cands:
        return []
    pick = rng.choice(len(cands), size=min(n_literals, len(cands)), replace=False)
    goal = [cands[int(p)] for p in sorted(pick)]
    if fill and len(goal) < n_literals:
        # fixed literals (positive, or negated on an observed-true pair) only add constraints the plan must keep
        rest = goal_candidates(rec, changed=False)
        extra = rng.choice(len(rest), size=min(n_literals - len(goal), len(rest)), replace=False) if rest else []
        goal += [rest[int(p)] for p in sorted(extra)]
    return goal


def trials(domain: str, steps: int, seed: int, literals: int = 0, objects: tuple[int, int] | None = None,
           fill: bool = False, max_episodes: int = 200, generation: dict | None = None,
           arm: bool = False) -> Iterator[Trial]:
    """Achievable trials in seed order, from at most ``max_episodes`` episodes; take as many as needed.

    ``arm``: every random skill that makes a goal is one the Panda can carry
    out (``ArmActionFilter``), so the goals are achievable by the arm, not
    only by the floating gripper the data were made with (a separate stream:
    other goals than without).
    """
    from tamp.data.episode import GenerationConfig, run_episode

    cfg = GenerationConfig(domain=domain, steps=steps, carry_out_of_view=False, objects=objects, **(generation or {}))
    stream = seed + 1000 * steps
    episode = 0
    from tamp.motion.action_filter import ArmActionFilter

    filt = ArmActionFilter(seed) if arm else None
    try:
        while episode < max_episodes:
            rec = run_episode(cfg, stream, episode, action_filter=filt).record
            episode += 1
            if rec is None:
                continue
            rng = np.random.default_rng([stream, episode])
            goal = sample_goal(rec, rng, literals or steps, fill=fill)
            if not goal or (literals and len(goal) < literals):
                continue
            yield Trial(domain, steps, episode, episode - 1, goal, rec)
    finally:
        if filt is not None:
            filt.close()


@functools.lru_cache(maxsize=None)
def _domain(name: str):
    from tamp.pddl import read_domain

    return read_domain(shipped_domain_file(name))


def problem_for(trial: Trial, typed: bool = True):
    """The trial as a problem; ``typed=False`` leaves every object an untyped ``segment`` (pruning then decides)."""
    from tamp.pddl import Literal, Problem

    dom = _domain(trial.domain)
    objects = {n: (("movable" if m else "fixture") if typed else "segment") for n, m in zip(trial.record.names, trial.record.movable)}
    return Problem(trial.name, Path(f"<trial {trial.domain} steps={trial.steps} episode={trial.episode}>"), dom, objects,
                   [Literal(a, 0) for a in trial.goal])


def _goal_in_workspace(trial: Trial, spec) -> bool:
    """Whether every movable object the trial's goal involves stands (as the scene places it) inside the arm's documented workspace."""
    from tamp.motion.placement import base_for, in_workspace

    rec = trial.record
    involved = {n for a in trial.goal for n in a.args if rec.movable[rec.names.index(n)]}
    centres = np.array([b.position for b in spec.bodies if b.name in involved], float).reshape(-1, 3)
    return bool(in_workspace(base_for(spec), centres).all())


def _physics_twin(session, spec):
    """A planning copy of the scene for the physics-in-the-loop rollout (closed by the caller through ``.world``)."""
    from tamp.search.physics import PhysicsRollout
    from tamp.world.sim import World

    twin = World(spec)
    twin.restore(session.world.snapshot())
    return PhysicsRollout(twin, session.perceived.names)


def run_trial(trial: Trial, planner, config, robot: bool = False, reach: bool = True, max_replans: int = 2,
              physics: bool = False, typed: bool = True, log_fn=None) -> dict[str, Any]:
    """Plan the trial's goal from its untouched scene, execute, judge by ground truth.

    ``config`` is a ``tamp.planner.PlanConfig``. ``robot``: the Panda executes,
    closed loop (a trial whose goal involves an object outside the documented
    workspace returns ``{"skipped": "outside workspace"}``); otherwise the fast
    executors. ``physics``: plan with the physics-in-the-loop rollout
    (``tamp.search.physics``) in a planning copy of the scene. ``typed=False``:
    the problem does not say which objects are fixtures (see ``problem_for``).
    """
    from tamp.session import PlanningSession
    from tamp.world.spec import SceneSpec

    prob = problem_for(trial, typed)
    spec = SceneSpec.from_dict(trial.record.scene)
    if robot and not _goal_in_workspace(trial, spec):
        return {"skipped": "outside workspace"}
    with PlanningSession(prob, planner.model, spec=spec, robot=robot, reach=robot and reach, seed=trial.index, planner=planner) as session:
        simulator = _physics_twin(session, spec) if physics else None
        try:
            out = session.planner.plan(prob, session.perceived, config, session.checker if session.reach else None, simulator=simulator)
        except ValueError as exc:  # e.g. a literal the model already misjudges as fixed
            print(f"  skip {prob.name}: {exc}", file=sys.stderr)
            return {"skipped": "model calls a goal object immobile"}
        finally:
            if simulator is not None:
                simulator.world.close()
        if robot:
            ex = session.execute(out, config, max_replans, log_fn=log_fn) if out.result.solved else {"success": False, "replans": 0, "execution": []}
        else:
            ex = session.execute(out, config)
    return {
        "trial": trial.name, "domain": trial.domain, "steps": trial.steps, "episode": trial.episode,
        "objects": trial.n_objects, "literals": len(trial.goal), "goal": [a.pddl_str() for a in trial.goal],
        "status": out.status, "plan_length": len(out.result.steps), "success": bool(ex["success"]),
        "planning_time_s": out.planning_time_s, "cem_calls": out.result.cem_calls,
        "simulated_candidates": simulator.simulated if simulator is not None else 0,
        "replans": int(ex.get("replans", 0)),
        "unreachable_at_execution": sum(1 for e in ex.get("execution", []) if not e["executed"]),
        "unreachable": out.to_json().get("unreachable"),
    }
