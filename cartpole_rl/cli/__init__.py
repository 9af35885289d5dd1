"""The ``cartpole-rl`` command: ``main(argv) -> exit status``, one module per subcommand.

Usage errors exit 2 with a one-line reason, failures exit 1; neither prints a traceback
unless ``--debug`` is given.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from cartpole_rl import __version__
from cartpole_rl.errors import CartpoleRLError, UsageError

#: Subcommand modules of ``cartpole_rl.cli``, in the order ``--help`` lists them.
COMMANDS: tuple[str, ...] = (
    "list",
    "evaluate",
    "robustness",
    "train",
    "sweep",
    "space",
    "dashboard",
    "storage-server",
    "benchmark",
    "replay",
    "play",
)


class _Parser(argparse.ArgumentParser):
    """argparse's errors as one :class:`UsageError` line: the subcommand, argparse's reason,
    where to look (``evaluate: argument --episodes: ... (see `cartpole-rl evaluate --help`).``);
    ``main`` puts ``cartpole-rl: error:`` in front, once."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise usage_error(self.prog.removeprefix(PROG).strip(), message)


#: the command's name, the program of every parser
PROG = "cartpole-rl"


def usage_error(command: str, message: str) -> UsageError:
    """The error of argparse's ``message`` about ``command`` (a subcommand, or ``""``).

    Example:
        >>> print(usage_error("evaluate", "argument --episodes: expected a positive integer"))
        evaluate: argument --episodes: expected a positive integer (see `cartpole-rl evaluate --help`).
    """  # noqa: E501
    where, prog = (f"{command}: ", f"{PROG} {command}") if command else ("", PROG)
    return UsageError(f"{where}{message} (see `{prog} --help`).")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        description="Evaluate, train and tune CartPole agents of every kind.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of failures")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        module = importlib.import_module(f"cartpole_rl.cli.{name.replace('-', '_')}_cmd")
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``cartpole-rl`` with ``argv`` (``sys.argv[1:]`` by default); return the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        parser = build_parser()
        args, extra = parser.parse_known_args(argv)
        if extra:  # the subcommand's own parser collected them: name it, not the top level
            command = args.command or ""
            raise usage_error(command, f"unrecognized arguments: {' '.join(extra)}")
        if args.command is None:
            parser.print_help(sys.stderr)
            return 2
        return int(args.run(args) or 0)
    except SystemExit as exit_:  # --help / --version
        return int(exit_.code or 0) if not isinstance(exit_.code, str) else 2
    except KeyboardInterrupt as stop:  # Ctrl-C: 130; SIGTERM (procs.Terminated): 143
        from cartpole_rl.procs import interrupt_status

        print("cartpole-rl: interrupted", file=sys.stderr)
        return interrupt_status(stop)
    except UsageError as error:
        if debug:
            raise
        print(f"cartpole-rl: error: {error}", file=sys.stderr)
        return 2
    except CartpoleRLError as error:
        if debug:
            raise
        print(f"cartpole-rl: failed: {error}", file=sys.stderr)
        return 1
    except Exception as error:
        if debug:
            raise
        print(
            f"cartpole-rl: failed: {type(error).__name__}: {error} (run with --debug for the "
            "traceback)",
            file=sys.stderr,
        )
        return 1


def console_script() -> None:
    """Entry point of the installed ``cartpole-rl`` script."""
    sys.exit(main())
