"""The `retarget` command line. User errors print one line `retarget: error: ...` and exit with status 2.

Each command has an `_add_<command>(subparsers)` function that registers its arguments and handler;
handlers return an exit status.
"""

from __future__ import annotations

import argparse
import logging
import sys

from .errors import RetargetError


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser."""
    parser = argparse.ArgumentParser(prog="retarget", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in COMMANDS:
        add(sub)
    return parser


COMMANDS: list = []  # each section below appends its _add_<command> functions, in help order

# --- observation: encode, convert, synth ---

# --- robots and decoding: robots, decode ---

# --- planning: plan, learn ---

# --- streaming: stream, servos ---

# --- demo and bench ---


def _add_bench(sub) -> None:
    """retarget bench [NAME [ARGS...]]: list or run the benchmarks in problems/."""
    p = sub.add_parser("bench", help="list or run a benchmark from problems/")
    p.add_argument("name", nargs="?", help="benchmark to run (omit to list them)")
    p.add_argument("args", nargs=argparse.REMAINDER, help="arguments passed to the benchmark")
    p.set_defaults(func=_run_bench)


def _run_bench(args) -> int:
    from . import bench

    if args.name is None:
        for name in bench.available():
            print(name)
        return 0
    return bench.run(args.name, args.args)


COMMANDS.append(_add_bench)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="retarget: %(message)s")
    try:
        return int(args.func(args) or 0)
    except RetargetError as exc:
        print(f"retarget: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("retarget: interrupted", file=sys.stderr)
        return 130
