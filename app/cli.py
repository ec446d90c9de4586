"""The ``gljmpa`` command line. With no arguments it runs the paper's experiment and replays it
in MuJoCo (``gljmpa simulate``)."""

from __future__ import annotations

import argparse
import sys

from . import (
    bench,
    optimal_command,
    plan_command,
    render_command,
    simulate_command,
    study_command,
)

#: Each module registers one subcommand with ``add_parser(subparsers)``.
COMMANDS = (plan_command, simulate_command, render_command, bench, optimal_command,
            study_command)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gljmpa",
        description="GLJMPA motion planning (Tchoń & Ratajczak) for the SRC space robot. "
                    "With no command, runs the paper's experiment and replays it in MuJoCo "
                    "(`gljmpa simulate`).")
    sub = parser.add_subparsers(dest="command")
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    if not argv:
        argv = ["simulate"]
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, TypeError, RuntimeError) as exc:
        print(f"gljmpa: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
