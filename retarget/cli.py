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


def _add_convert(sub) -> None:
    """retarget convert SCORE -o OUT --format F: a score in any format (auto-detected) to another."""
    from .io import SCORE_FORMATS

    p = sub.add_parser("convert", help="convert a score between retarget, LabanEditor and gestureBot JSON")
    p.add_argument("score", help="score file (format detected from its content)")
    p.add_argument("-o", "--output", required=True, help="output file")
    p.add_argument("--format", choices=SCORE_FORMATS, default="retarget", help="output format (default retarget)")
    p.set_defaults(func=_run_convert)


def _run_convert(args) -> int:
    """Read, convert, write atomically."""
    from .io import read_score, write_score

    write_score(read_score(args.score), args.output, args.format)
    return 0


COMMANDS.append(_add_convert)

# --- robots and decoding: robots, decode ---


def _add_robots(sub) -> None:
    """`retarget robots`: the shipped robots with their DOF and parts."""
    p = sub.add_parser("robots", help="list the known robots (name, DOF, parts)")
    p.set_defaults(func=_cmd_robots)


def _cmd_robots(args) -> int:
    """Print one row per robot in robots/."""
    from .robot import robots_table
    print(robots_table())
    return 0


def _add_decode(sub) -> None:
    """`retarget decode SCORE --robot NAME -o KEYPOSES.json`."""
    p = sub.add_parser("decode", help="turn a score into key poses of a robot (QP decoder)")
    p.add_argument("score", help="score file (retarget, LabanEditor or gestureBot JSON)")
    p.add_argument("--robot", required=True, help="robot name (see `retarget robots`) or a robot TOML path")
    p.add_argument("-o", "--output", required=True, help="KEYPOSES.json to write")
    p.add_argument("--solver", default=None, help="qpsolvers backend (default: the fastest installed)")
    p.add_argument("--no-collision", action="store_true", help="skip the self-collision constraints")
    p.set_defaults(func=_cmd_decode)


def _cmd_decode(args) -> int:
    """Decode a score on a robot and write KEYPOSES.json."""
    from .decode import decode, error_table
    from .io import read_score
    from .robot import RobotModel
    score = read_score(args.score)
    robot = RobotModel.load(args.robot)
    keyposes = decode(score, robot, solver=args.solver, collision=not args.no_collision)
    keyposes.save(args.output)
    print(error_table(keyposes))
    return 0


COMMANDS += [_add_robots, _add_decode]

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
