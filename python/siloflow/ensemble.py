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
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import polars as pl

__all__ = ["ensemble_table", "ensemble_errors"]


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
