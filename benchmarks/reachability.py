"""How often the arm reaches the skills' key poses: IK per key pose, then whole motions (IK + OMPL paths).

    python benchmarks/reachability.py [--domains table shelf] [--scenes 20] [--per-object 5] [--seed 9100]
                                      [--isolated] [--json OUT]

For seeded test scenes of each family (the arm placed by ``tamp.motion.placement``),
every movable object whose centre lies inside the documented workspace gets
``--per-object`` candidates of each skill from the planner's own proposals
(``propose`` + ``repair``, so placements sit on observed surfaces), keeping
those whose reach points (``reach_points``: the object and the goal, or the
push line) all lie inside the workspace. Each key pose is solved by IK
(collision-free, joint limits), and each candidate's whole motion by
``Reachability.check(paths=True)``. Per key pose, a candidate counts the
key poses that its furthest-reaching alternative passed as found and the one
it stopped at as not found (``Verdict.reached``): with IK alone, and with IK
and the path into each pose (the way home counts in whole motions only).
Candidates the skill's own rule turns down
before any IK, as CEM's prefilter does (``Skill.feasible``: a pick of an object
wider than the hand opens on every side, or one under a shelf's board with no
grasp through the open side that serves both the grasp and the release; a push
out of a shelf from behind, within 37 degrees of straight out),
are counted apart: they are the skill's limit, not the arm's. ``--isolated``
leaves the other movable objects out of the collision scene (the fixtures
stay): the arm's reach in the workspace, without the clutter that blocks some
grasps.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from tamp.data.episode import GenerationConfig, episode_rng, reset_world
from tamp.motion.execute import PandaArm
from tamp.motion.placement import in_workspace, robot_base
from tamp.motion.reach import MotionContext, Reachability
from tamp.observation import perceive
from tamp.skills.pick_place import covered_by_board
from tamp.skills.registry import get_skill


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domains", nargs="+", default=["table", "shelf"], choices=["table", "shelf"])
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--per-object", type=int, default=5)
    ap.add_argument("--seed", type=int, default=9100)
    ap.add_argument("--isolated", action="store_true", help="check each object with the other movables left out")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows = []
    for domain in args.domains:
        cfg = GenerationConfig(domain=domain, carry_out_of_view=False)
        poses_ok = Counter()
        poses_n = Counter()
        paths_ok = Counter()
        paths_n = Counter()
        motions = Counter()
        fails = Counter()
        ungraspable = 0
        turned_down = Counter()
        t0 = time.perf_counter()
        scenes = 0
        attempt = 0
        while scenes < args.scenes and attempt < 5 * args.scenes:
            attempt += 1
            try:
                world = reset_world(cfg, episode_rng(args.seed, attempt, 0))
            except Exception:  # noqa: BLE001 - a rejected draw: take the next
                continue
            scenes += 1
            spec = world.spec
            base = robot_base(spec)
            PandaArm(world, base)
            world.settle()
            per = perceive(world)
            g = per.geometry()
            g.movable = world.movable
            reach = Reachability(base, MotionContext.from_spec(spec), [b for b in spec.bodies if not b.movable], seed=attempt)
            rng = np.random.default_rng([args.seed, attempt])
            try:
                for t in np.nonzero(world.movable)[0]:
                    if per.flags[t] != 0 or not in_workspace(base, world.poses()[t, :3])[()]:
                        continue
                    if args.isolated:
                        g = per.geometry()
                        g.movable = np.arange(len(world.names)) == t
                    under_board = bool(covered_by_board(g, t, 0.5 * (g.lo[t:t + 1, :2] + g.hi[t:t + 1, :2]), g.hi[t:t + 1, 2])[0])
                    for name in ("pick_place", "push"):
                        sk = get_skill(name)
                        th = sk.repair(g, t, sk.propose(g, t, rng, 20 * args.per_object))
                        inside = in_workspace(base, sk.reach_points(g, t, th, reach.context)).all(axis=1)
                        th = th[inside][: args.per_object]
                        # the skill's own rule (CEM's prefilter) turns some down before any IK: counted apart
                        rule = sk.feasible(g, t, th, reach.context) if hasattr(sk, "feasible") else np.ones(len(th), bool)
                        turned_down[name] += int((~rule).sum())
                        for theta in th[rule]:
                            alts = sk.key_poses(g, t, theta, reach.context)
                            if isinstance(alts, str):
                                ungraspable += 1
                                continue
                            # per key pose, of the alternative that got furthest: the poses it passed count as found, the one
                            # it stopped at as not found, the rest not at all (Verdict.reached); first IK alone, then IK and paths
                            v_ik = reach.check(sk, g, t, theta, paths=False)
                            poses_ok[name] += v_ik.reached
                            poses_n[name] += min(v_ik.reached + 1, v_ik.poses)
                            v = reach.check(sk, g, t, theta, paths=True) if v_ik.ok else v_ik
                            paths_ok[name] += v.reached
                            paths_n[name] += min(v.reached + 1, v.poses)
                            motions[(name, v.ok)] += 1
                            if spec.approach == "front":  # split by where the object stands: under a board, or with room above
                                motions[(name, "under" if under_board else "open", v.ok)] += 1
                            if not v.ok:
                                fails[(name, v.stage, v.failed_pose, v.reason.split(":")[0])] += 1
            finally:
                reach.close()
                world.close()
        el = time.perf_counter() - t0
        for name in ("pick_place", "push"):
            n_m = motions[(name, True)] + motions[(name, False)]
            rows.append({
                "domain": domain, "skill": name, "key_poses": poses_n[name],
                "ik_rate": poses_ok[name] / max(1, poses_n[name]),
                "pose_path_rate": paths_ok[name] / max(1, paths_n[name]), "pose_path_poses": paths_n[name],
                "candidates": n_m, "motion_rate": motions[(name, True)] / max(1, n_m), "turned_down_by_rule": turned_down[name],
            })
            for where in ("under", "open"):  # a shelf's candidates split by where the object stands
                n_w = motions[(name, where, True)] + motions[(name, where, False)]
                if n_w:
                    rows[-1][f"motion_rate_{where}"], rows[-1][f"candidates_{where}"] = motions[(name, where, True)] / n_w, n_w
        print(f"{domain}{' (isolated)' if args.isolated else ''}: {scenes} scenes in {el:.0f} s; not counted, as the skills' rules turn them down: "
              f"{ungraspable + turned_down['pick_place']} picks (too wide for the gripper, or under a board with no grasp through the open side "
              f"at both the grasp and the release), {turned_down['push']} pushes (out of a shelf from behind)")
        for (name, stage, pose, reason), k in fails.most_common(6):
            print(f"  {k:4d} x {name} {stage} at {pose}: {reason}")
        for r in rows[-2:]:
            parts = [f"{words} {r[f'motion_rate_{where}']:.1%} of {r[f'candidates_{where}']}"
                     for where, words in (("under", "objects under a board"), ("open", "objects with no board less than 25 cm above them"))
                     if f"candidates_{where}" in r]
            if parts:
                print(f"  {r['skill']} whole motions: " + ", ".join(parts))
    print()
    print("| domain | skill | key poses | IK found | key poses | IK and the path into it found | candidates | whole motions (IK + every path, home included) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['domain']} | {r['skill']} | {r['key_poses']} | {r['ik_rate']:.1%} | {r['pose_path_poses']} | {r['pose_path_rate']:.1%} "
              f"| {r['candidates']} | {r['motion_rate']:.1%} |")
    if args.json:
        from tamp.io import atomic_write_json

        atomic_write_json(args.json, {"rows": rows, "args": vars(args)})


if __name__ == "__main__":
    main()
