"""Where the Panda stands when a scene does not say (``robot:`` in a scene file overrides).

* table: 12 cm outside the table's far edge (+x, behind the scene as the
  camera sees it) or a side edge (+y, -y), abreast of the objects' centroid,
  facing across the table, the base 5 cm below the top; of the three, the one
  with the most objects inside the workspace (the far edge on a tie);
* shelf: 45 cm in front of the open side, facing the shelf centre, the base
  at the middle of the board tops' heights (on a pedestal). The arm stands on
  the camera's side of the shelf, so where along the front it stands decides
  what it hides: of ``SHELF_LATERALS`` (both stow poses each), the place with
  the fewest objects either hidden from the camera (``arm_occlusion``: rays
  from the camera to points on every object and board, tested against the
  stowed arm alone) or more than ``SHELF_OBJECT_REACH`` from the shoulder,
  then the one nearest 10 cm to the side away from the camera, then the one
  that hides least.

The stow pose folds the arm down to the side away from the camera.

The documented workspace: object centres 0.25 to 0.75 m from the base axis,
from 15 cm below to 60 cm above the base. A large table's far side lies beyond
it (``tamp.motion.reach`` reports goals there as unreachable).
"""

from __future__ import annotations

import numpy as np

from tamp.motion.panda import RobotBase

WORKSPACE_RADIAL = (0.25, 0.75)  # m from the base axis
WORKSPACE_HEIGHT = (-0.15, 0.6)  # m below / above the base
SHELF_STANDOFF = 0.45  # m in front of a shelf's open side
SHELF_LATERALS = (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3)  # m along the front, from the shelf's centre
HIDDEN_FRACTION = 1.0 / 3.0  # an object counts as hidden when the arm covers this share of its points
SHELF_OBJECT_REACH = 0.8  # m from the shoulder: an object the arm counts as reachable
SHELF_BELOW_MID = 0.0  # m the base stands below the middle of the board tops


def robot_base(spec) -> RobotBase:
    """The base (and a stow pose folded away from the camera, clear of the scene) for a scene spec."""
    return _with_home(_base(spec), spec)


def _with_home(base: RobotBase, spec) -> RobotBase:
    """Of the stow pose folded to the left or the right (or upright, pointing back), the collision-free one farthest from the camera."""
    from tamp.motion.collision import CollisionScene
    from tamp.motion.panda import READY

    eye = np.asarray(spec.camera.eye, float)
    scene = CollisionScene(base, [b for b in spec.bodies if not b.movable])
    try:
        mov = [b for b in spec.bodies if b.movable]
        if mov:
            c = np.array([b.position for b in mov], float)
            half = np.array([0.5 * max(b.size) for b in mov], float)[:, None]
            scene.set_boxes(c - half, c + half, list(range(len(mov))))
        cands = _stow_poses()
        back = READY.copy()
        back[0] = np.pi * 0.9
        cands.append(back)
        best = None
        for q in cands:
            key = (scene.valid(q), float(np.linalg.norm(scene.kin.fk(q)[:3, 3] - eye)))
            if best is None or key > best[0]:
                best = (key, q)
    finally:
        scene.close()
    return RobotBase(base.position, base.yaw, tuple(float(v) for v in best[1]))


def base_for(spec) -> RobotBase:
    """Where the base stands (without the stow pose): the scene's ``robot:``, or the placement rules above."""
    return _base(spec)


def _base(spec) -> RobotBase:
    if spec.robot is not None:
        x, y, z, yaw = spec.robot
        return RobotBase((float(x), float(y), float(z)), float(yaw))
    fixtures = [b for b in spec.bodies if not b.movable]
    table = next((b for b in fixtures if b.kind == "table"), None)
    if spec.approach == "front":
        return _shelf_base(spec, fixtures)
    elif table is not None:
        from tamp.geometry import inside_depth, quat_to_matrix

        c = np.asarray(table.position[:2], float)
        top = table.position[2] + table.size[2] / 2
        objs = np.array([b.position for b in spec.bodies if b.movable]).reshape(-1, 3)
        m = objs[:, :2].mean(0) if len(objs) else c
        r = quat_to_matrix(np.asarray(table.orientation))[:2, :2]
        hx, hy = table.size[0] / 2, table.size[1] / 2
        if table.shape == "rect":
            outline = c + np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ r.T
        else:
            a = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)
            outline = c + hx * np.stack([np.cos(a), np.sin(a)], axis=1)
        best = None
        for d in (np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([0.0, -1.0])):  # behind the table, or a side edge
            local = r.T @ d
            if table.shape == "rect":
                t = min(hx / max(1e-9, abs(local[0])), hy / max(1e-9, abs(local[1])))
            else:
                t = hx
            xy = c + (t + 0.12) * d
            k = int(np.argmax(np.abs(d) < 0.5))  # the coordinate along the edge: abreast of the objects
            xy[k] = float(np.clip(m[k], c[k] - 0.5 * hx, c[k] + 0.5 * hx))
            for _ in range(40):  # the pedestal (9 cm radius) stands clear of the table top's outline
                if inside_depth(xy[None], outline)[0] < -0.12:
                    break
                xy = xy + 0.02 * d
            cand = RobotBase((float(xy[0]), float(xy[1]), float(top - 0.05)), float(np.arctan2(-d[1], -d[0])))
            n = int(in_workspace(cand, objs).sum()) if len(objs) else 0
            if best is None or n > best[0]:
                best = (n, cand)
        return best[1]
    return RobotBase()


def _stow_poses() -> list[np.ndarray]:
    """The stow pose folded to the base's left and mirrored to its right."""
    from tamp.motion.panda import STOW

    out = []
    for s in (1.0, -1.0):
        q = STOW.copy()
        q[0] = s * abs(STOW[0])
        out.append(q)
    return out


def _shelf_base(spec, fixtures) -> RobotBase:
    """The least occluding of the candidate places in front of the shelf (see the module docstring)."""
    f = np.asarray(spec.front, float)
    plane = np.asarray(spec.front_origin, float) + spec.front_offset * f
    lateral = np.array([-f[1], f[0]])
    tops = spec.meta.get("board_tops") or [b.position[2] + b.size[2] / 2 for b in fixtures if b.kind == "shelf_board"]
    z = max(0.0, float(np.mean(tops)) - SHELF_BELOW_MID) if tops else 0.4
    objs = np.array([b.position for b in spec.bodies if b.movable], float).reshape(-1, 3)
    away = -np.sign((np.asarray(spec.camera.eye[:2]) - plane) @ lateral) or 1.0  # the side away from the camera
    cands = []
    for side in SHELF_LATERALS:
        xy = plane + SHELF_STANDOFF * f + side * lateral
        aim = np.asarray(spec.front_origin, float) - xy
        cands.append(RobotBase((float(xy[0]), float(xy[1]), z), float(np.arctan2(aim[1], aim[0]))))
    hidden = arm_occlusion(spec, cands, _stow_poses())  # (C, bodies) share of each body's points the arm covers
    movable = np.array([b.movable for b in spec.bodies])
    best = None
    for k, (side, cand) in enumerate(zip(SHELF_LATERALS, cands)):
        n_hidden = int((hidden[k, movable] >= HIDDEN_FRACTION).sum())
        n_far = int((np.linalg.norm(objs - cand.shoulder(), axis=1) > SHELF_OBJECT_REACH).sum())
        cover = float(hidden[k, movable].sum() + 0.25 * hidden[k, ~movable].sum())
        key = (-(n_hidden + n_far), -abs(side - 0.1 * away), -cover)
        if best is None or key > best[0]:
            best = (key, cand)
    return best[1]


def _body_points(body) -> np.ndarray:
    """(P, 3) points on a body: its shrunk box corners, face centres and centre (boards: a grid on the top)."""
    from tamp.geometry import quat_to_matrix

    half = 0.5 * np.asarray(body.size, float)
    rot = quat_to_matrix(np.asarray(body.orientation, float))
    if body.kind == "shelf_board":
        u = np.linspace(-0.85, 0.85, 5)
        gx, gy = np.meshgrid(u, u)
        local = np.stack([gx.ravel() * half[0], gy.ravel() * half[1], np.full(gx.size, half[2])], 1)
    else:
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        faces = np.vstack([np.eye(3), -np.eye(3)])
        local = np.vstack([0.8 * signs, 0.9 * faces, np.zeros((1, 3))]) * half
    return local @ rot.T + np.asarray(body.position, float)


def arm_occlusion(spec, bases: list[RobotBase], stows: list[np.ndarray]) -> np.ndarray:
    """(len(bases), len(spec.bodies)): the share of each body's sample points the arm hides from the camera.

    The bases share one height (the pedestal's). For each base the better of
    ``stows`` (joint angles) counts. Only the arm
    and its pedestal are in the ray test, so what the scene hides of itself is
    the same for every base and left out. Frames are skipped (always 0).
    """
    import pybullet as p

    from tamp.motion.panda import ARM_JOINTS, load_panda

    eye = np.asarray(spec.camera.eye, float)
    pts = [(_body_points(b) if b.kind != "shelf_frame" else np.zeros((0, 3))) for b in spec.bodies]
    owner = np.concatenate([np.full(len(q), i) for i, q in enumerate(pts)])
    ends = np.vstack(pts)
    out = np.zeros((len(bases), len(spec.bodies)))
    if not len(ends):
        return out
    c = p.connect(p.DIRECT)
    try:
        body, idx = load_panda(c)
        joints = [idx[n] for n in ARM_JOINTS]
        h = max(bases[0].position[2], 0.01)
        col = p.createCollisionShape(p.GEOM_CYLINDER, radius=0.09, height=h, physicsClientId=c)
        ped = p.createMultiBody(0.0, col, -1, [0, 0, h / 2], physicsClientId=c)
        counts = np.bincount(owner, minlength=len(spec.bodies)).astype(float)
        for k, base in enumerate(bases):
            p.resetBasePositionAndOrientation(body, list(base.position), p.getQuaternionFromEuler([0, 0, base.yaw]), physicsClientId=c)
            p.resetBasePositionAndOrientation(ped, [base.position[0], base.position[1], base.position[2] / 2], [0, 0, 0, 1], physicsClientId=c)
            best = None
            for q in stows:
                for j, v in zip(joints, q):
                    p.resetJointState(body, j, float(v), physicsClientId=c)
                p.performCollisionDetection(physicsClientId=c)
                hits = p.rayTestBatch([eye.tolist()] * len(ends), ends.tolist(), physicsClientId=c)
                blocked = np.array([hit[0] >= 0 for hit in hits])
                share = np.bincount(owner[blocked], minlength=len(spec.bodies)) / np.maximum(counts, 1)
                if best is None or share.sum() < best.sum():
                    best = share
            out[k] = best
    finally:
        p.disconnect(c)
    return out


def in_workspace(base: RobotBase, points: np.ndarray) -> np.ndarray:
    """(...,) bool: object centres (..., 3) inside the documented workspace of an arm at ``base``.

    A ring about the base axis, ``WORKSPACE_RADIAL`` (m) from it, between
    ``WORKSPACE_HEIGHT`` (m) below and above the base.
    """
    pts = np.asarray(points, float)
    radial = np.linalg.norm(pts[..., :2] - np.asarray(base.position[:2]), axis=-1)
    dz = pts[..., 2] - base.position[2]
    return (radial > WORKSPACE_RADIAL[0]) & (radial < WORKSPACE_RADIAL[1]) & (dz > WORKSPACE_HEIGHT[0]) & (dz < WORKSPACE_HEIGHT[1])


WORKSPACE_SLACK = 0.25  # m past the documented workspace that a scene file's object may stand (a shipped scene has one at 0.753 m)


def beyond_reach(base: RobotBase, bodies) -> list[str]:
    """Why each movable body lies out of the arm's reach: more than ``WORKSPACE_SLACK`` outside the documented workspace."""
    out = []
    for b in bodies:
        if not b.movable:
            continue
        p = np.asarray(b.position, float)
        radial = float(np.linalg.norm(p[:2] - np.asarray(base.position[:2])))
        dz = float(p[2] - base.position[2])
        far = radial > WORKSPACE_RADIAL[1] + WORKSPACE_SLACK or radial < WORKSPACE_RADIAL[0] - WORKSPACE_SLACK
        if far or not (WORKSPACE_HEIGHT[0] - WORKSPACE_SLACK < dz < WORKSPACE_HEIGHT[1] + WORKSPACE_SLACK):
            out.append(f"{b.name!r} stands {radial:.2f} m from the arm's base axis and {dz:+.2f} m above it, outside its workspace "
                       f"({WORKSPACE_RADIAL[0]:g}-{WORKSPACE_RADIAL[1]:g} m out, {WORKSPACE_HEIGHT[0]:g} to {WORKSPACE_HEIGHT[1]:g} m up)")
    return out
