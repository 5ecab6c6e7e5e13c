"""Cost-bounded iterative deepening over the subgoal graph (IDA*), for long plans and large goals.

Each node of the graph is a state the search reached (its latent state, the
geometry the skills imagine there, the step that led to it, the goal
literals' probabilities). Its cost is ``f = g + w * h`` (``w`` the config's
``weight``; 1 is IDA* proper, more lets a dive that nearly reached the goal
finish before the search widens): ``g`` the steps taken,
``h`` the learned predicates' estimate of the steps still needed: the sum of
``1 - p`` over the goal literals it does not yet satisfy (an unmet literal
counts nearly one when the model is sure it does not hold, less when it
nearly does), divided by the most literals one step has achieved so far in
the search (a step that puts a block on another achieves ``above`` and
``contact`` at once). A satisfied literal of a pair that the goal stacks
(``above a b`` or ``below b a``: ``b`` bears ``a``) counts as unmet, fully,
while the bearer still has an unmet literal of its own (is the first
argument of one): the bearer will move, and what rests on it falls, so a
tower's top block set down first is no progress. That is the goal's
reasonable order, read from its arguments; nothing else orders the literals.
Every iteration is a depth-first search that expands nodes whose ``f`` is
within the bound, best child first; the next bound is the least ``f`` that
the last one cut off. The depth limit (``max_depth``) bounds ``g``.

Expanding a node is one batched CEM for the whole goal over the (skill,
segment) pairs of the objects a literal still open names (``open_pairs``;
moving anything else achieves nothing the goal names), scored by
``progress``: the summed log-probability of its literals,
each one the node does not satisfy counted at no less than the config's
``unmet_floor`` (0.1; 0 is the plain sum, which would prefer a step that
lifts every unmet literal a little to one that achieves two; docs/results.md,
"The search's objective"). Each
pair's best candidate that satisfies a goal literal the node does not and
keeps every literal the node satisfies (protection) is a candidate child,
and the ``branching`` ones with the least ``h`` become children: a literal
counts as achieved when it exceeds the planning threshold and the step raised it
by at least ``RAISED``, or when it exceeds the hold threshold anyway.

A transposition table keys each node's state by the literals it satisfies
and the imagined boxes rounded to ``CELL``; a state reached again by a path
no shorter is not expanded twice, and each node's CEM result is cached, so a
deeper bound repeats no CEM. Work is counted in CEM calls: ``max_expansions``
stops the search after that many, whatever the machine's load, beside the
wall-clock ``timeout``.

With reachability checked, CEM's reach walk checks the candidates in the
order the children are kept (those that make progress, the least ``h``
first) and returns the first ``branching`` the arm can carry out, so the arm
keeps the search's order and its alternatives; where the search ends without
a plan, the planner falls back to the exhaustive subgoal search
(``tamp.search.graph``), which also knows enabling steps.
"""

from __future__ import annotations

import logging
import time

import numpy as np
import torch

from tamp.predicates.thresholds import Thresholds
from tamp.search.cem import Candidate, cem
from tamp.search.clearing import Upright, clearing, objective as clearing_objective
from tamp.search.graph import UNMET_FLOOR, SearchResult, SearchRun, Step, SubgoalSearch

log = logging.getLogger(__name__)

RAISED = 0.05  # a literal a step achieves: above the threshold and raised by at least this (else: above the hold threshold)
CELL = 0.01  # m: imagined boxes equal to this are one state (the transposition table)


def _support(goal_atoms: list) -> tuple[list, list]:
    """Per goal literal: the object bearing its pair in the goal (``above a b`` or ``below b a`` makes ``b`` bear ``a``,
    for every literal of that pair), or None; and the object it moves (its first argument, for a positive literal)."""
    bears: dict[frozenset, str] = {}
    for a in goal_atoms:
        if not a.negated and len(a.args) == 2 and a.predicate in ("above", "below"):
            top, base = a.args if a.predicate == "above" else a.args[::-1]
            bears[frozenset((top, base))] = base
    bearer = [bears.get(frozenset(a.args)) if len(a.args) == 2 else None for a in goal_atoms]
    mover = [a.args[0] if a.args and not a.negated else None for a in goal_atoms]
    return bearer, mover


def progress(literals: int, satisfied: frozenset, floor: float = UNMET_FLOOR):
    """The whole goal's CEM objective from a node that satisfies ``satisfied`` (indices of the ``literals`` goal
    literals): the summed log-probability of the goal literals, each one the node does not satisfy counted at no
    less than ``floor`` (``UNMET_FLOOR``). A literal a step leaves unmet costs at most log(floor), since a later
    step can still achieve it, so a step that achieves two literals outscores one that lifts every unmet literal a little
    (which the plain sum prefers: a block set beside the tower's next block rather than on it); a literal the node
    satisfies keeps its full log-probability (protection), and the confidence of the literals achieved still counts."""
    kept = torch.zeros(literals, dtype=torch.bool)
    kept[sorted(satisfied)] = True

    def score(probs: torch.Tensor) -> torch.Tensor:
        return probs[:, kept].clamp_min(1e-6).log().sum(-1) + probs[:, ~kept].clamp_min(max(floor, 1e-6)).log().sum(-1)
    return score


class _Stop(Exception):
    """The time or work budget ran out."""


class CostSearch(SubgoalSearch):
    """IDA* over the subgoal graph (the module docstring); the same inputs and result as ``SubgoalSearch``."""

    def plan(self, latent, goal_atoms: list, geometry) -> SearchResult:
        return _Run(self, latent, goal_atoms, geometry).search()


class _Run(SearchRun):
    """One search: the graph, the CEM results per node, the transposition table, the best node, the budgets."""

    def __init__(self, owner: CostSearch, latent, goal_atoms: list, geometry) -> None:
        super().__init__(owner, latent, goal_atoms, geometry)
        self.thresholds = Thresholds.of(self.cfg)
        self.children: dict[int, list[int]] = {}  # node -> its children, from its one CEM call
        self.seen: dict[tuple, int] = {}  # state key -> fewest steps it was reached in
        self.bound = 0.0
        self.per_step = 1  # the most goal literals one step has achieved so far (h's divisor)
        self.bearer, self.mover = _support(goal_atoms)
        self.cleared: set[int] = set()  # nodes whose clearing steps were computed (_clear_later)
        self.names = getattr(self.rollout, "names", None)  # segment names (None: a rollout without them, no clearing)
        self.movable = {self.names[t] for _, t in owner.pairs} if self.names else set()
        self.upright = Upright(self.rollout, goal_atoms if self.cfg.clear and self.names else [], self.thresholds.holds,
                               self.movable)
        root = self.g.nodes[0]
        root["satisfied"], root["probs"] = self.upright.drop(root["latent"], root["satisfied"], root["probs"])

    # ------------------------------------------------------------------ the search
    def search(self) -> SearchResult:
        if self.g.nodes[0]["satisfied"] == self.everything:
            return self.finish("solved", 0)
        try:
            self.expand(0)  # the root's children tell h how many literals one step achieves
            self.bound = self.f(0)
            while True:
                self.seen.clear()
                found, next_bound = self.dfs(0)
                if found is not None:
                    return self.finish("solved", found)
                if not np.isfinite(next_bound):
                    return self.finish("no_plan", self.best)
                log.info("cost bound %.2f -> %.2f after %d CEM calls", self.bound, next_bound, self.owner.cem_calls)
                self.bound = next_bound
        except _Stop as stop:
            return self.finish(str(stop), self.best)

    def dfs(self, node: int) -> tuple[int | None, float]:
        """A goal node within the bound below ``node``, or the least cost past the bound met on the way."""
        data = self.g.nodes[node]
        cost = self.f(node)
        if cost > self.bound + 1e-9:
            return None, cost
        if data["satisfied"] >= self.everything:
            return node, cost
        key = self.state_key(node)
        if self.seen.get(key, 1 << 30) < data["depth"] or data["depth"] >= self.cfg.max_depth:
            return None, float("inf")
        self.seen[key] = data["depth"]
        least = float("inf")
        for later in (False, True):  # the node's children; then, once, its clearing steps (where those found nothing)
            if later and node in self.cleared:
                break
            kids = self.expand(node) if not later else self._clear_later(node)
            for child in sorted(kids, key=lambda c: (self.f(c), -float(self.g.nodes[c]["score"]))):
                found, c = self.dfs(child)
                if found is not None:
                    return found, c
                least = min(least, c)
        return None, least

    def _clear_later(self, node: int) -> list[int]:
        """The node's clearing children (``tamp.search.clearing``), computed the first time its other children found
        no goal within the bound, and kept with them from then on."""
        self.cleared.add(node)
        extra = self._clearing(node)
        self.children[node] += extra  # expand(node) ran first
        return extra

    # ------------------------------------------------------------------ costs and states
    def f(self, node: int) -> float:
        """Steps taken plus the steps still needed as the predicates estimate them (``h``), over the most literals one
        step has achieved in this search."""
        data = self.g.nodes[node]
        return data["depth"] + self.cfg.weight * self.h(data["satisfied"], data["probs"]) / self.per_step

    def h(self, satisfied: frozenset, probs: np.ndarray) -> float:
        """The literals still to achieve, undivided: 1 - p for each unmet one, 1 for each unsettled one."""
        unmet = sorted(self.everything - satisfied)
        return float(np.sum(1.0 - probs[unmet])) + len(self.unsettled(satisfied))

    def unsettled(self, satisfied: frozenset) -> list[int]:
        """Satisfied literals whose pair rests on a bearer that an unmet literal will still move."""
        moving = {self.mover[i] for i in self.everything - satisfied if self.mover[i] is not None}
        return [i for i in satisfied if self.bearer[i] is not None and self.bearer[i] in moving]

    def state_key(self, node: int) -> tuple:
        data = self.g.nodes[node]
        geo = data["geometry"]
        return data["satisfied"], tuple(np.round(np.concatenate([geo.lo, geo.hi], axis=1) / CELL).astype(int).ravel())

    def _held(self, probs: np.ndarray) -> frozenset:
        return frozenset(int(i) for i in np.nonzero(probs > self.thresholds.held)[0])

    def achieved(self, parent: dict, probs: np.ndarray, released: frozenset = frozenset()) -> frozenset | None:
        """The literals a child with ``probs`` satisfies, or None when it undoes one its parent satisfied (but for
        ``released`` ones: a clearing step's, ``tamp.search.clearing``)."""
        kept = parent["satisfied"] - released
        if any(probs[i] <= self.thresholds.holds for i in kept):
            return None
        raised = probs - parent["probs"] >= RAISED
        new = {int(i) for i in np.nonzero((probs > self.thresholds.holds) & raised)[0]}
        return frozenset(kept | new | self._held(probs))

    # ------------------------------------------------------------------ expansion
    def check_budget(self) -> None:
        if time.perf_counter() > self.deadline:
            raise _Stop("timeout")
        if self.cfg.max_expansions is not None and self.owner.cem_calls >= self.cfg.max_expansions:
            raise _Stop("budget")

    def expand(self, node: int) -> list[int]:
        """The node's children: one CEM for the whole goal (``open_pairs``); where none of its candidates makes
        progress, one CEM per unmet literal (with the satisfied ones), most probable first. Cached per node; its
        clearing steps come later, where these lead nowhere (``_clear_later``)."""
        if node in self.children:
            return self.children[node]
        data = self.g.nodes[node]
        kids = self._children(node, self._cem(node, self.goal, objective=progress(len(self.goal_atoms), data["satisfied"], self.cfg.unmet_floor)))
        if not kids:
            unmet = sorted(self.everything - data["satisfied"], key=lambda i: -float(data["probs"][i]))
            for i in unmet[: self.cfg.focus]:
                kids += self._children(node, self._cem(node, self.rollout.compile(
                    [self.goal_atoms[k] for k in sorted(data["satisfied"] | {i})]), focus=sorted(data["satisfied"] | {i})))
                if len(kids) >= self.cfg.branching:
                    break
        self.children[node] = kids[: self.cfg.branching]
        self._report(node, kids)
        return self.children[node]

    def _clearing(self, node: int) -> list[int]:
        """Children that take a blocker off an object the goal must move or stack onto, keeping the satisfied
        literals but those the clearing releases; the least ``h`` first."""
        aim = clearing(self, node) if self.cfg.clear else None
        if aim is None:
            return []
        self.check_budget()
        self.owner.cem_calls += 1
        data = self.g.nodes[node]
        keep = sorted(data["satisfied"] - aim.released)
        goal = self.rollout.compile([self.goal_atoms[k] for k in keep] + aim.atoms + aim.watched)
        pairs = [(op, t) for op, t in self.owner.pairs if t in aim.movers]
        pairs = [(op, t) for op, t in pairs if op.skill.lifts] or pairs  # lifted off, not knocked off
        aimed = len(keep) + len(aim.atoms)
        own = {t: len(keep) + np.flatnonzero(np.asarray(aim.movers) == t) for t in set(aim.movers)}  # each mover's aims
        ahead = []
        for c in cem(self.rollout, data["latent"], goal, pairs, data["geometry"], self.owner.rng, self.cfg.cem, self.cfg.reach,
                     deadline=self.deadline, objective=clearing_objective(aimed), want=self.cfg.branching):
            if not np.all(c.probs[own[c.target]] > self.thresholds.holds):
                continue  # still above what it should leave, or set down on another object of the goal
            c.probs = self.rollout.probabilities(c.latent, self.goal)[0].numpy()
            satisfied = self.achieved(data, c.probs, aim.released)
            if satisfied is not None:
                ahead.append((self.h(satisfied, c.probs), -float(c.score), len(ahead), c, satisfied))
        log.info("clearing at node %d: %s, %d children", node, ", ".join(map(str, aim.atoms)), len(ahead))
        return [self.add_child(node, c, satisfied) for *_, c, satisfied in sorted(ahead)[: self.cfg.branching]]

    def _cem(self, node: int, goal, focus: list[int] | None = None, objective=None) -> list[Candidate]:
        """One CEM from the node for ``goal`` (compiled); with ``focus`` (its literals' indices), the candidates'
        probabilities of every goal literal, so that progress is judged on the whole goal. With reachability, the
        walk checks the candidates in the order ``_children`` keeps them (``walk_order``) and returns ``branching``."""
        self.check_budget()
        data = self.g.nodes[node]
        self.owner.cem_calls += 1
        seen: dict[int, np.ndarray] = {}  # id(candidate) -> its whole-goal probabilities, each decoded once per call

        def whole(c: Candidate) -> np.ndarray:
            if focus is None:
                return c.probs
            if id(c) not in seen:
                seen[id(c)] = self.rollout.probabilities(c.latent, self.goal)[0].numpy()
            return seen[id(c)]
        pairs = self.owner.pairs if focus is not None else self.open_pairs(data["satisfied"])
        cands = cem(self.rollout, data["latent"], goal, pairs, data["geometry"], self.owner.rng, self.cfg.cem,
                    self.cfg.reach, deadline=self.deadline, objective=objective, order=self.walk_order(node, whole),
                    want=self.cfg.branching)
        for c in cands:
            c.probs = whole(c)
        return cands

    def open_pairs(self, satisfied: frozenset) -> list:
        """The (skill, segment) pairs of the whole goal's CEM: those on an argument of a literal still to achieve or
        unsettled. Moving anything else achieves nothing the goal names (what stands in the way: the clearing
        steps; the per-literal CEMs keep every pair). Every pair when the rollout has no names."""
        if not self.names:
            return self.owner.pairs
        open_ = (self.everything - satisfied) | set(self.unsettled(satisfied))
        named = {arg for i in open_ for arg in self.goal_atoms[i].args}
        return [(op, t) for op, t in self.owner.pairs if self.names[t] in named] or self.owner.pairs

    def walk_order(self, node: int, whole):
        """The reach walk's order (``tamp.search.walk``): the candidates that make progress on the whole goal, the
        least ``h`` first, as ``_children`` keeps them, so that the arm's check does not narrow the search to the
        best-scored step (e.g. a tower's top block first). ``whole``: a candidate's whole-goal probabilities."""
        if self.cfg.reach is None:
            return None
        data = self.g.nodes[node]

        def order(pool: list[Candidate]) -> list[Candidate]:
            ahead = []
            for k, c in enumerate(pool):
                probs = whole(c)
                satisfied = self.achieved(data, probs)
                if satisfied is not None and len(satisfied) > len(data["satisfied"]):
                    ahead.append((self.h(satisfied, probs), -float(c.score), k, c))
            return [c for *_, c in sorted(ahead)]
        return order

    def _children(self, node: int, cands: list[Candidate]) -> list[int]:
        """The ``branching`` candidates that make progress with the least estimated steps left (``h``; the score breaks
        ties), as children: the score alone favours a step toward many literals, e.g. a tower's top block first."""
        data = self.g.nodes[node]
        ahead = []  # (h, -score, order, candidate, satisfied) of the candidates that make progress
        for c in cands:
            satisfied = self.achieved(data, c.probs)
            if satisfied is None or len(satisfied) <= len(data["satisfied"]):
                continue  # undoes a literal it should keep, or achieves nothing new
            ahead.append((self.h(satisfied, c.probs), -float(c.score), len(ahead), c, satisfied))
            self.per_step = max(self.per_step, len(satisfied) - len(data["satisfied"]))
        return [self.add_child(node, c, satisfied) for *_, c, satisfied in sorted(ahead)[: self.cfg.branching]]

    def add_child(self, node: int, c: Candidate, satisfied: frozenset) -> int:
        sk = self.owner._skills[c.skill]
        data = self.g.nodes[node]
        satisfied, probs = self.upright.drop(c.latent, satisfied, c.probs)  # the step keeps the model's probabilities
        child = self.next_id
        self.next_id += 1
        self.g.add_node(child, satisfied=satisfied, latent=c.latent, geometry=sk.imagine(data["geometry"], c.target, c.theta),
                        action=Step(c.skill, c.target, c.theta, c.probs, c.reach), probs=probs, depth=data["depth"] + 1,
                        score=c.score)
        self.g.add_edge(node, child, score=c.score)
        if (len(satisfied), float(np.log(np.clip(probs, 1e-6, 1)).sum())) > (
                len(self.g.nodes[self.best]["satisfied"]), float(np.log(np.clip(self.g.nodes[self.best]["probs"], 1e-6, 1)).sum())):
            self.best = child
        return child

    def _report(self, node: int, kids: list[int]) -> None:
        data = self.g.nodes[node]
        best = self.g.nodes[self.best]
        log.info("expand node %d (depth %d, %d/%d literals, f %.2f, bound %.2f): %d children after %d CEM calls", node, data["depth"],
                  len(data["satisfied"]), len(self.everything), self.f(node), self.bound, len(kids), self.owner.cem_calls)
        if self.cfg.progress is not None:
            self.cfg.progress({"depth": data["depth"], "bound": self.bound, "expansions": self.owner.cem_calls,
                               "best_satisfied": len(best["satisfied"]), "literals": len(self.everything),
                               "best_p_goal": float(np.prod(best["probs"])), "time_s": time.perf_counter() - self.t0})
