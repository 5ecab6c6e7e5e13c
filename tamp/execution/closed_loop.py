"""Closed loop: the Panda (or the fast executors) carries the plan out step by step; each step is verified and the plan repaired.

Before each step the scene is observed again and the step's motion is
planned against it (IK + OMPL); the arm carries it out; the scene is
observed once more and the step verified with the learned predicates (the
literals the plan expected to hold after it) and, for the record, with
ground truth. What happens next is ``after_step``'s decision, a pure
function of what was observed:

* the goal counts as achieved by the rule the planner applies to an
  observation, every literal above the hold threshold: the loop stops, even
  with steps left;
* a step the arm could not carry out, or whose subgoal does not hold,
  triggers a replan from the new observation (at most ``max_replans``),
  warm-started from the rest of the plan: when its remaining steps, rolled
  out from the new observation (``Planner.rescore``), still make every goal
  literal hold, they are kept and no search runs (``replan_log`` says
  ``kept``; it does not count against ``max_replans``, which bounds the
  searches); otherwise the planner searches anew;
* a plan carried out to its end whose goal is observed with a literal at or
  below the planning threshold is replanned; with every literal above it but
  not all above the hold threshold, the loop stops: on the shelf's 3-step arm
  goals such a replan's step undid a goal that held in two of the four trials
  where one ran, and won none (docs/motion.md).

Every step in the report carries its parameters, and so does every step of
every replan in ``replan_log``.

``execute_closed_loop`` runs the same loop with the skills' fast executors in
the arm's place (``FastExecutors``): no motion to check, the same observing,
verifying and replanning (``tamp plan --execute --closed-loop``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from tamp.predicates.grounding import LiteralScorer
from tamp.predicates.thresholds import Thresholds
from tamp.execution.open_loop import true_literals

# The closed loop verifies a step on the mean of this many encodings of the observation (observed_probabilities).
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


@dataclass(frozen=True)
class Decision:
    """What the loop does after a step: ``done`` (goal observed), ``stop``, ``replan`` or ``continue``; ``reason`` says why."""

    action: str
    reason: str = ""


def after_step(probs: np.ndarray, subgoal_ok: bool, motion_ok: bool, motion_reason: str, steps_left: int, step: int,
               thresholds: Thresholds) -> Decision:
    """The closed loop's rule (the module docstring), from the goal literals' observed probabilities ``probs`` (L,)."""
    if np.all(probs > thresholds.held):
        return Decision("done", "goal observed to hold")
    if not (subgoal_ok and motion_ok):
        return Decision("replan", f"step {step} {'subgoal not verified' if motion_ok else motion_reason}")
    if steps_left:
        return Decision("continue")
    if np.all(probs > thresholds.holds):
        # the goal is likely as observed, not verified: a further step gambles it
        return Decision("stop", f"plan carried out; every goal literal observed above {thresholds.holds}, "
                                f"not all above {thresholds.held}: stopping")
    return Decision("replan", f"plan carried out, goal not verified (a literal at or below {thresholds.holds})")


class ClosedLoop:
    """One closed-loop execution of a planned outcome (``run`` returns its report)."""

    def __init__(self, world, planner, problem, outcome, config, reach, arm, max_replans: int = 2,
                 log_fn: Callable[[str], None] | None = None) -> None:
        self.world, self.planner, self.problem, self.outcome = world, planner, problem, outcome
        self.config, self.reach, self.arm, self.max_replans = config, reach, arm, max_replans
        self.plan_reach = reach  # what a replan checks its steps with (the fast executors' loop: the planning's own, or None)
        self.say = log_fn or (lambda msg: None)
        self.thresholds = Thresholds.of(config)
        self.grounding = LiteralScorer(planner.model, world.names)
        self.compiled = self.grounding.compile(outcome.goal)
        self.goal_str = [a.pddl_str() for a in outcome.goal]
        self.steps = list(outcome.result.steps)
        self.perceived = outcome.perceived
        self.latent = planner.encode(self.perceived)  # of the latest observation
        self.report: list[dict[str, Any]] = []
        self.replan_log: list[dict[str, Any]] = []
        self.replans = self.executed = 0

    def run(self) -> dict[str, Any]:
        while self.steps:
            s = self.steps.pop(0)
            verdict, geometry, entry = self._check(s)
            if not verdict.ok:
                if self._replan(f"{s.skill}({self.world.names[s.target]}) unreachable at {verdict.failed_pose}"):
                    continue
                break
            decision = self._carry_out(s, verdict, geometry, entry)
            if decision.action == "done":
                break
            if decision.action == "stop":
                self.say(decision.reason)
                break
            if decision.action == "replan" and not self._replan(decision.reason):
                break
        return self._result()

    def _check(self, s):
        """(verdict, geometry, report entry) of a step's motion against the latest observation (an unreachable one goes in the report)."""
        name = self.world.names[s.target]
        geometry = self.perceived.geometry()
        pm = self.grounding.movable_probability(self.latent)
        if pm is not None:
            geometry.movable = (pm > self.thresholds.movable).numpy()
        verdict = self.reach.check(self.planner.skills[s.skill], geometry, s.target, s.theta, paths=True)
        entry = {"step": self.executed + 1, "skill": s.skill, "object": name, "params": [round(float(v), 5) for v in s.theta],
                 "reachability": verdict.to_json()}
        if not verdict.ok:
            entry["executed"] = False
            self.report.append(entry)
            self.say(f"step {s.skill}({name}): unreachable at {verdict.failed_pose} ({verdict.reason})")
            return verdict, geometry, entry
        if verdict.stage == "unchecked":
            raise ValueError(f"skill {s.skill} names no key poses; the robot cannot carry it out (run without --robot)")
        return verdict, geometry, entry

    def _carry_out(self, s, verdict, geometry, entry: dict[str, Any]) -> Decision:
        """The arm runs the step; the scene is observed and the step verified; the next move decided."""
        from tamp.perception.observation import perceive

        world, config = self.world, self.config
        run = self.arm.run(verdict, world.segments[s.target].body_id)
        if not run["ok"]:  # for the record: where the camera put the object, and where it was
            run["perceived_centre"] = [round(float(v), 4) for v in geometry.centre(s.target)]
            run["true_centre"] = [round(float(v), 4) for v in world.poses()[s.target, :3]]
        world.settle()
        self.executed += 1
        self.perceived = perceive(world, k=self.planner.model.config.points)
        self.latent = self.planner.encode(self.perceived)
        probs = observed_probabilities(self.planner, self.grounding, self.perceived, self.compiled, seed=self.executed)
        expect = [k for k, p in enumerate(s.probs) if p > config.threshold]
        ok_learned = all(probs[k] > config.threshold for k in expect)
        truth = true_literals(world, self.outcome.goal)
        entry.update(executed=True, motion=run, expected=[self.goal_str[k] for k in expect],
                           learned={g: float(p) for g, p in zip(self.goal_str, probs)}, truth=truth, verified=bool(ok_learned and run["ok"]))
        self.report.append(entry)
        extra = {k: v for k, v in run.items() if k not in ("ok", "reason")}
        self.say(f"step {self.executed} {s.skill}({world.names[s.target]}): {'ok' if run['ok'] else run['reason'] + ' ' + str(extra)}; subgoal "
                 f"{'holds' if ok_learned else 'does NOT hold'} (learned; goal literals planned "
                 f"{', '.join(f'{p:.2f}' for p in s.probs)}, observed {', '.join(f'{p:.2f}' for p in probs)}), "
                 f"goal literals true: {sum(truth.values())}/{len(truth)}")
        return after_step(probs, ok_learned, bool(run["ok"]), run["reason"], len(self.steps), self.executed, self.thresholds)

    def _replan(self, reason: str) -> bool:
        """Keep the rest of the plan when it still reaches the goal from the new observation (no search, so it does not
        spend ``max_replans``), else search anew if the budget allows."""
        if self._rest_still_holds():
            self.replan_log.append({"after_step": self.executed, "after_attempts": len(self.report), "reason": reason, "status": "kept",
                                    "plan": self._listed(self.steps)})
            self.say(f"{reason}: the rest of the plan ({len(self.steps)} step(s)) still reaches the goal from the new "
                     "observation; kept")
            return True
        if self.replans >= self.max_replans:
            self.say(f"replan needed ({reason}) but --max-replans {self.max_replans} is spent")
            return False
        self.replans += 1
        self.say(f"replanning ({reason}), attempt {self.replans} of {self.max_replans}")
        current = self.planner.plan(self.problem, self.perceived, self.config, self.plan_reach)
        self.replan_log.append({"after_step": self.executed, "after_attempts": len(self.report), "reason": reason, "status": current.status,
                                "plan": self._listed(current.result.steps)})
        self.steps = list(current.result.steps) if current.result.solved else []
        self.say(f"replan: {current.status}, {len(self.steps)} step(s)")
        return current.result.solved

    def _listed(self, steps) -> list[dict[str, Any]]:
        return [{"skill": s.skill, "object": self.perceived.names[s.target], "params": [round(float(v), 5) for v in s.theta]} for s in steps]

    def _rest_still_holds(self) -> bool:
        """The warm start: the plan's remaining steps, rolled out from the latest observation, still make every goal
        literal hold (above the threshold) as the model predicts; then no new search is needed."""
        if not self.steps:
            return False
        probs = self.planner.rescore(self.problem, self.perceived, self.steps, frame=self.config.frame)
        return bool(np.all(probs[-1] > self.thresholds.holds))

    def _result(self) -> dict[str, Any]:
        truth = true_literals(self.world, self.outcome.goal)
        final = self.grounding.probabilities(self.latent, self.compiled)[0].numpy() if self.executed else self.outcome.result.initial_probs
        failures = [{"step": e["step"], "skill": e["skill"], "reason": "unreachable" if not e["executed"] else e["motion"]["reason"] or "not verified"}
                    for e in self.report if not e.get("verified", False)]
        return {
            "success": bool(all(truth.values())),
            "true_relations": truth,
            "learned_relations": {g: float(p) for g, p in zip(self.goal_str, final)},
            "executed_steps": self.executed,
            "replans": self.replans,
            "replan_log": self.replan_log,
            "execution": self.report,
            "execution_failures": failures,
        }


def execute_with_robot(world, planner, problem, outcome, config, reach, arm, max_replans: int = 2, log_fn=None) -> dict[str, Any]:
    """Run the plan with the Panda, closed loop (the module docstring); the execution report."""
    return ClosedLoop(world, planner, problem, outcome, config, reach, arm, max_replans, log_fn).run()


@dataclass
class FastStep:
    """The fast executors' verdict on a step: there is no arm to check, so every step may run."""

    skill: Any
    target: int
    theta: np.ndarray
    ok: bool = True
    stage: str = "fast executor"
    reason: str = ""
    failed_pose: None = None

    def to_json(self) -> dict[str, Any]:
        return {"ok": True, "stage": self.stage}


class FastExecutors:
    """The skills' fast executors (a floating gripper) in the arm's place in the closed loop.

    ``check`` passes every step, ``run`` carries it out with the skill's own
    executor; the loop observes, verifies and replans exactly as with the arm.
    """

    def __init__(self, world) -> None:
        self.world = world

    def check(self, skill, geometry, target: int, theta: np.ndarray, paths: bool = True) -> FastStep:
        return FastStep(skill, target, np.asarray(theta))

    def run(self, verdict: FastStep, body_id: int) -> dict[str, Any]:
        if not self.world.segments[verdict.target].movable:  # only when a problem leaves fixtures untyped and pruning is off
            return {"ok": False, "reason": f"target {self.world.names[verdict.target]!r} is a fixture"}
        out = verdict.skill.execute(self.world, verdict.target, verdict.theta)
        return {"ok": bool(out.ok), "reason": out.reason or ""}


def execute_closed_loop(world, planner, problem, outcome, config, max_replans: int = 2, log_fn=None, reach=None) -> dict[str, Any]:
    """Run the plan with the fast executors, closed loop: each step observed, verified and replanned as with the arm;
    replans check their steps with ``reach`` (the arm's reachability the plan was made with), or nothing."""
    fast = FastExecutors(world)
    loop = ClosedLoop(world, planner, problem, outcome, config, fast, fast, max_replans, log_fn)
    loop.plan_reach = reach
    return loop.run()
