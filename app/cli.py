"""The ``gljmpa`` command line. With no arguments it runs the paper's experiment and replays it
in MuJoCo (``gljmpa simulate``)."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import PurePath

import gljmpa
from gljmpa import __version__
from gljmpa.planner.names import TABLE_I

from . import (
    bench,
    execute_command,
    interrupts,
    optimal_command,
    plan_command,
    render_command,
    simulate_command,
    study_command,
)
from .arguments import Parser
from .interrupts import Terminated  # noqa: F401  (SIGTERM's exception, raised in main)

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


def main(argv: list[str] | None = None, *, watchdog: bool = False) -> int:
    """Run the command line; the exit status: 0 success, 1 a result that failed its check
    (a plan that did not converge, a replay off its target), 2 bad input or an error,
    130 interrupted (Ctrl-C), 143 terminated (SIGTERM). ``watchdog``: end the process within
    a second of a signal even if the main thread cannot unwind (:mod:`.interrupts`; the
    ``gljmpa`` command, not a host program)."""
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
    shown = warnings.showwarning, warnings.formatwarning
    warnings.showwarning, warnings.formatwarning = _show_warning, _format_warning
    try:
        # After a signal, whatever ends the command (KeyboardInterrupt, an exception numba made
        # of it, or a normal return when it was swallowed) ends it as interrupted: one line,
        # 130/143.
        with interrupts.Guard(watchdog=watchdog) as guard:
            try:
                check = getattr(args, "check", None)
                if check is not None:  # the options' own checks, before anything is built
                    check(args)
                code = args.func(args)
            except (ValueError, OSError, TypeError, RuntimeError) as exc:
                if guard.signum is None:
                    print(f"gljmpa: error: {_one_line(exc)}", file=sys.stderr)
                    return 2
            except BaseException as exc:
                if not guard.caught(exc):
                    raise
            finally:
                _release_output_folders()
            return guard.stopped() if guard.signum is not None else code
    finally:
        warnings.showwarning, warnings.formatwarning = shown


def entry() -> None:
    """The ``gljmpa`` console script and ``python -m gljmpa``: :func:`main`, then a quick exit.

    When ``main`` returns, every output is committed (written, flushed to disk, renamed) and
    every helper process and thread stopped; what the interpreter would still do is tear
    numba's compiled code down, about 0.12 s. So the streams are flushed and the process ends
    with ``os._exit``. Calling :func:`main` from Python keeps the ordinary exit.
    """
    import os

    code = main(watchdog=True)
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed pipe: nothing more can be said
        code = code or 1
    os._exit(code)


def _release_output_folders() -> None:
    """Unlock the output folders the command locked (:mod:`.outputs`), if it locked any."""
    outputs = sys.modules.get("gljmpa.app.outputs")
    if outputs is not None:
        outputs.release_output_folders()


if __name__ == "__main__":
    entry()
