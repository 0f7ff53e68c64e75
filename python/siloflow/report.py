"""``siloflow report OUTDIRS... --png DIR``: the analysis of a sweep over outlet radii.

Loads finished runs (``run.json`` with ``"complete": true``), or the finished runs of one
``siloflow sweep`` root (``--png`` defaults to ``ROOT/report``), runs
:func:`siloflow.analysis.analyze` and writes into the PNG directory:

* ``fig2.png`` (paper Fig. 2: v(r), the collapse v/v(0), v(0) against √(2gR)),
* ``fig3.png`` (paper Fig. 3: φ(r), the collapse φ/φ(0), φ(0)(R)),
* ``w_of_R.png`` (W(R) with the Eq. 3 and Beverloo fits),
* ``sweep.parquet`` (one row per run, every field with its ``unit`` metadata),
* ``fits.json`` (every fit's parameters with their quoted ``errors`` and their
  ``errors_unscaled``, ``error_scale``, ``chi2``, ``dof``, ``chi2_dof``, ``p_value`` and
  ``model_rejected``, and the fits that were skipped with the reason),
* ``verdicts.parquet`` (each claim of the paper, our number, whether it holds and by how much:
  :mod:`siloflow.analysis.verdicts`; the same list is in ``fits.json`` under ``verdicts``),
* ``ensemble.parquet`` (a sweep with several seeds per scene: W's SE from the spread across
  seeds beside the mean blocking SE, :mod:`siloflow.ensemble`; the W(R) fits then use it).

Errors follow the PDG (Birge) convention: the errors from the measured standard errors
(``errors_unscaled``, ``curve_fit`` with ``absolute_sigma``) are scaled by √(χ²/dof) where
χ²/dof > 1 (``error_scale``; 1 where χ²/dof ≤ 1 or dof = 0), and everything propagated from a fit
(C ± C_err_total, the Eq. 3 constant predicted by the profiles) uses the scaled errors. A fit whose
χ² has a p-value P(χ²_dof ≥ χ²) below 0.001 is marked as one its model does not describe
(``model_rejected``, the text and the legends). The text, the legends and ``fits.json`` give
χ²/dof with its dof for every fit.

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

__all__ = ["report", "main", "summary_text", "continuity_lines", "verdict_lines", "chi2_dof_plausible", "fit_quality"]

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
    **{f"dec_{t}{s}": "kg/s" for t in an.DECOMPOSITION_ESTIMATES for s in ("", "_se")},
    "v0_pooled": "m/s",
    "v0_shape_factor": "1",
    "v0_nu_v": "1",
    "v0_source": "",
    "v0_over_sqrt_2gR": "1",
    "v0_within_10pct": "",
    "flags": "",
    "flagged": "",
    "transient_at_bound": "",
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
    "phi_mean": "1",
    "phi_mean_se": "1",
    "phi0_paper": "1",
    "phi0_paper_se": "1",
    "phi0_centred": "1",
    "phi0_centred_se": "1",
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
    # The quoted SEs against the scatter across seeds (se_calibration.parquet).
    "quantity": "",
    "groups": "1",
    "values": "1",
    "dof": "1",
    "chi2": "1",
    "chi2_dof": "1",
    "p_value": "1",
    "se_scale": "1",
    "se_scale_lo": "1",
    "se_scale_hi": "1",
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
        run = an.Run(d, require_complete=True)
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
        run = an.Run(p, require_complete=True)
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


def _p_text(p: float) -> str:
    return f"p = {p:.2g}" if p > 0 else "p below 1e-300"


def fit_quality(f: an.Fit) -> str:
    """How well a fit describes its data, for the text: χ²/dof with its dof, the scale of the
    quoted errors where it is not 1, and a remark where the model does not describe the data
    (p-value of χ² below 0.001: ``Fit.model_rejected``) or where χ²/dof is far from 1 without that
    (:func:`chi2_dof_plausible`: the errors do not describe the scatter)."""
    if f.dof <= 0 or not math.isfinite(f.chi2):
        return "dof 0: no chi2 test, errors unscaled"
    parts = [f"chi2/dof = {f.chi2_dof:.2f} (dof {f.dof})"]
    if f.error_scale > 1.0:
        parts.append(f"errors scaled by sqrt(chi2/dof) = {f.error_scale:.2f}")
    if f.model_rejected:
        parts.append(f"p < 0.001 ({_p_text(f.p_value)}): the model does not describe the data")
    elif not chi2_dof_plausible(f.chi2, f.dof):
        if f.chi2_dof > 1.0:
            parts.append(f"{_p_text(f.p_value)}, model not rejected; far above 1: the errors understate the scatter")
        else:
            parts.append(f"{_p_text(f.p_value)}; far below 1: the errors overstate the scatter")
    return "; ".join(parts)


def summary_text(a: an.Analysis, verdicts: Sequence[an.Verdict] | None = None) -> str:
    """A short plain-text summary of the fits (and of the fits that were skipped). Every fit
    quotes its χ²/dof and dof (:func:`fit_quality`); errors are the quoted ones (scaled by
    √(χ²/dof) where it exceeds 1)."""
    lines = [f"siloflow report: {len(a.runs)} run(s), R = " + ", ".join(f"{r.R:.4g}" for r in a.runs) + " m"]
    vc, pc, vs = a.v_collapse, a.phi_collapse, a.v0_scaling

    def chi(f: an.Fit | None) -> str:
        return "" if f is None else f"  ({fit_quality(f)})"

    lines.append(f"  nu_v   = {_pm(vc, 'nu')}  (paper 2){chi(vc)}")
    lines.append(f"  nu_phi = {_pm(pc, 'nu')}  (paper 4){chi(pc)}")
    if vs is not None:
        rt = vs.tables["per_R"]
        ratios = ", ".join(f"{x:.3f}" for x in rt["ratio"])
        ok = all(rt["within_10pct"])
        lines.append(
            f"  v0/sqrt(2gR) = {_pm(vs, 'c')} (fit; {fit_quality(vs)}); per R: {ratios}; "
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
    lines.append(f"  Eq. 3 (3D) C = {_pm(a.w_eq3, 'C')}{tot}{chi(a.w_eq3)}")
    lines.append(
        f"  Eq. 3 with measured phi(0): C = {_pm(a.w_eq3_measured_phi0, 'C')}{chi(a.w_eq3_measured_phi0)}"
    )
    for f, what, paper in ((a.v0_power, "v(0)", "1/2"), (a.w_phi0_power, "W/phi(0)", "5/2")):
        if f is not None:
            lines.append(
                f"  {what} = A (R/R_ref)^m, free exponent: m = {_pm(f, 'm')} (paper {paper}; "
                f"R_ref = {f.extra['R_ref']:.4g} m){chi(f)}"
            )
    if a.eq3_constant_from_profiles is not None:
        cp = a.eq3_constant_from_profiles
        lines.append(
            f"  C predicted by the profiles, pi sqrt(2) c / (1 + 1/nu_v + 1/nu_phi) = {cp.value:.4g} ± {cp.se:.2g}"
            " (from the quoted errors of nu_v, nu_phi, c)"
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
    if a.se_calibration is not None:
        lines.append(
            "  quoted SEs against the scatter across seeds (chi2 about each scene's weighted mean; "
            "scale = sqrt(chi2/dof), > 1: the SEs are too small):"
        )
        for r in a.se_calibration.iter_rows(named=True):
            lines.append(
                f"    {r['quantity']}: scale {r['se_scale']:.2f} (95 %: {r['se_scale_lo']:.2f} to {r['se_scale_hi']:.2f}), "
                f"chi2/dof = {r['chi2_dof']:.2f} ({r['dof']} dof, {r['values']} values in {r['groups']} scene(s)), "
                f"{_p_text(r['p_value'])}"
            )
    lines.extend(v0_lines(a))
    lines.extend(steadiness_lines(a))
    lines.extend(continuity_lines(a))
    lines.extend(verdict_lines(an.verdicts(a) if verdicts is None else verdicts))
    return "\n".join(lines)


def verdict_lines(vs: Sequence[an.Verdict]) -> list[str]:
    """The paper's claims against ours, one line each: holds / fails / not decided."""
    lines = ["  the paper's claims (holds: within 2 SE where it is a comparison):"]
    for v in vs:
        word = "not decided" if v.holds is None else ("holds" if v.holds else "FAILS")
        note = f"; {v.note}" if v.note else ""
        lines.append(f"    {v.claim}: {word}. Paper: {v.paper}; ours: {v.ours}; {v.deviation}{note}")
    return lines


def chi2_dof_plausible(chi2: float, dof: int) -> bool:
    """Whether χ²/dof is near 1: χ²/dof has mean 1 and standard deviation √(2/dof) for a correct
    model with correct errors, so a value more than 3 of those from 1 says the errors do not
    describe the scatter (too small above 1, too large below). That the model does not describe the
    data is the stricter test of the p-value, ``Fit.model_rejected`` (p < 0.001), which the text
    and ``fits.json`` report separately."""
    if dof <= 0 or not math.isfinite(chi2):
        return True
    return abs(chi2 / dof - 1.0) <= 3.0 * math.sqrt(2.0 / dof)


def _est(v: float, se: float) -> str:
    if not math.isfinite(v):
        return "n/a"
    return f"{v:.4g} ± {se:.2g}" if math.isfinite(se) else f"{v:.4g}"


def _nan(row: dict[str, Any], key: str) -> float:
    v = row.get(key)
    return math.nan if v is None else float(v)


def continuity_lines(a: an.Analysis) -> list[str]:
    """The continuity check per radius for both prisms (the paper's, z ∈ [0, h], and the one
    centred on the plane), and the flux decomposition's terms of W_paper − W_counted (kg/s).

    Where the run has a decomposition, W_paper, W_centred and W_counted are the decomposition's
    own (its fine snapshots), so that the four terms add up to W_paper − W_counted as printed;
    otherwise W_paper and W_centred are ρ ∫ φ v dA of the packing snapshots."""
    lines = ["  continuity, W counted against rho * integral of phi v dA (kg/s):"]
    for row in a.sweep.iter_rows(named=True):
        terms = [(t, _nan(row, f"dec_{t}"), _nan(row, f"dec_{t}_se")) for t in an.DECOMPOSITION_TERMS]
        dec = all(math.isfinite(v) for _, v, _ in terms) and math.isfinite(_nan(row, "dec_w_paper"))
        if dec:
            w, w_se = _nan(row, "dec_w_counted"), _nan(row, "dec_w_counted_se")
            paper, paper_se = _nan(row, "dec_w_paper"), _nan(row, "dec_w_paper_se")
            centred, centred_se = _nan(row, "dec_w_centred"), _nan(row, "dec_w_centred_se")
            source = "the decomposition's snapshots"
        else:
            w, w_se = row["W"], row["W_se"]
            paper, paper_se = _nan(row, "W_prof_paper"), _nan(row, "W_prof_paper_se")
            centred, centred_se = _nan(row, "W_prof_centred"), _nan(row, "W_prof_centred_se")
            source = "the packing snapshots"
        rel = f" ({(paper / w - 1) * 100:+.1f} %)" if math.isfinite(paper) and w else ""
        lines.append(
            f"    R = {row['R']:.4g} m ({source}): W counted = {_est(w, w_se)}; paper's prism {_est(paper, paper_se)}"
            f"{rel}, centred prism {_est(centred, centred_se)}"
        )
        if dec:
            total = sum(v for _, v, _ in terms)
            lines.append(
                "      W_paper - W_counted = " + ", ".join(f"{t} {v:+.3g} ± {se:.2g}" for t, v, se in terms)
                + f" (sum {total:+.4g}; W_paper - W_counted = {paper - w:+.4g})"
            )
    return lines


def _run_name(row: dict[str, Any]) -> str:
    """A run's name for the text: "SCENE seed N" for a sweep's run directory
    (``runs/scene=SCENE/seed=N``), else the directory's name."""
    p = Path(str(row.get("path") or ""))
    parts = dict(q.split("=", 1) for q in p.parts[-2:] if "=" in q)
    if "scene" in parts and "seed" in parts:
        return f"{parts['scene']} seed {parts['seed']}"
    return p.name or f"R = {row['R']:.4g} m"


def v0_lines(a: an.Analysis) -> list[str]:
    """Each run's measured v(0) against √(2gR) (the estimator of docs/physics.md §8, from the
    crossings, not from a fit), naming every run outside the paper's 10 %."""
    lines = ["  v(0)/sqrt(2gR) measured per run (pooled central crossings / fitted shape factor):"]
    outside = []
    for row in a.sweep.iter_rows(named=True):
        ratio = _nan(row, "v0_over_sqrt_2gR")
        scene = _run_name(row)
        tag = ""
        if math.isfinite(ratio) and abs(ratio - 1.0) > 0.10:
            tag = "  OUTSIDE the paper's 10 %"
            outside.append(f"{scene} ({ratio:.3f})")
        lines.append(
            f"    R = {row['R']:.4g} m, {scene}: v(0) = {_est(row['v0'], row['v0_se'])} m/s = {ratio:.3f} sqrt(2gR)"
            f" (pooled {_nan(row, 'v0_pooled'):.4g}, shape factor {_nan(row, 'v0_shape_factor'):.4f}, nu_v {_nan(row, 'v0_nu_v'):.3g}){tag}"
        )
    lines.append(
        "    outside the paper's 10 %: " + (", ".join(outside) if outside else "none")
    )
    return lines


def steadiness_lines(a: an.Analysis) -> list[str]:
    """The runs that carry steadiness flags (docs/physics.md §9: z = 2, a false alarm per test
    about 5 % of stationary runs), and the runs whose run.json predates the flags."""
    lines = ["  steadiness flags (z = 2; each test flags about 5 % of stationary runs by chance):"]
    flagged, unassessed = [], []
    for row in a.sweep.iter_rows(named=True):
        scene = _run_name(row)
        if row.get("flags") is None:
            unassessed.append(scene)
        elif row["flags"]:
            flagged.append(f"{scene}: {row['flags']}")
    n = a.sweep.height
    lines.append(f"    {len(flagged)} of {n} run(s) flagged" + (":" if flagged else ""))
    lines.extend(f"      {f}" for f in flagged)
    if unassessed:
        lines.append(f"    not assessed (run.json without steadiness): {', '.join(unassessed)}")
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
    vs = an.verdicts(a)
    ver_path = out / "verdicts.parquet"
    with atomic_path(ver_path) as tmp:
        pq.write_table(an.verdict_table(vs).to_arrow(), tmp)
    files["verdicts"] = str(ver_path)
    if a.ensemble is not None:
        ens_path = out / "ensemble.parquet"
        write_units_table(a.ensemble, ens_path)
        files["ensemble"] = str(ens_path)
    if a.se_calibration is not None:
        cal_path = out / "se_calibration.parquet"
        write_units_table(a.se_calibration, cal_path)
        files["se_calibration"] = str(cal_path)
    doc: dict[str, Any] = {
        "runs": [{"path": str(r.out), "R": r.R} for r in a.runs],
        "constants": {"rho": a.rho, "g": a.g, "d": a.d, "phi_b": a.phi_b},
        "paper": {"nu_v": 2.0, "nu_phi": 4.0, "v0_over_sqrt_2gR": 1.0, "eq3_constant": an.eq3_constant(2.0, 4.0)},
        "error_convention": (
            "errors = errors_unscaled * error_scale, error_scale = sqrt(max(1, chi2/dof)) (1 where "
            "dof = 0; PDG/Birge); model_rejected: p_value = P(chi2_dof >= chi2) < 0.001"
        ),
        "fits": fits,
        "skipped": {_FIT_KEYS.get(k, k): v for k, v in a.skipped.items()},
        "w_errors": a.w_errors,
        "verdicts": [{k: an.json_num(x) for k, x in v.to_dict().items()} for v in vs],
    }
    if a.ensemble is not None:
        doc["ensemble"] = [{k: an.json_num(v) for k, v in r.items()} for r in a.ensemble.iter_rows(named=True)]
    if a.se_calibration is not None:
        doc["se_calibration"] = [{k: an.json_num(v) for k, v in r.items()} for r in a.se_calibration.iter_rows(named=True)]
    fits_path = out / "fits.json"
    write_text(fits_path, json.dumps(doc, indent=2, allow_nan=False) + "\n")
    files["fits"] = str(fits_path)
    text = summary_text(a, vs)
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
