"""Task families with known plan lengths: towers, sorting onto a board, lineups, swapping boards, arranged scenes.

``make(family, domain, objects, seed)`` draws one instance: a scene document
(the scene-file YAML of ``tamp.scenefile``), the goal literals, the minimal
number of steps, and a *witness*, a plan of that many pick-and-place steps
that reaches the goal with the fast executors (``tests/test_families.py``
carries each family's witness out and checks the goal by ground truth).

* ``tower`` (table): k blocks apart on the table; goal: each ``on`` the one
  before (the domain's derived predicate: ``above`` and ``contact``). Every block but the
  first must move: k-1 steps.
* ``sort`` (shelf): k objects on another board; goal: all ``on`` one board. k steps.
* ``lineup`` (table): k objects; goal: a chain of ``left`` in the reverse of
  their order across the view. Two objects that stay put keep their order, so
  all but one must move: k-1 steps.
* ``swap`` (shelf): the objects of two boards change boards. Each must move:
  k steps. Boards of five spots: up to 8 objects, 4 or 5 a board; the
  witness takes them in turns so that each lands on a free spot.
* ``reverse`` (table): k blocks stand in towers of at most ``REVERSE_HEIGHT``
  (as even as the count allows); goal: each tower upside down, its top block
  at the bottom. Every block's support changes, so each moves: k steps. The
  first step of each tower achieves no goal literal (its top block must come
  off first): the cost search's clearing steps (``tamp.search.clearing``).
* ``arrange`` (table or shelf): the final state of k random steps that the
  Panda can carry out, as a fully specified goal (every relation that changed
  and, up to 20 literals, relations that must be kept; ``tamp.bench.trials``).
  The k random steps are the witness, so k is an upper bound on the minimal
  plan, not always the minimum.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

FAMILIES = ("tower", "sort", "lineup", "swap", "reverse", "arrange")
DOMAIN_OF = {"tower": ("table",), "lineup": ("table",), "sort": ("shelf",), "swap": ("shelf",), "reverse": ("table",),
             "arrange": ("table", "shelf")}
OBJECTS = {"tower": (2, 6), "lineup": (2, 5), "sort": (1, 5), "swap": (2, 8), "reverse": (2, 8), "arrange": (1, 8)}  # what fits
REVERSE_HEIGHT = 4  # the tallest tower a reverse instance starts from
TABLE = {"name": "table", "kind": "table", "position": [0.65, 0.0], "size": [0.8, 0.6, 0.6], "yaw": 0.0}
TABLE_AREA = ((0.42, 0.88), (-0.24, 0.24))  # x, y (m) where objects are set down
SHELF = {"kind": "shelf", "position": [0.75, 0.0], "yaw": 3.14159, "width": 0.75, "depth": 0.35, "boards": [0.15, 0.5]}
# offsets (m) across a board where objects stand: 11 cm apart (SPACING), and no nearer the side panels than the
# Panda's hand can come through the open side (at 26 cm out, a block's centre 9.5 cm from a panel's inner face, the
# hand closing across a block in the lower compartment meets the panel: tests/test_families.py)
SHELF_SPOTS = [-0.22, -0.11, 0.0, 0.11, 0.22]
SPACING = 0.11  # m between the centres of objects set down apart
LINE_STEP = 0.10  # m between neighbours of a lineup
MAX_LITERALS = 20


class FamilyError(ValueError):
    """A request no instance satisfies (a tower of one block, more objects than fit)."""


@dataclass
class Instance:
    name: str
    family: str
    domain: str
    seed: int
    objects: int
    min_steps: int  # the fewest steps that reach the goal (for arrange: the random steps that made it, an upper bound)
    goal: list[str]  # literals as PDDL
    scene: dict[str, Any] = field(repr=False)  # the scene file's document
    witness: list[dict[str, Any]] = field(default_factory=list, repr=False)  # {skill, object, params}: a plan of min_steps steps
    exact: bool = True  # min_steps is the minimum (False: an upper bound)

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("scene")
        return d


def check_request(family: str, domain: str, objects: int) -> None:
    if family not in FAMILIES:
        raise FamilyError(f"unknown family {family!r}; known: {', '.join(FAMILIES)}")
    if domain not in DOMAIN_OF[family]:
        raise FamilyError(f"family {family!r} is a {' or '.join(DOMAIN_OF[family])} family, not {domain}")
    lo, hi = OBJECTS[family]
    if not lo <= objects <= hi:
        raise FamilyError(f"--objects {objects}: a {family} takes {lo} to {hi} objects")


def make(family: str, domain: str, objects: int, seed: int, steps: int = 3) -> Instance:
    """One instance of the family (the module docstring), drawn from ``seed``; ``steps``: arrange's random steps."""
    check_request(family, domain, objects)
    rng = np.random.default_rng([seed, FAMILIES.index(family), objects])
    name = f"{family}{objects}_s{seed}"
    if family == "arrange":
        if not 1 <= steps <= 8:
            raise FamilyError(f"--steps {steps}: an arrangement takes 1 to 8 random steps")
        return _arrange(f"arrange{objects}x{steps}_{domain}_s{seed}", domain, objects, seed, steps)
    build = {"tower": _tower, "sort": _sort, "lineup": _lineup, "swap": _swap, "reverse": _reverse}[family]
    return build(name, objects, seed, rng)


def _block(name: str, side: float, **where: Any) -> dict[str, Any]:
    return {"name": name, "size": [round(float(side), 3)] * 3, **where}


def _spots(rng: np.random.Generator, n: int, avoid=lambda p: False) -> list[np.ndarray]:
    """``n`` points of the table area at least ``SPACING`` apart (and not where ``avoid`` says)."""
    (x0, x1), (y0, y1) = TABLE_AREA
    for _ in range(200):
        pts: list[np.ndarray] = []
        for _ in range(400):
            p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
            if not avoid(p) and all(np.linalg.norm(p - q) >= SPACING for q in pts):
                pts.append(p)
                if len(pts) == n:
                    return pts
    raise FamilyError(f"no room for {n} objects {SPACING} m apart on the table")


def _table_scene(seed: int, objects: list[dict]) -> dict[str, Any]:
    return {"domain": "table", "camera": {"seed": int(seed)}, "fixtures": [dict(TABLE)], "objects": objects}


def _release(x: float, y: float, top: float, side: float, yaw: float = 0.0) -> list[float]:
    """pick_place parameters that set a cube of ``side`` down on a surface at height ``top`` with its centre over (x, y)."""
    return [round(float(x), 4), round(float(y), 4), round(float(top + side / 2 + 0.003), 4), round(float(yaw), 4)]


def _tower(name: str, k: int, seed: int, rng: np.random.Generator) -> Instance:
    sides = sorted(rng.uniform(0.045, 0.06, size=k), reverse=True)  # wider blocks lower
    spots = _spots(rng, k)
    blocks = [_block(f"block_{i}", s, on="table", at=[round(float(p[0]), 3), round(float(p[1]), 3)]) for i, (s, p) in enumerate(zip(sides, spots))]
    goal = [f"(on block_{i} block_{i - 1})" for i in range(1, k)]
    top = TABLE["size"][2] + round(sides[0], 3)
    x, y = blocks[0]["at"]
    witness = []
    for i in range(1, k):
        s = round(sides[i], 3)
        witness.append({"skill": "pick_place", "object": f"block_{i}", "params": _release(x, y, top, s)})
        top += s
    return Instance(name, "tower", "table", seed, k, k - 1, goal, _table_scene(seed, blocks), witness)


def _reverse(name: str, k: int, seed: int, rng: np.random.Generator) -> Instance:
    n = -(-k // REVERSE_HEIGHT)  # towers
    heights = [k // n + (t < k % n) for t in range(n)]
    spots = _spots(rng, 2 * n)  # where the towers stand, and where each is rebuilt
    sides = rng.uniform(0.045, 0.06, size=k)
    blocks, goal, witness, first = [], [], [], 0
    for t, h in enumerate(heights):
        ids = list(range(first, first + h))  # bottom to top
        for level, i in enumerate(ids):
            where = {"on": "table", "at": [round(float(spots[t][0]), 3), round(float(spots[t][1]), 3)]} if level == 0 else {"on": f"block_{i - 1}"}
            blocks.append(_block(f"block_{i}", sides[i], **where))
        goal += [f"(on block_{i} block_{i + 1})" for i in ids[:-1]]
        x, y = (round(float(v), 3) for v in spots[n + t])
        top = TABLE["size"][2]
        for i in reversed(ids):  # the top block first, onto the new spot; each next one onto it
            s = round(float(sides[i]), 3)
            witness.append({"skill": "pick_place", "object": f"block_{i}", "params": _release(x, y, top, s)})
            top += s
        first += h
    return Instance(name, "reverse", "table", seed, k, k, goal, _table_scene(seed, blocks), witness)


def _view_right(scene: dict) -> np.ndarray:
    """The unit horizontal direction (world x, y) that the scene's camera sees as right."""
    from tamp.scenefile import spec_from_document

    probe = {**scene, "objects": [_block("probe", 0.05, on="table")]}  # the camera does not depend on the objects
    cam = spec_from_document(probe).camera
    f = np.asarray(cam.target, float)[:2] - np.asarray(cam.eye, float)[:2]
    f /= np.linalg.norm(f)
    return np.array([f[1], -f[0]])


def _lineup(name: str, k: int, seed: int, rng: np.random.Generator) -> Instance:
    right = _view_right(_table_scene(seed, []))
    centre = np.array([np.mean(TABLE_AREA[0]), np.mean(TABLE_AREA[1])])
    anchor_at = centre + rng.uniform(-0.03, 0.03, size=2)
    line = lambda p: abs(float(right[0] * (p - anchor_at)[1] - right[1] * (p - anchor_at)[0])) < 0.08  # noqa: E731  the lineup's band stays free
    others = _spots(rng, k - 1, avoid=lambda p: line(p) or np.linalg.norm(p - anchor_at) < SPACING)
    pts = [anchor_at, *others]
    sides = rng.uniform(0.045, 0.06, size=k)
    objs = [_block(f"block_{i}", s, on="table", at=[round(float(p[0]), 3), round(float(p[1]), 3)]) for i, (s, p) in enumerate(zip(sides, pts))]
    order = sorted(range(k), key=lambda i: -float(np.dot(pts[i], right)))  # right to left now: the goal runs left to right
    goal = [f"(left block_{a} block_{b})" for a, b in zip(order, order[1:])]
    p = order.index(0)  # block_0 (the anchor) stays; the others line up beside it
    witness = [{"skill": "pick_place", "object": f"block_{i}",
                "params": _release(*(anchor_at + (j - p) * LINE_STEP * right), TABLE["size"][2], round(float(sides[i]), 3))}
               for j, i in enumerate(order) if i != 0]
    return Instance(name, "lineup", "table", seed, k, k - 1, goal, _table_scene(seed, objs), witness)


def _shelf_scene(seed: int, objects: list[dict]) -> dict[str, Any]:
    return {"domain": "shelf", "camera": {"seed": int(seed)}, "fixtures": [dict(SHELF)], "objects": objects}


def _board_point(scene: dict, board: int, offset: float) -> tuple[float, float, float]:
    """World (x, y) of a spot ``offset`` across board ``board`` of the scene's shelf, and the board's top (m)."""
    from tamp.scenefile import spec_from_document

    spec = spec_from_document({**scene, "objects": [_block("probe", 0.05, on="shelf_board_0")]})
    b = next(b for b in spec.bodies if b.name == f"shelf_board_{board}")
    yaw = SHELF["yaw"]
    x = b.position[0] - np.sin(yaw) * offset
    y = b.position[1] + np.cos(yaw) * offset
    return float(x), float(y), float(b.position[2] + b.size[2] / 2)


def _sort(name: str, k: int, seed: int, rng: np.random.Generator) -> Instance:
    target = int(rng.integers(2))
    other = 1 - target
    spots = rng.permutation(len(SHELF_SPOTS))[:k]
    sides = rng.uniform(0.045, 0.06, size=k)
    objs = [_block(f"block_{i}", s, on=f"shelf_board_{other}", offset=[0.0, float(SHELF_SPOTS[j])]) for i, (s, j) in enumerate(zip(sides, spots))]
    scene = _shelf_scene(seed, objs)
    goal = [f"(on block_{i} shelf_board_{target})" for i in range(k)]
    witness = []
    for i, j in enumerate(rng.permutation(len(SHELF_SPOTS))[:k]):
        x, y, top = _board_point(scene, target, SHELF_SPOTS[j])
        witness.append({"skill": "pick_place", "object": f"block_{i}", "params": _release(x, y, top, round(float(sides[i]), 3))})
    return Instance(name, "sort", "shelf", seed, k, k, goal, scene, witness)


def _swap(name: str, k: int, seed: int, rng: np.random.Generator) -> Instance:
    n0 = (k + 1) // 2  # on board 0; the rest on board 1
    spots = len(SHELF_SPOTS)
    if n0 > spots or k >= 2 * spots:
        raise FamilyError(f"--objects {k}: a swap needs a free spot on the boards and at most {spots} objects a board")
    on = [sorted(rng.permutation(spots)[:n].tolist()) for n in (n0, k - n0)]
    sides = rng.uniform(0.045, 0.06, size=k)
    where = [(0, s) for s in on[0]] + [(1, s) for s in on[1]]
    objs = [_block(f"block_{i}", sd, on=f"shelf_board_{b}", offset=[0.0, float(SHELF_SPOTS[s])]) for i, (sd, (b, s)) in enumerate(zip(sides, where))]
    scene = _shelf_scene(seed, objs)
    goal = [f"(on block_{i} shelf_board_{1 - b})" for i, (b, _) in enumerate(where)]
    witness = []
    for i, (board, spot) in _swap_order(where, spots):
        x, y, top = _board_point(scene, board, SHELF_SPOTS[spot])
        witness.append({"skill": "pick_place", "object": f"block_{i}", "params": _release(x, y, top, round(float(sides[i]), 3))})
    return Instance(name, "swap", "shelf", seed, k, k, goal, scene, witness)


def _swap_order(where: list[tuple[int, int]], spots: int) -> list[tuple[int, tuple[int, int]]]:
    """Each object once to a free spot of the other board, ``(object, (board, spot))`` in order: the object whose
    target board has the most free spots goes next. With at most ``spots`` objects a board and one spot free, one
    always has a free spot to go to, so every object moves exactly once."""
    taken = [{s for b, s in where if b == board} for board in (0, 1)]
    left, order = list(range(len(where))), []
    while left:
        i = max(left, key=lambda j: (spots - len(taken[1 - where[j][0]]), -j))
        board, spot = 1 - where[i][0], where[i][1]
        free = [s for s in range(spots) if s not in taken[board]]
        assert free, "a swap with no free spot"  # ruled out by the caller's check
        to = min(free, key=lambda s: (abs(s - spot), s))
        taken[where[i][0]].discard(spot)
        taken[board].add(to)
        order.append((i, (board, to)))
        left.remove(i)
    return order


def _arrange(name: str, domain: str, n: int, seed: int, k: int) -> Instance:
    """The first trial of ``k`` random arm-achievable steps in a scene of ``n`` objects whose goal has as many literals
    as it can, up to ``MAX_LITERALS`` (``tamp.bench.trials``)."""
    from tamp.bench.trials import trials

    for lits in (MAX_LITERALS, 16, 12, 8):
        for t in trials(domain, k, seed, literals=lits, objects=(n, n), fill=True, max_episodes=12, arm=True):
            rec = t.record
            scene = {"family": {"domain": domain, "seed": int(seed + 1000 * k), "episode": int(t.episode), "attempt": int(rec.attempt),
                                "objects": [n, n]}}
            witness = [{"skill": str(rec.action_skill[s]), "object": rec.names[int(rec.action_target[s])],
                        "params": [round(float(v), 5) for v in rec.action_params[s] if np.isfinite(v)]} for s in range(rec.n_steps)]
            return Instance(name, "arrange", domain, seed, n, k, [a.pddl_str() for a in t.goal], scene, witness, exact=False)
    raise FamilyError(f"no arrangement of {k} arm-achievable steps among {n} objects with a goal of 8 or more literals (seed {seed})")


def problem_text(inst: Instance) -> str:
    """The instance's PDDL problem, its scene beside it in ``../scenes/``."""
    movable = sorted({lit.split()[1].strip("()") for lit in inst.goal} | {f"block_{i}" for i in range(inst.objects)}
                     if inst.family != "arrange" else _arrange_objects(inst), key=_natural)
    fixtures = ["table"] if inst.domain == "table" else ["shelf_frame", "shelf_board_0", "shelf_board_1"]
    length = f"minimal plan {inst.min_steps} step{'s' * (inst.min_steps != 1)}" if inst.exact else \
        f"made by {inst.min_steps} random step{'s' * (inst.min_steps != 1)} (a plan needs at most as many)"
    goal = "\n    ".join(inst.goal)
    return (f"; {inst.family} of {inst.objects} object{'s' * (inst.objects != 1)} (seed {inst.seed}): {len(inst.goal)} literals, {length}.\n"
            f"; written by: tamp problems --family {inst.family} --domain {inst.domain} --objects {inst.objects} --seed {inst.seed}"
            f"{f' --steps {inst.min_steps}' if inst.family == 'arrange' else ''}\n"
            f"; @scene ../scenes/{inst.name}.yaml\n"
            f"(define (problem {inst.name}) (:domain {inst.domain})\n"
            f"  (:objects {' '.join(movable)} - movable {' '.join(fixtures)} - fixture)\n"
            f"  (:init)  ; perceived from the scene, not written\n"
            f"  (:goal (and\n    {goal})))\n")


def _natural(name: str) -> tuple:
    head, _, tail = name.rpartition("_")
    return (head, int(tail)) if tail.isdigit() else (name, -1)


def _arrange_objects(inst: Instance) -> set[str]:
    from tamp.scenefile import spec_from_document

    return {b.name for b in spec_from_document(inst.scene).bodies if b.movable}


def write(instances: list[Instance], out: str | Path, domain_file: str | Path) -> Path:
    """Scene files, problems and ``index.json`` (merged with an index already there) under ``out``; returns the index."""
    import json

    import yaml

    from tamp.io import atomic_write_bytes, atomic_write_json

    out = Path(out)
    (out / "scenes").mkdir(parents=True, exist_ok=True)
    (out / "problems").mkdir(parents=True, exist_ok=True)
    if not (out / "domain.pddl").exists():
        atomic_write_bytes(out / "domain.pddl", Path(domain_file).read_bytes())
    index_path = out / "index.json"
    index = json.loads(index_path.read_text()) if index_path.exists() else {"instances": []}
    names = {i.name for i in instances}
    index["instances"] = [e for e in index["instances"] if e["name"] not in names]
    for inst in instances:
        head = f"# {inst.family} of {inst.objects} objects, seed {inst.seed} (tamp problems); goal and plan length in ../problems/{inst.name}.pddl\n"
        atomic_write_bytes(out / "scenes" / f"{inst.name}.yaml", (head + yaml.safe_dump(inst.scene, sort_keys=False, default_flow_style=None)).encode())
        atomic_write_bytes(out / "problems" / f"{inst.name}.pddl", problem_text(inst).encode())
        index["instances"].append({**inst.to_json(), "problem": f"problems/{inst.name}.pddl", "scene": f"scenes/{inst.name}.yaml"})
    index["instances"].sort(key=lambda e: e["name"])
    atomic_write_json(index_path, index)
    return index_path
