"""Seed ensembles: W's error from the spread across independent realisations.

A run's blocking SE estimates W's error from the correlations inside one run; runs that differ
only in the seed measure the real scatter. For a group of n ≥ 2 runs of one scene with W_i and
blocking SE s_i:

* ``W_mean`` = Σ W_i / n;
* ``W_seed_sd`` = √(Σ (W_i − W_mean)² / (n − 1)), the SE of one run's W from the spread;
* ``W_mean_se`` = W_seed_sd / √n, the SE of ``W_mean``;
* ``W_blocking_se`` = Σ s_i / n, the mean blocking SE of one run;
* ``seed_sd_over_blocking_se`` = W_seed_sd / W_blocking_se (> 1: the blocking SE is too small).

:func:`ensemble_errors` gives each run the SE its group's spread measures, for the fits of
W(R): n points at one R with σ = W_seed_sd weigh in a least-squares fit exactly like their mean
with σ = W_mean_se.

:func:`se_calibration` asks the same question of every quoted SE at once: W, v(0), φ(0) with each
prism, and every bin of v(r) and φ(r). For one quantity and one scene with n runs x_i ± s_i,
χ² = Σ (x_i − x̄)²/s_i² about the weighted mean x̄ has n − 1 degrees of freedom when the s_i are
right; χ² and the degrees of freedom are summed over scenes (and over the bins of a profile).
``se_scale`` = √(χ²/dof) is the factor by which the quoted SEs under- (> 1) or overstate (< 1)
the scatter across seeds, with its 95 % interval √(χ²/χ²_q(dof)) at q = 0.975 and 0.025. The
bins of one run share its batches, so for the profiles the interval is somewhat too narrow.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import polars as pl

__all__ = ["ensemble_table", "ensemble_errors", "se_calibration", "SE_QUANTITIES"]

#: The quantities of :func:`se_calibration`, in its row order: the run's scalars, then the
#: profile bins (``(r)``: every radial bin, matched by bin index across the runs of a scene).
SE_QUANTITIES = ("W", "v0", "phi0", "phi0_paper", "phi0_centred", "v(r)", "phi(r)", "phi_paper(r)", "phi_centred(r)")


def ensemble_table(
    groups: Sequence[str], R: Sequence[float] | np.ndarray, W: Sequence[float] | np.ndarray, W_se: Sequence[float] | np.ndarray
) -> pl.DataFrame:
    """One row per group (a scene) with ≥ 2 runs: scene, R, n_seeds, W_mean, W_seed_sd,
    W_mean_se, W_blocking_se, seed_sd_over_blocking_se (see the module docstring); sorted by R."""
    df = pl.DataFrame({"scene": list(groups), "R": list(R), "W": list(W), "W_se": list(W_se)})
    out = (
        df.group_by("scene")
        .agg(
            pl.col("R").first(),
            pl.len().cast(pl.Int64).alias("n_seeds"),
            pl.col("W").mean().alias("W_mean"),
            pl.col("W").std(ddof=1).alias("W_seed_sd"),
            pl.col("W_se").mean().alias("W_blocking_se"),
        )
        .filter(pl.col("n_seeds") >= 2)
        .with_columns(
            (pl.col("W_seed_sd") / pl.col("n_seeds").cast(pl.Float64).sqrt()).alias("W_mean_se"),
            (pl.col("W_seed_sd") / pl.col("W_blocking_se")).alias("seed_sd_over_blocking_se"),
        )
        .select(
            "scene", "R", "n_seeds", "W_mean", "W_seed_sd", "W_mean_se", "W_blocking_se", "seed_sd_over_blocking_se"
        )
        .sort(["R", "scene"])
    )
    return out


def ensemble_errors(groups: Sequence[str], W_se: Sequence[float] | np.ndarray, table: pl.DataFrame) -> np.ndarray:
    """Each run's SE for the fits: its group's ``W_seed_sd`` when the group is in ``table`` (≥ 2
    seeds, a positive spread), else its own blocking SE."""
    sd = {row["scene"]: row["W_seed_sd"] for row in table.iter_rows(named=True)}
    out = []
    for g, s in zip(groups, W_se):
        v = sd.get(g)
        out.append(float(v) if v is not None and math.isfinite(v) and v > 0 else float(s))
    return np.asarray(out, dtype=float)


def se_calibration(samples: pl.DataFrame) -> pl.DataFrame:
    """Quoted SEs against the scatter across seeds (see the module docstring).

    ``samples`` has one row per measured value: ``quantity`` (one of :data:`SE_QUANTITIES`),
    ``group`` (the scene), ``item`` (the bin index of a profile; 0 for a scalar), ``value`` and
    ``se``. Values or SEs that are not finite, and SEs ≤ 0, are left out; a (quantity, group,
    item) with fewer than two values adds nothing. One row per quantity that has at least one
    degree of freedom: quantity, groups (scenes that contribute), values, dof, chi2, chi2_dof,
    p_value (P(χ²_dof ≥ χ²)), se_scale, se_scale_lo, se_scale_hi (95 %)."""
    from scipy import stats

    ok = samples.filter(
        pl.col("value").is_finite() & pl.col("se").is_finite() & (pl.col("se") > 0)
    ).with_columns((1.0 / pl.col("se") ** 2).alias("w"))
    cells = (
        ok.group_by("quantity", "group", "item")
        .agg(
            pl.len().alias("n"),
            ((pl.col("w") * pl.col("value")).sum() / pl.col("w").sum()).alias("mean"),
            pl.col("value"),
            pl.col("w"),
        )
        .filter(pl.col("n") >= 2)
        .explode("value", "w")
        .with_columns((pl.col("w") * (pl.col("value") - pl.col("mean")) ** 2).alias("c"))
        .group_by("quantity", "group", "item")
        .agg(pl.col("c").sum().alias("chi2"), pl.len().alias("n"))
    )
    rows = []
    for q in SE_QUANTITIES:
        sub = cells.filter(pl.col("quantity") == q)
        dof = int((sub["n"] - 1).sum()) if sub.height else 0
        if dof < 1:
            continue
        chi2 = float(sub["chi2"].sum())
        rows.append(
            {
                "quantity": q,
                "groups": sub["group"].n_unique(),
                "values": int(sub["n"].sum()),
                "dof": dof,
                "chi2": chi2,
                "chi2_dof": chi2 / dof,
                "p_value": float(stats.chi2.sf(chi2, dof)),
                "se_scale": math.sqrt(chi2 / dof),
                "se_scale_lo": math.sqrt(chi2 / float(stats.chi2.ppf(0.975, dof))),
                "se_scale_hi": math.sqrt(chi2 / float(stats.chi2.ppf(0.025, dof))),
            }
        )
    schema = {
        "quantity": pl.String,
        "groups": pl.Int64,
        "values": pl.Int64,
        "dof": pl.Int64,
        "chi2": pl.Float64,
        "chi2_dof": pl.Float64,
        "p_value": pl.Float64,
        "se_scale": pl.Float64,
        "se_scale_lo": pl.Float64,
        "se_scale_hi": pl.Float64,
    }
    return pl.DataFrame(rows, schema=schema)
