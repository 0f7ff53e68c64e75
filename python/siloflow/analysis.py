"""Outlet profiles, self-similar collapses and flow-rate fits (docs/physics.md, analysis).

Everything here follows Maza, Janda, Rubio-Largo, Zuriguel & Hidalgo, AIP Conf. Proc. 1542, 674
(2013) ("the paper"):

* Eq. 1: v(r) = √(2gR) √(1 − (r/R)²), the vertical velocity across the outlet of radius R;
* Eq. 2: φ(r) = φ∞ [1 − α e^(−R/β)] [1 − (r/R)²]^(1/ν), the volume fraction;
* Eq. 3 (3D form): W = C ρ √g φ∞ [1 − α e^(−R/β)] R^(5/2);
* Beverloo's law: W = C ρ φ_b √g (2R − k d)^(5/2).

Conventions
-----------
* Units are SI throughout (m, s, kg, m/s, kg/s); φ is dimensionless.
* ``v`` is the downward speed, v = −v_z > 0 (gravity along −z). The Rust side and the paper's
  Fig. 2 keep the sign (v_z < 0); the shapes and fits are the same.
* Crossings are counted net, down minus up: ``crossings.parquet`` has a ``direction`` column
  (+1 downward, −1 upward crossing), counts are sums of it and means over crossings are
  direction-weighted (:func:`crossing_directions`). A table written before the column existed
  holds downward crossings only and is read as all +1.
* Every table is a :class:`polars.DataFrame`; functions that take a table also accept a
  :class:`pyarrow.Table` (converted with :func:`polars.from_arrow`).
* Every fit returns a :class:`Fit`: a frozen dataclass with the parameters, their one-standard-error
  uncertainties from the covariance matrix (``scipy.optimize.curve_fit`` with
  ``absolute_sigma=True``, i.e. the errors follow from the data's standard errors and are *not*
  rescaled by χ²/dof), χ², the degrees of freedom and the number of points, plus named tables where
  a fit produces per-point or per-radius results.
* Bad input (too few points for the number of parameters, missing columns, missing keys in
  ``run.json``) raises :class:`ValueError` with a message that names what is wrong.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence, Union

import numpy as np
import polars as pl
import pyarrow as pa
from scipy.optimize import curve_fit

__all__ = [
    "PHI_BULK",
    "FIT_NAMES",
    "Fit",
    "Run",
    "Analysis",
    "read_run",
    "load_run",
    "load_runs",
    "bin_edges",
    "crossing_directions",
    "velocity_profile",
    "packing_profile",
    "split_profiles",
    "profile_shape",
    "fit_profile",
    "collapse_velocity",
    "collapse_packing",
    "v0_vs_sqrt2gR",
    "fit_phi0",
    "phi0_model",
    "fit_w_eq3",
    "fit_w_eq3_measured_phi0",
    "w_eq3_model",
    "fit_beverloo",
    "beverloo_model",
    "eq3_constant",
    "sweep_table",
    "sweep_row",
    "SWEEP_SCHEMA",
    "analyze",
]

#: Names of the fits of :class:`Analysis` as they appear in reports (``fits.json``).
FIT_NAMES = {
    "v_collapse": "velocity_collapse",
    "phi_collapse": "packing_collapse",
    "v0_scaling": "v0_vs_sqrt_2gR",
    "phi0_fit": "phi0_of_R",
    "w_eq3": "w_eq3",
    "w_eq3_measured_phi0": "w_eq3_measured_phi0",
    "beverloo": "beverloo",
}

#: Bulk volume fraction of the random close packing quoted by the paper (φ_bulk = 0.64); the
#: default φ_b of Beverloo's law.
PHI_BULK = 0.64

Table = Union[pl.DataFrame, pa.Table]
ArrayLike = Union[Sequence[float], np.ndarray, pl.Series]


# --------------------------------------------------------------------------------------------
# Fit results
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fit:
    """Result of one least-squares fit.

    ``params`` and ``errors`` map parameter names to values and one-standard-error
    uncertainties (square roots of the covariance diagonal). ``chi2`` is Σ ((y − f)/σ)², ``dof``
    is n − (number of fitted parameters) and ``n`` the number of data points. ``extra`` holds
    derived numbers (e.g. propagated errors, predictions); ``tables`` holds per-point or
    per-radius results as polars DataFrames.
    """

    model: str
    params: dict[str, float]
    errors: dict[str, float]
    chi2: float
    dof: int
    n: int
    cov: np.ndarray = field(repr=False, compare=False)
    extra: dict[str, float] = field(default_factory=dict)
    tables: dict[str, pl.DataFrame] = field(default_factory=dict, repr=False, compare=False)

    @property
    def chi2_dof(self) -> float:
        """χ²/dof (NaN when dof = 0)."""
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    def __getitem__(self, name: str) -> float:
        return self.params[name]

    def err(self, name: str) -> float:
        """Standard error of parameter ``name``."""
        return self.errors[name]

    def to_dict(self, *, with_tables: bool = True) -> dict[str, Any]:
        """JSON-ready dictionary (NaN and ±inf become ``None``)."""
        d: dict[str, Any] = {
            "model": self.model,
            "params": {k: _json_num(v) for k, v in self.params.items()},
            "errors": {k: _json_num(v) for k, v in self.errors.items()},
            "chi2": _json_num(self.chi2),
            "dof": self.dof,
            "chi2_dof": _json_num(self.chi2_dof),
            "n": self.n,
        }
        if self.extra:
            d["extra"] = {k: _json_num(v) for k, v in self.extra.items()}
        if with_tables and self.tables:
            d["tables"] = {
                k: [{c: _json_num(v) for c, v in row.items()} for row in t.to_dicts()]
                for k, t in self.tables.items()
            }
        return d


def _json_num(v: Any) -> Any:
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return v if math.isfinite(v) else None
    return v


def _fit(
    what: str,
    model_text: str,
    f: Callable[..., np.ndarray],
    y: np.ndarray,
    sigma: np.ndarray,
    names: Sequence[str],
    p0: Sequence[float],
    bounds: tuple[Sequence[float], Sequence[float]] | None = None,
    points: str = "points",
) -> tuple[np.ndarray, np.ndarray, float]:
    """Weighted least squares of ``y`` ± ``sigma`` against ``f(idx, *p)``.

    Returns (popt, pcov, chi2). ``f`` receives the integer index array of the points.
    """
    y = np.asarray(y, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    n, k = y.size, len(names)
    if n < k:
        raise ValueError(
            f"{what}: fitting {k} parameter(s) ({', '.join(names)}) needs at least {k} {points}, "
            f"got {n}"
        )
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(sigma))):
        raise ValueError(f"{what}: values and standard errors must be finite")
    if np.any(sigma <= 0):
        raise ValueError(f"{what}: standard errors must be > 0")
    idx = np.arange(n)
    kw: dict[str, Any] = {"p0": list(p0), "sigma": sigma, "absolute_sigma": True}
    if bounds is not None:
        lo, hi = (np.asarray(b, dtype=float) for b in bounds)
        p = np.clip(np.asarray(p0, dtype=float), lo, hi)
        # curve_fit needs a start strictly inside the bounds.
        width = np.where(np.isfinite(hi - lo), hi - lo, np.maximum(np.abs(p), 1.0))
        p = np.where(p <= lo, lo + 1e-6 * width, p)
        p = np.where(p >= hi, hi - 1e-6 * width, p)
        kw.update(p0=list(p), bounds=(lo, hi), max_nfev=20000)
    else:
        kw.update(maxfev=20000)
    try:
        popt, pcov = curve_fit(lambda x, *par: f(np.asarray(x).astype(np.intp), *par), idx, y, **kw)
    except (RuntimeError, ValueError) as e:  # no convergence / degenerate problem
        raise ValueError(f"{what}: {model_text} did not converge ({e})") from e
    resid = (y - f(idx, *popt)) / sigma
    chi2 = float(np.sum(resid**2))
    pcov = np.atleast_2d(np.asarray(pcov, dtype=float))
    return np.asarray(popt, dtype=float), pcov, chi2


def _errors(pcov: np.ndarray) -> np.ndarray:
    d = np.diag(pcov).copy()
    d[~np.isfinite(d) | (d < 0)] = np.nan
    return np.sqrt(d)


def _make_fit(
    model_text: str,
    names: Sequence[str],
    popt: np.ndarray,
    pcov: np.ndarray,
    chi2: float,
    n: int,
    extra: Mapping[str, float] | None = None,
    tables: Mapping[str, pl.DataFrame] | None = None,
) -> Fit:
    e = _errors(pcov)
    return Fit(
        model=model_text,
        params={k: float(v) for k, v in zip(names, popt)},
        errors={k: float(v) for k, v in zip(names, e)},
        chi2=chi2,
        dof=n - len(names),
        n=n,
        cov=pcov,
        extra=dict(extra or {}),
        tables=dict(tables or {}),
    )


# --------------------------------------------------------------------------------------------
# Input helpers
# --------------------------------------------------------------------------------------------


def _frame(t: Any, name: str) -> pl.DataFrame:
    if isinstance(t, pl.DataFrame):
        return t
    if isinstance(t, (pa.Table, pa.RecordBatch)):
        out = pl.from_arrow(t)
        assert isinstance(out, pl.DataFrame)
        return out
    raise TypeError(f"{name}: expected a polars DataFrame or a pyarrow Table, got {type(t).__name__}")


def _require(df: pl.DataFrame, cols: Iterable[str], name: str) -> None:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise ValueError(f"{name}: missing column(s) {missing} (has {df.columns})")


def crossing_directions(crossings: Table) -> np.ndarray:
    """The direction of each row of a crossings table as int64: +1 downward, −1 upward.

    From the ``direction`` column; a table without it (written before upward crossings were
    recorded) holds downward crossings only, so every row is +1. Any other value is a
    ValueError naming the row."""
    df = _frame(crossings, "crossings")
    if "direction" not in df.columns:
        return np.ones(df.height, dtype=np.int64)
    d = df["direction"].to_numpy().astype(np.int64)
    bad = np.flatnonzero((d != 1) & (d != -1))
    if bad.size:
        raise ValueError(
            f"crossings: direction[{bad[0]}] = {d[bad[0]]}: allowed +1 (down) or -1 (up)"
        )
    return d


def _arr(x: ArrayLike, name: str) -> np.ndarray:
    a = np.asarray(x.to_numpy() if isinstance(x, pl.Series) else x, dtype=float).ravel()
    return a


def _same_len(**arrays: np.ndarray) -> int:
    lens = {k: v.size for k, v in arrays.items()}
    if len(set(lens.values())) > 1:
        raise ValueError(f"arrays must have the same length, got {lens}")
    return next(iter(lens.values()))


# --------------------------------------------------------------------------------------------
# Runs
# --------------------------------------------------------------------------------------------


def _key(d: Mapping[str, Any], dotted: str, where: str) -> Any:
    cur: Any = d
    for part in dotted.split("."):
        if not isinstance(cur, Mapping) or part not in cur:
            raise ValueError(f"{where}: run.json has no key {dotted!r}")
        cur = cur[part]
    return cur


@dataclass(frozen=True)
class Run:
    """One run directory (output of ``siloflow run``): the Parquet tables and ``run.json``.

    Tables that are not in the directory are ``None``.
    """

    path: Path
    summary: dict[str, Any] = field(repr=False)
    crossings: pl.DataFrame | None = field(default=None, repr=False)
    packing: pl.DataFrame | None = field(default=None, repr=False)
    flow: pl.DataFrame | None = field(default=None, repr=False)
    profiles: pl.DataFrame | None = field(default=None, repr=False)

    def get(self, dotted: str) -> Any:
        """``run.json`` value at a dotted key path, e.g. ``"scene.outlet.radius"``."""
        return _key(self.summary, dotted, str(self.path))

    @property
    def complete(self) -> bool:
        """True when ``run.json`` says ``"complete": true``."""
        return self.summary.get("complete") is True

    @property
    def R(self) -> float:
        """Outlet radius R (m)."""
        return float(self.get("scene.outlet.radius"))

    @property
    def r_p(self) -> float:
        """Particle radius r_p (m)."""
        return float(self.get("scene.particles.radius"))

    @property
    def d(self) -> float:
        """Particle diameter d = 2 r_p (m)."""
        return 2.0 * self.r_p

    @property
    def rho(self) -> float:
        """Particle material density ρ (kg/m³)."""
        return float(self.get("scene.material.density"))

    @property
    def g(self) -> float:
        """Magnitude of gravity |g| (m/s²)."""
        return float(np.linalg.norm(np.asarray(self.get("scene.gravity"), dtype=float)))

    @property
    def particle_mass(self) -> float:
        """m = ρ (4/3) π r_p³ (kg)."""
        return self.rho * 4.0 / 3.0 * math.pi * self.r_p**3

    @property
    def window(self) -> tuple[float, float]:
        """Steady sampling window [t0, t1] (s)."""
        w = self.get("sampling_window_s")
        if not (isinstance(w, (list, tuple)) and len(w) == 2):
            raise ValueError(f"{self.path}: run.json sampling_window_s must be [t0, t1], got {w!r}")
        return float(w[0]), float(w[1])

    @property
    def radial_bins(self) -> int:
        """Number of radial bins: ``scene.sampling.radial_bins``, else round(2R/r_p)."""
        try:
            return int(self.get("scene.sampling.radial_bins"))
        except ValueError:
            return max(1, int(round(2.0 * self.R / self.r_p)))

    def result(self, key: str) -> float:
        """``run.json["results"][key]`` as a float (NaN when absent or null)."""
        v = self.summary.get("results", {}).get(key)
        return math.nan if v is None else float(v)

    def _table(self, name: str) -> pl.DataFrame:
        t = getattr(self, name)
        if t is None:
            raise ValueError(f"{self.path}: {name}.parquet is missing")
        return t

    def velocity_profile(self, bins: int | Sequence[float] | None = None) -> pl.DataFrame:
        """v(r) from this run's crossings in its sampling window (see :func:`velocity_profile`)."""
        return velocity_profile(
            self._table("crossings"),
            self.R,
            bins=self.radial_bins if bins is None else bins,
            window=self.window,
        )

    def packing_profile(self) -> pl.DataFrame:
        """φ(r) averaged over this run's snapshots in its window (see :func:`packing_profile`)."""
        return packing_profile(self._table("packing"), window=self.window)


def read_run(path: str | Path) -> tuple[dict[str, Any], dict[str, pl.DataFrame]]:
    """Read a run directory: (``run.json`` as a dict, {table name: DataFrame}).

    Tables: ``crossings``, ``packing``, ``flow``, ``profiles`` (the ones present).
    """
    p = Path(path)
    if not p.is_dir():
        raise ValueError(f"{p}: not a run directory (does not exist or is not a directory)")
    js = p / "run.json"
    if not js.is_file():
        raise ValueError(f"{p}: no run.json (not a siloflow run directory)")
    try:
        summary = json.loads(js.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{js}: invalid JSON ({e})") from e
    if not isinstance(summary, dict):
        raise ValueError(f"{js}: expected a JSON object")
    tables: dict[str, pl.DataFrame] = {}
    for name in ("crossings", "packing", "flow", "profiles"):
        f = p / f"{name}.parquet"
        if f.is_file():
            tables[name] = pl.read_parquet(f)
    return summary, tables


def load_run(path: str | Path, *, require_complete: bool = False) -> Run:
    """Load one run directory as a :class:`Run`.

    With ``require_complete`` a run whose ``run.json`` lacks ``"complete": true`` is refused with a
    ValueError naming the directory.
    """
    summary, tables = read_run(path)
    run = Run(path=Path(path), summary=summary, **tables)
    if require_complete and not run.complete:
        raise ValueError(
            f"{run.path}: run is not complete (run.json has no \"complete\": true; "
            f"status = {summary.get('status')!r})"
        )
    # Fail early on the keys every analysis needs.
    run.R, run.r_p, run.rho, run.g  # noqa: B018
    return run


def load_runs(paths: Iterable[str | Path], *, require_complete: bool = False) -> list[Run]:
    """Load several run directories, sorted by outlet radius R."""
    runs = [load_run(p, require_complete=require_complete) for p in paths]
    return sorted(runs, key=lambda r: r.R)


# --------------------------------------------------------------------------------------------
# Profiles
# --------------------------------------------------------------------------------------------


def bin_edges(R: float, bins: int | Sequence[float]) -> np.ndarray:
    """Radial bin edges over [0, R]: ``bins`` equal-width bins (r_k = R k/n) or explicit edges."""
    if R <= 0 or not math.isfinite(R):
        raise ValueError(f"outlet radius R must be > 0, got {R}")
    if isinstance(bins, (int, np.integer)):
        if bins < 1:
            raise ValueError(f"bins must be >= 1, got {bins}")
        return np.linspace(0.0, R, int(bins) + 1)
    e = np.asarray(bins, dtype=float)
    if e.ndim != 1 or e.size < 2 or np.any(np.diff(e) <= 0) or e[0] < 0:
        raise ValueError("bin edges must be an increasing sequence of >= 2 values >= 0")
    return e


def _bin_frame(edges: np.ndarray) -> pl.DataFrame:
    nb = edges.size - 1
    return pl.DataFrame(
        {
            "bin": pl.Series(np.arange(nb), dtype=pl.UInt32),
            "r_lo": edges[:-1],
            "r_hi": edges[1:],
            "r_mid": 0.5 * (edges[:-1] + edges[1:]),
        }
    )


def velocity_profile(
    crossings: Table,
    R: float,
    bins: int | Sequence[float] = 12,
    window: tuple[float, float] | None = None,
) -> pl.DataFrame:
    """Azimuthally averaged vertical velocity v(r) at the outlet plane (paper Fig. 2a).

    For the crossings with ``window[0] <= time <= window[1]``, binned by r = √(x² + y²) into
    ``bins`` (bin k = [r_k, r_{k+1}), the last bin also holds r = R; crossings with r > R are
    dropped), each weighted by its direction d = ±1 (:func:`crossing_directions`; a table without
    the column keeps its rows with v_z < 0, all +1), with u = −v_z:

        v_k = Σ u / N_k,   N_k = Σ d   (net count, down − up),
        v_se_k = √(n_k/(n_k − 1) · Σ (u − v_k d)²) / N_k   (n_k crossings of either direction).

    This is the direction-weighted mean of the downward speed |v_z| (d·|v_z| = u): an upward
    crossing cancels the downward one that brought the sphere below the plane. With every
    crossing downward it is the plain mean per crossing (weighted by the number flux through the
    bin) with v_se = s/√n, and the same arithmetic as the engine's ``profiles.parquet``.

    Columns: bin, r_lo, r_hi, r_mid, r_mean (direction-weighted mean r of the crossings in the
    bin), v (m/s, > 0 downward), v_se, count (net, Int64). Bins with no net downward crossing have
    v = NaN; bins with one crossing v_se = NaN.
    """
    df = _frame(crossings, "crossings")
    _require(df, ["x", "y", "vz"] + (["time"] if window is not None else []), "crossings")
    edges = bin_edges(R, bins)
    if window is not None:
        t0, t1 = window
        df = df.filter((pl.col("time") >= t0) & (pl.col("time") <= t1))
    if "direction" not in df.columns:
        df = df.filter(pl.col("vz") < 0)
    d = crossing_directions(df).astype(float)
    if "r" in df.columns:
        r = df["r"].to_numpy().astype(float)
    else:
        r = np.hypot(df["x"].to_numpy(), df["y"].to_numpy())
    nb = edges.size - 1
    k = np.searchsorted(edges, r, side="right") - 1
    k[r == edges[-1]] = nb - 1
    keep = (k >= 0) & (k < nb)
    k, d, r = k[keep], d[keep], r[keep]
    u = -df["vz"].to_numpy().astype(float)[keep]
    n = np.bincount(k, minlength=nb).astype(float)
    net = np.bincount(k, weights=d, minlength=nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(net > 0, np.bincount(k, weights=u, minlength=nb) / net, math.nan)
        r_mean = np.where(net > 0, np.bincount(k, weights=d * r, minlength=nb) / net, math.nan)
        e = u - v[k] * d
        ss = np.bincount(k, weights=e * e, minlength=nb)
        se = np.where((n >= 2) & (net > 0), np.sqrt(n / (n - 1) * ss) / net, math.nan)
    return _bin_frame(edges).with_columns(
        pl.Series("r_mean", r_mean),
        pl.Series("v", v),
        pl.Series("v_se", se),
        pl.Series("count", np.rint(net).astype(np.int64), dtype=pl.Int64),
    ).select("bin", "r_lo", "r_hi", "r_mid", "r_mean", "v", "v_se", "count")


def packing_profile(packing: Table, window: tuple[float, float] | None = None) -> pl.DataFrame:
    """Volume fraction φ(r) averaged over snapshots (paper Fig. 3a).

    Per radial bin: φ = (1/N) Σ_snapshots φ_s, φ_se = s/√N (s with N − 1 in the denominator),
    N the number of snapshots (optionally only those with ``window[0] <= time <= window[1]``).
    Columns: bin, r_lo, r_hi, r_mid, phi, phi_se, snapshots.
    """
    df = _frame(packing, "packing")
    _require(df, ["bin", "r_lo", "r_hi", "r_mid", "phi"], "packing")
    if window is not None:
        _require(df, ["time"], "packing")
        t0, t1 = window
        df = df.filter((pl.col("time") >= t0 - 1e-9) & (pl.col("time") <= t1 + 1e-9))
    if df.height == 0:
        raise ValueError("packing: no snapshots (in the sampling window)")
    out = (
        df.group_by("bin")
        .agg(
            pl.col("r_lo").first(),
            pl.col("r_hi").first(),
            pl.col("r_mid").first(),
            phi=pl.col("phi").mean(),
            phi_sd=pl.col("phi").std(ddof=1),
            snapshots=pl.len().cast(pl.UInt64),
        )
        .sort("bin")
        .with_columns(
            (pl.col("phi_sd") / pl.col("snapshots").cast(pl.Float64).sqrt())
            .fill_null(math.nan)
            .alias("phi_se")
        )
    )
    return out.select("bin", "r_lo", "r_hi", "r_mid", "phi", "phi_se", "snapshots")


def split_profiles(profiles: Table) -> tuple[pl.DataFrame, pl.DataFrame]:
    """Split the Rust side's ``profiles.parquet`` into (velocity, packing) tables in this module's
    conventions: (bin, r_lo, r_hi, r_mid, v = −v_mean, v_se, count) and
    (bin, r_lo, r_hi, r_mid, phi, phi_se, snapshots)."""
    df = _frame(profiles, "profiles")
    _require(df, ["bin", "r_lo", "r_hi", "r_mid", "v_mean", "v_se", "v_count", "phi_mean", "phi_se"], "profiles")
    geo = ["bin", "r_lo", "r_hi", "r_mid"]
    v = df.select(*geo, (-pl.col("v_mean")).alias("v"), "v_se", pl.col("v_count").alias("count"))
    snaps = [pl.col("phi_snapshots").alias("snapshots")] if "phi_snapshots" in df.columns else []
    phi = df.select(*geo, pl.col("phi_mean").alias("phi"), "phi_se", *snaps)
    return v, phi


# --------------------------------------------------------------------------------------------
# Profile shape and the collapses (Eqs. 1 and 2)
# --------------------------------------------------------------------------------------------


def profile_shape(
    nu: float,
    x: np.ndarray | None = None,
    x_lo: np.ndarray | None = None,
    x_hi: np.ndarray | None = None,
) -> np.ndarray:
    """Scaling function f(x) = (1 − x²)^(1/ν), x = r/R (paper Eqs. 1 and 2; f = 0 for x ≥ 1).

    With ``x`` the function is evaluated at the points. With ``x_lo``/``x_hi`` it is the
    area-weighted average over the annuli x ∈ [x_lo, x_hi] (what a bin samples when its samples
    are uniform in area, as the prism columns are):

        ⟨f⟩ = [(1 − x_lo²)^(a+1) − (1 − x_hi²)^(a+1)] / ((a + 1)(x_hi² − x_lo²)),   a = 1/ν.
    """
    a = 1.0 / nu
    if x is not None:
        return np.clip(1.0 - np.asarray(x, dtype=float) ** 2, 0.0, None) ** a
    if x_lo is None or x_hi is None:
        raise ValueError("profile_shape needs x, or x_lo and x_hi")
    lo = np.clip(np.asarray(x_lo, dtype=float), 0.0, 1.0)
    hi = np.clip(np.asarray(x_hi, dtype=float), 0.0, 1.0)
    u_lo, u_hi = 1.0 - lo**2, 1.0 - hi**2
    den = (a + 1.0) * (u_lo - u_hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        avg = (u_lo ** (a + 1.0) - u_hi ** (a + 1.0)) / den
    pt = np.clip(1.0 - (0.5 * (lo + hi)) ** 2, 0.0, None) ** a
    return np.where(u_lo - u_hi > 1e-12, avg, pt)


@dataclass(frozen=True)
class _Prepared:
    R: float
    y: np.ndarray
    se: np.ndarray
    x: np.ndarray | None  # point positions r/R (mode "point")
    x_lo: np.ndarray | None  # bin edges r/R (mode "bin")
    x_hi: np.ndarray | None
    x_plot: np.ndarray  # r/R shown in the collapse
    used: np.ndarray  # which rows of the input enter the fit
    rows: pl.DataFrame  # the input rows, in order


def _prepare(
    R: float,
    df: pl.DataFrame,
    value: str,
    se: str,
    at: str,
    r_max_over_R: float,
    min_count: int,
    name: str,
    r_access: float | None = None,
) -> _Prepared:
    df = _frame(df, name)
    _require(df, [value, se], name)
    if R <= 0 or not math.isfinite(R):
        raise ValueError(f"{name}: outlet radius R must be > 0, got {R}")
    if at == "r_mean" and "r_mean" not in df.columns:
        at = "r_mid"
    if at == "bin":
        _require(df, ["r_lo", "r_hi"], name)
        pos = 0.5 * (df["r_lo"].to_numpy() + df["r_hi"].to_numpy())
    elif at in ("r_mid", "r_mean"):
        _require(df, [at], name)
        pos = df[at].to_numpy().astype(float)
    else:
        raise ValueError(f"{name}: at must be 'bin', 'r_mid' or 'r_mean', got {at!r}")
    y = df[value].to_numpy().astype(float)
    s = df[se].to_numpy().astype(float)
    used = np.isfinite(y) & np.isfinite(s) & (s > 0) & np.isfinite(pos) & (pos / R <= r_max_over_R)
    if min_count > 0 and "count" in df.columns:
        used &= df["count"].to_numpy() >= min_count
    x_plot = pos / R
    if at == "bin":
        lo = df["r_lo"].to_numpy().astype(float)
        hi = df["r_hi"].to_numpy().astype(float)
        if r_access is not None:
            # Samples exist only at r <= r_access: average over the accessible part of the bin; a
            # bin beyond it (samples just past r_access) is evaluated at its mean sample radius.
            hi = np.minimum(hi, r_access)
            beyond = hi <= lo
            if beyond.any():
                rm = df["r_mean"].to_numpy().astype(float) if "r_mean" in df.columns else 0.5 * (lo + hi)
                lo = np.where(beyond, rm, lo)
                hi = np.where(beyond, rm, hi)
        x_plot = 0.5 * (lo + hi) / R
        x_lo = lo[used] / R
        x_hi = hi[used] / R
        x = None
    else:
        x_lo = x_hi = None
        x = x_plot[used]
    return _Prepared(R, y[used], s[used], x, x_lo, x_hi, x_plot, used, df)


def _shape_of(p: _Prepared, nu: float) -> np.ndarray:
    if p.x is not None:
        return profile_shape(nu, x=p.x)
    return profile_shape(nu, x_lo=p.x_lo, x_hi=p.x_hi)


def fit_profile(
    R: float,
    profile: Table,
    value: str = "v",
    se: str | None = None,
    *,
    nu: float | None = None,
    nu0: float = 2.0,
    at: str = "bin",
    r_max_over_R: float = 1.0,
    min_count: int = 0,
    r_access: float | None = None,
) -> Fit:
    """Fit one radial profile to y(r) = A (1 − (r/R)²)^(1/ν) (paper Eqs. 1 and 2).

    ``value``/``se`` name the columns (``se`` defaults to ``value + "_se"``); ``nu`` fixes ν
    (then only A is fitted), otherwise ν is fitted from ``nu0``. ``at`` chooses how the model
    meets a bin: ``"bin"`` (area-weighted average over [r_lo, min(r_hi, r_access)], see
    :func:`profile_shape`), ``"r_mid"`` or ``"r_mean"`` (evaluated at that radius; ``"r_mean"``
    falls back to ``"r_mid"`` when absent). Bins with r/R above ``r_max_over_R``, a ``count``
    below ``min_count``, or no finite positive SE are left out.
    Parameters: A (the profile's value at r = 0, i.e. v(0) or φ(0)) and nu.
    """
    se = se or f"{value}_se"
    p = _prepare(R, _frame(profile, "profile"), value, se, at, r_max_over_R, min_count, "profile", r_access)
    what = f"profile fit at R = {R:g} m"
    a0 = float(p.y[np.argmin(p.x if p.x is not None else p.x_lo)]) if p.y.size else 1.0
    if nu is not None:
        text = f"y = A (1 - (r/R)^2)^(1/{nu:g})"
        popt, pcov, chi2 = _fit(
            what, text, lambda i, A: A * _shape_of(p, nu)[i], p.y, p.se, ["A"], [a0], points="bins"
        )
        return _make_fit(text, ["A"], popt, pcov, chi2, p.y.size, extra={"nu_fixed": nu})
    text = "y = A (1 - (r/R)^2)^(1/nu)"
    popt, pcov, chi2 = _fit(
        what,
        text,
        lambda i, A, n_: A * _shape_of(p, n_)[i],
        p.y,
        p.se,
        ["A", "nu"],
        [a0, nu0],
        bounds=([0.0, 0.05], [np.inf, 1e3]),
        points="bins",
    )
    return _make_fit(text, ["A", "nu"], popt, pcov, chi2, p.y.size)


def _collapse(
    profiles: Sequence[tuple[float, Table]],
    value: str,
    se: str,
    nu0: float,
    at: str,
    r_max_over_R: float,
    min_count: int,
    label: str,
    r_p: float | None = None,
) -> Fit:
    if len(profiles) == 0:
        raise ValueError(f"{label} collapse: no profiles")
    preps = [
        _prepare(
            float(R),
            _frame(df, f"{label} profile"),
            value,
            se,
            at,
            r_max_over_R,
            min_count,
            f"{label} profile at R = {R}",
            None if r_p is None else float(R) - r_p,
        )
        for R, df in profiles
    ]
    for p in preps:
        if p.y.size == 0:
            raise ValueError(f"{label} collapse: the profile at R = {p.R:g} m has no usable bins")
    m = len(preps)
    y = np.concatenate([p.y for p in preps])
    s = np.concatenate([p.se for p in preps])
    sizes = [p.y.size for p in preps]
    starts = np.cumsum([0] + sizes)

    def model(i: np.ndarray, *par: float) -> np.ndarray:
        nu = par[-1]
        out = np.concatenate([par[j] * _shape_of(p, nu) for j, p in enumerate(preps)])
        return out[i]

    a0 = []
    for p in preps:
        order = np.argsort(p.x if p.x is not None else p.x_lo)
        a0.append(float(np.mean(p.y[order[: min(3, order.size)]])) or 1.0)
    text = f"{label}(r) = A_R (1 - (r/R)^2)^(1/nu), one nu shared by all R"
    names = [f"A{j}" for j in range(m)] + ["nu"]
    popt, pcov, chi2 = _fit(
        f"{label} collapse",
        text,
        model,
        y,
        s,
        names,
        a0 + [nu0],
        bounds=([0.0] * m + [0.05], [np.inf] * m + [1e3]),
        points="bins (over all radii)",
    )
    e = _errors(pcov)
    nu, nu_se = float(popt[-1]), float(e[-1])
    # Per-R table: amplitude from the joint fit and ν from each profile alone.
    pulls = (y - model(np.arange(y.size), *popt)) / s
    nu_i, nu_i_se, chi_i = [], [], []
    for j, p in enumerate(preps):
        try:
            sub = _fit(
                f"{label} profile at R = {p.R:g} m",
                f"{label}(r) = A (1 - (r/R)^2)^(1/nu)",
                lambda i, A, n_, p=p: A * _shape_of(p, n_)[i],
                p.y,
                p.se,
                ["A", "nu"],
                [popt[j], nu],
                bounds=([0.0, 0.05], [np.inf, 1e3]),
            )
            se_sub = _errors(sub[1])
            nu_i.append(float(sub[0][1]))
            nu_i_se.append(float(se_sub[1]))
        except ValueError:
            nu_i.append(math.nan)
            nu_i_se.append(math.nan)
        chi_i.append(float(np.sum(pulls[starts[j] : starts[j + 1]] ** 2)))
    z = f"{label}0"
    per_r = pl.DataFrame(
        {
            "R": [p.R for p in preps],
            z: popt[:m],
            f"{z}_se": e[:m],
            f"nu_{label}_R": nu_i,
            f"nu_{label}_R_se": nu_i_se,
            "bins_used": pl.Series(sizes, dtype=pl.UInt32),
            "chi2": chi_i,
        }
    )
    rows = []
    for j, p in enumerate(preps):
        yy = p.rows[value].to_numpy().astype(float)
        ss = p.rows[se].to_numpy().astype(float)
        rows.append(
            pl.DataFrame(
                {
                    "R": np.full(yy.size, p.R),
                    "r_over_R": p.x_plot,
                    f"{label}_over_{z}": yy / popt[j],
                    "err": ss / popt[j],
                    "used": p.used,
                }
            )
        )
    collapsed = pl.concat(rows)
    return Fit(
        model=text,
        params={"nu": nu},
        errors={"nu": nu_se},
        chi2=chi2,
        dof=y.size - len(names),
        n=int(y.size),
        cov=pcov,
        extra={"radii": float(m)},
        tables={"per_R": per_r, "collapsed": collapsed},
    )


def collapse_velocity(
    profiles: Sequence[tuple[float, Table]],
    *,
    r_p: float | None = None,
    at: str = "bin",
    r_max_over_R: float = 1.0,
    min_count: int = 10,
    nu0: float = 2.0,
) -> Fit:
    """Collapse of v(r) (paper Eq. 1, Fig. 2b): v(r)/v(0) = (1 − (r/R)²)^(1/ν_v); paper ν_v = 2.

    ``profiles`` is a list of (R, table) with columns v, v_se, r_lo, r_hi (and r_mean, count),
    as from :func:`velocity_profile`. One joint weighted fit of all profiles with one amplitude
    v(0)_R per radius and one shared ν: v(0) per R is this fit's amplitude (it uses every bin, so it
    is better determined than the innermost bins alone). The model of a bin is the area-weighted
    average of the scaling function over the bin (``at="bin"``; exact when crossings are uniform
    in area within a bin, unbiased where evaluating at the bin centre or mean radius is not).
    A sphere's centre crosses only at r ≤ R − r_p: with the particle radius ``r_p`` each bin is
    averaged over its part below R − r_p, and a bin beyond it (spheres squeezing past the rim) is
    evaluated at its mean crossing radius. Bins with fewer than ``min_count`` crossings are left
    out.

    Returns a :class:`Fit` with params ``nu``; tables ``per_R`` (R, v0, v0_se from the joint fit,
    nu_v_R ± nu_v_R_se from each profile fitted alone, bins_used, chi2) and ``collapsed`` (R,
    r_over_R, v_over_v0, err = v_se/v(0), used). The errors on v/v(0) leave out the error of v(0),
    which is common to a whole profile.
    """
    return _collapse(profiles, "v", "v_se", nu0, at, r_max_over_R, min_count, "v", r_p)


def collapse_packing(
    profiles: Sequence[tuple[float, Table]],
    *,
    at: str = "bin",
    r_max_over_R: float = 1.0,
    min_count: int = 0,
    nu0: float = 4.0,
) -> Fit:
    """Collapse of φ(r) (paper Eq. 2, Fig. 3b): φ(r)/φ(0) = (1 − (r/R)²)^(1/ν_φ); paper ν_φ = 4.

    ``profiles`` is a list of (R, table) with columns phi, phi_se, r_lo, r_hi, as from
    :func:`packing_profile`. Same joint fit as :func:`collapse_velocity` (amplitudes φ(0)_R, one
    shared ν). The prism columns are uniform in area, so the model of a bin is the exact
    area-weighted average of the scaling function over the bin (``at="bin"``). The paper notes the
    scaling fails very close to the border; ``r_max_over_R`` < 1 leaves those bins out.

    Returns a :class:`Fit` with params ``nu``; tables ``per_R`` (R, phi0, phi0_se, nu_phi_R,
    nu_phi_R_se, bins_used, chi2) and ``collapsed`` (R, r_over_R, phi_over_phi0, err, used).
    """
    return _collapse(profiles, "phi", "phi_se", nu0, at, r_max_over_R, min_count, "phi")


# --------------------------------------------------------------------------------------------
# Scalings with R
# --------------------------------------------------------------------------------------------


def v0_vs_sqrt2gR(R: ArrayLike, v0: ArrayLike, v0_se: ArrayLike, g: float) -> Fit:
    """v(0) against the free-fall scale √(2gR) (paper Eq. 1, inset of Fig. 2b).

    Fits v(0) = c √(2gR) (weighted, one parameter c; paper: v(0) within 10 % of √(2gR), c ≈ 1).
    Table ``per_R``: R, v0, v0_se, sqrt_2gR, ratio = v0/√(2gR), ratio_se, within_10pct.
    """
    R_, v, s = _arr(R, "R"), np.abs(_arr(v0, "v0")), _arr(v0_se, "v0_se")
    _same_len(R=R_, v0=v, v0_se=s)
    if g <= 0:
        raise ValueError(f"g must be > 0, got {g}")
    scale = np.sqrt(2.0 * g * R_)
    text = "v(0) = c sqrt(2 g R)"
    popt, pcov, chi2 = _fit("v(0) vs sqrt(2gR)", text, lambda i, c: c * scale[i], v, s, ["c"], [1.0], points="radii")
    ratio = v / scale
    table = pl.DataFrame(
        {
            "R": R_,
            "v0": v,
            "v0_se": s,
            "sqrt_2gR": scale,
            "ratio": ratio,
            "ratio_se": s / scale,
            "within_10pct": np.abs(ratio - 1.0) <= 0.10,
        }
    )
    return _make_fit(text, ["c"], popt, pcov, chi2, v.size, tables={"per_R": table})


def phi0_model(R: ArrayLike | float, phi_inf: float, alpha: float, beta: float) -> np.ndarray:
    """φ(0)(R) = φ∞ (1 − α e^(−R/β)) (prefactor of paper Eq. 2)."""
    return phi_inf * (1.0 - alpha * np.exp(-np.asarray(R, dtype=float) / beta))


def fit_phi0(R: ArrayLike, phi0: ArrayLike, phi0_se: ArrayLike) -> Fit:
    """Fit φ(0)(R) = φ∞ (1 − α e^(−R/β)) (paper Eq. 2) for φ∞, α, β (β in metres).

    Needs at least 3 radii. The start is found by variable projection: for β on a logarithmic grid
    the model is linear in (φ∞, φ∞ α), which is solved exactly; the best β starts the full fit.
    """
    R_, y, s = _arr(R, "R"), _arr(phi0, "phi0"), _arr(phi0_se, "phi0_se")
    _same_len(R=R_, phi0=y, phi0_se=s)
    text = "phi(0) = phi_inf (1 - alpha exp(-R/beta))"
    if y.size < 3:
        raise ValueError(f"phi(0)(R) fit: fitting 3 parameters (phi_inf, alpha, beta) needs at least 3 radii, got {y.size}")
    if np.any(~np.isfinite(s)) or np.any(s <= 0):
        raise ValueError("phi(0)(R) fit: standard errors must be finite and > 0")
    w = 1.0 / s**2
    best = (math.inf, float(np.max(y)), 0.0, float(np.median(R_)))
    span = max(float(np.max(R_)), 1e-12)
    for beta in np.geomspace(span / 200.0, span * 50.0, 400):
        e = np.exp(-R_ / beta)
        X = np.stack([np.ones_like(e), e], axis=1) * np.sqrt(w)[:, None]
        coef, *_ = np.linalg.lstsq(X, y * np.sqrt(w), rcond=None)
        chi2 = float(np.sum(w * (y - coef[0] - coef[1] * e) ** 2))
        if chi2 < best[0] and coef[0] > 0:
            best = (chi2, float(coef[0]), float(-coef[1] / coef[0]), float(beta))
    _, a, al, b = best
    popt, pcov, chi2 = _fit(
        "phi(0)(R) fit",
        text,
        lambda i, pi, al_, be: phi0_model(R_, pi, al_, be)[i],
        y,
        s,
        ["phi_inf", "alpha", "beta"],
        [a, al, b],
        bounds=([0.0, -np.inf, 1e-9 * span], [np.inf, np.inf, np.inf]),
        points="radii",
    )
    return _make_fit(text, ["phi_inf", "alpha", "beta"], popt, pcov, chi2, y.size)


def eq3_constant(nu_v: float, nu_phi: float, c: float = 1.0) -> float:
    """The constant of the 3D Eq. 3 predicted by the profile shapes.

    With v(r) = c √(2gR) (1 − x²)^(1/ν_v) and φ(r) = φ(0) (1 − x²)^(1/ν_φ), x = r/R,
    W = ρ ∫₀^R φ v 2πr dr = ρ φ(0) c √(2gR) π R² / (1 + 1/ν_v + 1/ν_φ), i.e.

        C = π √2 c / (1 + 1/ν_v + 1/ν_φ)    (= 2.539 for the paper's ν_v = 2, ν_φ = 4, c = 1).
    """
    return math.pi * math.sqrt(2.0) * c / (1.0 + 1.0 / nu_v + 1.0 / nu_phi)


def w_eq3_model(R: ArrayLike | float, C: float, rho: float, g: float, phi0: ArrayLike | float) -> np.ndarray:
    """W = C ρ √g φ(0) R^(5/2) (3D form of paper Eq. 3; φ(0) = φ∞ (1 − α e^(−R/β)))."""
    R_ = np.asarray(R, dtype=float)
    return C * rho * math.sqrt(g) * np.asarray(phi0, dtype=float) * R_**2.5


def _w_inputs(R: ArrayLike, W: ArrayLike, W_se: ArrayLike, rho: float, g: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    R_, w, s = _arr(R, "R"), _arr(W, "W"), _arr(W_se, "W_se")
    _same_len(R=R_, W=w, W_se=s)
    if rho <= 0 or g <= 0:
        raise ValueError(f"rho and g must be > 0, got rho = {rho}, g = {g}")
    return R_, w, s


def fit_w_eq3(
    R: ArrayLike,
    W: ArrayLike,
    W_se: ArrayLike,
    rho: float,
    g: float,
    phi_inf: float,
    alpha: float,
    beta: float,
    *,
    phi0_cov: np.ndarray | None = None,
) -> Fit:
    """Fit the 3D form of paper Eq. 3, W = C ρ √g φ∞ (1 − α e^(−R/β)) R^(5/2), for C.

    The paper's Eq. 3 is the 2D law W = C″ √g φ∞ [1 − α e^(−R/β)] R^(3/2); in 3D the integral of
    φ v over the circular outlet gives R^(5/2) (paper, Discussion). ρ is written out so that C is
    dimensionless with W in kg/s; no π is taken out of C (compare :func:`eq3_constant`).
    φ∞, α, β come from :func:`fit_phi0` and are held fixed. ``errors["C"]`` is the statistical
    error from W_se; with ``phi0_cov`` (the 3×3 covariance of φ∞, α, β) ``extra`` also holds
    ``C_err_phi0`` (the error propagated from φ∞, α, β) and ``C_err_total`` (both in quadrature).
    """
    R_, w, s = _w_inputs(R, W, W_se, rho, g)
    text = "W = C rho sqrt(g) phi_inf (1 - alpha exp(-R/beta)) R^(5/2)"

    def solve(pi: float, al: float, be: float) -> tuple[np.ndarray, np.ndarray, float]:
        base = w_eq3_model(R_, 1.0, rho, g, phi0_model(R_, pi, al, be))
        c0 = float(np.sum(w * base / s**2) / np.sum(base**2 / s**2))
        return _fit("W Eq. 3 fit", text, lambda i, C: C * base[i], w, s, ["C"], [c0], points="radii")

    popt, pcov, chi2 = solve(phi_inf, alpha, beta)
    extra: dict[str, float] = {}
    if phi0_cov is not None:
        cov = np.asarray(phi0_cov, dtype=float)
        theta = np.array([phi_inf, alpha, beta])
        jac = np.zeros(3)
        for k in range(3):
            h = 1e-6 * max(abs(theta[k]), 1e-6)
            tp, tm = theta.copy(), theta.copy()
            tp[k] += h
            tm[k] -= h
            jac[k] = (solve(*tp)[0][0] - solve(*tm)[0][0]) / (2 * h)
        var = float(jac @ cov @ jac)
        extra["C_err_phi0"] = math.sqrt(var) if var >= 0 else math.nan
        extra["C_err_total"] = math.hypot(math.sqrt(pcov[0, 0]), extra["C_err_phi0"])
    extra.update(phi_inf=phi_inf, alpha=alpha, beta=beta)
    return _make_fit(text, ["C"], popt, pcov, chi2, w.size, extra=extra)


def fit_w_eq3_measured_phi0(
    R: ArrayLike,
    W: ArrayLike,
    W_se: ArrayLike,
    rho: float,
    g: float,
    phi0: ArrayLike,
    phi0_se: ArrayLike,
) -> Fit:
    """Fit W = C ρ √g φ(0)_R R^(5/2) with the measured φ(0) of each radius instead of the
    φ∞ (1 − α e^(−R/β)) fit (usable with fewer than 3 radii).

    The error of φ(0) enters each point's σ: σ_W,eff² = W_se² + (W φ0_se/φ0)².
    """
    R_, w, s = _w_inputs(R, W, W_se, rho, g)
    p0, ps = _arr(phi0, "phi0"), _arr(phi0_se, "phi0_se")
    _same_len(R=R_, phi0=p0, phi0_se=ps)
    text = "W = C rho sqrt(g) phi(0)_R R^(5/2)"
    base = w_eq3_model(R_, 1.0, rho, g, p0)
    sig = np.sqrt(s**2 + (w * ps / p0) ** 2)
    c0 = float(np.sum(w * base / sig**2) / np.sum(base**2 / sig**2)) if base.size else 1.0
    popt, pcov, chi2 = _fit("W Eq. 3 fit (measured phi(0))", text, lambda i, C: C * base[i], w, sig, ["C"], [c0], points="radii")
    table = pl.DataFrame({"R": R_, "W": w, "W_se": s, "reduced": w / base, "reduced_se": sig / base})
    return _make_fit(text, ["C"], popt, pcov, chi2, w.size, tables={"per_R": table})


def beverloo_model(R: ArrayLike | float, C: float, k: float, rho: float, phi_b: float, g: float, d: float) -> np.ndarray:
    """Beverloo's law W = C ρ φ_b √g (2R − k d)^(5/2) (paper ref. 1; 0 where 2R ≤ k d)."""
    D = np.clip(2.0 * np.asarray(R, dtype=float) - k * d, 0.0, None)
    return C * rho * phi_b * math.sqrt(g) * D**2.5


def fit_beverloo(
    R: ArrayLike,
    W: ArrayLike,
    W_se: ArrayLike,
    rho: float,
    phi_b: float,
    g: float,
    d: float,
) -> Fit:
    """Fit Beverloo's law W = C ρ φ_b √g (2R − k d)^(5/2) for C and k (d the particle diameter;
    φ_b the bulk volume fraction, the paper's φ_bulk = 0.64 by default in :func:`analyze`).

    Needs at least 2 radii; k is bounded so that 2R − k d > 0 at every R. The start is a grid over
    k with C solved linearly at each k.
    """
    R_, w, s = _w_inputs(R, W, W_se, rho, g)
    if d <= 0 or phi_b <= 0:
        raise ValueError(f"d and phi_b must be > 0, got d = {d}, phi_b = {phi_b}")
    text = "W = C rho phi_b sqrt(g) (2R - k d)^(5/2)"
    if w.size < 2:
        raise ValueError(f"Beverloo fit: fitting 2 parameters (C, k) needs at least 2 radii, got {w.size}")
    k_max = float(np.min(2.0 * R_) / d) * (1.0 - 1e-6)
    best = (math.inf, 1.0, 0.0)
    for k in np.linspace(min(-5.0, k_max - 10.0), k_max * (1 - 1e-3), 600):
        base = beverloo_model(R_, 1.0, k, rho, phi_b, g, d)
        if np.any(base <= 0):
            continue
        c = float(np.sum(w * base / s**2) / np.sum(base**2 / s**2))
        chi2 = float(np.sum(((w - c * base) / s) ** 2))
        if chi2 < best[0]:
            best = (chi2, c, float(k))
    popt, pcov, chi2 = _fit(
        "Beverloo fit",
        text,
        lambda i, C, k: beverloo_model(R_, C, k, rho, phi_b, g, d)[i],
        w,
        s,
        ["C", "k"],
        [best[1], best[2]],
        bounds=([0.0, -np.inf], [np.inf, k_max]),
        points="radii",
    )
    return _make_fit(text, ["C", "k"], popt, pcov, chi2, w.size, extra={"phi_b": phi_b, "d": d})


# --------------------------------------------------------------------------------------------
# Sweep over radii
# --------------------------------------------------------------------------------------------


def _run_w(run: Run) -> tuple[float, float]:
    """W ± SE from run.json, else the net m N / T ± m √n / T from the crossings in the window
    (N = down − up, n = down + up: the variance of a difference of two independent Poisson
    counts is the sum of their means)."""
    w, se = run.result("w_kg_s"), run.result("w_se_kg_s")
    if math.isfinite(w) and math.isfinite(se):
        return w, se
    if run.crossings is None:
        raise ValueError(f"{run.path}: no results.w_kg_s in run.json and no crossings.parquet")
    t0, t1 = run.window
    c = run.crossings.filter((pl.col("time") >= t0) & (pl.col("time") <= t1))
    if "direction" not in c.columns:
        c = c.filter(pl.col("vz") < 0)
    d = crossing_directions(c)
    N, n, T, m = int(d.sum()), d.size, t1 - t0, run.particle_mass
    return m * N / T, m * math.sqrt(max(n, 1)) / T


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
    "path": pl.String,
}


def sweep_row(run: Run) -> dict[str, Any]:
    """One row of :func:`sweep_table` (the columns of :data:`SWEEP_SCHEMA`)."""
    w, wse = _run_w(run)
    return {
        "R": run.R,
        "R_over_d": run.R / run.d,
        "W": w,
        "W_se": wse,
        "W_prof": run.result("w_from_profiles_kg_s"),
        "W_prof_se": run.result("w_from_profiles_se_kg_s"),
        "v0": abs(run.result("v0_m_s")),
        "v0_se": run.result("v0_se_m_s"),
        "phi0": run.result("phi0"),
        "phi0_se": run.result("phi0_se"),
        "sqrt_2gR": math.sqrt(2.0 * run.g * run.R),
        "path": str(run.path),
    }


def sweep_table(runs: Sequence[Run]) -> pl.DataFrame:
    """One row per run, sorted by R, from each ``run.json``.

    Columns: R (m), R_over_d, W, W_se (kg/s, counted crossings; from the crossings when run.json
    lacks them), W_prof, W_prof_se (kg/s, ρ ∫ φ v 2πr dr from the Rust profiles), v0, v0_se (m/s,
    downward speed at the centre as the Rust side measured it), phi0, phi0_se (innermost bin),
    sqrt_2gR (m/s), path.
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
    v_profiles: list[tuple[float, pl.DataFrame]] = field(repr=False)
    phi_profiles: list[tuple[float, pl.DataFrame]] = field(repr=False)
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
    eq3_constant_from_profiles: tuple[float, float] | None = None
    skipped: dict[str, str] = field(default_factory=dict)
    #: Several seeds per scene: W's spread across seeds per scene
    #: (:func:`siloflow.ensemble.ensemble_table`), else None.
    ensemble: pl.DataFrame | None = field(default=None, repr=False)
    #: Which W errors the W(R) fits used: "blocking" (each run's) or "ensemble" (the spread
    #: across seeds of the run's scene, where it has several).
    w_errors: str = "blocking"

    def fits(self) -> dict[str, Fit]:
        """The fits that were done, by name."""
        names = ["v_collapse", "phi_collapse", "v0_scaling", "phi0_fit", "w_eq3", "w_eq3_measured_phi0", "beverloo"]
        return {n: getattr(self, n) for n in names if getattr(self, n) is not None}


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
            raise ValueError(f"{r.path}: density, gravity or particle size differ from {runs[0].path}")
    sweep = sweep_table(runs)
    v_prof = [(r.R, r.velocity_profile()) for r in runs]
    phi_prof = [(r.R, r.packing_profile()) for r in runs]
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
        from .ensemble import ensemble_errors, ensemble_table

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
    else:
        skipped["v0_scaling"] = "needs the velocity collapse (skipped)"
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
    else:
        for n in ("phi0_fit", "w_eq3", "w_eq3_measured_phi0"):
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
        c_pred = (c0, math.sqrt(var))
    # Per-R fitted values next to the run.json summary.
    extra_cols = []
    if vc is not None:
        t = vc.tables["per_R"]
        extra_cols += [t["v0"].alias("v0_fit"), t["v0_se"].alias("v0_fit_se"), t["nu_v_R"], t["nu_v_R_se"]]
    if pc is not None:
        t = pc.tables["per_R"]
        extra_cols += [t["phi0"].alias("phi0_fit"), t["phi0_se"].alias("phi0_fit_se"), t["nu_phi_R"], t["nu_phi_R_se"]]
    if extra_cols:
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
        eq3_constant_from_profiles=c_pred,
        skipped=skipped,
        ensemble=ens,
        w_errors=w_errors,
    )
