"""A planning session: everything that plans builds its world, arm, reachability and model here, once.

    session = PlanningSession.open("domains/shelf/problems/stack.pddl", robot=True)
    with session:
        outcome = session.plan(PlanConfig(seed=0))
        report = session.execute(outcome, PlanConfig(seed=0))

``open`` reads the problem (and its domain), resolves and loads the
checkpoint, loads the scene file or the recorded observation, and checks
that they fit together (one domain; the problem's objects are the scene's
segments; objects within the arm's reach when the arm plans) before the
simulator is built. The constructor takes what is already loaded (a problem,
a model, a scene spec), as the benchmarks do.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from tamp.execution import execute_closed_loop, execute_plan, execute_with_robot
from tamp.perception.observation import Observation, load_observation, perceive
from tamp.planner import PlanConfig, PlanOutcome, Planner, check_problem_against_scene, scene_for
from tamp.pddl import Problem

DOMAINS = ("table", "shelf")


class SessionError(ValueError):
    """Inputs that do not fit together (a checkpoint of another domain, an object out of the arm's reach)."""


class PlanningSession:
    """World (or a recorded observation), the Panda, its reachability checker and the model, for one problem."""

    def __init__(self, problem: Problem, model, spec=None, perceived: Observation | None = None, robot: bool = False,
                 reach: bool = True, seed: int = 0, path_budget: float | None = None, path_checks: int | None = None,
                 planner: Planner | None = None, gui: bool = False) -> None:
        """``spec``: the scene to simulate, or ``perceived``: a recorded observation (no world, no arm);
        ``planner``: one with the caller's skills (default: the model's registered skills); ``gui``: show the world in
        pybullet's GUI (``tamp.world.sim.check_display`` first)."""
        if (spec is None) == (perceived is None):
            raise ValueError("a planning session needs a scene spec or a recorded observation, not both")
        self.problem, self.model, self.planner = problem, model, planner or Planner(model)
        self.checkpoint: Path | None = None  # the checkpoint folder, when ``open`` resolved one
        self.world = self.arm = self.checker = self.base = None
        self.reach = reach
        try:
            if spec is not None:
                self._build(spec, robot, seed, path_budget, path_checks, gui)
                perceived = perceive(self.world, k=model.config.points)
        except BaseException:
            self.close()
            raise
        self.perceived = perceived

    def _build(self, spec, robot: bool, seed: int, path_budget: float | None, path_checks: int | None, gui: bool = False) -> None:
        from tamp.world.sim import World

        self.world = World(spec, gui=gui)
        if robot or self.reach:
            rig = ArmRig.build(self.world, robot, seed, path_budget, path_checks)
            self.base, self.arm, self.checker = rig.base, rig.arm, rig.checker
        self.world.settle()
        check_problem_against_scene(self.problem, self.world.names, list(self.world.movable))

    @classmethod
    def open(cls, problem_path: str | Path, domain_file: str | Path | None = None, checkpoint: str | Path | None = None,
             scene: str | Path | None = None, observation: str | Path | None = None, any_domain: bool = False,
             robot: bool = False, reach: bool = True, seed: int = 0, path_budget: float | None = None,
             path_checks: int | None = None, gui: bool = False) -> "PlanningSession":
        """Read, resolve and check every input, then build the session (see the module docstring)."""
        from tamp.pddl import check_skills, read_domain, read_problem
        from tamp.training.checkpoint import load_checkpoint, resolve_checkpoint

        if gui:
            from tamp.world.display import check_display

            check_display()  # before any file is read or model loaded

        domain = read_domain(domain_file) if domain_file is not None else None
        problem = read_problem(problem_path, domain)
        check_skills(problem.domain)
        ck = checkpoint or problem.domain.checkpoint
        if ck is None:
            raise SessionError(f"{problem.domain.path}: names no default checkpoint ('; @checkpoint NAME'); pass --checkpoint")
        folder = resolve_checkpoint(ck)
        if observation is not None:
            model, meta = load_checkpoint(folder)
            check_domains(problem, None, folder, meta, any_domain)
            check_model_skills(problem, model, str(ck))
            session = cls(problem, model, perceived=load_observation(observation, k=model.config.points))
        else:
            spec = scene_for(problem, scene)
            if (robot or reach) and "scene_file" in spec.meta:
                check_reach(spec)
            model, meta = load_checkpoint(folder)
            check_domains(problem, spec.domain, folder, meta, any_domain)
            check_model_skills(problem, model, str(ck))
            session = cls(problem, model, spec=spec, robot=robot, reach=reach, seed=seed, path_budget=path_budget, path_checks=path_checks,
                          gui=gui)
        session.checkpoint = folder
        return session

    def plan(self, config: PlanConfig, perceived: Observation | None = None) -> PlanOutcome:
        """Search a plan from the session's observation (or ``perceived``), with the arm's checks unless ``reach`` is off."""
        return self.planner.plan(self.problem, perceived or self.perceived, config, self.checker if self.reach else None)

    def execute(self, outcome: PlanOutcome, config: PlanConfig, max_replans: int = 2,
                log_fn: Callable[[str], None] | None = None, closed_loop: bool = False) -> dict[str, Any]:
        """Carry a solved plan out: the Panda in closed loop when the session has one, else the fast executors, open
        loop or (``closed_loop``) observed, verified and replanned after each step as the arm's loop does."""
        if self.world is None:
            raise SessionError("executing needs a simulated scene; a recorded observation cannot be run")
        if self.arm is not None:
            return execute_with_robot(self.world, self.planner, self.problem, outcome, config, self.checker, self.arm,
                                      max_replans, log_fn=log_fn)
        if closed_loop:
            return execute_closed_loop(self.world, self.planner, self.problem, outcome, config, max_replans, log_fn=log_fn,
                                       reach=self.checker if self.reach else None)
        return execute_plan(self.world, outcome, self.planner.skills, config.threshold)

    def close(self) -> None:
        for part in (self.checker, self.world):
            if part is not None:
                part.close()
        self.checker = self.world = None

    def __enter__(self) -> "PlanningSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class ArmRig:
    """The Panda for a world: where its base stands, the arm itself (when it acts in the scene) and its reachability
    checker. Built by every session that plans with the arm, and by ``benchmarks/reachability.py``."""

    base: Any
    arm: Any
    checker: Any

    @classmethod
    def build(cls, world, robot: bool = True, seed: int = 0, path_budget: float | None = None,
              path_checks: int | None = None) -> "ArmRig":
        """The base placed for ``world.spec``; with ``robot`` the arm stands in the scene (stowed), so build this before
        the camera looks; the checker knows the scene's fixtures."""
        from tamp.motion.placement import robot_base
        from tamp.motion.reach import MotionContext, Reachability

        spec = world.spec
        base = robot_base(spec)
        arm = None
        if robot:
            from tamp.motion.execute import PandaArm

            arm = PandaArm(world, base)
        checker = Reachability(base, MotionContext.from_spec(spec), [b for b in spec.bodies if not b.movable],
                               path_budget_s=path_budget, path_checks=path_checks, seed=seed)
        return cls(base, arm, checker)

    def close(self) -> None:
        self.checker.close()


def check_model_skills(problem: Problem, model, checkpoint: str) -> None:
    """Every action of the domain needs a dynamics head in the checkpoint; the error says how to add one."""
    missing = [a for a in problem.domain.actions if a not in model.config.skills]
    if missing:
        raise SessionError(f"checkpoint {checkpoint} has no dynamics for {', '.join(missing)} (it has {', '.join(model.config.skills)}); "
                           f"add with: tamp train --init {checkpoint} --add-skill {missing[0]} --data DATA --out DIR")


def check_domains(problem: Problem, scene_domain: str | None, folder: Path, meta: dict, any_domain: bool) -> None:
    """The scene, the problem's domain and the checkpoint's training data must be of one domain."""
    from tamp.training.checkpoint import checkpoint_domains

    pddl = problem.domain.name
    if scene_domain is not None and pddl in DOMAINS and scene_domain != pddl:
        raise SessionError(f"{problem.path}: domain {pddl!r}, but its scene is a {scene_domain} scene")
    wanted = scene_domain or (pddl if pddl in DOMAINS else None)
    trained = checkpoint_domains(meta)
    if wanted is not None and trained and wanted not in trained and not any_domain:
        raise SessionError(f"checkpoint {folder} was trained on {', '.join(trained)} data, not {wanted}; "
                           f"pass --checkpoint for a {wanted} model, or --any-domain to use it anyway")


def check_reach(spec) -> None:
    """Every object of a scene file within the arm's reach (``tamp.motion.placement.beyond_reach``)."""
    from tamp.motion.placement import base_for, beyond_reach

    far = beyond_reach(base_for(spec), spec.bodies)
    if far:
        raise SessionError(f"{spec.meta['scene_file']}: object {far[0]}; move it, or plan without the arm (--no-reach)")
