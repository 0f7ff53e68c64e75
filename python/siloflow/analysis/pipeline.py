"""The whole analysis of a set of runs, one per outlet radius R (docs/physics.md): the sweep
table, the profiles, every fit of the paper's scalings, and the :class:`Analysis` that holds them
for the report and the figures."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Callable

import polars as pl

from siloflow.analysis.collapse import collapse_packing, collapse_velocity
from siloflow.analysis.frames import crossing_directions
from siloflow.analysis.profiles import outlet_mean_phi
from siloflow.analysis.results import Estimate, Fit, Profile
from siloflow.analysis.run import Run
from siloflow.analysis.scaling import (
    PHI_BULK,
    eq3_constant,
    fit_beverloo,
    fit_phi0,
    fit_v0_power,
    fit_w_eq3,
    fit_w_eq3_measured_phi0,
    fit_w_over_phi0_power,
    v0_vs_sqrt2gR,
)

__all__ = ["FIT_NAMES", "Analysis", "analyze", "sweep_table"]

#: Names of the fits of :class:`Analysis` as they appear in reports (``fits.json``).
FIT_NAMES = {
    "v_collapse": "velocity_collapse",
    "phi_collapse": "packing_collapse",
    "v0_scaling": "v0_vs_sqrt_2gR",
    "phi0_fit": "phi0_of_R",
    "w_eq3": "w_eq3",
    "w_eq3_measured_phi0": "w_eq3_measured_phi0",
    "beverloo": "beverloo",
    "v0_power": "v0_power_law",
    "w_phi0_power": "w_over_phi0_power_law",
}


def _run_w(run: Run) -> Estimate:
    """W ± SE from run.json, else the net m N / T ± m √n / T from the crossings in the window
    [t0, t1) (N = down − up, n = down + up: the variance of a difference of two independent Poisson
    counts is the sum of their means)."""
    w, se = run.result("w_kg_s"), run.result("w_se_kg_s")
    if math.isfinite(w) and math.isfinite(se):
        return Estimate(w, se)
    if not run.has("crossings"):
        raise ValueError(f"{run.out}: no results.w_kg_s in run.json and no crossings.parquet")
    t0, t1 = run.window
    c = run.frame("crossings").filter((pl.col("time") >= t0) & (pl.col("time") < t1))
    if "direction" not in c.columns:
        c = c.filter(pl.col("vz") < 0)
    d = crossing_directions(c)
    N, n, T, m = int(d.sum()), d.size, t1 - t0, run.particle_mass
    return Estimate(m * N / T, m * math.sqrt(max(n, 1)) / T)


#: The flux decomposition's terms in the sweep table (``dec_<term>``, ``dec_<term>_se``).
DECOMPOSITION_TERMS = ("position", "weighting", "correlation", "residual")


#: The decomposition's own estimates in the sweep table (``dec_<name>``, ``dec_<name>_se``): the
#: counted W inside R, W_paper (the paper's prism) and W_centred, from the same fine snapshots as
#: the terms, so that W_paper − W_counted = position + weighting + correlation + residual exactly.
DECOMPOSITION_ESTIMATES = {"w_counted": "w_counted", "w_paper": "w_paper_estimate", "w_centred": "w_centred_estimate"}


def _decomposition_columns(run: Run) -> dict[str, float]:
    dec = run.results.get("flux_decomposition") or {}
    out: dict[str, float] = {}
    for name, key in DECOMPOSITION_ESTIMATES.items():
        t = dec.get(key) or {}
        for suffix, k in (("", "kg_s"), ("_se", "se_kg_s")):
            v = t.get(k)
            out[f"dec_{name}{suffix}"] = math.nan if v is None else float(v)
    for term in DECOMPOSITION_TERMS:
        t = dec.get(term) or {}
        for suffix, key in (("", "kg_s"), ("_se", "se_kg_s")):
            v = t.get(key)
            out[f"dec_{term}{suffix}"] = math.nan if v is None else float(v)
    return out


#: The columns of :func:`sweep_table` (and of the report's ``sweep.parquet``, and the first
#: columns of a sweep's ``runs.parquet``) with their types.
SWEEP_SCHEMA: dict[str, Any] = {
    "R": pl.Float64,
    "R_over_d": pl.Float64,
    "W": pl.Float64,
    "W_se": pl.Float64,
    "W_prof": pl.Float64,
    "W_prof_se": pl.Float64,
    "v0": pl.Float64,
    "v0_se": pl.Float64,
    "phi0": pl.Float64,
    "phi0_se": pl.Float64,
    "sqrt_2gR": pl.Float64,
    "W_prof_paper": pl.Float64,
    "W_prof_paper_se": pl.Float64,
    "W_prof_centred": pl.Float64,
    "W_prof_centred_se": pl.Float64,
    **{f"dec_{t}{s}": pl.Float64 for t in DECOMPOSITION_ESTIMATES for s in ("", "_se")},
    **{f"dec_{t}{s}": pl.Float64 for t in DECOMPOSITION_TERMS for s in ("", "_se")},
    "v0_pooled": pl.Float64,
    "v0_shape_factor": pl.Float64,
    "v0_nu_v": pl.Float64,
    "v0_source": pl.String,
    "v0_over_sqrt_2gR": pl.Float64,
    "v0_within_10pct": pl.Boolean,
    "flags": pl.String,
    "flagged": pl.Boolean,
    "transient_at_bound": pl.Boolean,
    "path": pl.String,
}

#: The steadiness flags a run can carry (run.json ``steadiness.flags``, docs/physics.md §9).
STEADINESS_FLAGS = (
    "transient_at_bound",
    "window_slope",
    "window_halves",
    "window_too_short",
    "series_not_steady",
    "steady_start_after_sampling",
)


def steadiness_flags(run: Run) -> list[str] | None:
    """The run's steadiness flags (run.json ``steadiness.flags``), None for a run.json written
    before the flags existed (unassessed, which is not the same as unflagged)."""
    st = run.summary.steadiness
    if st is None:
        return None
    return [f.value for f in st.flags]


def sweep_row(run: Run) -> dict[str, Any]:
    """One row of :func:`sweep_table` (the columns of :data:`SWEEP_SCHEMA`)."""
    w = _run_w(run)
    flags = steadiness_flags(run)
    st = run.summary.steadiness
    v0, scale = abs(run.result("v0_m_s")), math.sqrt(2.0 * run.g * run.R)
    ratio = v0 / scale
    source = run.results.get("v0_source")
    return {
        "R": run.R,
        "R_over_d": run.R / run.d,
        "W": w.value,
        "W_se": w.se,
        "W_prof": run.result("w_from_profiles_kg_s"),
        "W_prof_se": run.result("w_from_profiles_se_kg_s"),
        "v0": abs(run.result("v0_m_s")),
        "v0_se": run.result("v0_se_m_s"),
        "phi0": run.result("phi0"),
        "phi0_se": run.result("phi0_se"),
        "sqrt_2gR": math.sqrt(2.0 * run.g * run.R),
        "W_prof_paper": run.result("w_from_profiles_paper_prism_kg_s"),
        "W_prof_paper_se": run.result("w_from_profiles_paper_prism_se_kg_s"),
        "W_prof_centred": run.result("w_from_profiles_centred_prism_kg_s"),
        "W_prof_centred_se": run.result("w_from_profiles_centred_prism_se_kg_s"),
        **_decomposition_columns(run),
        "v0_pooled": abs(run.result("v0_pooled_m_s")),
        "v0_shape_factor": run.result("v0_shape_factor"),
        "v0_nu_v": run.result("v0_nu_v"),
        "v0_source": "measured" if isinstance(source, str) and source.startswith("measured") else "unknown (older run.json)",
        "v0_over_sqrt_2gR": ratio,
        "v0_within_10pct": bool(abs(ratio - 1.0) <= 0.10) if math.isfinite(ratio) else None,
        "flags": None if flags is None else ",".join(flags),
        "flagged": None if flags is None else bool(flags),
        "transient_at_bound": st.transient_at_bound if st is not None else None,
        "path": str(run.out),
    }


def sweep_table(runs: Sequence[Run]) -> pl.DataFrame:
    """One row per run, sorted by R, from each ``run.json``.

    Columns: R (m), R_over_d, W, W_se (kg/s, counted crossings; from the crossings when run.json
    lacks them), W_prof, W_prof_se (kg/s, ρ ∫ φ v 2πr dr from the Rust profiles, the scene's
    prism), W_prof_paper(_se) and W_prof_centred(_se) (the same with the paper's prism,
    z ∈ [0, h], and the one centred on the plane), dec_position, dec_weighting, dec_correlation,
    dec_residual and their _se (kg/s, the terms of W_paper − W from ``results.flux_decomposition``;
    NaN without it), dec_w_counted, dec_w_paper, dec_w_centred and their _se (the decomposition's
    own counted W, W_paper and W_centred, of which the terms are the exact differences), v0,
    v0_se (m/s, downward speed at the centre as the Rust side measured it: the pooled innermost
    bins divided by the fitted shape's flux-weighted mean, docs/physics.md §8), v0_pooled (the
    uncorrected pooled mean), v0_shape_factor, v0_nu_v, v0_source ("measured"), v0_over_sqrt_2gR,
    v0_within_10pct (the paper's claim), phi0, phi0_se (innermost bin), sqrt_2gR (m/s), flags
    (the steadiness flags, comma-separated; "" for none, null where run.json predates them),
    flagged, transient_at_bound, path.
    """
    rows = [sweep_row(run) for run in sorted(runs, key=lambda r: r.R)]
    if not rows:
        raise ValueError("sweep_table: no runs")
    return pl.DataFrame(rows, schema=SWEEP_SCHEMA)


@dataclass(frozen=True)
class Analysis:
    """Everything the report and the figures need for a set of runs (see :func:`analyze`).

    A fit that could not be done is ``None`` and ``skipped`` says why.
    """

    runs: list[Run] = field(repr=False)
    sweep: pl.DataFrame = field(repr=False)
    v_profiles: list[Profile] = field(repr=False)
    phi_profiles: list[Profile] = field(repr=False)
    rho: float
    g: float
    d: float
    phi_b: float
    v_collapse: Fit | None = None
    phi_collapse: Fit | None = None
    v0_scaling: Fit | None = None
    phi0_fit: Fit | None = None
    w_eq3: Fit | None = None
    w_eq3_measured_phi0: Fit | None = None
    beverloo: Fit | None = None
    #: v(0) = A (R/R_ref)^m with a free exponent (the paper's √R: m = 1/2), on the same v(0) as
    #: ``v0_scaling``.
    v0_power: Fit | None = None
    #: W/φ(0) = A (R/R_ref)^m with a free exponent (Eq. 3: m = 5/2), on the same W and φ(0) as
    #: ``w_eq3_measured_phi0``.
    w_phi0_power: Fit | None = None
    eq3_constant_from_profiles: Estimate | None = None
    skipped: dict[str, str] = field(default_factory=dict)
    #: Several seeds per scene: W's spread across seeds per scene
    #: (:func:`siloflow.ensemble.ensemble_table`), else None.
    ensemble: pl.DataFrame | None = field(default=None, repr=False)
    #: Which W errors the W(R) fits used: "blocking" (each run's) or "ensemble" (the spread
    #: across seeds of the run's scene, where it has several).
    w_errors: str = "blocking"
    #: Several seeds per scene: every quoted SE (W, v(0), φ(0), the profile bins) against the
    #: scatter across seeds (:func:`siloflow.ensemble.se_calibration`), else None.
    se_calibration: pl.DataFrame | None = field(default=None, repr=False)

    def fits(self) -> dict[str, Fit]:
        """The fits that were done, by name."""
        return {n: getattr(self, n) for n in FIT_NAMES if getattr(self, n) is not None}


def analyze(
    runs: Sequence[Run],
    *,
    phi_b: float = PHI_BULK,
    v_min_count: int = 10,
    phi_r_max_over_R: float = 1.0,
    groups: Sequence[str] | None = None,
) -> Analysis:
    """Run the whole analysis (docs/physics.md) on a set of runs (one per R).

    Profiles come from each run's raw tables (crossings and packing snapshots in its sampling
    window). v(0)_R and φ(0)_R are the amplitudes of the joint collapse fits; they feed the
    v(0) = c √(2gR) and φ(0)(R) fits. W is the counted flow rate of ``run.json``. Fits that cannot
    be done (too few radii, a failed earlier fit) are recorded in ``skipped`` with the reason.

    ``groups`` names each run's scene (a sweep's seed ensembles): scenes with several runs get
    W's spread across seeds (:attr:`Analysis.ensemble`), and the W(R) fits use it as each of
    their runs' error (:func:`siloflow.ensemble.ensemble_errors`) instead of the blocking SE.
    """
    if groups is not None:
        if len(groups) != len(runs):
            raise ValueError(f"analyze: {len(groups)} group names for {len(runs)} runs")
        pairs = sorted(zip(runs, groups), key=lambda p: p[0].R)
        runs, groups = [p[0] for p in pairs], [p[1] for p in pairs]
    else:
        runs = sorted(runs, key=lambda r: r.R)
    if not runs:
        raise ValueError("analyze: no runs")
    rho, g, d = runs[0].rho, runs[0].g, runs[0].d
    for r in runs[1:]:
        if not (math.isclose(r.rho, rho) and math.isclose(r.g, g) and math.isclose(r.d, d)):
            raise ValueError(f"{r.out}: density, gravity or particle size differ from {runs[0].out}")
    sweep = sweep_table(runs)
    v_prof = [Profile(r.R, r.velocity_profile()) for r in runs]
    phi_prof = [Profile(r.R, r.packing_profile()) for r in runs]
    skipped: dict[str, str] = {}
    res: dict[str, Any] = {}

    def attempt(name: str, fn: Callable[[], Any]) -> Any:
        try:
            res[name] = fn()
        except ValueError as e:
            skipped[name] = str(e)
            res[name] = None
        return res[name]

    R = sweep["R"].to_numpy()
    W, W_se = sweep["W"].to_numpy(), sweep["W_se"].to_numpy()
    ens = None
    w_errors = "blocking"
    if groups is not None:
        from siloflow.ensemble import ensemble_errors, ensemble_table

        ens = ensemble_table(groups, R, W, W_se)
        if ens.height:
            W_se = ensemble_errors(groups, W_se, ens)
            w_errors = "ensemble"
        else:
            ens = None
    vc = attempt("v_collapse", lambda: collapse_velocity(v_prof, r_p=runs[0].r_p, min_count=v_min_count))
    pc = attempt("phi_collapse", lambda: collapse_packing(phi_prof, r_max_over_R=phi_r_max_over_R))
    if vc is not None:
        t = vc.tables["per_R"]
        attempt("v0_scaling", lambda: v0_vs_sqrt2gR(t["R"], t["v0"], t["v0_se"], g))
        attempt("v0_power", lambda: fit_v0_power(t["R"], t["v0"], t["v0_se"]))
    else:
        skipped["v0_scaling"] = skipped["v0_power"] = "needs the velocity collapse (skipped)"
    if pc is not None:
        t = pc.tables["per_R"]
        pf = attempt("phi0_fit", lambda: fit_phi0(t["R"], t["phi0"], t["phi0_se"]))
        if pf is not None:
            attempt(
                "w_eq3",
                lambda: fit_w_eq3(R, W, W_se, rho, g, pf["phi_inf"], pf["alpha"], pf["beta"], phi0_cov=pf.cov),
            )
        else:
            skipped["w_eq3"] = "needs the phi(0)(R) fit (skipped)"
        attempt("w_eq3_measured_phi0", lambda: fit_w_eq3_measured_phi0(R, W, W_se, rho, g, t["phi0"], t["phi0_se"]))
        attempt("w_phi0_power", lambda: fit_w_over_phi0_power(R, W, W_se, t["phi0"], t["phi0_se"]))
    else:
        for n in ("phi0_fit", "w_eq3", "w_eq3_measured_phi0", "w_phi0_power"):
            skipped[n] = "needs the packing collapse (skipped)"
    attempt("beverloo", lambda: fit_beverloo(R, W, W_se, rho, phi_b, g, d))
    c_pred = None
    if vc is not None and pc is not None and res.get("v0_scaling") is not None:
        vals = (vc["nu"], pc["nu"], res["v0_scaling"]["c"])
        errs = (vc.err("nu"), pc.err("nu"), res["v0_scaling"].err("c"))
        c0 = eq3_constant(*vals)
        var = 0.0
        for k in range(3):
            h = 1e-6 * max(abs(vals[k]), 1e-6)
            vp = list(vals)
            vp[k] += h
            var += ((eq3_constant(*vp) - c0) / h * errs[k]) ** 2
        c_pred = Estimate(c0, math.sqrt(var))
    # Per-R fitted values next to the run.json summary.
    extra_cols = []
    if vc is not None:
        t = vc.tables["per_R"]
        extra_cols += [t["v0"].alias("v0_fit"), t["v0_se"].alias("v0_fit_se"), t["nu_v_R"], t["nu_v_R_se"]]
    if pc is not None:
        t = pc.tables["per_R"]
        extra_cols += [t["phi0"].alias("phi0_fit"), t["phi0_se"].alias("phi0_fit_se"), t["nu_phi_R"], t["nu_phi_R_se"]]
    means = [outlet_mean_phi(r.frame("packing"), r.R, r.window) for r in runs]
    extra_cols += [pl.Series("phi_mean", [m.value for m in means]), pl.Series("phi_mean_se", [m.se for m in means])]
    prisms = [r.phi0_prisms() for r in runs]
    for prism in ("paper", "centred"):
        extra_cols += [
            pl.Series(f"phi0_{prism}", [p[prism].value for p in prisms], dtype=pl.Float64),
            pl.Series(f"phi0_{prism}_se", [p[prism].se for p in prisms], dtype=pl.Float64),
        ]
    se_cal = None
    if groups is not None:
        from siloflow.ensemble import se_calibration

        se_cal = se_calibration(_se_samples(runs, groups, sweep, prisms))
        if se_cal.height == 0:
            se_cal = None
    sweep = sweep.with_columns(extra_cols)
    return Analysis(
        runs=list(runs),
        sweep=sweep,
        v_profiles=v_prof,
        phi_profiles=phi_prof,
        rho=rho,
        g=g,
        d=d,
        phi_b=phi_b,
        v_collapse=vc,
        phi_collapse=pc,
        v0_scaling=res.get("v0_scaling"),
        phi0_fit=res.get("phi0_fit"),
        w_eq3=res.get("w_eq3"),
        w_eq3_measured_phi0=res.get("w_eq3_measured_phi0"),
        beverloo=res.get("beverloo"),
        v0_power=res.get("v0_power"),
        w_phi0_power=res.get("w_phi0_power"),
        eq3_constant_from_profiles=c_pred,
        skipped=skipped,
        ensemble=ens,
        w_errors=w_errors,
        se_calibration=se_cal,
    )


#: The profile columns of :func:`_se_samples`: quantity, ``profiles.parquet``'s mean and SE.
_SE_PROFILE_COLUMNS = (
    ("v(r)", "v_mean", "v_se"),
    ("phi(r)", "phi_mean", "phi_se"),
    ("phi_paper(r)", "phi_paper_mean", "phi_paper_se"),
    ("phi_centred(r)", "phi_centred_mean", "phi_centred_se"),
)


def _se_samples(runs: Sequence[Run], groups: Sequence[str], sweep: pl.DataFrame, prisms: Sequence[dict[str, Estimate]]) -> pl.DataFrame:
    """The input of :func:`siloflow.ensemble.se_calibration`: every run's W (its own blocking SE),
    v(0), φ(0), φ(0) with each prism, and the bins of its ``profiles.parquet`` (where it has one)."""
    q, grp, item, val, se = [], [], [], [], []

    def add(quantity: str, group: str, i: int, v: Any, e: Any) -> None:
        q.append(quantity)
        grp.append(group)
        item.append(i)
        val.append(math.nan if v is None else float(v))
        se.append(math.nan if e is None else float(e))

    for k, (run, group) in enumerate(zip(runs, groups)):
        row = sweep.row(k, named=True)
        for name in ("W", "v0", "phi0"):
            add(name, group, 0, row[name], row[f"{name}_se"])
        for prism in ("paper", "centred"):
            add(f"phi0_{prism}", group, 0, prisms[k][prism].value, prisms[k][prism].se)
        if run.has("profiles"):
            prof = run.frame("profiles").sort("bin")
            for name, m, e in _SE_PROFILE_COLUMNS:
                if m in prof.columns and e in prof.columns:
                    for b, v, s_ in zip(prof["bin"].to_list(), prof[m].to_list(), prof[e].to_list()):
                        add(name, group, int(b), v, s_)
    return pl.DataFrame(
        {"quantity": q, "group": grp, "item": item, "value": val, "se": se},
        schema={"quantity": pl.String, "group": pl.String, "item": pl.Int64, "value": pl.Float64, "se": pl.Float64},
    )
