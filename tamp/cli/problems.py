"""``tamp problems``: task families with known plan lengths written as scene files and PDDL problems (tamp.families)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.table import Table

from tamp.cli.common import check_outputs, console, nonneg, positive


def add_parsers(sub) -> None:
    from tamp.families import FAMILIES

    p = sub.add_parser("problems", help="write task-family problems (towers, sorting, lineups, swaps, towers upside down, arranged scenes) with their "
                                        "minimal plan lengths: scenes/, problems/ and index.json under --out")
    p.add_argument("--family", required=True, choices=FAMILIES)
    p.add_argument("--domain", required=True, choices=["table", "shelf"])
    p.add_argument("--objects", type=positive("--objects", 12), nargs="+", required=True, metavar="N",
                   help="objects per instance (several: one instance per count and seed)")
    p.add_argument("--seed", type=nonneg("--seed"), nargs="+", default=[0], metavar="S", help="one instance per seed (default: 0)")
    p.add_argument("--steps", type=positive("--steps", 8), default=3, help="arrange: the random steps whose final state is the goal")
    p.add_argument("--out", type=Path, required=True, help="folder for scenes/, problems/, index.json (and domain.pddl, when absent)")
    p.set_defaults(func=cmd_problems)


def cmd_problems(args: argparse.Namespace) -> int:
    from tamp.pddl.reader import shipped_domain_file
    from tamp.families import check_request, make, write

    check_outputs(out=args.out)
    for n in args.objects:  # every request is checked before any instance is drawn
        check_request(args.family, args.domain, n)
    domain_file = shipped_domain_file(args.domain)
    insts = [make(args.family, args.domain, n, s, steps=args.steps) for n in args.objects for s in args.seed]
    index = write(insts, args.out, domain_file)
    table = Table("problem", "objects", "goal literals", "plan length", title=f"{args.family} ({args.domain})")
    for i in insts:
        table.add_row(str(args.out / "problems" / f"{i.name}.pddl"), str(i.objects), str(len(i.goal)),
                      f"{i.min_steps}" if i.exact else f"<= {i.min_steps}")
    console.print(table)
    print(f"wrote {len(insts)} problem(s) and {index}")
    return 0
