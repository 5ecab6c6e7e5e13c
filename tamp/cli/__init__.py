"""The ``tamp`` command line: parses, calls the library, prints (library code only logs).

One module per command group (``data``, ``models``, ``plan``, ``problems``, ``bench``);
``common`` holds the argument types with their bounds, progress output and
the one-line errors every bad input gets.
"""

from __future__ import annotations

import logging
import sys
from typing import Sequence

from rich.logging import RichHandler

from tamp import __version__
from tamp.cli import bench, data, models, plan, problems
from tamp.cli.common import Parser, UsageError, err_console, error_line, one_line

__all__ = ["build_parser", "main", "run"]


def build_parser() -> Parser:
    parser = Parser(prog="tamp", description="Task and motion planning with learned relational predicates.")
    parser.add_argument("--version", action="version", version=f"latent-tamp {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for group in (data, models, plan, problems, bench):
        group.add_parsers(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(message)s", handlers=[RichHandler(console=err_console, show_path=False)])
    from tamp.data.generate import DatasetError

    try:
        return int(args.func(args))
    except (UsageError, DatasetError, FileNotFoundError, ValueError, KeyError, RuntimeError, OSError) as exc:
        msg = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
        error_line(one_line(msg))
        return 1
    except KeyboardInterrupt:
        err_console.print("interrupted; completed shards are kept (rerun with --resume)")
        return 130
    except MemoryError:
        error_line("out of memory")
        return 1
    except Exception as exc:  # noqa: BLE001 - a bug, not bad input: one line, the traceback only with -v
        if args.verbose:
            raise
        error_line(one_line(f"internal error ({type(exc).__name__}: {exc}); rerun with -v for the traceback and please report it"))
        return 3


def run() -> None:
    """Console-script entry point.

    Exits with ``os._exit`` after flushing Python's streams: pybullet (and
    OMPL's bindings) write messages from C buffers at interpreter exit that
    are not part of the command's output.
    """
    import os

    try:
        code = main()
    except SystemExit as exc:  # argparse --help / --version
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
