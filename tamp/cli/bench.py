"""``tamp bench NAME``: the benchmarks that reproduce the paper's evaluation."""

from __future__ import annotations

import argparse
from pathlib import Path

from tamp.cli.common import Parser, check_outputs


def add_parsers(sub) -> None:
    """The bench subcommands."""
    b = sub.add_parser("bench", help="benchmarks that reproduce the paper's evaluation: Markdown table + PNG per question")
    bsub = b.add_subparsers(dest="bench_command", metavar="BENCHMARK", parser_class=Parser)
    bsub.required = True
    from tamp.bench import BENCHMARKS, module

    for name, doc in BENCHMARKS.items():
        bp = bsub.add_parser(name, help=doc)
        bp.add_argument("--quick", action="store_true", help="small counts, a few minutes (a smoke test, not a result)")
        bp.add_argument("--out", type=Path, default=None, help=f"output folder (default: runs/bench/{name}, or runs/bench/{name}-quick)")
        module(name).add_arguments(bp)
        bp.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace) -> int:
    from tamp.bench import module

    if args.out is None:  # quick runs never land on (or reuse) a full-mode report
        args.out = Path("runs") / "bench" / (args.bench_command + ("-quick" if args.quick else ""))
    check_outputs(out=args.out)
    md = module(args.bench_command).run(args)
    print(f"wrote {md} and {md.with_suffix('.png')}")
    return 0
