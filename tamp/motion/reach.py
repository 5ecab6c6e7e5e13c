"""Reachability of skill candidates: key tool poses by IK, then joint paths between them.

A skill names the key tool poses of one candidate (``Skill.key_poses``): for
pick-and-place pre-grasp, grasp, lift, pre-place, place, retreat; for a push
pre-push, push start, push end, retreat. Each comes with how the tool gets
there (``free``: an OMPL path; ``linear``: a straight Cartesian line), what it
may touch on the way, and what the gripper does on arrival. A candidate is
checked cheap-first:

1. ``prefilter`` (vectorised, every CEM sample): the skill's reach points lie
   within the arm's reach sphere about the shoulder, and the skill's own
   ``feasible`` rule holds (e.g. no outward push from behind in a shelf).
   ``wide=True`` also lets a reach point through whose hand flange lies
   inside the sphere (``TOOL_OFFSET`` back along a tool pointing down, or in
   a shelf horizontally out through the open side): the horizontal hand
   reaches points up to 10 cm beyond it. CEM tries it second, when nothing
   the narrow test lets through is both reachable and expected to reach the
   subgoal (``tamp.search.cem.ReachConfig.widen``);
2. ``check(..., paths=False)``: a collision-free IK solution for every key pose;
3. ``check(..., paths=True)`` (only the candidates CEM would return): the
   whole motion from the stow pose and back, free segments by RRTConnect,
   linear ones by IK tracking, within a budget of collision checks
   (``path_checks``: the same verdict for the same seed on a busy machine as
   on an idle one) and a wall-clock limit (``path_budget_s``, the safety net;
   reaching it is reported as ``timeout``).

Verdicts are cached per plan (keyed by the geometry, skill, target and the
parameters rounded to 1 mm / 0.01 rad).
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tamp.motion.collision import CollisionScene, Held
from tamp.motion.panda import READY, REACH, TOOL_OFFSET, RobotBase
from tamp.motion.paths import plan_free, plan_linear


REACH_MARGIN = 0.02  # m: the prefilter keeps reach points this far inside the reach sphere
PATH_CHECKS = 6000  # collision checks for one candidate's whole motion (one check: about 0.1 ms of CPU)
PATH_BUDGET_S = 5.0  # s of wall clock for one candidate's whole motion: the safety net behind PATH_CHECKS


@dataclass(frozen=True)
class MotionContext:
    """How the scene may be approached: ``approach`` "top" or "front"; ``front`` unit xy out of a shelf's open side; ``front_plane`` a point on it."""

    approach: str = "top"
    front: tuple[float, float] = (-1.0, 0.0)
    front_plane: tuple[float, float] = (0.0, 0.0)
    boards: tuple = ()  # the known fixed boards: (outline ((x, y) corners), underside z), from the scene's fixtures

    @classmethod
    def from_spec(cls, spec) -> "MotionContext":
        from tamp.geometry import box_corners, convex_hull_2d, quat_to_matrix

        f = np.asarray(spec.front, float)
        plane = np.asarray(spec.front_origin, float) + spec.front_offset * f
        boards = []
        for b in spec.bodies:  # the camera may see little of a board above an object (its front edge): the arm knows the shelf
            if b.movable or b.kind != "shelf_board":
                continue
            c = box_corners(np.asarray(b.position, float), 0.5 * np.asarray(b.size, float), quat_to_matrix(np.asarray(b.orientation, float)))
            boards.append((tuple(map(tuple, convex_hull_2d(c[:, :2]).tolist())), float(c[:, 2].min())))
        return cls(spec.approach, tuple(map(float, f)), tuple(map(float, plane)), tuple(boards))

    def outside(self, point: np.ndarray, margin: float) -> float:
        """Distance (m) to move ``point`` along ``front`` so it lies ``margin`` beyond the front plane."""
        f = np.asarray(self.front)
        return max(0.0, margin - float((np.asarray(point[:2]) - np.asarray(self.front_plane)) @ f))


@dataclass
class Waypoint:
    """A key tool pose and how to reach it from the previous one."""

    name: str
    pose: np.ndarray  # (4, 4) world
    motion: str = "free"  # "free" (OMPL) or "linear" (straight line)
    ignore: str = "none"  # what the arm may touch on the way: "none", "target", "movables"
    touch: str = "arm"  # which links may touch it: "arm" (any) or "fingers" (the fingers only: the target has not moved yet)
    carrying: bool = False  # the target (and what rests on it) moves with the tool on the way here
    gripper: str = ""  # on arrival: "close" (grasp the target), "open" (release), "" nothing


@dataclass
class Verdict:
    """Reachability of one candidate. ``stage``: where it stopped ("prefilter", "ik", "path", "ok", "unchecked")."""

    ok: bool
    stage: str
    failed_pose: str = ""
    reason: str = ""
    position: list[float] | None = None  # the failed pose's tool position (m)
    moves: list[dict[str, Any]] = field(default_factory=list, repr=False)  # the motion plan, one move per key pose: {"to", "path", "gripper", "carrying"}
    time_s: float = 0.0
    reached: int = -1  # key poses passed (IK, and with paths the motion into each) by the alternative that got furthest
    poses: int = -1  # key poses of that alternative

    @property
    def blocking(self) -> list[int]:
        """The segments the failed pose collided with (the reason names them "segment k": ``CollisionScene._what``)."""
        if self.ok or not self.reason.startswith("collision"):
            return []
        return [int(k) for k in re.findall(r"segment (\d+)", self.reason)]

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"ok": self.ok, "stage": self.stage, "time_s": round(self.time_s, 4)}
        if not self.ok:
            out.update(failed_pose=self.failed_pose, reason=self.reason, position=self.position)
        return out


def _key(geometry, skill: str, target: int, theta: np.ndarray, paths: bool) -> tuple:
    g = (round(float(np.abs(geometry.lo).sum() + 7 * np.abs(geometry.hi).sum()), 4), len(geometry.names))
    return (g, skill, target, tuple(np.round(np.asarray(theta, float), 2)), paths)


class Reachability:
    """Checks skill candidates against the arm and the known scene; one per plan (its cache)."""

    def __init__(
        self,
        base: RobotBase,
        context: MotionContext = MotionContext(),
        fixtures: list | None = None,
        path_budget_s: float | None = None,
        seed: int = 0,
        home: np.ndarray | None = None,
        path_checks: int | None = None,
    ) -> None:
        self.base = base
        self.context = context
        self.scene = CollisionScene(base, list(fixtures or []))
        self.path_budget_s = PATH_BUDGET_S if path_budget_s is None else float(path_budget_s)
        self.path_checks = PATH_CHECKS if path_checks is None else int(path_checks)
        self.rng = np.random.default_rng(seed)
        self.seed = seed
        self.home = np.asarray(base.home if home is None else home, float)
        self.cache: dict[tuple, Verdict] = {}
        self._ik: dict[tuple, tuple[Verdict, dict[str, np.ndarray]]] = {}  # (IK key, alternative) -> IK pass
        from tamp.motion.panda import posture_library

        posture_library()  # the IK seeds (seeded, solved once per process) before any search starts its clock

    def close(self) -> None:
        self.scene.close()

    # ------------------------------------------------------------------ cheap
    def prefilter(self, skill, geometry, target: int, thetas: np.ndarray, wide: bool = False) -> np.ndarray:
        """(n,) bool: every reach point of each candidate within the arm's reach (no IK); ``wide``: it or the flange behind it."""
        pts = skill.reach_points(geometry, target, thetas, self.context)
        ok = skill.feasible(geometry, target, thetas, self.context)
        if pts is None:
            return ok
        return ok & np.all(self.reach_distance(pts, wide) < REACH - REACH_MARGIN, axis=1)

    def reach_distance(self, points: np.ndarray, wide: bool = False) -> np.ndarray:
        """(...,) distance (m) from the shoulder to ``points`` (..., 3); with ``wide``, to the nearest of the point and
        the hand flange behind it.

        The flange stands ``TOOL_OFFSET`` behind the tool point: above it for a
        tool pointing down, or in a shelf out through the open side for a
        horizontal tool. (The point itself is kept, so the wide test lets
        through everything the narrow one does.)
        """
        points = np.asarray(points, float)
        if not wide:
            return np.linalg.norm(points - self.base.shoulder(), axis=-1)
        offsets = [np.zeros(3), np.array([0.0, 0.0, TOOL_OFFSET])]
        if self.context.approach == "front":
            offsets.append(TOOL_OFFSET * np.array([*self.context.front, 0.0]))
        flange = points[..., None, :] + np.stack(offsets)  # (..., A, 3)
        return np.linalg.norm(flange - self.base.shoulder(), axis=-1).min(-1)

    def explain_prefilter(self, skill, geometry, target: int, theta: np.ndarray, wide: bool = False) -> Verdict:
        """The verdict for a candidate the prefilter rejected: which reach point lies how far out."""
        if not skill.feasible(geometry, target, np.asarray(theta, float)[None], self.context)[0]:
            why = skill.why_infeasible(geometry, target, np.asarray(theta, float), self.context)
            if why is not None:  # the skill's own reason (e.g. too wide to grasp)
                return Verdict(False, "prefilter", "grasp", why, geometry_centre(geometry, target))
            why = skill.key_poses(geometry, target, np.asarray(theta, float), self.context)
            if isinstance(why, str):
                return Verdict(False, "prefilter", "grasp", why, geometry_centre(geometry, target))
            return Verdict(False, "prefilter", "approach", f"{skill.name} cannot be approached this way through the open side",
                           geometry_centre(geometry, target))
        pts = skill.reach_points(geometry, target, np.asarray(theta, float)[None], self.context)[0]
        d = self.reach_distance(pts, wide)
        k = int(np.argmax(d))
        names = skill.reach_names
        return Verdict(False, "prefilter", names[k] if k < len(names) else f"point_{k}",
                       f"{'the hand flange behind it ' if wide else ''}{d[k]:.3f} m from the shoulder, beyond {REACH - REACH_MARGIN:.3f} m (the arm's {REACH} m reach less "
                       f"{100 * REACH_MARGIN:.0f} cm)", [float(v) for v in pts[k]])

    # ------------------------------------------------------------------ full
    def check(self, skill, geometry, target: int, theta: np.ndarray, paths: bool = True, budget_s: float | None = None,
              deadline: float | None = None) -> Verdict:
        """IK for every key pose of the candidate, and with ``paths`` the joint paths through them.

        Past ``deadline`` (``time.perf_counter()``) no further alternative is
        tried; such a cut-short verdict, like a path search cut to less than
        its own budget, is not cached.
        """
        key = _key(geometry, skill.name, target, theta, paths)
        if key in self.cache:
            return self.cache[key]
        t0 = time.perf_counter()
        alts = skill.key_poses(geometry, target, np.asarray(theta, float), self.context)
        if alts is None:
            v = Verdict(True, "unchecked", reason=f"skill {skill.name} names no key poses")
            self.cache[key] = v
            return v
        if isinstance(alts, str):  # the skill says why the candidate cannot be carried out (e.g. too wide to grasp)
            v = Verdict(False, "ik", "grasp", alts, geometry_centre(geometry, target))
            self.cache[key] = v
            return v
        best = None  # when every alternative fails: the one that got furthest (the first of those), as the verdict
        ik_key = _key(geometry, skill.name, target, theta, False)
        cut_short = False
        for i, wps in enumerate(alts):  # e.g. the two ways a parallel gripper can hold a box
            if best is not None and deadline is not None and time.perf_counter() > deadline:
                cut_short = True
                break
            if best is not None and (ik_key, i) not in self._ik:
                stop = self._hand_stop(wps, geometry, target)
                if stop is not None and stop <= best.reached:
                    continue  # its hand meets the scene at a pose no further than the best failure got: no IK for it
            if (ik_key, i) not in self._ik:  # IK once per alternative, for the IK check and the path check alike
                self._ik[(ik_key, i)] = self._ik_pass(wps, geometry, target, t0)
            v, configs = self._ik[(ik_key, i)]
            if v.ok and paths:
                v = self._path_pass(wps, configs, geometry, target, t0, budget_s)
            names = [w.name for w in wps]
            reached = len(names) if v.ok or v.failed_pose not in names else names.index(v.failed_pose)
            v = replace(v, reached=reached, poses=len(names))
            if v.ok:
                break
            if best is None or reached > best.reached:
                best = v
        v = v if v.ok else best
        cut_short = cut_short or (budget_s is not None and budget_s < self.path_budget_s and v.reason == "timeout")
        if not cut_short:  # a verdict cut short by the search's deadline says nothing about the candidate
            self.cache[key] = v
        return v

    def _hand_stop(self, wps: list[Waypoint], geometry, target: int) -> int | None:
        """The first key pose, before anything is carried, whose hand alone meets the scene (``hand_hits``, no IK); or None.

        The IK pass would stop there at the latest (``CollisionScene.solve``
        turns such a pose down first), so an alternative whose stop is no
        further than the best failure so far cannot change the verdict.
        """
        self.scene.set_geometry(geometry)
        movables, riders, _ = _scene_sets(geometry, target)
        for k, w in enumerate(wps):
            if w.carrying:
                return None  # from here on the held object's box moves with the tool
            if self.scene.hand_hits(w.pose, _ignore(w.ignore, target, riders, movables), w.touch == "fingers"):
                return k
        return None

    def _ik_pass(self, wps: list[Waypoint], geometry, target: int, t0: float) -> tuple[Verdict, dict[str, np.ndarray]]:
        """A collision-free IK solution for each key pose in turn, each seeded by the last."""
        self.scene.set_geometry(geometry)  # also puts back boxes a held-object check moved
        movables, riders, centre = _scene_sets(geometry, target)
        configs: dict[str, np.ndarray] = {}
        held = None
        q_prev = self.home
        for w in wps:
            ignore = _ignore(w.ignore, target, riders, movables)
            hold = held if w.carrying else None
            q, why = self.scene.solve(w.pose, [q_prev, READY], self.rng, restarts=4, ignore=ignore, held=hold, fingers_only=w.touch == "fingers")
            if q is None:
                return Verdict(False, "ik", w.name, why, [float(x) for x in w.pose[:3, 3]], time_s=time.perf_counter() - t0), configs
            configs[w.name] = q
            q_prev = q
            if w.gripper == "close":
                held = _held(self.scene, geometry, riders, centre, q)
        return Verdict(True, "ik", time_s=time.perf_counter() - t0), configs

    def _path_pass(self, wps: list[Waypoint], configs: dict[str, np.ndarray], geometry, target: int, t0: float,
                   budget_s: float | None) -> Verdict:
        """Joint paths from the stow pose through the key poses (IK solutions ``configs``) and back."""
        self.scene.set_geometry(geometry)  # the IK pass left held boxes at the placement
        movables, riders, centre = _scene_sets(geometry, target)
        deadline = t0 + (self.path_budget_s if budget_s is None else budget_s)
        check_limit = self.scene.checks + self.path_checks
        moves: list[dict[str, Any]] = []
        q = self.home
        held = None
        released = False  # a held object was put down: its box stands where the release left it
        for w in [*wps, Waypoint("home", np.eye(4), "free", "none")]:
            ignore = _ignore(w.ignore, target, riders, movables)
            hold = held if w.carrying else None
            left, checks = deadline - time.perf_counter(), check_limit - self.scene.checks
            if left <= 0 or checks <= 0:
                return Verdict(False, "path", w.name, "timeout" if left <= 0 else "no_path", [float(x) for x in w.pose[:3, 3]],
                               time_s=time.perf_counter() - t0)
            if w.name == "home":
                # the way home avoids an object just put down; after a push the target's box is where it stood before
                # (the hand ends inside that), so it is left out
                r = plan_free(self.scene, q, self.home, left, ignore if released else ignore | set(riders), None, self.seed, checks)
            elif w.motion == "linear":
                r = plan_linear(self.scene, q, w.pose, ignore=ignore, held=hold, fingers_only=w.touch == "fingers")
            else:
                r = plan_free(self.scene, q, configs[w.name], left, ignore, hold, self.seed, checks)
            if not r.ok:
                return Verdict(False, "path", w.name, r.status, [float(x) for x in w.pose[:3, 3]], time_s=time.perf_counter() - t0)
            moves.append({"to": w.name, "path": r.path, "gripper": w.gripper, "carrying": w.carrying, "motion": w.motion})
            q = r.path[-1]
            if w.gripper == "close":
                held = _held(self.scene, geometry, riders, centre, q)
            elif w.gripper == "open":
                if held is not None:
                    self.scene.place_held(held, q)
                    released = True
                held = None
        return Verdict(True, "ok", moves=moves, time_s=time.perf_counter() - t0)


def _scene_sets(geometry, target: int) -> tuple[set[int], list[int], np.ndarray]:
    """(movable segments, the target and what rests on it, the target's box centre)."""
    mov = geometry.movable_mask()
    return {k for k in range(len(geometry.names)) if mov[k]}, [target, *geometry.resting_on(target)], geometry.centre(target)


def geometry_centre(geometry, target: int) -> list[float]:
    return [float(x) for x in geometry.centre(target)]


def _ignore(what: str, target: int, riders: list[int], movables: set[int]) -> set[int]:
    if what == "target":
        return set(riders)
    if what == "movables":
        return set(movables)
    return set()


def _held(scene: CollisionScene, geometry, riders: list[int], centre: np.ndarray, q: np.ndarray) -> Held:
    t_tool = scene.kin.fk(q)
    inv = np.linalg.inv(t_tool)
    rel = []
    for k in riders:
        t = scene.box_pose.get(k)
        if t is None:
            t = np.eye(4)
            t[:3, 3] = geometry.centre(k)
        rel.append(inv @ t)
    return Held(list(riders), rel)
