"""One-step cross-entropy method over every (skill, segment) pair at once.

Each iteration draws ``samples`` parameter vectors for every pair (the skill's
``propose`` first, then a Gaussian fitted to that pair's ``elites``) and hands
all of them to a *rollout*, which says what each candidate leads to and how
likely each subgoal literal is afterwards. The best candidate over all
iterations and pairs wins; each pair's best is kept too, so the search can
report alternatives.

Rollouts (same interface, so the same search runs on either):

- ``LatentRollout``: the learned model. Candidates are encoded in the network
  frame, rolled out in **one** batched dynamics call and scored in one decoder
  call (``batched=False`` steps them one at a time, for the speed benchmark).
- ``tamp.search.physics.PhysicsRollout``: the physics-in-the-loop baseline,
  which simulates every candidate in pybullet and reads ground truth.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from tamp.geometry import wrap_angle
from tamp.models.common import Latent, LatentModel, latent_cat, latent_index
from tamp.predicates.grounding import CompiledGoal, LiteralScorer
from tamp.search.applicable import APPLIES, applicable
from tamp.search.frame import rider_table, touched
from tamp.search.walk import Order, by_score, past, reachable_first, taboo


@dataclass
class CEMConfig:
    samples: int = 200  # per (skill, segment) pair and iteration
    iterations: int = 2
    elites: int = 3
    min_std: float = 0.05  # floor on the Gaussian's std, as a fraction of each parameter's range
    keep: int = 4  # candidates kept per pair and iteration for the reachability walk
    # after the first iteration only this many pairs, the best-scored, iterate on (0: every pair); the others keep
    # their first iteration's best candidate
    narrow: int = 0
    # a (skill, segment) pair whose action precondition holds below this in the state CEM starts from is not tried
    # (tamp.search.applicable)
    applies: float = APPLIES


@dataclass
class ReachConfig:
    """Reachability inside CEM (``tamp.motion.reach.Reachability``).

    Samples outside the arm's reach sphere score -inf, and only a candidate
    whose key poses have IK solutions and whose paths exist is returned.
    At most ``max_ik`` IK checks and ``max_paths`` path checks per CEM call,
    best-scored first.
    """

    checker: object  # Reachability
    max_ik: int = 24
    max_paths: int = 6
    # no reachable candidate whose reach points lie inside the reach sphere gives every literal more than
    # ``widen_below``, and a sample outside it with its hand flange inside does (as the model predicts): CEM once
    # more with the flange's test (``Reachability.prefilter(wide=True)``), for steps deep in a shelf that the
    # horizontal hand reaches. Second, so that its far candidates do not spend the IK checks of the first
    widen: bool = True
    widen_below: float = 0.5
    # a candidate within this fraction of every parameter's range of one of its pair that failed IK is not checked
    # (CEM's converged elites are near-copies that fail alike); the IK checks go to other candidates instead
    near: float = 0.03
    # when nothing reachable reaches the subgoal, CEM once more with samples within this normalised distance (over
    # the parameters' ranges) of a candidate that failed IK barred; 0 turns the retry off
    taboo: float = 0.15
    last_failed_ik: dict = field(default_factory=dict)  # the latest walk's IK failures per (skill, target)
    failures: list = field(default_factory=list)  # per CEM call: the best-scored unreachable candidate of each pair walked


@dataclass
class Candidate:
    skill: str
    target: int
    theta: np.ndarray  # (P,) world frame
    score: float  # log-probability that every subgoal literal holds
    probs: np.ndarray  # (L,) literal probabilities after the step
    latent: object = field(repr=False, default=None)  # the state after the step (for LatentRollout: a Latent, batch of one)
    reach: object = None  # tamp.motion.reach.Verdict, when reachability was checked


@dataclass
class Operator:
    """A skill bound to the model: its index in the model's dynamics heads and its width."""

    skill: object  # tamp.skills.base.Skill
    index: int
    width: int
    applies: dict | None = field(default=None, compare=False)  # {segment: ground precondition} (tamp.search.applicable)


def operators(model: LatentModel, skills: dict[str, object]) -> dict[str, Operator]:
    """Bind skills to the model's dynamics heads; a skill the model lacks raises KeyError."""
    order = list(model.config.skills)
    out = {}
    for name, sk in skills.items():
        if name not in order:
            raise KeyError(f"skill {name!r} has no dynamics head in model {model.config.model!r} (it has: {', '.join(order)})")
        if model.config.skills[name] != sk.encoding_dim:
            raise KeyError(f"skill {name!r}: model expects an action encoding of width {model.config.skills[name]}, the skill gives {sk.encoding_dim}")
        out[name] = Operator(sk, order.index(name), model.config.skills[name])
    return out


class LatentRollout:
    """The learned latent dynamics and decoders as CEM's simulator.

    A state is a ``Latent`` (a batch of one for the search's nodes).
    ``view`` = (rotation, origin) maps world-frame parameters into the frame
    the network sees. ``frame``: a step changes only the latents of the
    segments it touches (``tamp.search.frame``; off for the ablation).
    """

    def __init__(self, model: LatentModel, grounding: LiteralScorer, view: tuple[np.ndarray, np.ndarray], batched: bool = True,
                 frame: bool = True) -> None:
        self.model, self.grounding, self.view, self.batched, self.frame = model, grounding, view, batched, frame
        self.dynamics_calls = 0
        self._base: tuple[Latent, Latent] | None = None  # (state, state repeated M times) of the latest batched rollout
        self._riders: tuple[object, list[list[int]]] | None = None  # (geometry, its rider_table) of the latest rollout

    @property
    def names(self) -> list[str]:
        """The segment names the literals are grounded in, in the planner's index order."""
        return self.grounding.names

    @property
    def relations(self) -> list[str]:
        """The model's relation vocabulary."""
        return self.grounding.relations

    def compile(self, atoms: list) -> CompiledGoal:
        return self.grounding.compile(atoms)

    def probabilities(self, state: Latent, goal: CompiledGoal) -> torch.Tensor:
        """(B, L) literal probabilities."""
        return self.grounding.probabilities(state, goal)

    def select(self, states: Latent, m: int) -> Latent:
        return latent_index(states, torch.tensor([m]))

    @torch.no_grad()
    def rollout(self, state: Latent, pairs: list[tuple["Operator", int]], thetas: list[np.ndarray], goal: CompiledGoal,
                geometry=None):
        """Next states of all candidates (M = pairs x n) and their literal probabilities (M, L). With ``geometry`` (the
        skills' world-frame boxes) and ``frame`` on, the segments a candidate does not touch keep their latent
        (``tamp.search.frame``)."""
        rot, origin = self.view
        n = len(thetas[0])
        e_max = max(self.model.config.skills.values())
        action = np.zeros((len(pairs) * n, e_max), np.float32)  # (M, E_max)
        for p, (op, _) in enumerate(pairs):
            action[p * n:(p + 1) * n, : op.width] = op.skill.encode(op.skill.to_frame(thetas[p], rot, origin))
        skill_idx = torch.tensor(np.repeat([op.index for op, _ in pairs], n), dtype=torch.long)  # (M,)
        target = torch.tensor(np.repeat([t for _, t in pairs], n), dtype=torch.long)  # (M,)
        act = torch.from_numpy(action)
        kept = None  # (M, N): the segments each candidate does not touch, which keep their latent
        if self.frame and geometry is not None:
            if self._riders is None or self._riders[0] is not geometry:  # a node's CEM calls share its geometry
                self._riders = (geometry, rider_table(geometry))
            kept = torch.from_numpy(np.concatenate([~touched(geometry, op.skill, t, thetas[p], riders=self._riders[1]) for p, (op, t) in enumerate(pairs)]))
        if self.batched:
            if self._base is None or self._base[0] is not state or next(iter(self._base[1].values())).shape[0] != len(target):  # CEM's iterations share it
                self._base = (state, latent_index(state, torch.zeros(len(target), dtype=torch.long)))  # (M, ...)
            nxt = self.model.step(self._base[1], skill_idx, target, act)  # one batched rollout of all candidates
            self.dynamics_calls += 1
            if kept is not None:
                nxt = self.model.hold(self._base[1], nxt, kept)
            return nxt, self.grounding.probabilities(nxt, goal)
        outs = []
        for m in range(len(target)):  # one candidate at a time: the comparison for the speed benchmark
            one = self.model.step(state, skill_idx[m:m + 1], target[m:m + 1], act[m:m + 1])
            self.dynamics_calls += 1
            if kept is not None:
                one = self.model.hold(state, one, kept[m:m + 1])
            outs.append((one, self.grounding.probabilities(one, goal)))
        return latent_cat([o[0] for o in outs]), torch.cat([o[1] for o in outs])


def _fit(skill, elites: np.ndarray, min_std: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std (P,) of elite parameters; periodic parameters use the circular mean."""
    lo, hi = skill.bounds()
    mean, std = elites.mean(0), elites.std(0)
    for k, q in enumerate(skill.params):
        if q.angle:
            s, c = np.sin(elites[:, k]).mean(), np.cos(elites[:, k]).mean()
            mean[k] = np.arctan2(s, c)
            std[k] = np.sqrt(np.mean(wrap_angle(elites[:, k] - mean[k]) ** 2))
    return mean, np.maximum(std, min_std * (hi - lo))


def _gaussian(skill, mean: np.ndarray, std: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    theta = mean + std * rng.standard_normal((n, len(mean)))
    for k, q in enumerate(skill.params):
        if q.angle:
            theta[:, k] = wrap_angle(theta[:, k])
    return skill.clip(theta)


@torch.no_grad()
def cem(
    rollout,
    state,
    goal,
    pairs: list[tuple[Operator, int]],
    geometry,
    rng: np.random.Generator,
    config: CEMConfig = CEMConfig(),
    reach: ReachConfig | None = None,
    wide: bool = False,
    avoid: dict | None = None,
    deadline: float | None = None,
    objective: Callable[[torch.Tensor], torch.Tensor] | None = None,
    order: Order | None = None,
    want: int = 1,
) -> list[Candidate]:
    """Best candidate per (operator, target) pair, best first.

    ``rollout`` is a ``LatentRollout`` (or any object with its interface),
    ``state`` one state of it (for the latent: a batch of one), ``goal`` the
    subgoal compiled by ``rollout.compile``. Pairs whose action precondition
    does not hold in ``state`` are not tried (``tamp.search.applicable``). With ``reach``, the list is the
    first ``want`` candidates found reachable in the walk's ``order`` (default
    best-scored first; ``tamp.search.walk``, ``ReachConfig``);
    it is empty when none is, in "reject" mode (after the wide
    prefilter's second try, ``ReachConfig.widen``). Past ``deadline``
    (``time.perf_counter()``), no further iteration starts, the reach walk
    stops and no retry starts: the call returns what it has (the search's
    time-out then ends the search). ``objective`` maps the (M, L) literal
    probabilities to the (M,) scores CEM maximises (default: the log-probability
    that every literal holds, ``LiteralScorer.score``).
    """
    pairs = applicable(rollout, state, pairs, config.applies)
    if not pairs:
        return []
    run = _CEM(rollout, state, goal, pairs, geometry, rng, config, reach, wide, avoid, deadline, objective, order, want)
    out = run.iterate()
    return out if reach is None else run.reachable()


class _CEM:
    """One CEM call: the samples of every pair, the best candidate per pair, and the pool the reach walk takes."""

    def __init__(self, rollout, state, goal, pairs, geometry, rng, config: CEMConfig, reach: ReachConfig | None,
                 wide: bool, avoid: dict | None, deadline: float | None, objective=None, order: Order | None = None,
                 want: int = 1) -> None:
        self.rollout, self.state, self.goal, self.pairs, self.geometry, self.rng = rollout, state, goal, pairs, geometry, rng
        self.config, self.reach, self.wide, self.avoid, self.deadline = config, reach, wide, avoid, deadline
        self.order, self.want = order or by_score, want
        self.objective = objective or LiteralScorer.score
        self.n = config.samples
        self.thetas = [op.skill.repair(geometry, t, op.skill.propose(geometry, t, rng, self.n)) for op, t in pairs]  # each (n, P_s)
        self.best: list[Candidate | None] = [None] * len(pairs)
        self.pool: list[Candidate] = []  # top candidates of every pair and iteration, for the reachability walk
        self.outside_best: Candidate | None = None  # best-scored sample before the reach prefilter
        self.wide_hit = False  # a sample the narrow prefilter turned down, the wide one would not, reaches the subgoal

    def iterate(self) -> list[Candidate]:
        """The iterations (one batched rollout each, of the pairs still iterating); the best candidate per pair, best
        first."""
        active = list(range(len(self.pairs)))
        for it in range(self.config.iterations):
            if it > 0 and past(self.deadline):
                break  # the best of the iterations done so far; one batched call past the deadline at most
            nxt, probs = self.rollout.rollout(self.state, [self.pairs[p] for p in active], [self.thetas[p] for p in active], self.goal,
                                              geometry=self.geometry)
            score = self.objective(probs).reshape(len(active), self.n)  # (active pairs, n); probs (M, L)
            if self.reach is not None:
                score = self._reach_scores(score, probs, active)
            going_on = active
            if it == 0 and 0 < self.config.narrow < len(active):
                best = score.max(dim=1).values  # (active pairs,)
                going_on = [active[r] for r in torch.argsort(best, descending=True)[: self.config.narrow].tolist()]
            self._keep(it, nxt, score, probs.reshape(len(active), self.n, -1), active, going_on)  # probs (active pairs, n, L)
            active = going_on
        return sorted([c for c in self.best if c is not None], key=lambda c: -c.score)

    def _reach_scores(self, score: torch.Tensor, probs: torch.Tensor, active: list[int]) -> torch.Tensor:
        """Scores with the samples the arm's prefilter turns down rejected."""
        reach, n = self.reach, self.n
        for row, p in enumerate(active):
            op, t = self.pairs[p]
            top = int(torch.argmax(score[row]))
            if self.outside_best is None or float(score[row, top]) > self.outside_best.score:  # kept to explain a total rejection
                self.outside_best = Candidate(op.skill.name, t, self.thetas[p][top].copy(), float(score[row, top]), probs[row * n + top].numpy().copy())
            ok = torch.from_numpy(reach.checker.prefilter(op.skill, self.geometry, t, self.thetas[p], wide=self.wide))
            if self.avoid and (op.skill.name, t) in self.avoid:  # the retry: away from candidates that failed IK
                ok &= torch.from_numpy(~taboo(op.skill, self.thetas[p], self.avoid[(op.skill.name, t)], reach.taboo))
            if reach.widen and not self.wide and not self.wide_hit:  # a sample only the wide test lets through reaches the subgoal
                band = torch.from_numpy(reach.checker.prefilter(op.skill, self.geometry, t, self.thetas[p], wide=True)) & ~ok
                if band.any():
                    least = probs[row * n:(row + 1) * n].min(-1).values  # (n,) each sample's least literal probability
                    self.wide_hit = bool((least[band] > reach.widen_below).any())
            score[row] = torch.where(ok, score[row], torch.full_like(score[row], -torch.inf))
        return score

    def _keep(self, it: int, nxt, score: torch.Tensor, probs: torch.Tensor, active: list[int], going_on: list[int]) -> None:
        """The best candidate per pair and the reach pool from this iteration (rows: the ``active`` pairs); the next
        samples, of the pairs ``going_on``, from its elites."""
        order = torch.argsort(score, dim=1, descending=True)  # (active pairs, n)
        for row, p in enumerate(active):
            op, t = self.pairs[p]
            top = int(order[row, 0])
            if self.best[p] is None or float(score[row, top]) > self.best[p].score:
                self.best[p] = Candidate(op.skill.name, t, self.thetas[p][top].copy(), float(score[row, top]), probs[row, top].numpy().copy(),
                                         self.rollout.select(nxt, row * self.n + top))
            if self.reach is not None:
                for r in order[row, : self.config.keep].tolist():
                    if np.isfinite(float(score[row, r])):
                        self.pool.append(Candidate(op.skill.name, t, self.thetas[p][r].copy(), float(score[row, r]), probs[row, r].numpy().copy(),
                                                   self.rollout.select(nxt, row * self.n + r)))
            if it + 1 < self.config.iterations and p in going_on:
                elite = self.thetas[p][order[row, : self.config.elites].numpy()]
                mean, std = _fit(op.skill, elite, self.config.min_std)
                self.thetas[p] = op.skill.repair(self.geometry, t, _gaussian(op.skill, mean, std, self.rng, self.n))

    def reachable(self) -> list[Candidate]:
        """The reach walk over the pool, the explanation of a total rejection, and the two retries (``cem``'s docstring)."""
        reach = self.reach
        reach.last_failed_ik = {}
        found = reachable_first(self.pool, self.pairs, self.geometry, reach, self.deadline, self.order, self.want) if self.pool else []
        self._explain_outside(found)
        failed_ik = reach.last_failed_ik
        if self._weak(found) and self.avoid is None and reach.taboo > 0 and failed_ik and not past(self.deadline):
            # CEM converged where the arm cannot go: once more, with the neighbourhoods of the failed candidates barred
            again = cem(self.rollout, self.state, self.goal, self.pairs, self.geometry, self.rng, self.config, reach, wide=self.wide,
                        avoid=failed_ik, deadline=self.deadline, objective=self.objective, order=self.order, want=self.want)
            found = self.order(found + again)[: self.want]
        if self._weak(found) and self.wide_hit and not past(self.deadline):
            # nothing it let through both reaches the subgoal and is reachable, and a sample only the wide test lets
            # through does reach it (as the model predicts)
            again = cem(self.rollout, self.state, self.goal, self.pairs, self.geometry, self.rng, self.config, reach, wide=True,
                        deadline=self.deadline, objective=self.objective, order=self.order, want=self.want)
            found = self.order(found + again)[: self.want]
        return found

    def _explain_outside(self, found: list[Candidate]) -> None:
        """The best sample before the reach checks, when it beats what was found: why the arm cannot do it."""
        c, reach = self.outside_best, self.reach
        if c is None or (found and max(f.score for f in found) >= c.score - 1e-6):
            return
        skill = next(op.skill for op, _ in self.pairs if op.skill.name == c.skill)
        if not reach.checker.prefilter(skill, self.geometry, c.target, c.theta[None], wide=self.wide)[0]:
            c.reach = reach.checker.explain_prefilter(skill, self.geometry, c.target, c.theta, wide=self.wide)
        else:
            c.reach = reach.checker.check(skill, self.geometry, c.target, c.theta, paths=False)
        if not c.reach.ok:
            reach.failures.append(c)

    def _weak(self, found: list[Candidate]) -> bool:
        """Nothing reachable that gives every literal more than ``widen_below``."""
        return not any(float(np.min(c.probs, initial=1.0)) > self.reach.widen_below for c in found)
