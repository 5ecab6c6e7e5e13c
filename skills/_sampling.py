"""Random placements for data generation: what ``PickPlace.sample`` draws, biased towards relation changes."""

from __future__ import annotations

import numpy as np

from tamp.geometry import heading
from tamp.skills._geometry import inside_convex, riders, z_range
from tamp.world.sim import World

SURFACE_KINDS = ("table", "shelf_board")

RELEASE_GAP = 0.005  # m: a placement's release height over the surface it lands on


def sample_placement(skill, world: World, target: int, rng: np.random.Generator, stack: float = 0.3,
                     stack_tops: float = 0.0) -> np.ndarray:
    """``PickPlace.sample``: a placement of ``target`` onto another object (``stack`` of the draws; onto a stack's top
    ``stack_tops`` of those, when there is one), next to one on the surface below it, or anywhere on a surface."""
    poses = world.poses()
    carried = {target} | riders(world, target, poses)
    b0, t0 = z_range(world, target, poses)
    half_h = 0.5 * (t0 - b0)
    r_t = float(np.linalg.norm(world.segments[target].half_extents[:2]))
    surfaces = [i for i, s in enumerate(world.segments) if s.kind in SURFACE_KINDS]
    objects = [i for i, s in enumerate(world.segments) if s.movable and i not in carried]
    boxes = world.segment_boxes(poses=poses)
    theta = skill.uniform(rng)
    theta[3] = rng.uniform(-np.pi, np.pi)
    for _ in range(30):
        mode = rng.random()
        if objects and mode < stack:  # stack on another object
            tops = stack_tops_of(world, objects, poses) if stack_tops > 0 else []
            if tops and rng.random() < stack_tops:
                j = tops[int(rng.integers(len(tops)))]
            else:
                j = objects[int(rng.integers(len(objects)))]
            xy = poses[j, :2] + rng.normal(0.0, 0.01, size=2)
            z = z_range(world, j, poses)[1] + half_h + RELEASE_GAP
        else:
            j = surfaces[int(rng.integers(len(surfaces)))] if surfaces else None
            if j is None:
                break
            if objects and mode < stack + 0.5 * (1.0 - stack):  # next to an object on some surface (0.65 by default)
                k = objects[int(rng.integers(len(objects)))]
                a = rng.uniform(-np.pi, np.pi)
                rk = float(np.linalg.norm(world.segments[k].half_extents[:2]))
                xy = poses[k, :2] + (r_t + rk + rng.uniform(0.0, 0.06)) * np.array([np.cos(a), np.sin(a)])
                below = [s for s in surfaces if inside_convex(xy, boxes.footprints[s])]
                tops = {s: z_range(world, s, poses)[1] for s in below}
                under_k = [s for s in below if tops[s] <= poses[k, 2]]
                if not under_k:
                    continue
                j = max(under_k, key=tops.__getitem__)
            else:
                hx, hy = world.segments[j].half_extents[:2] - 0.03
                local = rng.uniform(-1.0, 1.0, size=2) * [max(hx, 0.0), max(hy, 0.0)]
                yaw = heading(poses[j, 3:])
                c, s = np.cos(yaw), np.sin(yaw)
                xy = poses[j, :2] + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
                if not inside_convex(xy, boxes.footprints[j]):
                    continue
            z = z_range(world, j, poses)[1] + half_h + RELEASE_GAP
        theta[:3] = [xy[0], xy[1], z]
        lo, hi = skill.bounds()
        if np.all(theta >= lo) and np.all(theta <= hi):
            return theta
    return skill.clip(theta)


def stack_tops_of(world: World, objects: list[int], poses: np.ndarray) -> list[int]:
    """The objects among ``objects`` that rest on another movable object and carry none: the tops of stacks."""
    on_movable = {j for k in range(len(world.segments)) if world.segments[k].movable for j in riders(world, k, poses)}
    return [j for j in objects if j in on_movable and not riders(world, j, poses)]


def perceived_placement(skill, world: World, target: int, rng: np.random.Generator) -> np.ndarray:
    """``PickPlace.sample`` with ``perceived``: a placement drawn as the planner draws its first candidates, proposed
    and repaired on the geometry of what the camera sees (``tamp.perception.observation.perceive``), not on the true
    boxes. Objects seen from the front are shallower than they are, so some such placements meet an object's unseen
    part: the planner makes these, and a model trained only on placements drawn from the true geometry rarely sees
    their outcome."""
    from tamp.perception.observation import perceive

    geometry = perceive(world).geometry()
    geometry.movable = world.movable.copy()
    return skill.clip(skill.repair(geometry, target, skill.propose(geometry, target, rng, 1))[0])
