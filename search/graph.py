"""Subgoal graph search with iterative deepening over plan length.

The graph (a ``networkx.DiGraph``) grows from the root, the perceived latent
state (or, for the physics-in-the-loop baseline, the simulator state; see
``tamp.search.cem`` for the rollouts). A node holds the goal literals it
satisfies, its state (key ``latent``), its
imagined geometry and the one-step action that reached it. Expanding a node
with remaining literals ``R`` tries subgoals ``S ∪ T`` for subsets ``T`` of
``R``, larger ``T`` first (at the last level of the current depth limit only
``T = R``, since nothing else can finish in time), each with one batched CEM
over every (skill, segment) pair. A subgoal whose best candidate does not make
every literal of ``S ∪ T`` exceed the threshold fails and is marked visited;
a literal that no step aimed at (at the root: every literal) counts as holding
only above the stricter ``hold_threshold``, so that a goal believed to hold
with probability 0.6 is planned for rather than declared done;
CEM results are cached per (node, subgoal), so deepening the limit reuses all
earlier work.

With reachability checked, a subgoal whose best candidates the arm cannot
carry out may take two steps: an *enabling* step first moves the movable
segment the failed candidate collided with, or moves its target with another
skill when it failed at a pose its parameters do not move (a pick's grasp) or
lay beyond reach; the enabling step keeps the node's satisfied literals and
must make the failed candidate reachable in the geometry it leaves (see
``enable``). Each depth limit is searched without enabling steps first, then
with them. The search stops at the first node that satisfies the whole goal,
at the depth limit, or at the time limit (returning the best partial plan).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from typing import Callable

import networkx as nx
import numpy as np

from tamp.predicates.grounding import LiteralScorer
from tamp.predicates.thresholds import Thresholds
from tamp.search.cem import Candidate, CEMConfig, Operator, ReachConfig, cem


WEIGHT = 3.0  # the cost search's default heuristic weight (tamp.search.cost; docs/results.md, "Long plans")
UNMET_FLOOR = 0.1  # the cost search's CEM counts an unmet goal literal at no less than this probability (tamp.search.cost.progress)


@dataclass
class SearchConfig:
    max_depth: int = 3
    threshold: float = 0.5
    hold_threshold: float = 0.8  # a literal no step aimed at (every literal at the observed root) holds only above this
    max_subsets: int = 32  # subgoal subsets tried per node and depth
    timeout: float = 60.0
    cem: CEMConfig = field(default_factory=CEMConfig)
    reach: ReachConfig | None = None  # reachability inside CEM; None: not checked (--no-reach)
    enable: bool = True  # with reach: a step the arm cannot reach may first have its obstacle or its target moved
    clear: bool = True  # cost search: clearing steps, an object taken off one the goal stacks (tamp.search.clearing)
    branching: int = 3  # cost search: children per node (the best candidates of distinct pairs that make progress)
    focus: int = 4  # cost search: unmet literals tried one at a time where the whole goal's CEM makes no progress
    max_expansions: int | None = None  # a budget of CEM calls, as deterministic as the seed on any machine load
    weight: float = WEIGHT  # cost search: f = g + weight * h (1: IDA*'s shortest plans; more: deeper dives, fewer CEM calls)
    unmet_floor: float = UNMET_FLOOR  # cost search: least probability its CEM counts for an unmet literal (0: the plain sum)
    progress: Callable[[dict], None] | None = None  # called after each expansion of the cost search (depth, bound, expansions, ...)


@dataclass
class Step:
    skill: str
    target: int
    theta: np.ndarray
    probs: np.ndarray  # (L,) goal literal probabilities after this step
    reach: object = None  # tamp.motion.reach.Verdict when checked
    enables: tuple[str, int] | None = None  # an enabling step: the (skill, target) it makes reachable


@dataclass
class SearchResult:
    status: str  # "solved" | "no_plan" | "timeout"
    steps: list[Step]  # the plan, or the best partial plan
    initial_probs: np.ndarray  # (L,)
    graph: nx.DiGraph
    cem_calls: int
    time_s: float

    @property
    def solved(self) -> bool:
        return self.status == "solved"


class _Timeout(Exception):
    pass


class SubgoalSearch:
    def __init__(
        self,
        rollout,
        pairs: list[tuple[Operator, int]],
        config: SearchConfig = SearchConfig(),
        seed: int = 0,
    ) -> None:
        """``rollout``: a ``tamp.search.cem.LatentRollout`` or ``tamp.search.physics.PhysicsRollout``."""
        self.rollout, self.pairs, self.config = rollout, pairs, config
        self._skills = {op.skill.name: op.skill for op, _ in pairs}
        self.rng = np.random.default_rng(seed)
        self.cem_calls = 0

    def plan(self, latent, goal_atoms: list, geometry) -> SearchResult:
        """Search from the root state ``latent`` (a state of the rollout) for ``goal_atoms``."""
        return _Run(self, latent, goal_atoms, geometry).search()

    def _held(self, probs: np.ndarray) -> frozenset:
        """Literals that hold without a step aiming at them: above the hold threshold."""
        return frozenset(int(i) for i in np.nonzero(probs > Thresholds.of(self.config).held)[0])


class SearchRun:
    """What every search run starts from: the goal compiled, the root node (the observed state, the literals that hold
    there), the clock; and how it ends (``finish``: the plan to a node)."""

    def __init__(self, owner: SubgoalSearch, latent, goal_atoms: list, geometry) -> None:
        self.owner, self.cfg, self.rollout = owner, owner.config, owner.rollout
        self.t0 = time.perf_counter()
        self.deadline = self.t0 + self.cfg.timeout
        self.goal_atoms = goal_atoms
        self.goal = self.rollout.compile(goal_atoms)
        self.everything = frozenset(range(len(goal_atoms)))
        self.p0 = self.rollout.probabilities(latent, self.goal)[0].numpy()
        self.g = nx.DiGraph()
        self.root = 0
        self.g.add_node(self.root, satisfied=owner._held(self.p0), latent=latent, geometry=geometry, action=None, probs=self.p0, depth=0)
        self.next_id = 1
        self.best = self.root
        owner.cem_calls = 0

    def finish(self, status: str, node: int) -> SearchResult:
        path = nx.shortest_path(self.g, self.root, node)
        steps = [self.g.nodes[v]["action"] for v in path[1:]]
        return SearchResult(status, steps, self.p0, self.g, self.owner.cem_calls, time.perf_counter() - self.t0)


class _Run(SearchRun):
    """One search: its graph of states, the CEM results per (node, subgoal), the best node so far, the deadline.

    Nodes carry the literals they satisfy, the latent state, the geometry the
    skills imagine there, the step that led to them and the goal literals'
    probabilities. ``expand`` runs one CEM for a subgoal from a node (results
    cached per node and subgoal); ``enable`` tries a step that first moves
    what is in the arm's way; ``dfs`` walks subgoal subsets depth-first within
    a step budget; ``search`` deepens that budget one step at a time.
    """

    def __init__(self, owner: SubgoalSearch, latent, goal_atoms: list, geometry) -> None:
        super().__init__(owner, latent, goal_atoms, geometry)
        self.cache: dict[tuple, int | None] = {}
        self.failed: dict[tuple[int, frozenset], list[Candidate]] = {}  # per expansion: candidates the arm could not carry out

    def search(self) -> SearchResult:
        if self.g.nodes[self.root]["satisfied"] == self.everything:
            return self.finish("solved", self.root)
        try:
            for depth in range(1, self.cfg.max_depth + 1):
                found = self.dfs(self.root, depth)
                if found is None and depth > 1 and self.cfg.reach is not None and self.cfg.enable:
                    found = self.dfs(self.root, depth, enabling=True)  # only when no plan of this length needs none (CEM results are cached)
                if found is not None:
                    return self.finish("solved", found)
        except _Timeout:
            return self.finish("timeout", self.best)
        return self.finish("no_plan", self.best)

    def check_time(self) -> None:
        if time.perf_counter() > self.deadline:
            raise _Timeout

    def better(self, v: int) -> None:
        def key(n: dict) -> tuple:
            return len(n["satisfied"]), float(np.log(np.clip(n["probs"], 1e-6, 1)).sum()), -n["depth"]

        if key(self.g.nodes[v]) > key(self.g.nodes[self.best]):
            self.best = v

    def add_step(self, node: int, skill, target: int, theta: np.ndarray, state, verdict, satisfied: frozenset, geometry,
                 enables: tuple[str, int] | None = None, **edge) -> int:
        """A child of ``node`` reached by one step; it satisfies ``satisfied`` and what holds anyway."""
        probs = self.rollout.probabilities(state, self.goal)[0].numpy()
        child = self.next_id
        self.next_id += 1
        self.g.add_node(child, satisfied=self.owner._held(probs) | satisfied, latent=state, geometry=geometry,
                        action=Step(skill.name, target, theta, probs, verdict, enables=enables), probs=probs,
                        depth=self.g.nodes[node]["depth"] + 1)
        self.g.add_edge(node, child, **edge)
        return child

    def expand(self, node: int, subgoal: frozenset) -> int | None:
        """One step from ``node`` that makes every literal of ``subgoal`` hold (one CEM over every pair)."""
        key = (node, subgoal)
        if key in self.cache:
            return self.cache[key]
        self.check_time()
        cfg, data = self.cfg, self.g.nodes[node]
        sub_idx = sorted(subgoal)
        sub = self.rollout.compile([self.goal_atoms[i] for i in sub_idx])
        self.owner.cem_calls += 1
        before = len(cfg.reach.failures) if cfg.reach is not None else 0
        cands = cem(self.rollout, data["latent"], sub, self.owner.pairs, data["geometry"], self.owner.rng, cfg.cem, cfg.reach,
                    deadline=self.deadline)
        if cfg.reach is not None:
            self.failed[(node, subgoal)] = cfg.reach.failures[before:]
        child = None
        if cands and np.all(cands[0].probs > cfg.threshold):
            c: Candidate = cands[0]
            sk = self.owner._skills[c.skill]
            child = self.add_step(node, sk, c.target, c.theta, c.latent, c.reach, subgoal, sk.imagine(data["geometry"], c.target, c.theta),
                                  subgoal=tuple(sub_idx), score=c.score)
            self.better(child)
        else:
            self.g.add_node(("failed", node, subgoal), visited=True)
            self.g.add_edge(node, ("failed", node, subgoal), subgoal=tuple(sub_idx), failed=True)
        self.cache[key] = child
        return child

    def enable(self, node: int, subgoal: frozenset) -> int | None:
        """Two steps for a subgoal no one step reaches: first move what is in the way, then the step.

        Among the candidates of ``expand(node, subgoal)`` that the model
        expects to reach the subgoal but the arm cannot carry out, one that
        collided with a movable segment may have that segment moved first;
        one that failed at a pose its parameters do not move (a pick's
        grasp) or lay beyond reach may have its target moved by another
        skill first. An enabling step is drawn from its skill's proposals;
        it must keep the literals the node satisfies (as the model
        predicts), be one the arm can carry out, and, in the geometry it
        leaves, get the failed candidate past the key pose it failed at
        (IK). The subgoal is then searched again from the node it leads to,
        so the step after it need not be the failed candidate itself (a
        pick whose grasp the push freed may place elsewhere).
        """
        key = ("enable", node, subgoal)
        if key in self.cache:
            return self.cache[key]
        self.cache[key] = None
        blocked = [f for f in self.failed.get((node, subgoal), []) if np.all(f.probs > self.cfg.threshold) and f.reach is not None]
        tried: set[tuple[str, int]] = set()
        for f in sorted(blocked, key=lambda c: -c.score):
            moves = self._moves_for(f, tried)
            if not moves:
                continue
            self.check_time()
            child = self._enable_with(node, subgoal, f, moves)
            if child is not None:
                self.cache[key] = child
                return child
        return None

    def _moves_for(self, f: Candidate, tried: set[tuple[str, int]]) -> list[tuple[Operator, int]]:
        """The (operator, segment) pairs that might clear the way for the failed candidate ``f`` and were not tried yet."""
        fsk = self.owner._skills[f.skill]
        pairs = self.owner.pairs
        moves = [(op, t) for op, t in pairs if t in f.reach.blocking and t != f.target]
        if f.reach.failed_pose in (*getattr(fsk, "fixed_poses", ()), "object"):
            moves += [(op, t) for op, t in pairs if t == f.target and op.skill.name != f.skill]
        moves = [m for m in moves if (m[0].skill.name, m[1]) not in tried]
        tried |= {(op.skill.name, t) for op, t in moves}
        return moves

    def _enable_with(self, node: int, subgoal: frozenset, f: Candidate, moves: list[tuple[Operator, int]]) -> int | None:
        """The first enabling step among ``moves``' proposals (best-scored first) after which the subgoal is reached."""
        cfg, data = self.cfg, self.g.nodes[node]
        kept = sorted(data["satisfied"])
        keep = self.rollout.compile([self.goal_atoms[i] for i in kept])
        checker, fsk, n = cfg.reach.checker, self.owner._skills[f.skill], cfg.cem.samples
        thetas = [op.skill.repair(data["geometry"], t, op.skill.propose(data["geometry"], t, self.owner.rng, n)) for op, t in moves]
        nxt, probs = self.rollout.rollout(data["latent"], moves, thetas, keep, geometry=data["geometry"])  # (M, L_kept)
        self.owner.cem_calls += 1
        score = LiteralScorer.score(probs)
        checks = 0
        for m in np.argsort(-score.numpy(), kind="stable"):
            if checks >= cfg.reach.max_ik:
                break
            self.check_time()
            if len(kept) and not bool(np.all(probs[m].numpy() > cfg.threshold)):
                break  # sorted by score: none further keeps the satisfied literals either
            op, t = moves[m // n]
            theta = thetas[m // n][m % n]
            if not checker.prefilter(op.skill, data["geometry"], t, theta[None])[0]:
                continue
            checks += 1
            after = op.skill.imagine(data["geometry"], t, theta)
            v = checker.check(fsk, after, f.target, f.theta, paths=False)
            if not (v.ok or v.reached > f.reach.reached):
                continue  # the failed step would still fail where it did (its other poses: searched again below)
            verdict = checker.check(op.skill, data["geometry"], t, theta, paths=True)
            if not verdict.ok:
                continue
            mid = self.add_step(node, op.skill, t, theta.copy(), self.rollout.select(nxt, int(m)), verdict, data["satisfied"], after,
                                enables=(f.skill, f.target), subgoal=tuple(kept), score=float(score[m]), enabling=True)
            return self.expand(mid, subgoal)  # one enabling step per failed candidate
        return None

    def subsets(self, node: int, budget: int) -> list[frozenset]:
        s = self.g.nodes[node]["satisfied"]
        rest = sorted(self.everything - s)
        if budget == 1:
            return [frozenset(self.everything)]
        out = []
        for size in range(len(rest), 0, -1):
            for t in itertools.combinations(rest, size):
                out.append(s | frozenset(t))
                if len(out) >= self.cfg.max_subsets:
                    return out
        return out

    def dfs(self, node: int, budget: int, enabling: bool = False) -> int | None:
        for sub in self.subsets(node, budget):
            child, used = self.expand(node, sub), 1
            if child is None and enabling and budget > 1:
                child, used = self.enable(node, sub), 2
            if child is None:
                continue
            if self.g.nodes[child]["satisfied"] >= self.everything:
                return child
            if budget > used:
                found = self.dfs(child, budget - used, enabling)
                if found is not None:
                    return found
        return None

