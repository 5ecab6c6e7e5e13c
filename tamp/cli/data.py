"""Data commands: ``tamp generate``, ``tamp data info|check``, ``tamp scene``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from rich.table import Table

from tamp.cli.common import (Parser, UsageError, check_outputs, console, count_range, csv_list, image_size, nonneg, positive,
                             progress_bar)


def add_scene_family(p: argparse.ArgumentParser, domain_required: bool = True) -> None:
    p.add_argument("--domain", choices=("table", "shelf"), required=domain_required,
                   help=None if domain_required else "the seeded family to draw from (or give --scene FILE)")
    p.add_argument("--viewpoint", choices=("train", "novel"), default="train", help="camera pose range (see docs/data.md)")
    p.add_argument("--shapes", choices=("cuboid", "mesh", "mixed"), default="cuboid", help="object shapes: cuboids, pybullet_data meshes, or both")
    p.add_argument("--table-shapes", type=csv_list, default="rect", help="table top outlines to draw from: rect,round,hex")
    p.add_argument("--boards", type=positive("--boards", 12), default=2, help="shelf boards (2 in training, 3-6 for tests)")
    p.add_argument("--varied-boards", action="store_true", help="draw each board spacing independently (varied heights)")
    p.add_argument("--objects", type=count_range("--objects"), default=None, metavar="MIN-MAX",
                   help="movable objects per scene, e.g. 7-8 (default: table 2-6, shelf 3-6, as in training)")
    p.add_argument("--image", type=image_size, default="320x240", help="camera resolution WIDTHxHEIGHT")
    p.add_argument("--points", type=positive("--points", 4096), default=128, help="points per segment K")
    p.add_argument("--min-points", type=positive("--min-points"), default=20, help="fewer visible points than this flags a segment")
    p.add_argument("--skills", type=csv_list, default="push,pick_place", help="skills to draw from, comma separated")
    p.add_argument("--steps", type=positive("--steps", 100), default=2, help="skills per episode")
    p.add_argument("--no-carry", action="store_true", help="do not carry points of segments that left the view (test data)")
    p.add_argument("--arm-actions", action="store_true",
                   help="only actions the Franka Panda could carry out (IK + OMPL paths; redrawn otherwise; slower)")


def generation_config(args: argparse.Namespace):
    from tamp.data.episode import GenerationConfig

    cfg = GenerationConfig(
        domain=args.domain, steps=args.steps, skills=tuple(args.skills), points_per_segment=args.points,
        min_points=args.min_points, carry_out_of_view=not args.no_carry, arm_actions=args.arm_actions, viewpoint=args.viewpoint,
        shapes=args.shapes, table_shapes=tuple(args.table_shapes), n_boards=args.boards,
        varied_boards=args.varied_boards, objects=args.objects, image_width=args.image[0], image_height=args.image[1],
        sample_options=sample_options(getattr(args, "sample_option", None) or []),
    )
    try:
        cfg.validate()
    except (ValueError, KeyError) as exc:
        raise UsageError(str(exc).strip("'\"")) from None
    return cfg


def sample_options(items: list[str]) -> dict[str, dict[str, float]]:
    """``SKILL.NAME=VALUE`` items -> {skill: {name: value}}; the values are checked against the skill by the config."""
    out: dict[str, dict[str, float]] = {}
    for item in items:
        key, eq, value = item.partition("=")
        skill, dot, name = key.partition(".")
        try:
            number = float(value)
        except ValueError:
            number = None
        if not (eq and dot and skill and name) or number is None or not np.isfinite(number):
            raise UsageError(f"--sample-option {item!r}: expected SKILL.NAME=NUMBER, such as pick_place.stack_tops=0.7")
        out.setdefault(skill, {})[name] = number
    return out


def add_parsers(sub) -> None:
    """The generate, data and scene subcommands."""
    g = sub.add_parser("generate", help="generate a dataset of random skill sequences")
    add_scene_family(g)
    g.add_argument("--episodes", type=positive("--episodes"), required=True)
    g.add_argument("--workers", type=positive("--workers", 1024), default=1, help="worker processes (or Ray tasks in flight)")
    g.add_argument("--seed", type=nonneg("--seed"), required=True)
    g.add_argument("--out", type=Path, required=True, help="dataset folder")
    g.add_argument("--sample-option", action="append", metavar="SKILL.NAME=VALUE",
                   help="an option of a skill's random parameters, such as pick_place.stack_tops=0.7 (taller stacks); "
                        "repeatable; docs/data.md lists them")
    g.add_argument("--shard-size", type=positive("--shard-size"), default=10, help="episodes per HDF5 shard")
    g.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    g.add_argument("--ray", metavar="ADDRESS", default=None, help="run shards on a Ray cluster ('local' starts one here)")
    g.set_defaults(func=cmd_generate)

    d = sub.add_parser("data", help="inspect or check a dataset")
    dsub = d.add_subparsers(dest="data_command", metavar="SUBCOMMAND", parser_class=Parser)
    dsub.required = True
    di = dsub.add_parser("info", help="counts per relation, skill and object count")
    di.add_argument("dir", type=Path)
    di.add_argument("--json", action="store_true", help="print JSON instead of tables")
    di.set_defaults(func=cmd_data_info)
    dc = dsub.add_parser("check", help="validate every shard; names any bad one")
    dc.add_argument("dir", type=Path)
    dc.set_defaults(func=cmd_data_check)

    s = sub.add_parser("scene", help="render one scene (a seeded family's, or your --scene FILE): RGB with labels beside the segmented cloud")
    add_scene_family(s, domain_required=False)
    s.add_argument("--seed", type=nonneg("--seed"), default=0)
    s.add_argument("--episode", type=nonneg("--episode"), default=0, help="episode index of a run with --seed")
    s.add_argument("--scene", type=Path, default=None, metavar="FILE.yaml",
                   help="your own scene file (docs/planning.md) instead of a seeded family's episode")
    s.add_argument("--png", type=Path, default=None, help="write the picture here")
    s.add_argument("--gui", action="store_true", help="open the pybullet GUI (needs a display)")
    s.set_defaults(func=cmd_scene)


def cmd_generate(args: argparse.Namespace) -> int:
    from tamp.data.generate import generate

    cfg = generation_config(args)
    check_outputs(out=args.out)
    t0 = time.perf_counter()
    counts = {"transitions": 0}
    with progress_bar("episodes", "{task.fields[transitions]} transitions, {task.fields[rate]:.1f}/s") as bar:
        task = bar.add_task(f"generate {cfg.domain}", total=args.episodes, transitions=0, rate=0.0)

        def progress(episodes: int, transitions: int) -> None:
            counts["transitions"] += transitions
            rate = counts["transitions"] / max(time.perf_counter() - t0, 1e-9)
            bar.update(task, advance=episodes, transitions=counts["transitions"], rate=rate)

        manifest = generate(
            cfg, args.out, episodes=args.episodes, seed=args.seed, workers=args.workers,
            shard_size=args.shard_size, resume=args.resume, ray_address=args.ray, progress=progress,
        )
    dt = time.perf_counter() - t0
    tot = manifest["totals"]
    rej = sum(tot["rejected_attempts"].values())
    print(
        f"wrote {tot['episodes']} episodes, {tot['transitions']} transitions in {tot['shards_done']} shards "
        f"to {args.out} in {dt:.1f} s ({tot['transitions'] / max(dt, 1e-9):.1f} transitions/s); "
        f"{rej} rejected attempts {tot['rejected_attempts'] or ''}".rstrip()
    )
    if tot["failed_episodes"]:
        console.print(f"[yellow]episodes with every attempt rejected: {tot['failed_episodes']}[/]")
    return 0


def cmd_data_info(args: argparse.Namespace) -> int:
    from tamp.data.dataset import dataset_info

    info = dataset_info(args.dir)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    console.print(
        f"[bold]{info['path']}[/]: domain {info['domain']}, {info['episodes']} episodes, "
        f"{info['transitions']} transitions{'' if info['complete'] else ' [yellow](incomplete)[/]'}, seed {info['seed']}",
        highlight=False,
    )
    t = Table(title="relations over ordered segment pairs, all observations")
    for col in ("relation", "true", "false", "true %", "changes in % of transitions"):
        t.add_column(col, justify="right" if col != "relation" else "left")
    n_tr = max(info["transitions"], 1)
    for name, c in info["relations"].items():
        total = c["true"] + c["false"]
        t.add_row(name, str(c["true"]), str(c["false"]), f"{100.0 * c['true'] / max(total, 1):.1f}",
                  f"{100.0 * info['changed'][name] / n_tr:.0f}")
    console.print(t)
    console.print(f"{100.0 * info['transitions_with_change'] / n_tr:.0f}% of transitions change at least one relation", highlight=False)
    for title, key, col in (("skills", "skills", "skill"), ("transitions by movable objects", "objects", "objects")):
        t = Table(title=title)
        t.add_column(col)
        t.add_column("transitions", justify="right")
        for k, v in info[key].items():
            t.add_row(str(k), str(v))
        console.print(t)
    console.print(f"point sets: {info['point_flags']}; movable segments: {info['movable']}; rejected attempts: {info['rejected_attempts']}", highlight=False)
    return 0


def cmd_data_check(args: argparse.Namespace) -> int:
    from tamp.data.dataset import check_dataset

    problems, n = check_dataset(args.dir)
    if problems:
        for msg in problems:
            print(f"bad: {msg}", file=sys.stderr)
        print(f"tamp: error: {len(problems)} problem(s) in {args.dir}", file=sys.stderr)
        return 1
    print(f"ok: {n} shards in {args.dir} are sound")
    return 0


def cmd_scene(args: argparse.Namespace) -> int:
    from tamp.predicates import atoms_from_relations
    from tamp.relations import RELATIONS
    from tamp.viz import scene_figure

    if args.png is None and not args.gui:
        raise UsageError("nothing to do: give --png FILE and/or --gui")
    check_outputs(png=args.png)
    world, shown = _scene_world(args)
    try:
        world.settle()
        frame = world.render()
        t = Table(title=shown["title"])
        for col in ("segment", "kind", "movable", "visible px", "points"):
            t.add_column(col)
        from tamp.perception.pointcloud import FLAG_NAMES

        for i, name in enumerate(shown["names"]):
            t.add_row(name, shown["kinds"][i], "yes" if shown["movable"][i] else "no", str(shown["visible"][i]), FLAG_NAMES[int(shown["flags"][i])])
        console.print(t)
        atoms = atoms_from_relations(shown["relations"], shown["names"])
        rt = Table(title="ground-truth relations that hold: (relation a b)")
        rt.add_column("relation")
        rt.add_column("(a, b) pairs")
        for rel in RELATIONS:
            pairs = [" ".join(a.args) for a in atoms if a.predicate == rel]
            rt.add_row(rel, ", ".join(pairs) if pairs else "-")
        console.print(rt)
        if args.png is not None:
            scene_figure(frame.rgb, frame.seg, world.body_ids, shown["names"], shown["movable"], shown["points"], shown["flags"],
                         shown["title"], args.png)
            console.print(f"wrote {args.png}", highlight=False)
        if args.gui:
            console.print("GUI open; press Ctrl-C to close")
            try:
                while True:
                    time.sleep(0.1)
            except KeyboardInterrupt:
                pass
    finally:
        world.close()
    return 0


def _scene_world(args: argparse.Namespace):
    """The world to show and what to show of it: the user's scene file (``--scene``), or an episode of a seeded family."""
    from tamp.world.sim import World

    if args.scene is not None:
        from tamp.perception.observation import perceive
        from tamp.scenefile import load_scene

        world = World(load_scene(args.scene), gui=args.gui)
        world.settle()
        per = perceive(world)
        return world, {"title": f"{Path(args.scene).name} ({world.spec.domain})", "names": world.names, "kinds": [s.kind for s in world.segments],
                       "movable": world.movable, "visible": ["-"] * len(world.names), "flags": per.flags, "points": per.points_world,
                       "relations": world.relations()}
    from tamp.data.episode import run_episode
    from tamp.world.spec import SceneSpec

    if args.domain is None:
        raise UsageError("give --domain (an episode of a seeded family) or --scene FILE.yaml")
    cfg = generation_config(args)
    res = run_episode(cfg, args.seed, args.episode)
    if res.record is None:
        raise UsageError(f"episode {args.episode} of seed {args.seed}: every attempt was rejected ({dict(res.rejected)})")
    rec = res.record
    return World(SceneSpec.from_dict(rec.scene), gui=args.gui), {
        "title": f"{cfg.domain}, seed {args.seed}, episode {args.episode} (attempt {rec.attempt}), viewpoint {cfg.viewpoint}",
        "names": rec.names, "kinds": rec.kinds, "movable": rec.movable, "visible": rec.n_visible[0], "flags": rec.point_flags[0],
        "points": rec.points_world[0], "relations": rec.relations[0]}
