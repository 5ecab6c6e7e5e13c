"""Push: a paddle slides the target across its support in a straight line.

Parameters (names, units, bounds):

=========  ====  ===============  ==========================================
height     1     [0.15, 0.85]     contact height as a fraction of the object's height
offset     m     [-0.03, 0.03]    contact point's lateral offset from the centre line
direction  rad   [-pi, pi]        push direction (world yaw)
length     m     [0.02, 0.30]     travel after first contact
=========  ====  ===============  ==========================================

The paddle (1 x 5 x 3 cm) starts 1.5 cm behind the object's face opposite to
``direction`` and moves at 0.2 m/s; the object slides, turns or topples under
physics, carrying objects resting on it with it when friction allows.
"""

from __future__ import annotations

import numpy as np

from tamp.geometry import quat_to_matrix, wrap_angle, yaw_quat
from tamp.skills._geometry import z_range
from tamp.skills._shelf import FRONT_PITCH, pitch_down
from tamp.skills.base import Param, Skill, SkillOutcome
from tamp.world.effector import FloatingEffector
from tamp.world.sim import World

PADDLE = (0.01, 0.025, 0.015)  # half extents (m)
CLEARANCE = 0.015  # m between paddle and face at the start
HAND_STEP_BACK = 0.025  # m: the Panda hand reaches this much further towards the target than its closed fingertips
FRONT_POKE_MAX = np.deg2rad(60.0)  # in a shelf the hand points along the push, turned at most this far from straight in
UPRIGHT_TILTS = np.deg2rad([45.0, 75.0])  # in a shelf, after the flat hand: the hand upright, tilted down by these
# In a shelf, a push whose direction lies within this angle of straight out (through the open side) is turned down
# before any IK: the fingers would have to get behind the object, through it. Measured on 20 test scenes
# (whole motions, IK and paths): 8% of such pushes pass; 44% within 37-53 deg of straight out and 53% within
# 53-66 deg, as often as sideways pushes (59-65%), so the rule stops at 37 deg (until this release: 69 deg).
FRONT_OUTWARD_CONE = np.arccos(0.8)
FROM_ABOVE = 0.05  # m: a push whose way in would cross the target comes down onto its start from this far above the target's top
SPEED = 0.2  # m/s


class Push(Skill):
    name = "push"
    sweeps = turns = True  # the target slides along the stroke and may turn
    reach_names = ("push_start", "push_end")
    params = (
        Param("height", "1", 0.15, 0.85, "contact height, fraction of object height"),
        Param("offset", "m", -0.03, 0.03, "lateral contact offset from the centre line"),
        Param("direction", "rad", -np.pi, np.pi, "push direction, world yaw", angle=True, frame="yaw"),
        Param("length", "m", 0.02, 0.30, "travel after first contact"),
    )

    def start_and_end(self, world: World, target: int, theta: np.ndarray, poses: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Paddle start and end positions (3,) and orientation (4,) for ``theta``, from the world's true box."""
        theta = self.validate(theta)
        poses = world.poses() if poses is None else poses
        bottom, top = z_range(world, target, poses)
        start, end = stroke(poses[target, :3], bottom, top, quat_to_matrix(poses[target, 3:]), world.segments[target].half_extents, theta)
        return start[0], end[0], yaw_quat(float(theta[2]))

    def start_is_free(self, world: World, target: int, theta: np.ndarray) -> bool:
        start, _, q = self.start_and_end(world, target, theta)
        eff = FloatingEffector(world, start, q, PADDLE)
        try:
            return not eff.in_collision()
        finally:
            eff.remove()

    sample_options = {
        "through": (0.0, 1.0, "chance that a push aimed at another object drives on 3-12 cm past first touching it, "
                              "pushing it along or aside (knock-ons in the data); 0 unless set"),
    }

    def sample(self, world: World, target: int, rng: np.random.Generator, through: float = 0.0) -> np.ndarray:
        poses = world.poses()
        others = [j for j, s in enumerate(world.segments) if s.movable and j != target]
        theta = self.uniform(rng)
        for _ in range(15):
            theta = self.uniform(rng)
            theta[0] = rng.uniform(0.2, 0.8)
            theta[1] = rng.uniform(-0.015, 0.015)
            mode = rng.random()
            if others and mode < 0.45:  # towards another object: contact, left/right changes
                j = others[int(rng.integers(len(others)))]
                d = poses[j, :2] - poses[target, :2]
                theta[2] = np.arctan2(d[1], d[0]) + rng.normal(0.0, 0.25)
                gap = np.linalg.norm(d) - 0.06
                theta[3] = gap + rng.uniform(-0.04, 0.06)
                if through > 0.0 and rng.random() < through:  # no draw at 0: the data of earlier seeds stay as they were
                    theta[3] = gap + rng.uniform(0.03, 0.12)
            elif mode < 0.7:  # away from the scene centre: boundary, off the support
                d = poses[target, :2] - np.asarray(world.spec.camera.target[:2])
                theta[2] = np.arctan2(d[1], d[0]) + rng.normal(0.0, 0.6)
            theta[2] = wrap_angle(theta[2])
            theta = self.clip(theta)
            if self.start_is_free(world, target, theta):
                return theta
        return theta

    def propose(self, geometry, target: int, rng: np.random.Generator, n: int) -> np.ndarray:
        """Contact near the middle, any direction, any length."""
        theta = super().propose(geometry, target, rng, n)
        theta[:, 0] = rng.uniform(0.2, 0.8, size=n)
        theta[:, 1] = np.clip(rng.normal(0.0, 0.01, size=n), -0.03, 0.03)
        return theta

    def displacement(self, geometry, target: int, theta: np.ndarray) -> np.ndarray:
        """(n, 3) ``length`` along ``direction``: where the push ends, as ``imagine`` moves the target."""
        theta = np.asarray(theta, dtype=np.float64)
        return theta[:, 3:4] * np.stack([np.cos(theta[:, 2]), np.sin(theta[:, 2]), np.zeros(len(theta))], axis=1)

    def imagine(self, geometry, target: int, theta: np.ndarray):
        """The target and what rests on it slide by ``length`` along ``direction``."""
        g = geometry.copy()
        d = self.displacement(geometry, target, np.asarray(theta)[None])[0]
        for k in [target, *geometry.resting_on(target)]:
            g.shift(k, d)
        return g

    def execute(self, world: World, target: int, theta: np.ndarray) -> SkillOutcome:
        self.check_target(world, target)
        start, end, q = self.start_and_end(world, target, theta)
        eff = FloatingEffector(world, start, q, PADDLE)
        hits = eff.in_collision()
        if hits:
            eff.remove()
            return SkillOutcome(False, "start_in_collision", {"hits": hits})
        eff.move_to(end, speed=SPEED)
        eff.remove()
        return SkillOutcome(True, info={"start": start.tolist(), "end": end.tolist()})

    # ------------------------------------------------------------------ arm motion (tamp.motion)
    def contact_line(self, geometry, target: int, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Push start and end (3,) from the perceived box, the stroke ``start_and_end`` computes from the world."""
        start, end = self._strokes(geometry, target, theta)
        return start[0], end[0]

    def _strokes(self, geometry, target: int, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = geometry.lo[target], geometry.hi[target]
        return stroke(geometry.centre(target), lo[2], hi[2], np.eye(3), 0.5 * (hi - lo), theta)

    def reach_points(self, geometry, target: int, theta: np.ndarray, context) -> np.ndarray:
        """(n, 2, 3): the push's start and end."""
        return np.stack(self._strokes(geometry, target, theta), axis=1)

    def feasible(self, geometry, target: int, theta: np.ndarray, context) -> np.ndarray:
        """(n,) bool, vectorised: in a shelf the hand enters through the open side, so it cannot push straight out from behind
        (within ``FRONT_OUTWARD_CONE`` of straight out)."""
        theta = np.atleast_2d(theta)
        if context.approach != "front":
            return np.ones(len(theta), bool)
        u = np.stack([np.cos(theta[:, 2]), np.sin(theta[:, 2])], axis=1)
        return u @ np.asarray(context.front) <= np.cos(FRONT_OUTWARD_CONE)

    def key_poses(self, geometry, target: int, theta: np.ndarray, context):
        """Tool poses for the Panda: the closed fingertips travel the push line.

        Top approach: tool pointing down, down onto the start, along the line,
        up. Front approach (shelves): tool horizontal through the open side,
        pointing along the push as far as ``FRONT_POKE_MAX`` allows, then less
        turned, then straight in; each tilted down by ``FRONT_PITCH``; then each
        pointing with the hand upright, tilted down by ``UPRIGHT_TILTS``.
        The fingers may touch the target on the stroke (that is the push); the
        rest of the arm must clear everything else.
        """
        from tamp.motion.panda import tool_pose, translated
        from tamp.motion.reach import Waypoint

        start, end = self.contact_line(geometry, target, theta)
        if context.approach == "front":  # a horizontal hand is 6.4 cm thick and the wrist behind it wider: 5 cm up clears the board
            lo, hi = geometry.lo[target, 2], geometry.hi[target, 2]
            z = min(max(start[2], lo + 0.05), max(hi - 0.005, lo + 0.02))
            start, end = start + [0.0, 0.0, z - start[2]], end + [0.0, 0.0, z - end[2]]
        u = (end - start) / max(1e-9, float(np.linalg.norm(end - start)))
        v = np.array([-u[1], u[0], 0.0])
        up = np.array([0.0, 0.0, 1.0])
        # The hand is thicker than the closed fingers: where it would meet the target's edge on the way to the start,
        # the same stroke started HAND_STEP_BACK further back (ending at the same place) is the fallback. The line
        # itself stays the one the model chose (docs/motion.md: a moved line pushed objects elsewhere than predicted).
        lines = [(start, end), (start - HAND_STEP_BACK * u, end)]
        aims, fd, after = _aims(self, geometry, target, theta, u, context)
        ways = [_ways_in_and_out(geometry, after, target, s_pt, e_pt, fd, context) for s_pt, e_pt in lines]
        out = []
        for a, upright in aims:
            # upright, one stroke and one way round only: each alternative costs IK in every failing candidate
            for (s_pt, e_pt), (pre, back) in list(zip(lines, ways))[: 1 if upright else None]:
                for sign in ((1.0,) if upright else (1.0, -1.0)):
                    if context.approach != "front":
                        s0 = tool_pose(s_pt, a, sign * v)
                    elif upright:  # the closing axis in the vertical plane of the approach
                        s0 = tool_pose(s_pt, a, sign * np.cross(np.cross(a, up), a))
                    else:
                        s0 = tool_pose(s_pt, a, sign * np.array([-a[1], a[0], 0.0]))  # fingers side by side, horizontally
                    e0 = translated(s0, e_pt - s_pt)
                    out.append([
                        Waypoint("pre_push", translated(s0, pre), gripper="shut"),
                        Waypoint("push_start", s0, "linear", "target", touch="fingers"),
                        Waypoint("push_end", e0, "linear", "target"),
                        Waypoint("retreat", translated(e0, back), "linear", "target"),
                    ])
        return out


def _aims(skill: Push, geometry, target: int, theta: np.ndarray, u: np.ndarray, context) -> tuple[list, object, object]:
    """The hand's approach directions to try, each with whether the hand is upright; with the way out past the front
    plane (``fd``, in a shelf) and the geometry after the push (for the retreat)."""
    up = np.array([0.0, 0.0, 1.0])
    if context.approach != "front":
        return [(-up, False)], None, None
    # Through the open side, the hand flat (fingers side by side, horizontal). It points along the push,
    # turned at most FRONT_POKE_MAX from straight in, so that the fingertips lead the stroke and the hand,
    # 20 cm across, stays behind the face they push (pointing straight in, a sideways push puts half the
    # hand inside the target); pointing straight in is the fallback.
    f = np.array([*context.front, 0.0])
    inward = np.arctan2(-f[1], -f[0])
    turn = wrap_angle(np.arctan2(u[1], u[0]) - inward)
    heads: list[float] = []
    for lim in (FRONT_POKE_MAX, 0.5 * FRONT_POKE_MAX, 0.0):
        h = inward + float(np.clip(turn, -lim, lim))
        if all(abs(h - k) > np.deg2rad(10.0) for k in heads):
            heads.append(h)
    flat = [np.array([np.cos(h), np.sin(h), 0.0]) for h in heads]
    aims = [(a, False) for a in flat + [pitch_down(a, FRONT_PITCH) for a in flat]]  # then tilted down: the wrist clears a low object's board
    # then each pointing with the hand upright (the fingers one above the other), tilted down by each of
    # UPRIGHT_TILTS: its 6 cm thickness, not its 20 cm width, then lies across the way in, where a side
    # panel or the target stands beside the stroke
    aims += [(pitch_down(a, tilt), True) for tilt in UPRIGHT_TILTS for a in flat]
    fd = lambda p: f * max(0.05, context.outside(p, 0.06))  # noqa: E731  out past the front plane
    return aims, fd, skill.imagine(geometry, target, np.asarray(theta, float))  # where the target ends, for the way out


def _ways_in_and_out(geometry, after, target: int, s_pt: np.ndarray, e_pt: np.ndarray, fd, context) -> tuple[np.ndarray, np.ndarray]:
    """The tool's offsets from the stroke's start to pre_push and from its end to the retreat."""
    up = np.array([0.0, 0.0, 1.0])
    if context.approach != "front":
        return 0.10 * up, 0.10 * up
    pre, back = fd(s_pt), fd(e_pt)
    if _crosses(geometry, target, s_pt + pre, s_pt):
        # the way in would pass the fingers through the target (a push with an outward part, the start
        # behind the object): come down onto the start from above it instead
        pre = np.array([0.0, 0.0, geometry.hi[target, 2] + FROM_ABOVE - s_pt[2]])
    if _crosses(after, target, e_pt, e_pt + back, grow=-0.005):  # the fingers end against its face
        back = np.array([0.0, 0.0, after.hi[target, 2] + FROM_ABOVE - e_pt[2]])  # and leave upwards
    return pre, back


def stroke(centre: np.ndarray, bottom: float, top: float, rotation: np.ndarray, half: np.ndarray,
           theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The push stroke, the one computation behind execution, the arm's key poses and reachability.

    ``centre`` (3,), ``bottom``/``top`` (m) and the oriented box (``rotation`` (3, 3), ``half`` extents (3,)) of the
    target; ``theta`` (n, 4) or (4,). Returns the paddle's start and end (n, 3): the contact point at ``height`` of
    the target's height (kept clear of its bottom and top), ``offset`` to the side of the centre line, starting
    ``CLEARANCE`` behind the face opposite ``direction`` and travelling ``CLEARANCE + length`` along it.
    """
    theta = np.atleast_2d(np.asarray(theta, float))
    height, offset, direction, length = theta.T
    u = np.stack([np.cos(direction), np.sin(direction), np.zeros(len(theta))], axis=1)
    v = np.stack([-u[:, 1], u[:, 0], np.zeros(len(theta))], axis=1)
    low = bottom + PADDLE[2] + 0.003
    z = np.clip(bottom + height * (top - bottom), low, max(top - 0.005, low))
    along = np.abs(u @ rotation) @ np.asarray(half, float)  # the box's half width along each direction
    contact = np.column_stack([np.full(len(theta), centre[0]), np.full(len(theta), centre[1]), z])
    start = contact - (along + CLEARANCE + PADDLE[0])[:, None] * u + offset[:, None] * v
    return start, start + (CLEARANCE + length)[:, None] * u


def _crosses(geometry, target: int, p0: np.ndarray, p1: np.ndarray, grow: float = 0.01) -> bool:
    """True when the segment p0-p1 (3,) of the tool point passes through the target's observed box (its footprint
    rectangle over its height) grown by ``grow`` on every side, for the closed fingers' thickness about the tool point
    (a push's start, 2.5 cm off the face, stays outside it)."""
    a, su, sw, centre = geometry.footprint(target)
    c, s = np.cos(a), np.sin(a)
    rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # world to the rectangle's frame
    mid = np.array([centre[0], centre[1], 0.5 * (geometry.lo[target, 2] + geometry.hi[target, 2])])
    half = np.array([0.5 * su, 0.5 * sw, 0.5 * (geometry.hi[target, 2] - geometry.lo[target, 2])]) + grow
    if np.any(half <= 0.0):
        return False
    q0, q1 = rot @ (np.asarray(p0, float) - mid), rot @ (np.asarray(p1, float) - mid)
    d = q1 - q0
    t_lo, t_hi = 0.0, 1.0
    for k in range(3):  # slabs
        if abs(d[k]) < 1e-12:
            if abs(q0[k]) > half[k]:
                return False
            continue
        t0, t1 = sorted(((-half[k] - q0[k]) / d[k], (half[k] - q0[k]) / d[k]))
        t_lo, t_hi = max(t_lo, t0), min(t_hi, t1)
        if t_lo > t_hi:
            return False
    return True
