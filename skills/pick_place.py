"""Pick and place: grasp the target, carry it, and set it down at a pose.

Parameters (names, units, bounds):

=====  ====  ==============  ================================================
x      m     [-0.2, 1.5]     goal position of the object's box centre, world x
y      m     [-0.9, 0.9]     world y
z      m     [0.0, 1.8]      world z (release height of the box centre)
yaw    rad   [-pi, pi]       goal heading of the object's x axis
=====  ====  ==============  ================================================

The floating gripper holds the object rigidly at its box centre. Path: lift
2 cm, then either over the top (``approach: top``: up to a safe height, across,
down) or through the shelf's open side (``approach: front``: lifted over the
objects on its board, as the board above allows, out past the front plane, up
or down, in over the objects on the goal's board). The final descent goes on
past the release height, by up to ``TOUCH_DOWN``, and stops at first contact
with anything but the objects riding on the carried one (a guarded move: a
surface perceived a little high or low neither drops the object from a height
nor presses it in); then the gripper lets go. Objects resting on the carried
one ride along (several objects lifted at once). ``imagine`` sets the object
down ``RELEASE_GAP`` below its release height, where it comes to rest.
"""

from __future__ import annotations

import numpy as np

from tamp.geometry import heading, inside_depth, min_area_rect_centre, quat_multiply, yaw_quat
from tamp.perception.observation import THIN_SIDE
from tamp.skills._geometry import riders, z_range
from tamp.skills._sampling import RELEASE_GAP, perceived_placement, sample_placement
from tamp.skills._shelf import FRONT_CONE, FRONT_PITCH, TOP_OVERHEAD, board_gaps, front_faces, holdable, pitch_down
from tamp.skills._landing import clear_neighbours, land_in_crowd, land_on_cover, pull_onto
from tamp.skills._stacking import steady
from tamp.skills._waypoints import front_waypoints, top_waypoints
from tamp.skills.base import Param, Skill, SkillOutcome
from tamp.world.effector import FloatingEffector
from tamp.world.sim import World

LIFT = 0.02  # m
TOUCH_DOWN = 0.03  # m: the hand lowers the object past its release height, until it touches down, by at most this
GRASP_DEPTH = 0.03  # m: the fingertips reach at most this far past the face they enter by (the palm stays clear)
EDGE_MARGIN = 0.02  # m: a placement's centre stays this far inside a surface's observed outline
SPEED = 0.4  # m/s
MIN_SEEN_SIDE = THIN_SIDE  # m: an object whose observed footprint is narrower than this on a side is not grasped
# (one seen only face-on has been given a depth: tamp.perception.observation.face_on_rect)
PRE_GRASP_BACK = (0.08, 0.03)  # m: a front grasp's pre-grasp this far back along the approach; the shorter is the fallback
TOP_RISE = (0.10, 0.04)  # m: the hand's way into a grasp from above starts this far above it, and it lifts and releases as high; the lower under a board less than TOP_ROOM above
TOP_ROOM = 0.45  # m over the object's top (or its goal's) to a board above


class PickPlace(Skill):
    name = "pick_place"
    fixed_poses = ("pre_grasp", "grasp", "lift", "withdraw")  # key poses the parameters do not move (see tamp.search.cem)
    reach_names = ("object", "goal")
    lifts = True  # a clearing step's skill (tamp.search.clearing)
    turns = True  # set down at any heading
    params = (
        Param("x", "m", -0.2, 1.5, "goal x of the object's box centre", frame="x"),
        Param("y", "m", -0.9, 0.9, "goal y of the object's box centre", frame="y"),
        Param("z", "m", 0.0, 1.8, "release height of the object's box centre", frame="z"),
        Param("yaw", "rad", -np.pi, np.pi, "goal heading of the object", angle=True, frame="yaw"),
    )

    sample_options = {
        "stack": (0.0, 1.0, "chance of a placement onto another object (the rest go onto a surface, half of them next to "
                            "an object); 0.3 unless set"),
        "stack_tops": (0.0, 1.0, "chance that a placement onto another object goes onto the top of a stack, when the "
                                 "scene has one (taller stacks in the data; 0 draws every object alike)"),
        "perceived": (0.0, 1.0, "chance that a placement is drawn as the planner draws its candidates, on the observed "
                                "geometry instead of the true one (skills/_sampling.py); 0 unless set"),
    }

    def sample(self, world: World, target: int, rng: np.random.Generator, stack: float = 0.3, stack_tops: float = 0.0,
               perceived: float = 0.0) -> np.ndarray:
        if perceived > 0.0 and rng.random() < perceived:  # no draw at 0: the data of earlier seeds stay as they were
            return perceived_placement(self, world, target, rng)
        return sample_placement(self, world, target, rng, stack, stack_tops)

    def propose(self, geometry, target: int, rng: np.random.Generator, n: int) -> np.ndarray:
        """Place the target on some other segment's top: x, y inside its box, z resting on it."""
        lo, hi = self.bounds()
        carried = {target, *geometry.resting_on(target)}
        supports = [j for j in range(len(geometry.names)) if j not in carried]
        if not supports:
            return super().propose(geometry, target, rng, n)
        half_h = 0.5 * float(geometry.hi[target, 2] - geometry.lo[target, 2])
        j = np.asarray(supports)[rng.integers(len(supports), size=n)]  # (n,) a support per sample
        a, b = geometry.lo[j], geometry.hi[j]  # (n, 3)
        inset = np.minimum(0.03, 0.25 * (b[:, :2] - a[:, :2]))  # (n, 2)
        theta = np.empty((n, self.dim))
        theta[:, :2] = rng.uniform(a[:, :2] + inset, b[:, :2] - inset)
        theta[:, 2] = b[:, 2] + half_h + RELEASE_GAP
        theta[:, 3] = rng.uniform(-np.pi, np.pi, size=n)
        return np.clip(theta, lo, hi)

    def repair(self, geometry, target: int, theta: np.ndarray) -> np.ndarray:
        """Snap placements onto a surface the object would come to rest on.

        A surface is the outline of a segment's observed footprint at its top height. Among the other
        segments whose outline holds (x, y) at least ``EDGE_MARGIN`` deep, the
        landing surface is the highest top at or below the sample's bottom
        (+3 cm), or else the lowest top; a movable segment standing on that
        surface at (x, y) is landed on instead (stacking). An (x, y) over no
        surface is pulled into the nearest one, and landed on an object there
        if that puts its centre over one. A placement whose centre is not
        over a movable object standing on the landing surface but whose
        footprint, at any heading, would touch it (within ``_landing.CLEARANCE``) moves
        clear of it, so the object is set down beside it rather than on its
        edge; one still within half the target's shorter side of such an object (no room between two of them) lands on
        it (``_landing.land_in_crowd``). A placement onto a stack moves towards the middle of what it lands on until the stack's centre of
        mass stays over every level of it (``tamp.skills._stacking.steady``). z becomes the landing top plus half
        the target's height.
        """
        carried = {target, *geometry.resting_on(target)}
        sup = [j for j in range(len(geometry.names)) if j not in carried]
        if not sup:
            return theta
        theta = np.array(theta, dtype=np.float64)
        n = theta.shape[0]
        hulls = [geometry.top_outline(j) for j in sup]
        ok = np.array([len(h) >= 3 for h in hulls])
        centre = np.array([inside_depth(min_area_rect_centre(h)[None], h)[0] if len(h) >= 3 else 0.0 for h in hulls])  # (S,) inradius-like
        margin = np.minimum(EDGE_MARGIN, 0.5 * centre)  # small supports (a block) keep a smaller margin
        lo, hi = geometry.lo[sup], geometry.hi[sup]  # (S, 3)
        mov = geometry.movable_mask()[sup]  # (S,)
        half_h = 0.5 * float(geometry.hi[target, 2] - geometry.lo[target, 2])
        top = np.broadcast_to(hi[None, :, 2], (n, len(sup)))  # (n, S)
        j = None
        for _ in range(2):  # a second pass for the placements pulled onto a surface: they may now be over an object
            depth = _depths(theta[:, :2], hulls)  # (n, S)
            inside = ok[None] & (depth >= margin[None])
            if j is None:
                below = inside & (top <= theta[:, 2:3] - half_h + 0.03)
                j = np.where(below.any(1), np.where(below, top, -np.inf).argmax(1), np.where(inside, top, np.inf).argmin(1))  # (n,)
                j = np.where(inside.any(1), j, depth.argmax(1))  # outside everything: the surface it is least outside of
            j = land_on_cover(j, depth, ok, mov, lo, hi, top)
            checked = theta[:, :2].copy()  # where each placement's landing was last decided
            out = ~inside[np.arange(n), j]
            if not out.any():
                break
            pull_onto(theta, out, j, hulls, ok, margin)
        clear_neighbours(theta, j, hulls, ok, lo, hi, mov, margin, 0.5 * float(np.hypot(*(geometry.hi[target, :2] - geometry.lo[target, :2]))))
        # one moved since (pulled onto its surface, or clear of a block and back onto its board) may now stand over
        # another block: it lands there (so a repaired placement repairs to itself, and the model is asked about the
        # placement the executor makes); only those are decided again
        moved = np.any(theta[:, :2] != checked, axis=1)
        if moved.any():
            j[moved] = land_on_cover(j[moved], _depths(theta[moved, :2], hulls), ok, mov, lo, hi, top[moved])
            inner = 0.5 * float(np.min(geometry.hi[target, :2] - geometry.lo[target, :2]))
            j[moved] = land_in_crowd(j[moved], theta[moved], hulls, ok, lo, hi, mov, inner)
        steady(geometry, target, theta, np.asarray(sup)[j], carried)  # a stack keeps its centre of mass over every level
        theta[:, 2] = hi[j, 2] + half_h + RELEASE_GAP
        return self.clip(theta)

    def displacement(self, geometry, target: int, theta: np.ndarray) -> np.ndarray:
        """(n, 3) from the target's box centre to where it comes to rest, as ``imagine`` moves it."""
        return np.asarray(theta, dtype=np.float64)[:, :3] - geometry.centre(target) - [0.0, 0.0, RELEASE_GAP]

    def imagine(self, geometry, target: int, theta: np.ndarray):
        """The target's box (and what rests on it) moves to the placement, at rest ``RELEASE_GAP`` below its release
        height (a stack imagined at release heights would grow by the gap at every level)."""
        g = geometry.copy()
        d = self.displacement(geometry, target, np.asarray(theta)[None])[0]
        for k in [target, *geometry.resting_on(target)]:
            g.shift(k, d)
        return g

    def execute(self, world: World, target: int, theta: np.ndarray) -> SkillOutcome:
        self.check_target(world, target)
        x, y, z, yaw = self.validate(theta)
        poses = world.poses()
        seg = world.segments[target]
        carried = {target} | riders(world, target, poses)
        carried_ids = {world.segments[k].body_id for k in carried}
        start = poses[target, :3].copy()
        q0 = poses[target, 3:]
        goal_q = quat_multiply(yaw_quat(yaw - heading(q0)), q0)
        goal = np.array([x, y, z])
        eff = FloatingEffector(world, start, q0, (0.01, 0.01, 0.01), collides=False)
        eff.grasp(seg.body_id)
        b0, t0 = z_range(world, target, poses)
        stack_top = max(z_range(world, k, poses)[1] for k in carried)
        waypoints: list[tuple[np.ndarray, np.ndarray | None]] = [(start + [0, 0, LIFT], None)]
        spec = world.spec
        if spec.approach == "top":
            others_top = max((z_range(world, k, poses)[1] for k in range(len(world.segments)) if k not in carried), default=0.0)
            safe = max(others_top + (start[2] - b0) + 0.03, goal[2] + LIFT, start[2] + LIFT) + (stack_top - t0)
            waypoints += [
                (np.array([start[0], start[1], safe]), None),
                (np.array([x, y, safe]), goal_q),
                (goal + [0, 0, LIFT], None),
            ]
        else:
            f = np.array([*spec.front, 0.0])
            plane = np.array([*spec.front_origin, 0.0]) + spec.front_offset * f
            margin = float(np.linalg.norm(seg.half_extents[:2])) + 0.05
            corners = world.corners(poses)
            height = stack_top - b0
            lift_out = _over_neighbours(corners, carried, start, b0, height)  # out over what stands in front of it
            lift_in = _over_neighbours(corners, carried, goal, z - (start[2] - b0), height)
            p1 = start + [0, 0, lift_out]
            out = p1 + max(0.0, margin - float((p1 - plane) @ f)) * f
            goal_out = goal + [0, 0, lift_in]
            goal_out = goal_out + max(0.0, margin - float((goal_out - plane) @ f)) * f
            waypoints += [
                (p1, None),
                (out, None),
                (np.array([out[0], out[1], goal[2] + lift_in]), None),
                (np.array([goal_out[0], goal_out[1], goal[2] + lift_in]), goal_q),
                (goal + [0, 0, lift_in], None),
            ]
        for wp, q in waypoints:
            eff.move_to(wp, q, speed=SPEED)
        # a guarded descent: on past the release height until the object touches down (a stack perceived a little
        # low or high neither drops it from a height nor presses it in)
        touched = eff.move_to(goal - [0, 0, TOUCH_DOWN], None, speed=0.5 * SPEED, stop_on_contact=carried_ids)
        eff.hold(5)
        eff.remove()
        return SkillOutcome(True, info={"touched_down": bool(touched), "carried": sorted(int(k) for k in carried)})

    # ------------------------------------------------------------------ arm motion (tamp.motion)
    def feasible(self, geometry, target: int, theta: np.ndarray, context) -> np.ndarray:
        """(n,) bool, vectorised: the hand can hold the target some way that both its grasp and its release allow.

        Everywhere the hand must close across a side of the observed footprint
        narrower than it opens. In a shelf, a grasp or a release with a board
        less than ``TOP_OVERHEAD`` above the object's top, there or at the
        goal (``board_gap``: the boards seen and those the context knows), cannot
        come from above, as the hand and wrist pointing down do not fit: it
        needs a front grasp (the tool horizontal, square to a face within
        ``FRONT_CONE`` of straight in), and at a release under a board (less
        than ``OVERHEAD`` above) that grasp turned by the yaw change must still
        point within ``FRONT_CONE`` of straight in. Checked in the prefilter, so that
        CEM spends its elites on other yaws, segments and skills (a push).
        """
        theta = np.atleast_2d(np.asarray(theta, float))
        grasps = self.grasp_options(geometry, target, context)
        if context.approach != "front" or not grasps:
            return np.full(len(theta), any(mode == "top" for mode, _ in grasps))
        here, there = board_gaps(geometry, target, theta, context)
        turn = theta[:, 3] - geometry.footprint(target)[0]
        ok = np.zeros(len(theta), bool)
        for mode, e in grasps:
            ok |= holdable(mode, e, here, there, turn, context)
        return ok

    def why_infeasible(self, geometry, target: int, theta: np.ndarray, context) -> str:
        """The reason ``feasible`` turns the candidate down, in words."""
        if not self.grasp_options(geometry, target, context):
            _, su, sw, _ = geometry.footprint(target)
            from tamp.motion.panda import MAX_GRASP_WIDTH

            if min(su, sw) < MIN_SEEN_SIDE:
                return (f"{geometry.names[target]}: too little of it is seen to grasp it (footprint {su:.3f} x {sw:.3f} m, "
                        f"a side under {MIN_SEEN_SIDE} m)")
            return (f"{geometry.names[target]} footprint {su:.3f} x {sw:.3f} m: every side the fingers could close on "
                    f"{'from the open side ' if context.approach == 'front' else ''}exceeds {MAX_GRASP_WIDTH} m")
        return (f"{geometry.names[target]}: under a board (less than {TOP_OVERHEAD} m above, at the object or at the goal) the hand must come in through the "
                f"open side, and no grasp from there is square to the object within {np.rad2deg(FRONT_CONE):.0f} deg of "
                f"straight in at both the grasp and the release (yaw {float(np.atleast_2d(theta)[0, 3]):.2f} rad)")

    def grasp_options(self, geometry, target: int, context) -> list[tuple[str, np.ndarray]]:
        """(mode, approach direction (3,)) of every grasp the hand can close: "front" ones in a shelf, then "top" ones."""
        from tamp.motion.panda import MAX_GRASP_WIDTH

        h0, side_u, side_w, _ = geometry.footprint(target)
        if min(side_u, side_w) < MIN_SEEN_SIDE:  # a sliver of an object hidden behind others: where its sides are is a guess
            return []
        out = [("front", e) for e, _, _ in front_faces(h0, side_u, side_w, context)]
        if min(side_u, side_w) < MAX_GRASP_WIDTH:
            out.append(("top", np.array([0.0, 0.0, -1.0])))
        return out

    def reach_points(self, geometry, target: int, theta: np.ndarray, context) -> np.ndarray:
        """(n, 2, 3): the object's centre and its goal, which the tool must both reach."""
        c = geometry.centre(target)
        theta = np.atleast_2d(theta)
        return np.stack([np.broadcast_to(c, (len(theta), 3)), theta[:, :3]], axis=1)

    def key_poses(self, geometry, target: int, theta: np.ndarray, context):
        """Tool poses for the Panda: alternatives (one per way to hold the object), or a reason it cannot be grasped.

        Top approach: grasp from above at the centre of the footprint's
        rectangle (``Geometry.footprint``, fitted to the observed points; no
        deeper than 3 cm below the top, so the palm stays clear), closing
        across a side of it narrower than the hand opens; lift 10 cm, carry, lower to the release pose (the grasp turned by
        the yaw change), open, retreat up. Under a board less than ``TOP_ROOM``
        above the object (``board_gap``), the way in and the lift stay 4 cm
        over the grasp (``TOP_RISE``), and under one above its goal the way
        down to the release and the retreat: 10 cm up, the forearm meets the board. Front approach (shelves): the same
        with the tool horizontal, square to a face of the object, entering and
        leaving through the open side; grasps from above follow as alternatives
        (an object on top of the shelf, or with room overhead). The yaw change
        is taken modulo pi (a box held either way round), from the heading of
        the observed footprint.
        """
        from tamp.motion.panda import tool_pose

        grasps = self._grasps(geometry, target, theta, context)
        if isinstance(grasps, str):
            return grasps
        lo, hi = geometry.lo[target], geometry.hi[target]
        c = 0.5 * (lo + hi)  # theta places the box centre c
        x, y, z, yaw = np.asarray(theta, float)
        dyaw = (yaw - geometry.footprint(target)[0] + np.pi / 2) % np.pi - np.pi / 2
        cz, sz = np.cos(dyaw), np.sin(dyaw)
        rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
        goal = np.array([x, y, z])
        here, there = board_gaps(geometry, target, np.asarray(theta, float)[None], context)
        # from above under a board (room to grasp from above, too little for the usual rise): the hand stays low
        rise = tuple(TOP_RISE[1] if gap < TOP_ROOM else TOP_RISE[0] for gap in (here, float(there[0])))
        out = []
        for mode, a, closing, _, grasp_p, depth, pre in grasps:
            place_p = goal + rz @ (grasp_p - c)
            for sign in (1.0, -1.0):
                g = tool_pose(grasp_p, a, sign * closing)
                pl = np.eye(4)
                pl[:3, :3], pl[:3, 3] = rz @ g[:3, :3], place_p
                if mode == "front":
                    out.append(front_waypoints(g, pl, a, place_p, depth, pre, rz, context))
                else:
                    out.append(top_waypoints(g, pl, rise))
        return out

    def _grasps(self, geometry, target: int, theta: np.ndarray, context) -> list[tuple] | str:
        """(mode, approach, closing axis, width across the fingers, tool point, depth along the approach, pre-grasp
        back-off) of every way to hold the target that serves this candidate, best first; or why there is none."""
        from tamp.motion.panda import MAX_GRASP_WIDTH

        lo, hi = geometry.lo[target], geometry.hi[target]
        c, size = 0.5 * (lo + hi), hi - lo
        yaw = float(np.asarray(theta, float)[3])
        h0, side_u, side_w, mid = geometry.footprint(target)
        fc = np.array([mid[0], mid[1], c[2]])  # the grasps centre on the footprint's rectangle, nearer the object's own centre
        if min(side_u, side_w) < MIN_SEEN_SIDE:
            return self.why_infeasible(geometry, target, theta, context)
        e1, e2 = np.array([np.cos(h0), np.sin(h0), 0.0]), np.array([-np.sin(h0), np.cos(h0), 0.0])
        up = np.array([0.0, 0.0, 1.0])
        grasps = []
        for e, side_along, side_across in front_faces(h0, side_u, side_w, context):  # through the open side, square to a face
            p = fc - e * (0.5 * side_along) + e * min(0.5 * side_along, GRASP_DEPTH)
            p[2] = min(max(c[2], lo[2] + 0.05), hi[2] - 0.01)  # the hand's lower edge clears the board
            grasps.append(("front", e, np.array([-e[1], e[0], 0.0]), side_across, p, side_along))
        grasps.sort(key=lambda gr: gr[3])
        # from above: a table's objects, and in a shelf the ones with room overhead (IK's collision check decides)
        p = fc.copy()
        p[2] = hi[2] - min(0.5 * size[2], GRASP_DEPTH)
        top = [("top", -up, e1, side_u, p, size[2]), ("top", -up, e2, side_w, p, size[2])]  # across the footprint's sides
        grasps += sorted([gr for gr in top if gr[3] < MAX_GRASP_WIDTH], key=lambda gr: gr[3])
        here, there = board_gaps(geometry, target, np.asarray(theta, float)[None], context)
        if context.approach == "front":  # the grasps the prefilter's rule allows (feasible)
            grasps = [gr for gr in grasps if holdable(gr[0], gr[1], here, there, np.array([yaw - h0]), context)[0]]
        if not grasps:
            return self.why_infeasible(geometry, target, theta, context)
        # a front grasp horizontal, then tilted down by FRONT_PITCH (fingertips where they were, the wrist higher)
        grasps = [(*gr[:1], pitch_down(gr[1], tilt), *gr[2:]) for tilt in (0.0, FRONT_PITCH) for gr in grasps
                  if tilt == 0.0 or gr[0] == "front"]
        # a slanted front grasp backed off 8 cm along its approach can put the hand into a side panel: every
        # front grasp again with the short back-off, after all the others
        return [(*gr, PRE_GRASP_BACK[0]) for gr in grasps] + [(*gr, PRE_GRASP_BACK[1]) for gr in grasps if gr[0] == "front"]


def _depths(xy: np.ndarray, hulls) -> np.ndarray:
    """(n, S): how deep each (x, y) lies inside each surface's outline (-1 for a segment without one)."""
    return np.stack([inside_depth(xy, h) if len(h) >= 3 else np.full(len(xy), -1.0) for h in hulls], axis=1)


def _over_neighbours(corners: np.ndarray, carried: set[int], at: np.ndarray, bottom: float, height: float) -> float:
    """How far a front approach lifts an object (and what it carries, ``height`` tall) standing at ``at`` with its
    bottom at ``bottom``: over every other object standing on the same surface (its bottom within 2 cm), 1 cm
    clear, so that none is swept off on the way out or in; at least ``LIFT``, at most what the surface above allows
    (1 cm under the lowest segment over ``at`` whose bottom is above the object's top)."""
    lo, hi = corners.min(1), corners.max(1)  # (N, 3)
    others = np.array([k not in carried for k in range(len(corners))])
    beside = others & (np.abs(lo[:, 2] - bottom) < 0.02) & (hi[:, 2] > bottom + 0.01)
    need = max(LIFT, float(hi[beside, 2].max() - bottom + 0.01)) if beside.any() else LIFT
    over = others & (lo[:, 2] > bottom + height) & np.all((lo[:, :2] <= at[:2]) & (hi[:, :2] >= at[:2]), axis=1)
    room = float(lo[over, 2].min() - bottom - height - 0.01) if over.any() else np.inf
    return float(min(need, max(LIFT, room)))
