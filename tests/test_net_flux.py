"""Crossings are counted net, down minus up, in the Python reading of ``crossings.parquet``: the
``direction`` column (+1 down, −1 up) weights counts and means, and a table without it (written
before upward crossings were recorded) reads as all +1.

The test adds re-crossing pairs to a run's crossings: a sphere that came down comes back up
through the plane at speed b and falls through again at b (ballistic above the plane, so the two
speeds are equal). Every net count must be unchanged exactly, and every direction-weighted mean
to rounding (1e-12 relative: a sum of a few thousand velocities of order 1 m/s, each pair adding
+b − b).
"""

from __future__ import annotations

import json
import math

import numpy as np
import polars as pl
import pytest

from siloflow import analysis as A
from siloflow.analysis.pipeline import _run_w
from siloflow.converge.window import blocking_analysis, window_results
from synthetic_runs import R_P, make_run

REL = 1e-12


def _with_recrossings(cr: pl.DataFrame, window: tuple[float, float], rng, every: int = 10) -> pl.DataFrame:
    """``cr`` with a ``direction`` column (+1), plus for every ``every``-th crossing in the
    window an upward crossing and a downward one of the same sphere at the same place, 1 µs and
    2 µs later, at a speed b drawn in [0.1, 1) m/s."""
    t0, t1 = window
    base = cr.with_columns(pl.lit(1, dtype=pl.Int8).alias("direction"))
    pick = base.filter((pl.col("time") >= t0) & (pl.col("time") < t1 - 1e-3)).gather_every(every)
    b = 0.1 + 0.9 * rng.random(pick.height)
    up = pick.with_columns(
        (pl.col("time") + 1e-6).alias("time"),
        pl.Series("vz", b),
        pl.lit(-1, dtype=pl.Int8).alias("direction"),
    )
    down = pick.with_columns(
        (pl.col("time") + 2e-6).alias("time"),
        pl.Series("vz", -b),
        pl.lit(1, dtype=pl.Int8).alias("direction"),
    )
    return pl.concat([base, up, down]).sort("time")


def test_crossing_directions():
    df = pl.DataFrame({"vz": [-1.0, 0.5], "direction": pl.Series([1, -1], dtype=pl.Int8)})
    assert A.crossing_directions(df).tolist() == [1, -1]
    assert A.crossing_directions(df.drop("direction")).tolist() == [1, 1]
    with pytest.raises(ValueError, match=r"direction\[1\] = 0"):
        A.crossing_directions(df.with_columns(pl.Series("direction", [1, 0], dtype=pl.Int8)))


def test_velocity_profile_counts_a_recrossing_once():
    R = 4 * R_P
    one = pl.DataFrame({"x": [0.001, 0.002], "y": [0.0, 0.0], "vz": [-1.0, -1.5], "time": [0.0, 0.1]})
    # The first sphere comes back up at 0.375 m/s and falls through again at 0.375 m/s.
    two = pl.concat(
        [
            one.with_columns(pl.lit(1, dtype=pl.Int8).alias("direction")),
            pl.DataFrame(
                {
                    "x": [0.001, 0.001],
                    "y": [0.0, 0.0],
                    "vz": [0.375, -0.375],
                    "time": [0.01, 0.02],
                    "direction": pl.Series([-1, 1], dtype=pl.Int8),
                }
            ),
        ]
    )
    a, b = A.velocity_profile(one, R, bins=2), A.velocity_profile(two, R, bins=2)
    assert b["count"].to_list() == a["count"].to_list() == [2, 0]
    assert b["v"][0] == a["v"][0] == pytest.approx(1.25, rel=REL)
    assert b["r_mean"][0] == pytest.approx(0.0015, rel=REL)
    # Ratio-estimator SE, u = -vz: Σ (u - v d)² = 0.25² · 2 + (−0.375 + 1.25)² · 2, n = 4, N = 2.
    ss = 2 * 0.25**2 + 2 * 0.875**2
    assert b["v_se"][0] == pytest.approx(math.sqrt(4 / 3 * ss) / 2, rel=REL)
    assert a["v_se"][0] == pytest.approx(np.std([1.0, 1.5], ddof=1) / math.sqrt(2), rel=REL)
    # An upward crossing alone leaves its bin without a mean, and counts −1.
    lone = two.filter(pl.col("direction") == -1).with_columns(pl.lit(0.05).alias("x"))
    c = A.velocity_profile(pl.concat([two, lone]), R, bins=2)
    assert c["count"].to_list() == [2, -1] and math.isnan(c["v"][1])


def test_blocking_analysis_is_net():
    # The engine's blocking analysis through the extension: down − up, only t0 <= t < t1.
    b = blocking_analysis(np.array([0.1, 0.2, 0.3, 0.6, 1.0]), 2.0, 0.0, 1.0, 4, 4, np.array([1, -1, 1, 1, 1]))
    assert b.count == 2 and b.w == pytest.approx(4.0, rel=REL) and b.n_blocks == 4
    with pytest.raises(ValueError, match=r"direction\[1\] = 0"):
        blocking_analysis(np.array([0.1, 0.2]), 2.0, 0.0, 1.0, 4, 4, np.array([1, 0]))
    with pytest.raises(ValueError, match="base_blocks"):
        blocking_analysis(np.array([0.1, 0.2]), 2.0, 0.0, 1.0, 6, 4)


def test_window_results_and_profiles_are_net(tmp_path):
    rng = np.random.default_rng(3)
    run = make_run(tmp_path / "run", 6 * R_P, seed=3)
    summary = json.loads((run / "run.json").read_text())
    window = tuple(summary["sampling_window_s"])
    before = window_results(run)
    cr = pl.read_parquet(run / "crossings.parquet")
    more = _with_recrossings(cr, window, rng)
    assert more.height > cr.height + 100
    more.write_parquet(run / "crossings.parquet")
    after = window_results(run)
    assert after.count == before.count
    assert after.w == pytest.approx(before.w, rel=REL)
    assert after.w_se == pytest.approx(before.w_se, rel=REL)
    assert after.v0 == pytest.approx(before.v0, rel=REL)
    np.testing.assert_allclose(after.v_mean, before.v_mean, rtol=REL)
    assert after.w_prof == pytest.approx(before.w_prof, rel=REL)
    # The same through the analysis module's reading.
    R = summary["scene"]["outlet"]["radius"]
    pa, pb = (A.velocity_profile(t, R, bins=12, window=window) for t in (cr, more))
    assert pa["count"].to_list() == pb["count"].to_list()
    np.testing.assert_allclose(pb["v"].to_numpy(), pa["v"].to_numpy(), rtol=REL)
    # W from the crossings when run.json has none: net, with the Poisson SE of down + up.
    summary["results"].pop("w_kg_s")
    (run / "run.json").write_text(json.dumps(summary))
    loaded = A.Run(run)
    w = _run_w(loaded)
    t0, t1 = window
    inw = more.filter((pl.col("time") >= t0) & (pl.col("time") < t1))
    net = int(inw["direction"].cast(pl.Int64).sum())
    assert w.value == pytest.approx(loaded.particle_mass * net / (t1 - t0), rel=REL)
    assert w.se == pytest.approx(loaded.particle_mass * math.sqrt(inw.height) / (t1 - t0), rel=REL)


def test_analysis_profiles_are_the_engines(micro_run):
    # One statistics code: the analysis module's v(r) over the run's window [t0, t1) is the
    # engine's (profiles.parquet's v_mean and net counts, sign flipped: the analysis fits the
    # downward speed), its φ(r) the engine's φ mean, and converge's window statistics are
    # run.json's, bit for bit.
    out = micro_run.out
    summary = json.loads((out / "run.json").read_text())
    R = summary["scene"]["outlet"]["radius"]
    nb = summary["scene"]["sampling"]["radial_bins"]
    window = tuple(summary["sampling_window_s"])
    prof = pl.read_parquet(out / "profiles.parquet")
    mine = A.velocity_profile(pl.read_parquet(out / "crossings.parquet"), R, bins=nb, window=window)
    assert mine["count"].to_list() == prof["v_count"].to_list()
    np.testing.assert_allclose(mine["v"].to_numpy(), -prof["v_mean"].to_numpy(), rtol=1e-15, atol=0)
    phi = A.packing_profile(pl.read_parquet(out / "packing.parquet"), window=window)
    np.testing.assert_array_equal(phi["phi"].to_numpy(), prof["phi_mean"].to_numpy())
    assert phi["snapshots"].to_list() == prof["phi_snapshots"].to_list()
    wr = window_results(out)
    res = summary["results"]
    for got, key in ((wr.w, "w_kg_s"), (wr.w_se, "w_se_kg_s"), (wr.v0, "v0_m_s"), (wr.phi0, "phi0"),
                     (wr.w_prof, "w_from_profiles_kg_s"), (wr.phi0_se, "phi0_se")):
        want = math.nan if res[key] is None else res[key]
        assert got == want or (math.isnan(got) and math.isnan(want)), key
