"""The ``siloflow`` console command.

``run``, ``fill``, ``write-data``, ``check`` and ``demo`` are handed to the command-line parser
inside the extension (the same parser, messages and exit codes as the cargo-built binary);
``report``, ``converge``, ``export``, ``render`` and ``sweep`` are the Python-only subcommands.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Optional

# The helpers every subcommand shares live in siloflow.cmdline (no import back into this module);
# they are re-exported here for scripts that import them from siloflow.cli.
from siloflow.cmdline import ArgumentParser, UsageError, run_subcommand

__all__ = ["ArgumentParser", "UsageError", "entry", "main", "run_subcommand"]


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Runs ``siloflow ARGS...`` and returns its exit code."""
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
