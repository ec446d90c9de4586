"""The ``gljmpa`` command line. With no arguments it runs the paper's experiment and replays it
in MuJoCo (``gljmpa simulate``)."""

from __future__ import annotations

import argparse
import signal
import sys
import warnings
from pathlib import PurePath

import gljmpa
from gljmpa import __version__
from gljmpa.planner.names import TABLE_I

from . import (
    bench,
    execute_command,
    optimal_command,
    plan_command,
    render_command,
    simulate_command,
    study_command,
)
from .arguments import Parser

#: Each module registers one subcommand with ``add_parser(subparsers)``.
COMMANDS = (plan_command, simulate_command, render_command, bench, optimal_command,
            study_command, execute_command)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="gljmpa",
        description="GLJMPA motion planning (Tchoń & Ratajczak) for the SRC space robot. "
                    "With no command, runs the paper's experiment and replays it in MuJoCo "
                    "(`gljmpa simulate`).")
    parser.add_argument("--version", action="version", version=f"gljmpa {__version__}")
    sub = parser.add_subparsers(dest="command")  # the subcommands' parsers are Parsers too
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that partial files are removed as on Ctrl-C."""


def _terminate(signum, frame) -> None:
    raise Terminated()


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def warning_line(message, category, filename: str) -> str:
    """A warning as the user sees it: one line, ``gljmpa: warning: …``, naming the warning's
    kind and the package it came from (never a file path and a line of source)."""
    text = " ".join(str(message).split()) or category.__name__
    return f"gljmpa: warning: {text} ({category.__name__} in {_package(filename)})"


def _package(filename: str) -> str:
    """The installed package a source file belongs to (``numpy``, ``gljmpa``), else its name."""
    path = PurePath(filename)
    if path.is_relative_to(PurePath(gljmpa.__file__).parent):  # also an editable install's
        return "gljmpa"
    for i in range(len(path.parts) - 2, -1, -1):
        if path.parts[i] in ("site-packages", "dist-packages"):
            return path.parts[i + 1].removesuffix(".py")
    return path.stem or "python"


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    stream = sys.stderr if file is None else file
    try:
        stream.write(warning_line(message, category, filename) + "\n")
    except (OSError, ValueError, AttributeError):  # no stream, or a closed one
        pass


def _format_warning(message, category, filename, lineno, line=None) -> str:
    return warning_line(message, category, filename) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the command line; the exit status: 0 success, 1 a result that failed its check
    (a plan that did not converge, a replay off its target), 2 bad input or an error,
    130 interrupted (Ctrl-C), 143 terminated (SIGTERM)."""
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    if not argv:
        argv = ["simulate"]
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if hasattr(args, "inverse"):  # None: not given, all of Table I
        args.inverse_given = args.inverse is not None
        args.inverse = args.inverse or list(TABLE_I)
    previous = signal.signal(signal.SIGTERM, _terminate) if _main_thread() else None
    shown = warnings.showwarning, warnings.formatwarning
    warnings.showwarning, warnings.formatwarning = _show_warning, _format_warning
    try:
        check = getattr(args, "check", None)
        if check is not None:  # the options' own checks, before anything is imported or built
            check(args)
        return args.func(args)
    except KeyboardInterrupt:
        print("gljmpa: interrupted; finished files are kept, partial ones removed",
              file=sys.stderr)
        return 130
    except Terminated:
        print("gljmpa: terminated; finished files are kept, partial ones removed",
              file=sys.stderr)
        return 143
    except (ValueError, OSError, TypeError, RuntimeError) as exc:
        print(f"gljmpa: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    finally:
        warnings.showwarning, warnings.formatwarning = shown
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def entry() -> None:
    """The ``gljmpa`` console script and ``python -m gljmpa``: :func:`main`, then a quick exit.

    When ``main`` returns, every output is committed (written, flushed to disk, renamed) and
    every helper process and thread stopped; what the interpreter would still do is tear
    numba's compiled code down, about 0.12 s. So the streams are flushed and the process ends
    with ``os._exit``. Calling :func:`main` from Python keeps the ordinary exit.
    """
    import os

    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed pipe: nothing more can be said
        code = code or 1
    os._exit(code)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


if __name__ == "__main__":
    entry()
