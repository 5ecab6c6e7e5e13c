"""What the planner perceives: named segments with K points each, and the view frame.

A ``Observation`` scene comes from the simulated camera (``perceive``) or from a
recorded file (``load_observation``):

* ``.npz``: ``points`` (N, K, 3) float world frame (m), ``names`` (N,) str, and
  ``view_rotation`` (3, 3) (rows: the view frame's x, y, z in world
  coordinates) or ``camera_T_world_cam`` (4, 4), from which it follows.
  Optional ``flags`` (N,) uint8 (0 visible, 1 padded). ``tamp scene --save-observation`` writes one.
* ``.ply`` / ``.pcd`` (open3d, the ``real`` extra): one cloud whose point
  colours label the segments, plus a sidecar ``<file>.json`` with
  ``{"segments": {"block_0": [r, g, b], ...}, "view_rotation": [[...], ...]}``
  (colours 0-255); each segment is farthest-point sampled to K points.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tamp.perception.pointcloud import FLAG_NAMES, PADDED, VISIBLE, farthest_point_sample


class ObservationError(ValueError):
    """A recorded observation that cannot be used; names the file and the field."""


@dataclass
class Observation:
    """What the planner sees: every segment's name and points in the world frame, their visibility flags, and the
    camera's view rotation (whose axes are the network frame's). Made by ``perceive`` from the simulated camera,
    or read by ``load_observation`` from a recorded file."""

    names: list[str]
    points_world: np.ndarray  # (N, K, 3) float32
    flags: np.ndarray  # (N,) uint8
    view_rotation: np.ndarray  # (3, 3)

    def frame(self) -> tuple[np.ndarray, np.ndarray]:
        """(rotation, origin) of the network frame: view axes, centred on the points' centroid."""
        ok = self.flags != PADDED
        pts = self.points_world[ok] if ok.any() else self.points_world
        return self.view_rotation.astype(np.float64), pts.reshape(-1, 3).astype(np.float64).mean(0)

    def network_points(self) -> np.ndarray:
        """(N, K, 3) float32 points in the network frame (zeros for segments never seen)."""
        rot, origin = self.frame()
        pts = (self.points_world.astype(np.float64) - origin) @ rot.T
        empty = (self.flags == PADDED) & (np.abs(self.points_world).reshape(len(self.names), -1).sum(1) == 0)
        pts[empty] = 0.0
        return pts.astype(np.float32)

    def geometry(self) -> "Geometry":
        """Boxes, top outlines and footprint rectangles of the observed points; an object seen only face-on gets the
        depth it must at least have (``face_on_rect``)."""
        from tamp.geometry import convex_hull_2d, footprint_rect

        pts = self.points_world.astype(np.float64)
        lo, hi = pts.min(1), pts.max(1)
        away = np.asarray(self.view_rotation, float)[1, :2]  # the view's y axis: horizontal, away from the camera
        tops, rects = [], []
        for i in range(len(self.names)):
            hull = convex_hull_2d(pts[i, :, :2])  # the footprint as seen (a side view may show no top face)
            rect = footprint_rect(pts[i, :, :2], hull) if len(hull) >= 2 else None
            done = face_on_rect(rect, float(hi[i, 2] - lo[i, 2]), away) if rect is not None else None
            if done is not None:
                rect, hull = done, rect_corners(*done)
                lo[i, :2], hi[i, :2] = np.minimum(lo[i, :2], hull.min(0)), np.maximum(hi[i, :2], hull.max(0))
            elif len(hull) < 3:  # a sliver: fall back on the box outline
                rect = None
                hull = np.array([[lo[i, 0], lo[i, 1]], [hi[i, 0], lo[i, 1]], [hi[i, 0], hi[i, 1]], [lo[i, 0], hi[i, 1]]])
            rects.append(rect)
            tops.append(hull)
        return Geometry(list(self.names), lo, hi, tops=tops, rects=rects)

    def save(self, path: str | Path) -> None:
        from tamp.io import atomic_write_bytes

        buf = io.BytesIO()
        np.savez(buf, points=self.points_world, names=np.array(self.names), flags=self.flags, view_rotation=self.view_rotation)
        atomic_write_bytes(path, buf.getvalue())


THIN_SIDE = 0.015  # m: a footprint side narrower than this was not seen (``skills.pick_place`` grasps nothing thinner)
FACE_ON_DEPTH = 0.04  # m: the depth given to an object seen only face-on, the smallest side a scene's block has
FACE_ON_SIDES = (0.03, 0.15)  # m: the seen face's width and least height for an object, and the most it may be wide
FACE_ON_CONE = np.deg2rad(30.0)  # the unseen side's axis within this of the viewing direction


def face_on_rect(rect: tuple[float, float, float, np.ndarray], height: float, away: np.ndarray) -> tuple | None:
    """The footprint rectangle (angle, side along, side across, centre) of an object the camera saw only face-on,
    completed; None when ``rect`` is not one.

    A block on a shelf's top board, seen from below the board, shows its front face alone: its points lie on a
    vertical plane, the fitted footprint is a line, and no grasp closes on a side it never saw. When the footprint
    has a side under ``THIN_SIDE`` whose axis lies within ``FACE_ON_CONE`` of the viewing direction ``away`` (2,)
    (horizontal, away from the camera), and the face is object-sized (``FACE_ON_SIDES``: at least 3 cm wide and
    high, at most 15 cm wide; fixtures are larger), that side is given ``FACE_ON_DEPTH`` behind the seen face: the
    least any block has, so that a grasp planned on it stays inside the object. A sliver seen beside something
    (its thin side across the view) is left alone.
    """
    a, su, sw, centre = rect
    thin, wide = (su, sw) if su <= sw else (sw, su)
    lo_side, hi_side = FACE_ON_SIDES
    if thin >= THIN_SIDE or not (lo_side <= wide <= hi_side) or height < lo_side:
        return None
    axis = np.array([np.cos(a), np.sin(a)]) if su <= sw else np.array([-np.sin(a), np.cos(a)])
    toward = float(axis @ away) / max(float(np.linalg.norm(away)), 1e-9)
    if abs(toward) < np.cos(FACE_ON_CONE):
        return None
    shifted = np.asarray(centre, float) + np.sign(toward) * axis * 0.5 * (FACE_ON_DEPTH - thin)
    return (a, FACE_ON_DEPTH, sw, shifted) if su <= sw else (a, su, FACE_ON_DEPTH, shifted)


def rect_corners(a: float, su: float, sw: float, centre: np.ndarray) -> np.ndarray:
    """(4, 2) counter-clockwise corners of the rectangle of angle ``a``, sides ``su`` along it and ``sw`` across."""
    e1, e2 = np.array([np.cos(a), np.sin(a)]) * 0.5 * su, np.array([-np.sin(a), np.cos(a)]) * 0.5 * sw
    return np.asarray(centre, float) + np.array([-e1 - e2, e1 - e2, e1 + e2, -e1 + e2])


@dataclass
class Geometry:
    """World-frame axis-aligned boxes (N, 3) of each segment's observed points, for skill proposals."""

    names: list[str]
    lo: np.ndarray
    hi: np.ndarray
    movable: np.ndarray | None = None  # (N,) bool, e.g. the movable head's verdict; None: unknown
    tops: list[np.ndarray] | None = None  # per segment: CCW convex outline (V, 2) of its observed footprint; None: the boxes
    # per segment: the footprint's rectangle fitted to the points (tamp.geometry.footprint_rect: angle, sides, centre), or None
    rects: list[tuple[float, float, float, np.ndarray] | None] | None = None

    def copy(self) -> "Geometry":
        return Geometry(list(self.names), self.lo.copy(), self.hi.copy(), None if self.movable is None else self.movable.copy(),
                        None if self.tops is None else [t.copy() for t in self.tops],
                        None if self.rects is None else [None if r is None else (*r[:3], r[3].copy()) for r in self.rects])

    def footprint(self, k: int) -> tuple[float, float, float, np.ndarray]:
        """(angle in [-pi/4, pi/4), side along it, side across, centre (2,)) of segment k's footprint rectangle.

        The rectangle fitted to the observed points when there is one, else the
        minimum-area rectangle of the top outline.
        """
        from tamp.geometry import min_area_rect, min_area_rect_centre

        if self.rects is not None and self.rects[k] is not None:
            return self.rects[k]
        outline = self.top_outline(k)
        return (*min_area_rect(outline), min_area_rect_centre(outline))

    def top_outline(self, k: int) -> np.ndarray:
        if self.tops is not None:
            return self.tops[k]
        lo, hi = self.lo[k], self.hi[k]
        return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])

    def shift(self, k: int, d: np.ndarray) -> None:
        """Move segment k rigidly by d (3,)."""
        self.lo[k] += d
        self.hi[k] += d
        if self.tops is not None:
            self.tops[k] = self.tops[k] + d[:2]
        if self.rects is not None and self.rects[k] is not None:
            self.rects[k] = (*self.rects[k][:3], self.rects[k][3] + d[:2])

    def centre(self, k: int) -> np.ndarray:
        """(3,) centre of segment k's box."""
        return 0.5 * (self.lo[k] + self.hi[k])

    def movable_mask(self) -> np.ndarray:
        return np.ones(len(self.names), bool) if self.movable is None else np.asarray(self.movable, bool)

    def resting_on(self, k: int, tol: float = 0.02) -> list[int]:
        """Segments whose boxes sit on top of segment k (their bottom near k's top, footprints overlapping)."""
        out = []
        for j in range(len(self.names)):
            if j == k:
                continue
            near = abs(self.lo[j, 2] - self.hi[k, 2]) < tol
            overlap = np.all(np.minimum(self.hi[j, :2], self.hi[k, :2]) > np.maximum(self.lo[j, :2], self.lo[k, :2]))
            if near and overlap:
                out.append(j)
        return out


def perceive(world, k: int = 128, min_points: int = 20) -> Observation:
    """Render the world's camera and segment it (no carried points: the planner sees what is visible)."""
    from tamp.perception.pointcloud import segment_clouds

    frame = world.render(floor=False)
    obs = segment_clouds(frame, world.camera, world.body_ids, k=k, min_points=min_points)
    return Observation(world.names, obs.points_world, obs.flags, world.camera.view_rotation.copy())


def load_observation(path: str | Path, k: int = 128) -> Observation:
    """A recorded observation, checked: finite points, at least one seen segment, a proper rotation."""
    from tamp.inputs import MAX_OBSERVATION_BYTES, InputError, regular_file

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".npz", ".ply", ".pcd"):
        raise ObservationError(f"{path}: observation must be .npz, .ply or .pcd")
    try:
        regular_file(path, "observation", MAX_OBSERVATION_BYTES)
    except InputError as exc:
        raise ObservationError(str(exc)) from None
    out = _load_npz(path) if suffix == ".npz" else _load_cloud(path, k)
    if not (out.flags != PADDED).any():
        raise ObservationError(f"{path}: no segment has any observed point")
    return out


def _view_from_camera(t: np.ndarray, path: Path) -> np.ndarray:
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise ObservationError(f"{path}: camera_T_world_cam must be a finite (4, 4) matrix, got shape {t.shape}")
    fwd = t[:3, 2]
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-6:
        raise ObservationError(f"{path}: camera looks straight down its up vector; give view_rotation")
    right /= np.linalg.norm(right)
    y = np.cross([0.0, 0.0, 1.0], right)
    return np.stack([right, y, [0.0, 0.0, 1.0]])


def _rotation(view: np.ndarray, where: str) -> np.ndarray:
    """``view`` if it is a proper (3, 3) rotation: finite, orthonormal rows, determinant +1."""
    if view.shape != (3, 3):
        raise ObservationError(f"{where}: view_rotation must be (3, 3), got {view.shape}")
    if not np.all(np.isfinite(view)) or not np.allclose(view @ view.T, np.eye(3), atol=1e-3) or np.linalg.det(view) < 0:
        raise ObservationError(f"{where}: view_rotation is not a rotation (rows must be orthonormal, determinant +1)")
    return view


def _load_npz(path: Path) -> Observation:
    import zipfile

    if not zipfile.is_zipfile(path):  # numpy would read any other file as a pickle
        raise ObservationError(f"{path}: not a readable .npz (not a zip archive of arrays)")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {key: z[key] for key in z.files}
    except ValueError as exc:
        if "pickle" in str(exc):
            raise ObservationError(f"{path}: holds object arrays (pickled data), which are never loaded; "
                                   "store points, names and view_rotation as plain arrays") from None
        raise ObservationError(f"{path}: not a readable .npz ({str(exc)[:80]})") from None
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise ObservationError(f"{path}: not a readable .npz ({str(exc)[:80]})") from None
    for key in ("points", "names"):
        if key not in data:
            raise ObservationError(f"{path}: missing array {key!r} (has {sorted(data)[:8]})")
    if data["names"].dtype.kind not in "US" or data["names"].ndim != 1:
        raise ObservationError(f"{path}: names must be a 1-D array of strings")
    names = [str(n) for n in data["names"]]
    try:
        pts = np.asarray(data["points"], dtype=np.float32)
    except (TypeError, ValueError):
        raise ObservationError(f"{path}: points must be numbers") from None
    if pts.ndim != 3 or pts.shape[2] != 3 or pts.shape[0] != len(names) or pts.shape[0] == 0 or pts.shape[1] == 0:
        raise ObservationError(f"{path}: points must be (N, K, 3) with N = len(names) = {len(names)} >= 1 and K >= 1, got {pts.shape}")
    if len(set(names)) != len(names) or not all(names):
        raise ObservationError(f"{path}: segment names must be non-empty and distinct")
    bad = [names[i] for i in range(len(names)) if not np.all(np.isfinite(pts[i]))]
    if bad:
        raise ObservationError(f"{path}: points of segment(s) {', '.join(bad[:4])} contain NaN or infinite values")
    if "view_rotation" in data:
        view = np.asarray(data["view_rotation"], dtype=np.float64)
    elif "camera_T_world_cam" in data:
        view = _view_from_camera(np.asarray(data["camera_T_world_cam"], dtype=np.float64), path)
    else:
        raise ObservationError(f"{path}: needs 'view_rotation' (3, 3) or 'camera_T_world_cam' (4, 4)")
    flags = np.asarray(data.get("flags", np.zeros(len(names))))
    if flags.shape != (len(names),) or not np.isin(flags, list(FLAG_NAMES)).all():
        raise ObservationError(f"{path}: flags must be ({len(names)},) of {sorted(FLAG_NAMES)}")
    return Observation(names, pts, flags.astype(np.uint8), _rotation(view, str(path)))


OPEN3D_HINT = "open3d could not load the system library libusb-1.0 (install it: apt-get install -y libusb-1.0-0)"


def _open3d():
    try:
        import open3d as o3d
    except ImportError as exc:
        if "libusb" in str(exc):
            raise ObservationError(f"reading .ply/.pcd: {OPEN3D_HINT}") from None
        raise ObservationError(f"reading .ply/.pcd needs open3d (pip install 'latent-tamp[real]'): {exc}") from None
    return o3d


def _sidecar(path: Path) -> tuple[dict, Path]:
    from tamp.inputs import InputError, read_json_object

    side = path.with_suffix(path.suffix + ".json")
    try:
        meta = read_json_object(side, "observation sidecar",
                                missing=f"{path}: missing sidecar {side.name} naming the segment colours and the view rotation")
    except InputError as exc:
        raise ObservationError(str(exc)) from None
    segs = meta.get("segments")
    if not isinstance(segs, dict) or not segs:
        raise ObservationError(f"{side}: 'segments' must map names to [r, g, b] colours")
    for name, colour in segs.items():
        ok = isinstance(colour, list) and len(colour) == 3 and all(isinstance(c, int) and not isinstance(c, bool) and 0 <= c <= 255 for c in colour)
        if not ok:
            raise ObservationError(f"{side}: segment {name[:40]!r}: colour must be [r, g, b] integers 0-255, got {str(colour)[:40]}")
    return meta, side


def _load_cloud(path: Path, k: int) -> Observation:
    o3d = _open3d()
    meta, side = _sidecar(path)
    cloud = o3d.io.read_point_cloud(str(path))
    xyz = np.asarray(cloud.points, dtype=np.float64)
    rgb = np.rint(np.asarray(cloud.colors) * 255.0).astype(int)
    if xyz.shape[0] == 0 or rgb.shape[0] != xyz.shape[0]:
        raise ObservationError(f"{path}: needs points with colours labelling the segments")
    finite = np.all(np.isfinite(xyz), axis=1)
    xyz, rgb = xyz[finite], rgb[finite]
    if xyz.shape[0] == 0:
        raise ObservationError(f"{path}: every point is NaN or infinite")
    names, pts, flags = [], [], []
    for name, colour in meta["segments"].items():
        sel = np.all(rgb == np.asarray(colour, dtype=int), axis=1)
        names.append(name)
        if sel.sum() == 0:
            pts.append(np.zeros((k, 3))), flags.append(PADDED)
            continue
        mine = xyz[sel]
        pts.append(mine[farthest_point_sample(mine, k)]), flags.append(VISIBLE)
    if VISIBLE not in flags:
        raise ObservationError(f"{path}: no point has any colour {side.name} names (segments: {', '.join(names[:6])})")
    try:
        view = np.asarray(meta.get("view_rotation", np.eye(3).tolist()), dtype=np.float64)
    except (TypeError, ValueError):
        raise ObservationError(f"{side}: view_rotation must be a (3, 3) list of numbers") from None
    return Observation(names, np.stack(pts).astype(np.float32), np.array(flags, np.uint8), _rotation(view, str(side)))
