"""One episode of data: a random scene, then a random sequence of skills, all recorded.

Seeding: attempt ``a`` of episode ``e`` of a run with seed ``s`` draws every
random choice from ``numpy.random.default_rng(SeedSequence(s, spawn_key=(e, a)))``.
Attempts are retried on a simulator fault (objects interpenetrating or falling
at reset, a segment hidden at reset, objects leaving the workspace, a scene
that does not come to rest), and each rejection is counted by reason. So an
episode's content depends only on (seed, episode index, configuration), never
on which worker ran it or in which order.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from tamp.perception.pointcloud import VISIBLE, SegmentClouds, segment_clouds
from tamp.skills.registry import get_skill
from tamp.world.sampling import SHAPE_SETS, ObjectFamily, ShelfFamily, TableFamily, sample_scene
from tamp.world.sim import SimulationFault, World
from tamp.world.spec import TABLE_SHAPES

log = logging.getLogger(__name__)

DOMAINS = ("table", "shelf")


class EpisodeRejected(Exception):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class GenerationConfig:
    """Everything that decides what an episode contains (saved in the manifest)."""

    domain: str
    steps: int = 2
    skills: tuple[str, ...] = ("push", "pick_place")
    points_per_segment: int = 128
    min_points: int = 20
    carry_out_of_view: bool = True
    viewpoint: str = "train"
    shapes: str = "cuboid"
    table_shapes: tuple[str, ...] = ("rect",)
    n_boards: int = 2
    varied_boards: bool = False
    objects: tuple[int, int] | None = None  # (min, max) movable objects per scene; None: the family's default (table 2-6, shelf 3-6)
    image_width: int = 320
    image_height: int = 240
    max_attempts: int = 50
    # every drawn action is one the Franka Panda could carry out where ``robot_base`` puts it (IK and OMPL paths,
    # ``tamp.motion.action_filter.ArmActionFilter``), redrawn up to ACTION_DRAWS times; the floating executors still run it
    arm_actions: bool = False
    # per-skill options of ``Skill.sample`` ({"pick_place": {"stack_tops": 0.7}}); see each skill's ``sample_options``
    sample_options: dict[str, dict[str, float]] = field(default_factory=dict)

    def validate(self) -> None:
        if self.domain not in DOMAINS:
            raise ValueError(f"domain {self.domain!r} not one of {DOMAINS}")
        if self.steps < 1:
            raise ValueError(f"steps={self.steps}: need at least 1 step per episode")
        if not self.skills:
            raise ValueError("no skills given")
        for s in self.skills:
            get_skill(s)  # raises with the list of registered skills
        if self.points_per_segment < 8:
            raise ValueError(f"points_per_segment={self.points_per_segment}: need at least 8")
        if not (1 <= self.min_points <= self.points_per_segment * 64):
            raise ValueError(f"min_points={self.min_points} out of range")
        if self.shapes not in SHAPE_SETS:
            raise ValueError(f"shapes {self.shapes!r} not one of {SHAPE_SETS}")
        bad = [s for s in self.table_shapes if s not in TABLE_SHAPES]
        if bad or not self.table_shapes:
            raise ValueError(f"table shapes {bad or '()'} not among {TABLE_SHAPES}")
        if not (1 <= self.n_boards <= 8):
            raise ValueError(f"n_boards={self.n_boards}: expected 1 to 8")
        if self.viewpoint not in ("train", "novel"):
            raise ValueError(f"viewpoint {self.viewpoint!r} not 'train' or 'novel'")
        if self.objects is not None:
            lo, hi = self.objects
            if not (1 <= lo <= hi <= 12):
                raise ValueError(f"objects={lo}-{hi}: expected 1 <= min <= max <= 12")
        if self.max_attempts < 1:
            raise ValueError("max_attempts must be at least 1")
        for name, options in self.sample_options.items():
            if name not in self.skills:
                raise ValueError(f"sample option for skill {name!r}, which is not among the skills {list(self.skills)}")
            known = get_skill(name).sample_options
            for key, value in options.items():
                if key not in known:
                    raise ValueError(f"skill {name!r} has no sample option {key!r}; it has {sorted(known) or 'none'}")
                lo, hi, _ = known[key]
                if not (isinstance(value, (int, float)) and lo <= value <= hi):
                    raise ValueError(f"sample option {name}.{key}={value!r}: expected a number in [{lo}, {hi}]")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["skills"] = list(self.skills)
        d["table_shapes"] = list(self.table_shapes)
        if self.objects is None:
            del d["objects"]  # manifests written before the option read the same
        else:
            d["objects"] = list(self.objects)
        if not self.arm_actions:
            del d["arm_actions"]  # likewise
        if not self.sample_options:
            del d["sample_options"]  # likewise
        return d

    @staticmethod
    def from_dict(d: dict[str, Any]) -> "GenerationConfig":
        known = set(GenerationConfig.__dataclass_fields__)
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"unknown generation config keys {sorted(unknown)}")
        d = dict(d)
        for k in ("skills", "table_shapes", "objects"):
            if k in d:
                d[k] = tuple(d[k])
        if not isinstance(d.get("sample_options", {}), dict) or not all(
                isinstance(v, dict) for v in d.get("sample_options", {}).values()):
            raise ValueError("sample_options must map skill names to {option: value}")
        cfg = GenerationConfig(**d)
        cfg.validate()
        return cfg


@dataclass
class EpisodeRecord:
    """Arrays of one episode; T steps, T+1 observations, N segments, K points."""

    index: int
    seed: int
    attempt: int
    scene: dict[str, Any]
    names: list[str]
    kinds: list[str]
    movable: np.ndarray  # (N,) bool
    points_cam: np.ndarray  # (T+1, N, K, 3) float32
    points_world: np.ndarray  # (T+1, N, K, 3) float32
    n_visible: np.ndarray  # (T+1, N) int32
    point_flags: np.ndarray  # (T+1, N) uint8
    poses: np.ndarray  # (T+1, N, 7) float32
    obb: np.ndarray  # (T+1, N, 10) float32
    boxes: np.ndarray  # (T+1, N, 2, 3) float32, view frame
    relations: np.ndarray  # (T+1, N, N, R) uint8
    action_skill: list[str]
    action_target: np.ndarray  # (T,) int32
    action_params: np.ndarray  # (T, P_max) float32, NaN padded
    action_ok: np.ndarray  # (T,) bool
    camera_K: np.ndarray  # (3, 3)
    camera_T_world_cam: np.ndarray  # (4, 4)
    view_rotation: np.ndarray  # (3, 3)

    @property
    def n_steps(self) -> int:
        return len(self.action_skill)


@dataclass
class EpisodeResult:
    record: EpisodeRecord | None
    rejected: Counter = field(default_factory=Counter)


MAX_PARAMS = 8  # width of the padded action_params array
# Largest drift (m) while a fresh scene settles; more means a stack fell or an object slid off.
RESET_DRIFT = 0.02
RESET_DRIFT_MESH = 0.06  # meshes are dropped from their bounding box and may rock into place


def scene_families(cfg: GenerationConfig) -> tuple[TableFamily, ShelfFamily]:
    objs = ObjectFamily(shapes=cfg.shapes)
    counts = {} if cfg.objects is None else {"n_objects": tuple(cfg.objects)}
    table = TableFamily(top_shapes=tuple(cfg.table_shapes), objects=objs, **counts)
    shelf = ShelfFamily(n_boards=cfg.n_boards, varied_spacing=cfg.varied_boards, objects=objs, **counts)
    return table, shelf


def episode_rng(seed: int, index: int, attempt: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index, attempt)))


def reset_world(cfg: GenerationConfig, rng: np.random.Generator, gui: bool = False) -> World:
    """Sample, build and settle a scene; raises EpisodeRejected when it is unusable."""
    table, shelf = scene_families(cfg)
    spec = sample_scene(cfg.domain, rng, cfg.viewpoint, table=table, shelf=shelf)
    spec.camera.width, spec.camera.height = cfg.image_width, cfg.image_height
    world = World(spec, gui=gui)
    try:
        if world.penetrations():
            raise EpisodeRejected("interpenetration_at_reset")
        before = world.poses()
        if not world.settle():
            raise EpisodeRejected("unstable_at_reset")
        moved = np.linalg.norm(world.poses()[:, :3] - before[:, :3], axis=1)
        limit = np.array([RESET_DRIFT_MESH if s.kind == "mesh" else RESET_DRIFT for s in world.segments])
        if np.any((moved > limit)[world.movable]):
            raise EpisodeRejected("unstable_at_reset")
        world.check_workspace()
    except (EpisodeRejected, SimulationFault):
        world.close()
        raise
    return world


def _observe(world: World, cfg: GenerationConfig, prev: tuple[SegmentClouds, np.ndarray] | None) -> tuple[SegmentClouds, np.ndarray]:
    poses = world.poses()
    frame = world.render(floor=False)
    obs = segment_clouds(
        frame, world.camera, world.body_ids, k=cfg.points_per_segment, min_points=cfg.min_points,
        previous=prev[0] if (prev and cfg.carry_out_of_view) else None,
        previous_poses=prev[1] if prev else None, poses=poses,
    )
    return obs, poses


ACTION_DRAWS = 30  # with an action filter: draws per step before the attempt is rejected


def run_episode(cfg: GenerationConfig, seed: int, index: int, action_filter=None) -> EpisodeResult:
    """Generate episode ``index`` of a run with ``seed``; retries rejected attempts.

    ``action_filter(world, skill, target, theta) -> bool`` (optional) turns
    down drawn actions; each step redraws skill, target and parameters up to
    ``ACTION_DRAWS`` times (benchmarks use it for goals an arm can achieve).
    ``cfg.arm_actions`` without one: the Panda's filter
    (``tamp.motion.action_filter.ArmActionFilter``, seeded by ``seed``).
    """
    own = None
    if action_filter is None and cfg.arm_actions:
        from tamp.motion.action_filter import ArmActionFilter

        action_filter = own = ArmActionFilter(seed)
    rejected: Counter = Counter()
    skills = [get_skill(s) for s in cfg.skills]
    try:
        for attempt in range(cfg.max_attempts):
            rng = episode_rng(seed, index, attempt)
            try:
                record = _attempt(cfg, rng, skills, seed, index, attempt, action_filter)
                return EpisodeResult(record, rejected)
            except EpisodeRejected as exc:
                rejected[exc.reason] += 1
            except SimulationFault as exc:
                rejected[exc.reason] += 1
    finally:
        if own is not None:
            own.close()
    log.warning("episode %d: all %d attempts rejected (%s)", index, cfg.max_attempts, dict(rejected))
    return EpisodeResult(None, rejected)


def _attempt(cfg: GenerationConfig, rng: np.random.Generator, skills: list, seed: int, index: int, attempt: int,
             action_filter=None) -> EpisodeRecord:
    world = reset_world(cfg, rng)
    try:
        obs, poses = _observe(world, cfg, None)
        if np.any(obs.flags != VISIBLE):
            hidden = [world.names[i] for i in np.nonzero(obs.flags != VISIBLE)[0]]
            log.debug("episode %d attempt %d: hidden at reset %s", index, attempt, hidden)
            raise EpisodeRejected("occluded_at_reset")
        observations = [(obs, poses, world.oriented_boxes(poses), world.segment_boxes(poses=poses), world.relations(poses))]
        movable = np.nonzero(world.movable)[0]
        actions = []
        for _ in range(cfg.steps):
            for _draw in range(ACTION_DRAWS if action_filter is not None else 1):
                skill = skills[int(rng.integers(len(skills)))]
                target = int(movable[int(rng.integers(len(movable)))])
                theta = skill.sample(world, target, rng, **cfg.sample_options.get(skill.name, {}))
                if action_filter is None or action_filter(world, skill, target, theta):
                    break
            else:
                raise EpisodeRejected("no_accepted_action")
            outcome = skill.execute(world, target, theta)
            if not world.settle():
                raise EpisodeRejected("not_settled")
            world.check_workspace()
            if world.penetrations():
                raise EpisodeRejected("interpenetration")
            obs, poses = _observe(world, cfg, (obs, poses))
            observations.append((obs, poses, world.oriented_boxes(poses), world.segment_boxes(poses=poses), world.relations(poses)))
            actions.append((skill.name, target, theta, outcome.ok))
        return _record(world, observations, actions, seed, index, attempt)
    finally:
        world.close()


def _record(world: World, observations: list, actions: list, seed: int, index: int, attempt: int) -> EpisodeRecord:
    params = np.full((len(actions), MAX_PARAMS), np.nan, dtype=np.float32)
    for t, (_, _, theta, _) in enumerate(actions):
        params[t, : len(theta)] = theta
    return EpisodeRecord(
        index=index, seed=seed, attempt=attempt,
        scene=world.spec.to_dict(),
        names=world.names, kinds=[s.kind for s in world.segments],
        movable=world.movable.copy(),
        points_cam=np.stack([o[0].points_cam for o in observations]).astype(np.float32),
        points_world=np.stack([o[0].points_world for o in observations]).astype(np.float32),
        n_visible=np.stack([o[0].n_visible for o in observations]).astype(np.int32),
        point_flags=np.stack([o[0].flags for o in observations]).astype(np.uint8),
        poses=np.stack([o[1] for o in observations]).astype(np.float32),
        obb=np.stack([o[2] for o in observations]).astype(np.float32),
        boxes=np.stack([np.stack([o[3].lo, o[3].hi], axis=1) for o in observations]).astype(np.float32),
        relations=np.stack([o[4] for o in observations]).astype(np.uint8),
        action_skill=[a[0] for a in actions],
        action_target=np.array([a[1] for a in actions], dtype=np.int32),
        action_params=params,
        action_ok=np.array([a[3] for a in actions], dtype=bool),
        camera_K=world.camera.K.copy(),
        camera_T_world_cam=world.camera.T_world_cam.copy(),
        view_rotation=world.camera.view_rotation.copy(),
    )

