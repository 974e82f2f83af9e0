"""``cone-mission``: the command line. Subcommands live in mission/commands/.

Exit status: 0 success, 1 mission/run failure, 2 bad input or a bad environment (a missing
file, a read-only folder: one line on stderr, no traceback), 3 (``judge``) an incomplete
run, 130 / 143 interrupted by SIGINT / SIGTERM.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from typing import Optional, Sequence

import mission.commands as commands
from mission.interrupts import StopOnSignal


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line (``prog: error: ...``), exit 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="cone-mission",
        description="TurtleBot4 cone-gate mission: behaviour tree, simulator, perception.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    # A SIGINT / SIGTERM that comes while the CLI starts is kept: a command that stops cleanly
    # (``graceful_stop``: sim) sees it at once and still writes its record; any other command
    # gets the usual signal behaviour back before it runs, and exits now if one came already.
    stop = StopOnSignal().__enter__()
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as done:  # --help (0) or a usage error (2, already printed on one line)
            return int(done.code or 0) if not isinstance(done.code, str) else 2
        if not getattr(args, "graceful_stop", False):
            stop.restore()
            if stop.exit_status is not None:
                return stop.exit_status
        args.stop = stop
        return _run(parser, args)
    finally:
        stop.restore()


def _run(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """Run the parsed command; bad input and a bad environment are one line and exit 2."""
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except ValueError as err:  # every input error class is a ValueError with a one-line message
        if not hasattr(err, "one_line"):
            raise
        print(f"cone-mission {args.command}: error: {err.one_line()}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head & co.
        sys.stderr.close()
        return 0
    except OSError as err:  # a bad environment: read-only folder, full disk, missing file
        where = f"{err.filename}: " if getattr(err, "filename", None) else ""
        print(f"cone-mission {args.command}: error: {where}{err.strerror or err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cone-mission: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
