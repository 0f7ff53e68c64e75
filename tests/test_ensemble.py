"""The quoted SEs against the scatter across seeds (siloflow.ensemble.se_calibration): χ² about
each scene's weighted mean, pooled over scenes and bins, against a hand computation and against
synthetic ensembles whose true SEs are known."""

from __future__ import annotations

import math

import numpy as np
import polars as pl
import pytest
from scipy import stats

from siloflow.ensemble import SE_QUANTITIES, se_calibration


def _samples(rows):
    return pl.DataFrame(
        rows,
        schema={"quantity": pl.String, "group": pl.String, "item": pl.Int64, "value": pl.Float64, "se": pl.Float64},
        orient="row",
    )


def test_chi2_about_the_weighted_mean_pooled_over_scenes_and_bins():
    rows = [
        # Scene a: W = 10 ± 1 and 12 ± 2; weighted mean (10 + 12/4)/(1 + 1/4) = 10.4.
        ("W", "a", 0, 10.0, 1.0),
        ("W", "a", 0, 12.0, 2.0),
        # Scene b: three equal SEs, mean 2, chi^2 = (1 + 0 + 1)/0.25 = 8.
        ("W", "b", 0, 1.0, 0.5),
        ("W", "b", 0, 2.0, 0.5),
        ("W", "b", 0, 3.0, 0.5),
        # Scene c: one run, no degree of freedom; a NaN and a zero SE are left out.
        ("W", "c", 0, 5.0, 1.0),
        ("W", "c", 0, math.nan, 1.0),
        ("W", "c", 0, 6.0, 0.0),
        # A profile: two bins of two runs each, z = 1 and z = 2 (chi^2 = z^2).
        ("v(r)", "a", 0, 1.0, math.sqrt(0.5)),
        ("v(r)", "a", 0, 2.0, math.sqrt(0.5)),
        ("v(r)", "a", 1, 1.0, math.sqrt(0.5)),
        ("v(r)", "a", 1, 3.0, math.sqrt(0.5)),
    ]
    t = se_calibration(_samples(rows))
    assert t["quantity"].to_list() == ["W", "v(r)"]
    w = t.row(0, named=True)
    chi2_a = (10.0 - 10.4) ** 2 / 1.0 + (12.0 - 10.4) ** 2 / 4.0
    assert w["chi2"] == pytest.approx(chi2_a + 8.0, rel=1e-12)
    assert (w["dof"], w["values"], w["groups"]) == (1 + 2, 5, 2)
    assert w["p_value"] == pytest.approx(stats.chi2.sf(chi2_a + 8.0, 3), rel=1e-12)
    assert w["se_scale"] == pytest.approx(math.sqrt((chi2_a + 8.0) / 3), rel=1e-12)
    v = t.row(1, named=True)
    assert (v["chi2"], v["dof"]) == (pytest.approx(5.0, rel=1e-12), 2)


@pytest.mark.parametrize("understate", [1.0, 2.0])
def test_the_scale_finds_how_far_the_quoted_ses_understate_the_scatter(understate):
    """400 synthetic ensembles, each 2 scenes × 4 seeds × 10 bins of Gaussian values with known
    SEs, quoted `understate` times too small (60 degrees of freedom each). χ²/dof averages
    understate² (its SD is understate² √(2/60) per ensemble, so the mean of 400 is within 3 SE,
    ±0.026 understate²), and the 95 % interval holds the true factor in 95 % of them (binomial
    SD √(0.95 × 0.05/400) = 0.011: 3 SD is ±0.033)."""
    rng = np.random.default_rng(7)
    true_se = 0.01 * (1 + np.arange(10))
    chi2_dof, covered = [], 0
    for _ in range(400):
        rows = []
        for g in "ab":
            for _seed in range(4):
                x = 0.5 + true_se * rng.standard_normal(true_se.size)
                rows += [("phi(r)", g, b, float(x[b]), float(true_se[b] / understate)) for b in range(true_se.size)]
        r = se_calibration(_samples(rows)).row(0, named=True)
        assert r["dof"] == 60
        chi2_dof.append(r["chi2_dof"])
        covered += r["se_scale_lo"] < understate < r["se_scale_hi"]
    assert np.mean(chi2_dof) == pytest.approx(understate**2, abs=3 * understate**2 * math.sqrt(2 / 60) / math.sqrt(400))
    assert abs(covered / 400 - 0.95) < 3 * math.sqrt(0.95 * 0.05 / 400)


def test_nothing_to_calibrate_gives_an_empty_table():
    t = se_calibration(_samples([("v0", "a", 0, 1.0, 0.1), ("v0", "b", 0, 1.2, 0.1)]))
    assert t.height == 0
    assert t.columns[0] == "quantity" and "se_scale" in t.columns
    assert set(SE_QUANTITIES) >= {"W", "v0", "phi0", "v(r)", "phi(r)"}
