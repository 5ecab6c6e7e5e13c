"""Clearing steps for the cost search: a step that achieves no goal literal itself, but takes an object off one that
the goal still has to move or to stack something onto.

A pick-and-place carries what rests on the object it moves, and a block set onto another lands on whatever already
stands there. So a goal that stacks objects in another order than they stand cannot be reached one literal at a
time: a tower rebuilt upside down (``(on block_0 block_1)`` with ``block_1`` resting on ``block_0``), or the
Sussman anomaly (``block_2`` on ``block_0``; goal ``block_0`` on ``block_1`` on ``block_2``). The first step of
either achieves no goal literal, so the cost search, whose children must each achieve one (``tamp.search.cost``),
finds none there.

Where a node's other children lead to no goal within the search's cost bound (or it has none), the learned
predicates say what is in the way: for every unmet stacking literal (``above a b``, or ``below b a``), each
movable segment ``x`` predicted ``above`` ``a`` (what would ride along) or ``above`` ``b`` (where ``a`` would
land) with no fixture between them (a block on a shelf's upper board is above one on the lower board, and the
board is between them: in nobody's way), unless the goal itself wants ``x`` above it; of those, the ones with
nothing predicted over them (the top of a stack: a step lifts one object rather than a stack). One CEM over the pairs of those segments, with the skills
that lift their target (``Skill.lifts``: pick-and-place; a push knocks a block off a stack where it may land
anywhere, and the model's predictions of that are its least reliable), then aims at ``(not (above x y))`` for
each of them, and for every other object ``y`` of an unmet stacking literal (a blocker set down on the next block
of the goal blocks that one), together with the goal literals the node satisfies (protection). Every candidate
that leaves its segment above none of them and keeps what must be kept becomes a child, kept beside the node's
other children from then on (a step that seems to achieve a literal may lead nowhere: a block set beside a tower
can look ``above`` and in ``contact`` with the one over it). This is computed once per node, and only there, so a
search whose steps each achieve a literal spends nothing on it.

Many steps clear alike (a placement anywhere free), and their outcomes are not equally predictable. So CEM's
objective adds the log-probability that every relation of a moving segment with every other segment is what the
model decides it is (the log of the larger of ``p`` and ``1 - p``, summed): the step whose whole outcome the model
is surest of. Literals of a cleared pair (``block_0`` and ``block_1`` touch, but the wrong way up) and those the
search counts as unsettled (their bearer must still move) are not kept: clearing undoes them by design. Nothing
here is specific to towers: the blockers come from the predicted relations and the goal's arguments only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from tamp.predicates import GroundAtom

STACKING = {"above": False, "below": True}  # predicate -> whether its arguments are (base, top)


@dataclass
class Clearing:
    """What a node's clearing CEM aims at: ``atoms``, ``(not (above x y))`` for each blocker ``x`` and each object
    ``y`` it blocks or the goal stacks (it must not land on another one), with ``movers`` (``x``'s index, per
    atom); the goal literals it may undo (``released``); and every relation of a blocker with every other segment
    (``watched``, for the certainty of the outcome)."""

    atoms: list[GroundAtom]
    movers: list[int]
    released: frozenset
    watched: list[GroundAtom]


def objective(aimed: int):
    """CEM's scores (M,) from probabilities (M, L) of ``aimed`` literals and then the watched relations: the summed
    log-probability of the aimed ones and of the decided value of every watched one."""
    def score(probs: torch.Tensor) -> torch.Tensor:
        sure = torch.maximum(probs[:, aimed:], 1.0 - probs[:, aimed:])
        return probs[:, :aimed].clamp_min(1e-6).log().sum(-1) + sure.clamp_min(1e-6).log().sum(-1)
    return score


def stacked(goal_atoms: list[GroundAtom]) -> list[tuple[str, str] | None]:
    """Per goal literal: (top, base) of a positive stacking literal, else None."""
    out: list[tuple[str, str] | None] = []
    for a in goal_atoms:
        if a.negated or a.predicate not in STACKING or len(a.args) != 2:
            out.append(None)
        else:
            out.append(tuple(a.args[::-1]) if STACKING[a.predicate] else tuple(a.args))
    return out


class Upright:
    """Which goal literals stand the wrong way up: the stacking and ``contact`` literals of a pair the goal stacks
    (``top`` on ``base``, both movable) while the model predicts ``base`` above ``top``. (A shelf's upper board is
    above every block on the lower one: a fixture never counts.) ``block_0`` and ``block_1`` in contact count for
    ``(on block_0 block_1)`` only once ``block_1`` no longer stands on ``block_0``, so no step has to keep that
    contact."""

    def __init__(self, rollout, goal_atoms: list[GroundAtom], threshold: float, movable: set[str]) -> None:
        pairs = stacked(goal_atoms)
        flips = sorted({p for p in pairs if p is not None and set(p) <= movable})  # a board above a block stacks nothing
        self.rollout, self.threshold = rollout, threshold
        self.atoms = [GroundAtom("above", (base, top)) for top, base in flips]
        self.goal = rollout.compile(self.atoms) if self.atoms else None
        touching = [frozenset(a.args) if not a.negated and a.predicate in (*STACKING, "contact") and len(a.args) == 2 else None
                    for a in goal_atoms]
        self.of = [[k for k, t in enumerate(touching) if t == frozenset(f)] for f in flips]  # goal literals per flipped pair

    def drop(self, latent, satisfied: frozenset, probs: np.ndarray) -> tuple[frozenset, np.ndarray]:
        """``satisfied`` without the literals of pairs predicted the wrong way up in ``latent``, and ``probs`` with
        theirs at 0 (the search's ``h`` counts each of them as a whole step's work, however sure the contact)."""
        if self.goal is None:
            return satisfied, probs
        p = self.rollout.probabilities(latent, self.goal)[0].numpy()
        wrong = sorted({k for q, ks in zip(p, self.of) if q > self.threshold for k in ks})
        if not wrong:
            return satisfied, probs
        probs = np.array(probs, copy=True)
        probs[wrong] = 0.0
        return satisfied - frozenset(wrong), probs


def suspects(goal_atoms: list[GroundAtom], unmet, names: list[str], movable: set[str]) -> list[GroundAtom]:
    """``(above x y)`` for every movable object ``y`` an unmet stacking literal moves or stacks onto and every movable
    ``x`` the goal does not want above ``y`` (directly or higher up the same stack); the predicted ones among them are
    the blockers. A fixture (a board, the table) is no end: an object set onto it lands beside what stands there."""
    pairs = stacked(goal_atoms)
    wanted = {p for p in pairs if p is not None}
    while True:  # what the goal stacks on what, higher up included
        more = {(a, d) for a, b in wanted for c, d in wanted if b == c} - wanted
        if not more:
            break
        wanted |= more
    ends = []
    for i in sorted(unmet):
        if pairs[i] is not None:
            ends += [y for y in pairs[i] if y not in ends and y in movable]
    return [GroundAtom("above", (x, y)) for y in ends for x in names
            if x != y and x in movable and (x, y) not in wanted]


def stacked_over(run, latent, movable: list[str]) -> set[tuple[str, str]]:
    """(x, z) for each two movable segments where the model predicts ``x`` ``above`` ``z`` with no fixture between
    them (none that ``x`` is above and that is above ``z``): a block on a shelf's upper board is above one on the
    lower board, and the board stands between them."""
    pairs = [(x, z) for x in movable for z in movable if x != z]
    if not pairs:
        return set()
    fixtures = [f for f in run.names if f not in set(movable)]
    atoms = [GroundAtom("above", pr) for pr in pairs]
    atoms += [GroundAtom("above", (x, f)) for x in movable for f in fixtures] + [GroundAtom("above", (f, z)) for f in fixtures for z in movable]
    p = run.rollout.probabilities(latent, run.rollout.compile(atoms))[0].numpy() > run.thresholds.holds
    above = {a.args for a, q in zip(atoms, p) if q}
    return {(x, z) for x, z in pairs if (x, z) in above and not any((x, f) in above and (f, z) in above for f in fixtures)}


def riders(on: set[tuple[str, str]], ends) -> set[tuple[str, str]]:
    """(x, y) for each ``y`` of ``ends`` and each ``x`` over it, directly or over what is over it (``on``:
    ``stacked_over``)."""
    out = set()
    for y in ends:
        below = {y}
        while True:
            more = {x for x, z in on if z in below} - below
            if not more:
                break
            below |= more
        out |= {(x, y) for x in below - {y}}
    return out


def _clear_tops(on: set[tuple[str, str]], blockers: list[str]) -> list[str]:
    """The blockers nothing is predicted over (all of them when none is clear): a clearing step lifts one
    object, not a stack, whose move the model predicts less surely and a hand carries less safely."""
    covered = {z for _, z in on}
    return [x for x in blockers if x not in covered] or blockers


def clearing(run, node: int) -> Clearing | None:
    """The clearing aims of ``node`` of a cost-search run (``tamp.search.cost._Run``), or None when nothing blocks."""
    names, movable = run.names, run.movable
    if names is None:
        return None
    data = run.g.nodes[node]
    cands = suspects(run.goal_atoms, run.everything - data["satisfied"], names, movable)
    if not cands:
        return None
    on = stacked_over(run, data["latent"], sorted(movable))
    carried = riders(on, {a.args[1] for a in cands})
    blocking = [a for a in cands if tuple(a.args) in carried]
    if not blocking:
        return None
    cleared = {frozenset(a.args) for a in blocking}
    pairs_of = [frozenset(a.args) if len(a.args) == 2 else None for a in run.goal_atoms]
    released = frozenset(i for i in data["satisfied"] if pairs_of[i] in cleared) | frozenset(run.unsettled(data["satisfied"]))
    index = {n: k for k, n in enumerate(names)}
    movers = _clear_tops(on, sorted({a.args[0] for a in blocking}))
    aims = [a for a in cands if a.args[0] in movers]  # off what it blocks, and off every other object the goal stacks
    relations = getattr(run.rollout, "relations", None) or ["above"]
    watched = [GroundAtom(r, (x, z)) for x in movers for z in names if z != x for r in relations]
    return Clearing([GroundAtom("above", a.args, True) for a in aims], [index[a.args[0]] for a in aims], released, watched)
