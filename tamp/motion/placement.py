"""Where the Panda stands when a scene does not say (``robot:`` in a scene file overrides).

* table: 12 cm outside the table's far edge (+x, behind the scene as the
  camera sees it) or a side edge (+y, -y), abreast of the objects' centroid,
  facing across the table, the base 5 cm below the top; of the three, the one
  with the most objects inside the workspace (the far edge on a tie);
* shelf: 45 cm in front of the open side and 10 cm to the side away from the
  camera, facing the shelf centre, the base at the middle of the board tops'
  heights (on a pedestal).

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
SHELF_LATERAL = 0.1  # m to the side away from the camera
SHELF_BELOW_MID = 0.0  # m the base stands below the middle of the board tops


def robot_base(spec) -> RobotBase:
    """The base (and a stow pose folded away from the camera, clear of the scene) for a scene spec."""
    return _with_home(_base(spec), spec)


def _with_home(base: RobotBase, spec) -> RobotBase:
    """Of the stow pose folded to the left or the right (or upright, pointing back), the collision-free one farthest from the camera."""
    from tamp.motion.collision import CollisionScene
    from tamp.motion.panda import READY, STOW

    eye = np.asarray(spec.camera.eye, float)
    scene = CollisionScene(base, [b for b in spec.bodies if not b.movable])
    try:
        mov = [b for b in spec.bodies if b.movable]
        if mov:
            c = np.array([b.position for b in mov], float)
            half = np.array([0.5 * max(b.size) for b in mov], float)[:, None]
            scene.set_boxes(c - half, c + half, list(range(len(mov))))
        cands = []
        for s in (1.0, -1.0):
            q = STOW.copy()
            q[0] = s * abs(STOW[0])
            cands.append(q)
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


def _base(spec) -> RobotBase:
    if spec.robot is not None:
        x, y, z, yaw = spec.robot
        return RobotBase((float(x), float(y), float(z)), float(yaw))
    fixtures = [b for b in spec.bodies if not b.movable]
    table = next((b for b in fixtures if b.kind == "table"), None)
    if spec.approach == "front":
        f = np.asarray(spec.front, float)
        plane = np.asarray(spec.front_origin, float) + spec.front_offset * f
        lateral = np.array([-f[1], f[0]])
        side = -np.sign((np.asarray(spec.camera.eye[:2]) - plane) @ lateral) or 1.0
        xy = plane + SHELF_STANDOFF * f + SHELF_LATERAL * side * lateral
        tops = spec.meta.get("board_tops") or [b.position[2] + b.size[2] / 2 for b in fixtures if b.kind == "shelf_board"]
        mid = float(np.mean(tops)) if tops else 0.4
        z = max(0.0, mid - SHELF_BELOW_MID)
        aim = np.asarray(spec.front_origin, float) - xy
        yaw = float(np.arctan2(aim[1], aim[0]))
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
    else:
        return RobotBase()
    return RobotBase((float(xy[0]), float(xy[1]), float(z)), yaw)


def in_workspace(base: RobotBase, points: np.ndarray) -> np.ndarray:
    """(...,) bool: object centres (..., 3) inside the documented workspace of an arm at ``base``.

    A ring about the base axis, ``WORKSPACE_RADIAL`` (m) from it, between
    ``WORKSPACE_HEIGHT`` (m) below and above the base.
    """
    pts = np.asarray(points, float)
    radial = np.linalg.norm(pts[..., :2] - np.asarray(base.position[:2]), axis=-1)
    dz = pts[..., 2] - base.position[2]
    return (radial > WORKSPACE_RADIAL[0]) & (radial < WORKSPACE_RADIAL[1]) & (dz > WORKSPACE_HEIGHT[0]) & (dz < WORKSPACE_HEIGHT[1])
