"""Helpers shared by the Python subcommands of the ``siloflow`` console command.

Every subcommand (``report``, ``converge``, ``export``, ``render``) parses its arguments with
:class:`ArgumentParser` and reports bad input the same way: exit code 2 and one line
``error: ...`` on stderr. This module depends on nothing else in the package, so the subcommands
and the dispatcher in :mod:`siloflow.cli` can all import it without an import cycle.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any, Callable, NoReturn, Optional

__all__ = ["ArgumentParser", "UsageError", "one_line", "run_subcommand"]


class UsageError(Exception):
    """Bad command-line input of a Python subcommand (exit code 2, one line on stderr)."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse that raises :class:`UsageError` instead of exiting, so that a subcommand reports
    every bad input the same way."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def one_line(e: BaseException) -> str:
    """The message of ``e`` on one line (whitespace runs collapsed to one space)."""
    return " ".join(str(e).split())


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
        print(f"error: {one_line(e)}", file=sys.stderr)
        return 2
    if message:
        print(message)
    return 0
