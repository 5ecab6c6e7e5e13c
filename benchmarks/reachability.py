"""How often the arm reaches the skills' key poses: IK per key pose, then whole motions (IK + OMPL paths).

    python benchmarks/reachability.py [--domains table shelf] [--scenes 20] [--per-object 5] [--seed 9100]
                                      [--isolated | --execute] [--json OUT]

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
wider than the hand opens on every side, or one with a shelf's board less than
32 cm above it or its goal, too little for the hand pointing down, and no grasp
through the open side that serves both the grasp and the release; a push
out of a shelf from behind, within 37 degrees of straight out),
are counted apart: they are the skill's limit, not the arm's. ``--isolated``
leaves the other movable objects out of the collision scene (the fixtures
stay): the arm's reach in the workspace, without the clutter that blocks some
grasps.

``--execute`` also carries out, for each object and skill, the first candidate
whose whole motion was found, with the Panda in the simulated world (which is
then put back), and judges what happened: a pick is "ok" when the object
rests within 3 cm of where the hand, holding it rigidly from the grasp to the
release, would have put it; a push when it moved at least half its length
along its direction; "disturbed" when it did, but another object moved more
than 2 cm; "grasp failed" when the hand did not hold it (``PandaArm.run``).
This measures the chain from the camera's view to the motion, which IK and
paths alone do not: the boxes the arm plans against are what the camera saw.
"""

from __future__ import annotations

import time
from collections import Counter

import numpy as np

from tamp.data.episode import GenerationConfig, episode_rng, reset_world
from tamp.motion.placement import in_workspace
from tamp.perception.observation import perceive
from tamp.session import ArmRig
from tamp.skills._shelf import OVERHEAD, covered_by_board
from tamp.skills.registry import get_skill
from tamp.cli.common import Parser, nonneg, positive


def main() -> None:
    ap = Parser(prog="benchmarks/reachability.py", description=__doc__.splitlines()[0])
    ap.add_argument("--domains", nargs="+", default=["table", "shelf"], choices=["table", "shelf"])
    ap.add_argument("--scenes", type=positive("--scenes"), default=20)
    ap.add_argument("--per-object", type=positive("--per-object", 10_000), default=5)
    ap.add_argument("--seed", type=nonneg("--seed"), default=9100)
    ap.add_argument("--isolated", action="store_true", help="check each object with the other movables left out")
    ap.add_argument("--execute", action="store_true",
                    help="carry out each object's first reachable candidate of each skill with the arm, and judge the outcome")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if args.execute and args.isolated:
        ap.error("--execute carries motions out in the whole scene: they must be planned against it (leave out --isolated)")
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
        executed = Counter()  # (skill, outcome) of the executed candidates (--execute)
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
            rig = ArmRig.build(world, robot=True, seed=attempt)  # the arm stands in the scene before the camera looks
            base, arm, reach = rig.base, rig.arm, rig.checker
            world.settle()
            per = perceive(world)
            g = per.geometry()
            g.movable = world.movable
            rng = np.random.default_rng([args.seed, attempt])
            try:
                for t in np.nonzero(world.movable)[0]:
                    if per.flags[t] != 0 or not in_workspace(base, world.poses()[t, :3])[()]:
                        continue
                    if args.isolated:
                        g = per.geometry()
                        g.movable = np.arange(len(world.names)) == t
                    under_board = bool(covered_by_board(g, t, 0.5 * (g.lo[t:t + 1, :2] + g.hi[t:t + 1, :2]), g.hi[t:t + 1, 2], reach.context)[0])
                    for name in ("pick_place", "push"):
                        done = False  # with --execute: this object's first reachable candidate of the skill has run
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
                            elif args.execute and not done:
                                done = True
                                executed[(name, execute_and_judge(world, arm, sk, g, t, theta, v))] += 1
            finally:
                rig.close()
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
            if args.execute:  # outcome -> count of the executed candidates
                rows[-1]["executed"] = {o: k for (sk_name, o), k in sorted(executed.items()) if sk_name == name}
            for where in ("under", "open"):  # a shelf's candidates split by where the object stands
                n_w = motions[(name, where, True)] + motions[(name, where, False)]
                if n_w:
                    rows[-1][f"motion_rate_{where}"], rows[-1][f"candidates_{where}"] = motions[(name, where, True)] / n_w, n_w
        print(f"{domain}{' (isolated)' if args.isolated else ''}: {scenes} scenes in {el:.0f} s; not counted, as the skills' rules turn them down: "
              f"{ungraspable + turned_down['pick_place']} picks (too wide for the gripper, or with a board too close above for a grasp from above "
              f"and no grasp through the open side that serves both the grasp and the release), {turned_down['push']} pushes (out of a shelf from behind)")
        for (name, stage, pose, reason), k in fails.most_common(6):
            print(f"  {k:4d} x {name} {stage} at {pose}: {reason}")
        for r in rows[-2:]:
            parts = [f"{words} {r[f'motion_rate_{where}']:.1%} of {r[f'candidates_{where}']}"
                     for where, words in (("under", "objects under a board"), ("open", f"objects with no board less than {OVERHEAD * 100:.0f} cm above them"))
                     if f"candidates_{where}" in r]
            if parts:
                print(f"  {r['skill']} whole motions: " + ", ".join(parts))
    print()
    print("| domain | skill | key poses | IK found | key poses | IK and the path into it found | candidates | whole motions (IK + every path, home included) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['domain']} | {r['skill']} | {r['key_poses']} | {r['ik_rate']:.1%} | {r['pose_path_poses']} | {r['pose_path_rate']:.1%} "
              f"| {r['candidates']} | {r['motion_rate']:.1%} |")
    if args.execute:
        outcomes = sorted({o for r in rows for o in r["executed"]})
        print()
        print("| domain | skill | executed | " + " | ".join(outcomes) + " |")
        print("|---|---|---|" + "---|" * len(outcomes))
        for r in rows:
            n_x = sum(r["executed"].values())
            print(f"| {r['domain']} | {r['skill']} | {n_x} | " + " | ".join(f"{r['executed'].get(o, 0) / max(1, n_x):.1%}" for o in outcomes) + " |")
    if args.json:
        from tamp.io import atomic_write_json

        atomic_write_json(args.json, {"rows": rows, "args": vars(args)})


PLACE_TOLERANCE = 0.03  # m: a placed object's box centre within this of the goal, horizontally and in height
PUSH_FRACTION = 0.5  # a push moved the object at least this fraction of its length along its direction
DISTURB = 0.02  # m: another object moved more than this


def execute_and_judge(world, arm, skill, geometry, target: int, theta: np.ndarray, verdict) -> str:
    """Carry out a reachable candidate with the arm; the world and the arm are put back afterwards.

    Outcomes: "grasp failed" (the hand did not hold it: ``PandaArm.run``), "misplaced" (held,
    but the object's centre rests more than PLACE_TOLERANCE from the goal),
    "short" (a push moved it less than PUSH_FRACTION of its length along its
    direction), "disturbed" (the motion did its job but moved another object
    more than DISTURB), else "ok".
    """
    before = world.snapshot()
    others = [k for k in np.nonzero(world.movable)[0] if k != target]
    try:
        run = arm.run(verdict, world.segments[target].body_id)
        world.settle()
        after = world.poses()
        if not run["ok"]:
            return run["reason"].replace("_", " ")
        moved = after[target, :3] - before[target, :3]
        if skill.name == "pick_place":
            # where the object would rest, held rigidly from the grasp to the release: the tool's motion applied to its pose
            end = {seg["to"]: np.asarray(seg["path"][-1], float) for seg in verdict.moves}
            tool = arm.kin.fk(end["place"]) @ np.linalg.inv(arm.kin.fk(end["grasp"]))
            goal = tool[:3, :3] @ before[target, :3] + tool[:3, 3]
            if np.abs(after[target, :3] - goal).max() > PLACE_TOLERANCE:
                return "misplaced"
        else:
            direction = np.array([np.cos(theta[2]), np.sin(theta[2]), 0.0])
            if float(moved @ direction) < PUSH_FRACTION * float(theta[3]):
                return "short"
        if others and np.linalg.norm(after[others, :3] - before[others, :3], axis=1).max() > DISTURB:
            return "disturbed"
        return "ok"
    finally:
        if arm.grasp_cid is not None:
            arm.open()
        arm.reset(arm.home)
        world.restore(before)


if __name__ == "__main__":
    main()
