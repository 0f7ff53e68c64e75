"""The ``siloflow`` console command.

``run``, ``check`` and ``demo`` are handed to the command-line parser inside the extension (the
same parser, messages and exit codes as the cargo-built binary); ``report``, ``converge``,
``export``, ``render`` and ``sweep`` are the Python-only subcommands.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, Callable, Optional, Sequence


class UsageError(Exception):
    """Bad command-line input of a Python subcommand (exit code 2, one line on stderr)."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse that raises :class:`UsageError` instead of exiting, so that a subcommand reports
    every bad input the same way."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message)


def run_subcommand(
    parser: argparse.ArgumentParser, work: Callable[[Any], Optional[str]], argv: Optional[Sequence[str]]
) -> int:
    """Runs a Python subcommand: parses ``argv`` (default ``sys.argv[1:]``) with ``parser``,
    calls ``work`` with the parsed arguments and prints the line it returns, if any. Returns 0 on
    success, 2 with a one-line ``error: ...`` on stderr for bad input (and the exit code of
    ``--help``)."""
    try:
        args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
        message = work(args)
    except SystemExit as e:  # --help
        return int(e.code or 0) if not isinstance(e.code, str) else 2
    except (UsageError, ValueError, OSError) as e:
        msg = " ".join(str(e).split())
        print(f"error: {msg}", file=sys.stderr)
        return 2
    if message:
        print(message)
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] == "report":
        from siloflow.report import main as report_main

        return report_main(args[1:])
    if args and args[0] == "converge":
        from siloflow.converge import main as converge_main

        return converge_main(args[1:])
    if args and args[0] == "export":
        from siloflow.export import main as export_main

        return export_main(args[1:])
    if args and args[0] == "render":
        from siloflow.render import main as render_main

        return render_main(args[1:])
    if args and args[0] == "sweep":
        from siloflow.sweep import main as sweep_main

        return sweep_main(args[1:])
    from siloflow import _core

    sys.stdout.flush()
    sys.stderr.flush()
    return _core.cli(["siloflow", *args])


def entry() -> None:
    """Console-script entry point."""
    sys.exit(main())


if __name__ == "__main__":
    entry()
