"""The skill interface: a continuous parameter vector, its encoding, a sampler and an executor."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np

from tamp.geometry import wrap_angle
from tamp.world.sim import World


@dataclass(frozen=True)
class Param:
    """One continuous skill parameter with its unit and bounds [low, high].

    ``angle=True`` marks a periodic parameter (rad), encoded as (cos, sin).
    ``frame`` says how the parameter changes with the observer's frame: ``"x"``,
    ``"y"``, ``"z"`` are coordinates of one world position (m), ``"yaw"`` a
    heading about world z (rad); ``""`` is frame independent.
    """

    name: str
    unit: str
    low: float
    high: float
    doc: str = ""
    angle: bool = False
    frame: str = ""


@dataclass
class SkillOutcome:
    """What executing a skill did: ``ok`` False when it could not be carried out."""

    ok: bool
    reason: str = ""
    info: dict[str, Any] = field(default_factory=dict)


class Skill(ABC):
    """A parametric skill applied to one target segment (a movable object).

    Subclasses set ``name``, ``params`` and implement ``sample`` and ``execute``
    (what the data generator needs); ``propose``, ``repair`` and ``imagine``
    serve the planner. What the arm's reachability checks need
    (``tamp.motion.reach``) is the last group: ``key_poses`` (the motion as waypoints,
    ``tamp.motion.reach.Waypoint``, or a reason it cannot be done),
    ``reach_points`` with their ``reach_names`` for the cheap prefilter,
    ``feasible`` / ``why_infeasible`` for the skill's own rule, and
    ``fixed_poses``; the defaults say "no arm motion declared", and the arm
    then treats the skill as unchecked.
    """

    name: ClassVar[str]
    params: ClassVar[tuple[Param, ...]]
    target_type: ClassVar[str] = "movable"
    fixed_poses: ClassVar[tuple[str, ...]] = ()  # key poses the parameters do not move (a pick's grasp)
    reach_names: ClassVar[tuple[str, ...]] = ()  # names of the points reach_points returns, in order
    # the skill lifts its target clear of what it stands on and sets it down elsewhere, so the cost search takes it
    # for clearing steps (tamp.search.clearing); where no skill of a plan does, every skill may clear
    lifts: ClassVar[bool] = False
    # where the target goes (``displacement``): it slides there along the floor of its path (``sweeps``), and it may
    # turn on the way (``turns``); the step's frame (``tamp.search.frame``) reads them
    sweeps: ClassVar[bool] = False
    turns: ClassVar[bool] = False

    @property
    def dim(self) -> int:
        return len(self.params)

    @property
    def encoding_dim(self) -> int:
        return sum(2 if q.angle else 1 for q in self.params)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high), each (P,)."""
        return (np.array([q.low for q in self.params]), np.array([q.high for q in self.params]))

    def validate(self, theta: np.ndarray) -> np.ndarray:
        """Check shape, finiteness and bounds; returns theta as float64 (P,), clipped to the bounds.

        Values up to 1e-6 outside a bound pass (parameters stored as float32
        round past their bounds by ~1e-8)."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape != (self.dim,):
            raise ValueError(f"skill {self.name}: expected {self.dim} parameters {[q.name for q in self.params]}, got shape {theta.shape}")
        for q, v in zip(self.params, theta):
            if not np.isfinite(v) or v < q.low - 1e-6 or v > q.high + 1e-6:
                raise ValueError(f"skill {self.name}: parameter {q.name}={v} outside [{q.low}, {q.high}] {q.unit}")
        low, high = self.bounds()
        return np.clip(theta, low, high)

    def check_target(self, world: World, target: int) -> None:
        """Raise ValueError unless ``target`` indexes a movable segment of ``world``."""
        n = len(world.segments)
        if not (0 <= target < n):
            raise ValueError(f"skill {self.name}: target index {target} outside 0..{n - 1}")
        if self.target_type == "movable" and not world.segments[target].movable:
            raise ValueError(f"skill {self.name}: target {world.segments[target].name!r} is not movable")

    def to_frame(self, theta: np.ndarray, rotation: np.ndarray, origin: np.ndarray) -> np.ndarray:
        """Express world-frame parameters (..., P) in a frame ``p' = rotation @ (p - origin)``.

        ``rotation`` (3, 3) must keep world z up (a rotation about z), as the
        view frame does; positions move, headings turn, the rest stay.
        """
        theta = np.array(theta, dtype=np.float64)
        pos = [next((k for k, q in enumerate(self.params) if q.frame == a), None) for a in "xyz"]
        if any(k is not None for k in pos):
            if any(k is None for k in pos):
                raise ValueError(f"skill {self.name}: a position needs all of frame x, y and z")
            p = theta[..., pos] - np.asarray(origin, dtype=np.float64)
            theta[..., pos] = p @ np.asarray(rotation).T
        turn = float(np.arctan2(rotation[1, 0], rotation[0, 0]))
        for k, q in enumerate(self.params):
            if q.frame == "yaw":
                theta[..., k] = wrap_angle(theta[..., k] + turn)
        return theta

    def encode(self, theta: np.ndarray) -> np.ndarray:
        """Network input (..., E): angles as (cos, sin), positions in metres, others scaled to [-1, 1].

        Give ``theta`` in the frame the network sees (see ``to_frame``).
        """
        theta = np.asarray(theta, dtype=np.float64)
        cols = []
        for k, q in enumerate(self.params):
            v = theta[..., k]
            if q.angle:
                cols += [np.cos(v), np.sin(v)]
            elif q.frame in ("x", "y", "z"):
                cols.append(v)
            else:
                cols.append(2.0 * (v - q.low) / (q.high - q.low) - 1.0)
        return np.stack(cols, axis=-1).astype(np.float32)

    def uniform(self, rng: np.random.Generator) -> np.ndarray:
        lo, hi = self.bounds()
        return rng.uniform(lo, hi)

    def clip(self, theta: np.ndarray) -> np.ndarray:
        lo, hi = self.bounds()
        return np.clip(theta, lo, hi)

    def propose(self, geometry: Any, target: int, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, P) world-frame parameters for the planner's first CEM iteration.

        ``geometry`` (:class:`tamp.perception.observation.Geometry`) holds the boxes of the
        perceived (or imagined) segments, so proposals need no simulator. The
        default draws uniformly within the bounds; skills override it to aim
        at the scene.
        """
        lo, hi = self.bounds()
        return rng.uniform(lo, hi, size=(n, self.dim))

    def repair(self, geometry: Any, target: int, theta: np.ndarray) -> np.ndarray:
        """Map CEM samples (n, P) onto parameters the skill can carry out (default: unchanged).

        The planner applies it to every sample, so that the optimiser cannot
        exploit the model on actions the skill would never take (e.g. a
        placement in mid-air).
        """
        return theta

    def imagine(self, geometry: Any, target: int, theta: np.ndarray) -> Any:
        """Geometry after the skill, roughly, for the next step's proposals (default: unchanged).

        Only proposals use it; the learned dynamics decide what happens.
        """
        return geometry

    def displacement(self, geometry: Any, target: int, theta: np.ndarray) -> np.ndarray | None:
        """(n, 3) how far each candidate moves the target's box (and what rests on it), as ``imagine`` moves it; None:
        not declared, and the search takes the step to change any segment (``tamp.search.frame``)."""
        return None

    # ------------------------------------------------------------------ for the arm (tamp.motion.reach)
    def key_poses(self, geometry: Any, target: int, theta: np.ndarray, context: Any) -> list | str | None:
        """Alternatives, each a list of waypoints the hand passes through; a string says why it cannot be done; None: none declared."""
        return None

    def reach_points(self, geometry: Any, target: int, theta: np.ndarray, context: Any) -> np.ndarray | None:
        """(n, R, 3) points the hand must reach for each of n candidates (the prefilter's cheap test); None: none declared."""
        return None

    def feasible(self, geometry: Any, target: int, theta: np.ndarray, context: Any) -> np.ndarray:
        """(n,) bool: candidates the skill's own rule allows (before any IK)."""
        return np.ones(len(theta), bool)

    def why_infeasible(self, geometry: Any, target: int, theta: np.ndarray, context: Any) -> str | None:
        """Why ``feasible`` turns a candidate down, in words; None: no reason beyond ``key_poses``."""
        return None

    def describe(self) -> dict[str, Any]:
        """JSON-able layout of the skill (saved in manifests and checkpoints)."""
        return {
            "name": self.name,
            "target": self.target_type,
            "params": [asdict(q) for q in self.params],
            "encoding_dim": self.encoding_dim,
        }

    # Options of ``sample`` a dataset may set (``tamp generate --sample-option SKILL.NAME=VALUE``): name -> (low, high,
    # what it does). ``sample`` receives only the options a dataset sets; with none it must draw as it always has.
    sample_options: dict[str, tuple[float, float, str]] = {}

    @abstractmethod
    def sample(self, world: World, target: int, rng: np.random.Generator, **options: float) -> np.ndarray:
        """Random parameters for ``target``, biased towards ones that change relations."""

    @abstractmethod
    def execute(self, world: World, target: int, theta: np.ndarray) -> SkillOutcome:
        """Carry the skill out in ``world`` with the fast executor; the caller settles the world."""
