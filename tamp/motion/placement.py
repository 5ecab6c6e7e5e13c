"""Where the Panda stands when a scene does not say (``robot:`` in a scene file overrides).

* table: at the side edge of the table (world +y or -y, the side away from
  the camera so the arm does not hide the scene), 12 cm outside it, facing the
  table centre, the base 5 cm below the top;
* shelf: 50 cm in front of the open side and 20 cm to the side away from the
  camera, facing the shelf centre, the base 25 cm below the middle of the board
  tops (at least on the floor).

The documented workspace: tool positions within ``REACH - 5 cm`` of the
shoulder and at least 0.25 m from the base axis; a table's far side may lie
beyond it (``tamp.motion.reach`` reports such goals as unreachable).
"""

from __future__ import annotations

import numpy as np

from tamp.motion.panda import REACH, SHOULDER_HEIGHT, RobotBase

WORKSPACE_MARGIN = 0.05  # m inside the reach sphere
WORKSPACE_MIN_RADIUS = 0.25  # m from the base axis


def robot_base(spec) -> RobotBase:
    """The base (and a stow pose folded away from the camera) for a scene spec."""
    return _with_home(_base(spec), np.asarray(spec.camera.eye, float))


def _with_home(base: RobotBase, eye: np.ndarray) -> RobotBase:
    from tamp.motion.panda import STOW, PandaKinematics

    kin = PandaKinematics(base)
    best = None
    for s in (1.0, -1.0):
        q = STOW.copy()
        q[0] = s * abs(STOW[0])
        d = float(np.linalg.norm(kin.fk(q)[:3, 3] - eye))
        if best is None or d > best[0]:
            best = (d, q)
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
        xy = plane + 0.5 * f + 0.2 * side * lateral
        tops = spec.meta.get("board_tops") or [b.position[2] + b.size[2] / 2 for b in fixtures if b.kind == "shelf_board"]
        mid = float(np.mean(tops)) if tops else 0.4
        z = max(0.0, mid - 0.25)
        aim = np.asarray(spec.front_origin, float) - xy
        yaw = float(np.arctan2(aim[1], aim[0]))
    elif table is not None:
        c = np.asarray(table.position[:2], float)
        top = table.position[2] + table.size[2] / 2
        side = -np.sign(spec.camera.eye[1] - c[1]) or 1.0
        d = np.array([0.0, side])  # from the table centre towards the side away from the camera
        from tamp.geometry import quat_to_matrix

        r = quat_to_matrix(np.asarray(table.orientation))[:2, :2]
        local = r.T @ d
        hx, hy = table.size[0] / 2, table.size[1] / 2
        if table.shape == "rect":
            t = min(hx / max(1e-9, abs(local[0])), hy / max(1e-9, abs(local[1])))
        else:
            t = hx
        xy = c + (t + 0.12) * d
        z = top - 0.05
        yaw = float(np.arctan2(-d[1], -d[0]))
    else:
        return RobotBase()
    return RobotBase((float(xy[0]), float(xy[1]), float(z)), yaw)


def in_workspace(base: RobotBase, points: np.ndarray) -> np.ndarray:
    """(...,) bool: tool positions (..., 3) inside the documented workspace of an arm at ``base``."""
    pts = np.asarray(points, float)
    d = np.linalg.norm(pts - base.shoulder(), axis=-1)
    radial = np.linalg.norm(pts[..., :2] - np.asarray(base.position[:2]), axis=-1)
    return (d < REACH - WORKSPACE_MARGIN) & (radial > WORKSPACE_MIN_RADIUS) & (pts[..., 2] > base.position[2] + SHOULDER_HEIGHT - REACH)
