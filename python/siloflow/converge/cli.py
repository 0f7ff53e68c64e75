"""``siloflow converge SCENE --out DIR``: the command line of the convergence study."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Optional

from siloflow.cmdline import ArgumentParser, UsageError, one_line
from siloflow.converge.driver import converge
from siloflow.converge.ladder import KNOBS
from siloflow.converge.verdict import DEFAULT_TOLERANCE

__all__ = ["main"]


def _parser() -> ArgumentParser:
    p = ArgumentParser(
        prog="siloflow converge",
        description="Error against run time: run SCENE over a ladder of cheaper settings (time step, "
        "stiffness, silo size, sampling window; each alone from the scene as given), measure the error "
        "of W, v(0), phi(0) against it, and say which setting meets a tolerance and what the paper "
        "scene would then cost.",
    )
    p.add_argument("scene", metavar="SCENE", help="scene file (the reference: the finest setting)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (variant runs under DIR/runs)")
    p.add_argument("--knobs", default=",".join(KNOBS), help=f"comma-separated subset of {','.join(KNOBS)} (default all)")
    p.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE,
                   help=f"relative tolerance on the systematic error of W (default {DEFAULT_TOLERANCE})")
    p.add_argument("--threads", type=int, default=None, help="worker threads for every run (default the scene's)")
    p.add_argument("--paper", default=None, metavar="SCENE", help="scene whose cost is predicted (default paper_R09.toml)")
    p.add_argument("--contact", dest="contact", action="store_true", default=True,
                   help="also run the single-contact time-step study (default)")
    p.add_argument("--no-contact", dest="contact", action="store_false", help="skip the single-contact study")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``siloflow converge``: prints the verdict and returns 0; 2 with a one-line
    ``error: ...`` on stderr for bad input (missing scene, unknown knob, tolerance <= 0, bad
    arguments); 1 when the reference run does not finish."""
    try:
        args = _parser().parse_args(list(sys.argv[1:] if argv is None else argv))
        knobs = [k.strip() for k in args.knobs.split(",") if k.strip()]
        bad = [k for k in knobs if k not in KNOBS]
        if bad or not knobs:
            raise UsageError(f"invalid --knobs {args.knobs!r}: allowed a comma-separated subset of {','.join(KNOBS)}")
        if not (math.isfinite(args.tolerance) and args.tolerance > 0):
            raise UsageError(f"invalid --tolerance {args.tolerance!r}: allowed a number > 0")
        if args.threads is not None and args.threads < 1:
            raise UsageError(f"invalid --threads {args.threads}: allowed an integer >= 1")
        if not Path(args.scene).is_file():
            raise UsageError(f"invalid scene {args.scene!r}: no such file")
        if args.paper is not None and not Path(args.paper).is_file():
            raise UsageError(f"invalid --paper {args.paper!r}: no such file")
        res = converge(args.scene, args.out, knobs=knobs, tolerance=args.tolerance, threads=args.threads,
                       paper=args.paper, contact=args.contact, quiet=args.quiet)
    except SystemExit as e:  # --help
        return int(e.code or 0) if not isinstance(e.code, str) else 2
    except (UsageError, ValueError, OSError) as e:
        print(f"error: {one_line(e)}", file=sys.stderr)
        return 2
    except RuntimeError as e:
        print(f"error: {one_line(e)}", file=sys.stderr)
        return 1
    print(res.text)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
