"""``siloflow report OUTDIRS... --png DIR``: the analysis of a sweep over outlet radii.

Loads finished runs (``run.json`` with ``"complete": true``), or the finished runs of one
``siloflow sweep`` root (``--png`` defaults to ``ROOT/report``), runs
:func:`siloflow.analysis.analyze` and writes into the PNG directory:

* ``fig2.png`` (paper Fig. 2: v(r), the collapse v/v(0), v(0) against √(2gR)),
* ``fig3.png`` (paper Fig. 3: φ(r), the collapse φ/φ(0), φ(0)(R)),
* ``w_of_R.png`` (W(R) with the Eq. 3 and Beverloo fits),
* ``sweep.parquet`` (one row per run, every field with its ``unit`` metadata),
* ``fits.json`` (every fitted parameter with its error, χ², dof, and the fits that were skipped
  with the reason),
* ``ensemble.parquet`` (a sweep with several seeds per scene: W's SE from the spread across
  seeds beside the mean blocking SE, :mod:`siloflow.ensemble`; the W(R) fits then use it).

Fits that need more radii than given (φ(0)(R) has 3 parameters, Beverloo 2) are skipped and
reported, the figures are still made. Reference: Maza et al., AIP Conf. Proc. 1542, 674 (2013).
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

from . import analysis as an
from . import plots
from .atomic import atomic_path, write_text
from .cmdline import ArgumentParser, run_subcommand

__all__ = ["report", "main", "summary_text", "continuity_lines", "chi2_dof_plausible"]

#: Units of the sweep table's columns (written as Arrow field metadata ``unit``).
SWEEP_UNITS = {
    "R": "m",
    "R_over_d": "1",
    "W": "kg/s",
    "W_se": "kg/s",
    "W_prof": "kg/s",
    "W_prof_se": "kg/s",
    "W_prof_paper": "kg/s",
    "W_prof_paper_se": "kg/s",
    "W_prof_centred": "kg/s",
    "W_prof_centred_se": "kg/s",
    **{f"dec_{t}{s}": "kg/s" for t in an.DECOMPOSITION_TERMS for s in ("", "_se")},
    "v0": "m/s",
    "v0_se": "m/s",
    "phi0": "1",
    "phi0_se": "1",
    "sqrt_2gR": "m/s",
    "path": "",
    "v0_fit": "m/s",
    "v0_fit_se": "m/s",
    "nu_v_R": "1",
    "nu_v_R_se": "1",
    "phi0_fit": "1",
    "phi0_fit_se": "1",
    "nu_phi_R": "1",
    "nu_phi_R_se": "1",
    # The columns a sweep's runs.parquet adds (siloflow sweep).
    "scene": "",
    "seed": "",
    "status": "",
    "reason": "",
    "wall_time_s": "s",
    "fill_wall_time_s": "s",
    "particle_steps_per_s": "1/s",
    "skipped": "",
    # The ensemble table (several seeds per scene).
    "n_seeds": "1",
    "W_mean": "kg/s",
    "W_seed_sd": "kg/s",
    "W_mean_se": "kg/s",
    "W_blocking_se": "kg/s",
    "seed_sd_over_blocking_se": "1",
}

_FIT_KEYS = an.FIT_NAMES


def is_sweep_root(path: str | Path) -> bool:
    """Whether ``path`` is the root of a ``siloflow sweep`` (it has ``runs.parquet`` and ``runs/``)."""
    p = Path(path)
    return (p / "runs.parquet").is_file() and (p / "runs").is_dir()


def _load_sweep(root: Path) -> tuple[list[an.Run], list[str]]:
    """The finished runs of a sweep root (``runs.parquet``'s rows with status "finished") and
    their scenes."""
    rows = pl.read_parquet(root / "runs.parquet")
    ok = rows.filter(pl.col("status") == "finished")
    if ok.height == 0:
        raise ValueError(f"{root}: no finished run in runs.parquet ({rows.height} run(s), none finished)")
    runs, groups = [], []
    for r in ok.iter_rows(named=True):
        d = root / "runs" / f"scene={r['scene']}" / f"seed={r['seed']}"
        run = an.load_run(d, require_complete=True)
        for name in ("crossings", "packing"):
            if getattr(run, name) is None:
                raise ValueError(f"{d}: {name}.parquet is missing")
        runs.append(run)
        groups.append(str(r["scene"]))
    return runs, groups


def _load(dirs: Sequence[str | Path]) -> tuple[list[an.Run], list[str] | None]:
    if not dirs:
        raise ValueError("no run directories given")
    if any(is_sweep_root(d) for d in dirs):
        if len(dirs) > 1:
            raise ValueError(f"a sweep root is reported alone: got {len(dirs)} directories")
        return _load_sweep(Path(dirs[0]))
    runs = []
    for d in dirs:
        p = Path(d)
        if not p.is_dir():
            raise ValueError(f"{p}: no such run directory")
        run = an.load_run(p, require_complete=True)
        for name in ("crossings", "packing"):
            if not run.has(name):
                raise ValueError(f"{p}: {name}.parquet is missing")
        runs.append(run)
    return sorted(runs, key=lambda r: r.R), None


def write_units_table(df: pl.DataFrame, path: Path) -> None:
    """Writes ``df`` as Parquet with each column's ``unit`` metadata (:data:`SWEEP_UNITS`), to a
    temporary file renamed onto ``path``, so that a crash never leaves a partial table."""
    t = df.to_arrow()
    fields = [
        f.with_metadata({"unit": SWEEP_UNITS[f.name]}) if f.name in SWEEP_UNITS else f for f in t.schema
    ]
    with atomic_path(path) as tmp:
        pq.write_table(t.cast(pa.schema(fields)), tmp)


def _write_sweep(a: an.Analysis, path: Path) -> None:
    write_units_table(a.sweep, path)


def _pm(f: an.Fit | None, name: str) -> str:
    if f is None:
        return "skipped"
    v, e = f[name], f.err(name)
    return f"{v:.4g} ± {e:.2g}"


def summary_text(a: an.Analysis) -> str:
    """A short plain-text summary of the fits (and of the fits that were skipped)."""
    lines = [f"siloflow report: {len(a.runs)} run(s), R = " + ", ".join(f"{r.R:.4g}" for r in a.runs) + " m"]
    vc, pc, vs = a.v_collapse, a.phi_collapse, a.v0_scaling

    def chi(f: an.Fit | None) -> str:
        if f is None or not math.isfinite(f.chi2_dof):
            return ""
        flag = ""
        if not chi2_dof_plausible(f.chi2, f.dof):
            flag = ": far from 1, the errors or the model do not describe the scatter"
        return f"  (chi2/dof = {f.chi2_dof:.2f}{flag})"

    lines.append(f"  nu_v   = {_pm(vc, 'nu')}  (paper 2){chi(vc)}")
    lines.append(f"  nu_phi = {_pm(pc, 'nu')}  (paper 4){chi(pc)}")
    if vs is not None:
        rt = vs.tables["per_R"]
        ratios = ", ".join(f"{x:.3f}" for x in rt["ratio"])
        ok = all(rt["within_10pct"])
        lines.append(
            f"  v0/sqrt(2gR) = {_pm(vs, 'c')} (fit); per R: {ratios}; "
            f"{'all' if ok else 'not all'} within 10 % (paper: within 10 %)"
        )
    else:
        lines.append("  v0/sqrt(2gR): skipped")
    pf = a.phi0_fit
    if pf is not None:
        lines.append(
            f"  phi(0)(R) = phi_inf (1 - alpha e^(-R/beta)): phi_inf = {_pm(pf, 'phi_inf')}, "
            f"alpha = {_pm(pf, 'alpha')}, beta = {_pm(pf, 'beta')} m{chi(pf)}"
        )
        loose = [k for k in ("phi_inf", "alpha", "beta") if not (abs(pf.errors[k]) < abs(pf.params[k]))]
        if loose:
            lines.append(
                f"    not constrained by these radii: {', '.join(loose)} (error larger than the value); "
                "the saturation of phi(0) lies outside the range of R, and Eq. 3 with the measured "
                "phi(0) is the one to use"
            )
    else:
        lines.append("  phi(0)(R) = phi_inf (1 - alpha e^(-R/beta)): skipped")
    tot = ""
    if a.w_eq3 is not None and "C_err_total" in a.w_eq3.extra:
        tot = f" (± {a.w_eq3.extra['C_err_total']:.2g} with the phi(0)(R) errors)"
    lines.append(
        f"  Eq. 3 (3D) C = {_pm(a.w_eq3, 'C')}{tot}{chi(a.w_eq3)}; "
        f"with measured phi(0): C = {_pm(a.w_eq3_measured_phi0, 'C')}{chi(a.w_eq3_measured_phi0)}"
    )
    if a.eq3_constant_from_profiles is not None:
        cp = a.eq3_constant_from_profiles
        lines.append(
            f"  C predicted by the profiles, pi sqrt(2) c / (1 + 1/nu_v + 1/nu_phi) = {cp.value:.4g} ± {cp.se:.2g}"
        )
    b = a.beverloo
    if b is not None:
        lines.append(f"  Beverloo (phi_b = {a.phi_b:g}): C = {_pm(b, 'C')}, k = {_pm(b, 'k')}{chi(b)}")
    else:
        lines.append(f"  Beverloo (phi_b = {a.phi_b:g}): skipped")
    for name, why in a.skipped.items():
        lines.append(f"  skipped {_FIT_KEYS.get(name, name)}: {why}")
    if a.ensemble is not None:
        lines.append(
            "  W across seeds (the W(R) fits above use the spread across seeds as each run's error):"
        )
        for r in a.ensemble.iter_rows(named=True):
            lines.append(
                f"    {r['scene']} (R = {r['R']:.4g} m, {r['n_seeds']} seeds): W = {r['W_mean']:.4g} ± "
                f"{r['W_mean_se']:.2g} kg/s; one run's SE from the spread {r['W_seed_sd']:.3g} kg/s, "
                f"mean blocking SE {r['W_blocking_se']:.3g} kg/s, ratio {r['seed_sd_over_blocking_se']:.3g}"
            )
    lines.extend(continuity_lines(a))
    return "\n".join(lines)


def chi2_dof_plausible(chi2: float, dof: int) -> bool:
    """Whether χ² is consistent with its ``dof`` degrees of freedom: χ²/dof has mean 1 and
    standard deviation √(2/dof) for a correct model with correct errors, so a value more than
    3 of those from 1 says the errors or the model are wrong."""
    if dof <= 0 or not math.isfinite(chi2):
        return True
    return abs(chi2 / dof - 1.0) <= 3.0 * math.sqrt(2.0 / dof)


def _est(v: float, se: float) -> str:
    if not math.isfinite(v):
        return "n/a"
    return f"{v:.4g} ± {se:.2g}" if math.isfinite(se) else f"{v:.4g}"


def continuity_lines(a: an.Analysis) -> list[str]:
    """The continuity check per radius for both prisms (the paper's, z ∈ [0, h], and the one
    centred on the plane), and the flux decomposition's terms of W_paper − W (kg/s)."""
    lines = ["  continuity, W counted against rho * integral of phi v dA (kg/s):"]
    for row in a.sweep.iter_rows(named=True):
        w, paper, centred = row["W"], row.get("W_prof_paper", math.nan), row.get("W_prof_centred", math.nan)
        rel = f" ({(paper / w - 1) * 100:+.1f} %)" if math.isfinite(paper) and w else ""
        line = (
            f"    R = {row['R']:.4g} m: W = {_est(w, row['W_se'])}; paper's prism {_est(paper, row.get('W_prof_paper_se', math.nan))}"
            f"{rel}, centred prism {_est(centred, row.get('W_prof_centred_se', math.nan))}"
        )
        lines.append(line)
        terms = [(t, row.get(f"dec_{t}", math.nan), row.get(f"dec_{t}_se", math.nan)) for t in an.DECOMPOSITION_TERMS]
        if all(math.isfinite(v) for _, v, _ in terms):
            lines.append(
                "      W_paper - W = " + ", ".join(f"{t} {v:+.3g} ± {se:.2g}" for t, v, se in terms)
            )
    return lines


def report(
    dirs: Sequence[str | Path],
    png_dir: str | Path | None = None,
    *,
    phi_b: float = an.PHI_BULK,
    stream: TextIO | None = None,
) -> dict[str, Any]:
    """Analyse finished runs and write the figures, ``sweep.parquet`` and ``fits.json``.

    Raises ValueError naming the directory for a missing directory, a run that is not complete
    or missing tables. Prints :func:`summary_text` to ``stream`` (default stdout) and returns the
    contents of ``fits.json`` plus ``"files"`` (the paths written) and ``"summary"``.
    """
    runs, groups = _load(dirs)
    if png_dir is None:
        if groups is None:
            raise ValueError("no --png directory given (it defaults to ROOT/report only for a sweep root)")
        png_dir = Path(dirs[0]) / "report"
    a = an.analyze(runs, phi_b=phi_b, groups=groups)
    out = Path(png_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "fig2": str(plots.fig2(a, out / "fig2.png")),
        "fig3": str(plots.fig3(a, out / "fig3.png")),
        "w_of_R": str(plots.fig_w(a, out / "w_of_R.png")),
    }
    sweep_path = out / "sweep.parquet"
    _write_sweep(a, sweep_path)
    files["sweep"] = str(sweep_path)
    fits: dict[str, Any] = {}
    for name, key in _FIT_KEYS.items():
        f = getattr(a, name)
        fits[key] = None if f is None else f.to_dict()
    if a.eq3_constant_from_profiles is not None:
        fits["eq3_constant_from_profiles"] = {
            "model": "C = pi sqrt(2) c / (1 + 1/nu_v + 1/nu_phi)",
            **a.eq3_constant_from_profiles.to_dict(),
        }
    if a.ensemble is not None:
        ens_path = out / "ensemble.parquet"
        write_units_table(a.ensemble, ens_path)
        files["ensemble"] = str(ens_path)
    doc: dict[str, Any] = {
        "runs": [{"path": str(r.out), "R": r.R} for r in a.runs],
        "constants": {"rho": a.rho, "g": a.g, "d": a.d, "phi_b": a.phi_b},
        "paper": {"nu_v": 2.0, "nu_phi": 4.0, "v0_over_sqrt_2gR": 1.0, "eq3_constant": an.eq3_constant(2.0, 4.0)},
        "fits": fits,
        "skipped": {_FIT_KEYS.get(k, k): v for k, v in a.skipped.items()},
        "w_errors": a.w_errors,
    }
    if a.ensemble is not None:
        doc["ensemble"] = [{k: an.json_num(v) for k, v in r.items()} for r in a.ensemble.iter_rows(named=True)]
    fits_path = out / "fits.json"
    write_text(fits_path, json.dumps(doc, indent=2, allow_nan=False) + "\n")
    files["fits"] = str(fits_path)
    text = summary_text(a)
    print(text, file=stream if stream is not None else sys.stdout)
    return {**doc, "files": files, "summary": text}


def _parser() -> ArgumentParser:
    p = ArgumentParser(
        prog="siloflow report",
        description="Analyse finished siloflow runs (one per outlet radius): profiles, collapses, "
        "v(0) vs sqrt(2gR), phi(0)(R), W(R) against Eq. 3 and Beverloo (Maza et al. 2013).",
    )
    p.add_argument(
        "outdirs", nargs="+", metavar="OUTDIR", help="run directories written by `siloflow run`, or one sweep root (`siloflow sweep --out`)"
    )
    p.add_argument(
        "--png", metavar="DIR", help="directory for the figures, sweep.parquet, fits.json (default for a sweep root: ROOT/report)"
    )
    p.add_argument("--phi-b", type=float, default=an.PHI_BULK, help="bulk volume fraction for Beverloo (default 0.64)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``siloflow report``: 0 on success, 2 with a one-line ``error: ...`` on
    stderr for bad input (missing or unfinished run directory, bad arguments)."""

    def work(args: Any) -> None:
        report(args.outdirs, args.png, phi_b=args.phi_b)

    return run_subcommand(_parser(), work, argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
