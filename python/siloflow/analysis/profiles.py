"""Radial profiles at the outlet from a run's raw tables: v(r) from the crossings (paper Fig. 2a),
φ(r) from the packing snapshots (Fig. 3a), and the engine's own ``profiles.parquet`` split into
the two in this package's conventions."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import polars as pl

from siloflow import _core
from siloflow._typing import Array
from siloflow.analysis.frames import Table, _frame, _require, crossing_directions
from siloflow.analysis.results import Estimate

__all__ = ["bin_edges", "outlet_mean_phi", "packing_profile", "split_profiles", "velocity_profile"]


def bin_edges(R: float, bins: int | Sequence[float]) -> Array:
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


def _bin_frame(edges: Array) -> pl.DataFrame:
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

    For the crossings with ``window[0] <= time < window[1]`` (the engine's window [t0, t1)),
    binned by r = √(x² + y²) into ``bins`` (bin k = [r_k, r_{k+1}), the last bin also holds r = R; crossings with r > R are
    dropped), each weighted by its direction d = ±1 (:func:`crossing_directions`; a table without
    the column keeps its rows with v_z < 0, all +1), with u = −v_z:

        v_k = Σ u / N_k,   N_k = Σ d   (net count, down − up),
        v_se_k = √(n_k/(n_k − 1) · Σ (u − v_k d)²) / N_k   (n_k crossings of either direction).

    This is the direction-weighted mean of the downward speed |v_z| (d·|v_z| = u): an upward
    crossing cancels the downward one that brought the sphere below the plane. With every
    crossing downward it is the plain mean per crossing (weighted by the number flux through the
    bin) with v_se = s/√n. The numbers are the engine's (dem-sampling's ``velocity_profile``,
    through ``siloflow._core``), with the sign flipped; the engine's ``profiles.parquet`` adds
    batch-means SEs over time.

    Columns: bin, r_lo, r_hi, r_mid, r_mean (direction-weighted mean r of the crossings in the
    bin), v (m/s, > 0 downward), v_se, count (net, Int64). Bins with no net downward crossing have
    v = NaN; bins with one crossing v_se = NaN.
    """
    df = _frame(crossings, "crossings")
    _require(df, ["x", "y", "vz"] + (["time"] if window is not None else []), "crossings")
    edges = bin_edges(R, bins)
    if window is not None:
        t0, t1 = window
        df = df.filter((pl.col("time") >= t0) & (pl.col("time") < t1))
    if "direction" not in df.columns:
        df = df.filter(pl.col("vz") < 0)
    d = crossing_directions(df).astype(float)
    if "r" in df.columns:
        r = df["r"].to_numpy().astype(float)
    else:
        r = np.hypot(df["x"].to_numpy(), df["y"].to_numpy())
    vz = df["vz"].to_numpy().astype(float)
    # The engine's v(r) (dem-sampling's velocity_profile), here as the downward speed v = −v_z.
    p = _core.velocity_profile(r.tolist(), vz.tolist(), d.astype(np.int64).tolist(), edges.tolist())
    v = -np.asarray(p["mean"], dtype=float)
    se = np.asarray(p["se"], dtype=float)
    r_mean = np.asarray(p["r_mean"], dtype=float)
    net = np.asarray(p["count"], dtype=np.int64)
    return _bin_frame(edges).with_columns(
        pl.Series("r_mean", r_mean),
        pl.Series("v", v),
        pl.Series("v_se", se),
        pl.Series("count", net, dtype=pl.Int64),
    ).select("bin", "r_lo", "r_hi", "r_mid", "r_mean", "v", "v_se", "count")


def _snapshots_in(packing: Table, columns: list[str], window: tuple[float, float] | None) -> pl.DataFrame:
    """The packing table with ``columns`` required, only the snapshots with
    ``window[0] − 1e-9 <= time <= window[1] + 1e-9`` when a window is given."""
    df = _frame(packing, "packing")
    _require(df, columns, "packing")
    if window is not None:
        _require(df, ["time"], "packing")
        t0, t1 = window
        df = df.filter((pl.col("time") >= t0 - 1e-9) & (pl.col("time") <= t1 + 1e-9))
    return df


def packing_profile(packing: Table, window: tuple[float, float] | None = None) -> pl.DataFrame:
    """Volume fraction φ(r) averaged over snapshots (paper Fig. 3a).

    Per radial bin: φ = (1/N) Σ_snapshots φ_s, φ_se = s/√N (s with N − 1 in the denominator),
    N the number of snapshots with a value in the bin (NaN marks an empty bin and is skipped, as
    in the engine: dem-sampling's ``ProfileAccumulator`` through ``siloflow._core``), optionally
    only the snapshots with ``window[0] − 1e-9 <= time <= window[1] + 1e-9`` (a snapshot is an
    instant; the one at the window's end belongs to it).
    Columns: bin, r_lo, r_hi, r_mid, phi, phi_se, snapshots.
    """
    df = _snapshots_in(packing, ["bin", "r_lo", "r_hi", "r_mid", "phi"], window)
    if df.height == 0:
        raise ValueError("packing: no snapshots (in the sampling window)")
    geo = (
        df.group_by("bin")
        .agg(pl.col("r_lo").first(), pl.col("r_hi").first(), pl.col("r_mid").first())
        .sort("bin")
    )
    bins = geo["bin"].to_numpy().astype(np.int64)
    # One row of the table per snapshot (without a snapshot column, the k-th row of each bin).
    if "snapshot" in df.columns:
        _, row = np.unique(df["snapshot"].to_numpy(), return_inverse=True)
    else:
        row = df.select(pl.int_range(pl.len()).over("bin"))[:, 0].to_numpy()
    row = np.asarray(row, dtype=np.int64).ravel()
    col = np.searchsorted(bins, df["bin"].to_numpy().astype(np.int64))
    table = np.full((int(row.max()) + 1, bins.size), math.nan)
    table[row, col] = df["phi"].to_numpy().astype(float)
    p = _core.snapshot_profile(table.tolist())
    return geo.with_columns(
        pl.Series("phi", np.asarray(p["mean"], dtype=float)),
        pl.Series("phi_se", np.asarray(p["se"], dtype=float)),
        pl.Series("snapshots", np.asarray(p["counts"], dtype=np.uint64), dtype=pl.UInt64),
    ).select("bin", "r_lo", "r_hi", "r_mid", "phi", "phi_se", "snapshots")


def outlet_mean_phi(packing: Table, R: float, window: tuple[float, float] | None = None) -> Estimate:
    """The mean volume fraction over the outlet disk, ⟨φ⟩ = Σ A_i φ_i / Σ A_i over the radial bins
    inside R (A_i = π (r_hi² − r_lo²)), per snapshot, then averaged over the snapshots (in
    ``window``, as :func:`packing_profile`); SE = s/√N over the N snapshots, the convention of
    φ(r)'s own SE. Each snapshot's mean is taken over its non-empty bins (NaN skipped). The paper
    compares it with the bulk φ = 0.64.
    """
    df = _snapshots_in(packing, ["bin", "r_lo", "r_hi", "phi"], window)
    df = df.filter((pl.col("r_hi") <= R * (1.0 + 1e-9)) & pl.col("phi").is_not_nan())
    if df.height == 0:
        raise ValueError("outlet mean phi: no packing snapshots with bins inside R (in the sampling window)")
    key = "snapshot" if "snapshot" in df.columns else "time"
    _require(df, [key], "packing")
    area = math.pi * (pl.col("r_hi") ** 2 - pl.col("r_lo") ** 2)
    per = df.group_by(key).agg(((area * pl.col("phi")).sum() / area.sum()).alias("m"))["m"].to_numpy()
    n = per.size
    se = float(np.std(per, ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    return Estimate(float(np.mean(per)), se)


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
