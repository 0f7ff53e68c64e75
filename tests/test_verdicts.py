"""The paper's claims tested against an analysis (siloflow.analysis.verdicts), the free-exponent
power laws behind two of them, and the mean φ over the outlet."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from siloflow import analysis as A
from synthetic_runs import R_P, Truth, make_sweep

# Two numbers drawn from their distributions differ by more than 4 SE with probability 6e-5:
# the bound for the synthetic truths below, which the fits must recover.
K = 4.0


def test_power_law_recovers_an_exact_exponent_and_its_first_order_error():
    R = np.array([5.0, 7.0, 9.0, 11.0, 13.0]) * R_P
    y = 3.0 * R**0.7
    rel = 0.01
    f = A.fit_power_law("test", R, y, rel * y, "y")
    assert f["m"] == pytest.approx(0.7, abs=1e-9)
    assert f.chi2 == pytest.approx(0.0, abs=1e-12)
    assert f["A"] == pytest.approx(3.0 * f.extra["R_ref"] ** 0.7, rel=1e-9)
    # ln y has the error rel at every point, so m is a straight-line slope in ln R with
    # var(m) = rel² / Σ (ln R − mean ln R)² (to first order in rel).
    x = np.log(R)
    assert f.err("m") == pytest.approx(rel / math.sqrt(np.sum((x - x.mean()) ** 2)), rel=1e-3)
    # At R_ref (the weighted geometric mean) A and m are uncorrelated to first order.
    assert abs(f.cov_unscaled[0, 1]) / math.sqrt(f.cov_unscaled[0, 0] * f.cov_unscaled[1, 1]) < 1e-3


def test_power_law_refuses_one_radius_and_non_positive_values():
    R = np.full(4, 6 * R_P)
    with pytest.raises(ValueError, match="at least 2 distinct radii, got 1"):
        A.fit_v0_power(R, np.ones(4), np.full(4, 0.01))
    with pytest.raises(ValueError, match="must be > 0"):
        A.fit_power_law("test", [0.1, 0.2], [1.0, -1.0], [0.1, 0.1], "y")
    with pytest.raises(ValueError, match="phi\\(0\\) must be > 0"):
        A.fit_w_over_phi0_power([0.1, 0.2], [1.0, 2.0], [0.1, 0.1], [0.3, 0.0], [0.01, 0.01])


def test_outlet_mean_phi_is_the_area_weighted_mean_inside_R():
    R = 0.1
    rows = []
    for snap, (a, b, c) in enumerate([(0.2, 0.6, 0.9), (0.4, 0.4, 0.9)]):
        for k, (lo, hi, phi) in enumerate([(0.0, R / 2, a), (R / 2, R, b), (R, 1.5 * R, c)]):
            rows.append({"snapshot": snap, "time": float(snap), "bin": k, "r_lo": lo, "r_hi": hi, "phi": phi})
    t = pl.DataFrame(rows)
    m = A.outlet_mean_phi(t, R)
    # Areas 1 : 3 inside R; the bin beyond R is left out: (0.2 + 3 * 0.6)/4 = 0.5 and 0.4.
    assert m.value == pytest.approx(0.45, abs=1e-15)
    assert m.se == pytest.approx(np.std([0.5, 0.4], ddof=1) / math.sqrt(2), abs=1e-15)
    assert A.outlet_mean_phi(t, R, window=(0.5, 1.5)).value == pytest.approx(0.4, abs=1e-15)
    with pytest.raises(ValueError, match="no packing snapshots"):
        A.outlet_mean_phi(t, R, window=(5.0, 6.0))


@pytest.fixture(scope="module")
def analyses(tmp_path_factory):
    base = tmp_path_factory.mktemp("verdicts")
    out = {}
    for name, truth in {"paper": Truth(), "other": Truth(nu_v=3.0, c_v=0.85)}.items():
        dirs = make_sweep(base / name, ks=(5, 7, 9, 11, 13), truth=truth)
        out[name] = (truth, A.analyze([A.Run(d) for d in dirs]))
    return out


def test_mean_phi_over_the_outlet_of_synthetic_runs(analyses):
    truth, a = analyses["paper"]
    # ∫₀¹ (1 − x²)^(1/ν) 2x dx = 1/(1 + 1/ν): the disk mean is φ(0)/(1 + 1/ν_φ).
    for R, m, se in a.sweep.select("R", "phi_mean", "phi_mean_se").iter_rows():
        expect = truth.phi0(R) / (1.0 + 1.0 / truth.nu_phi)
        assert abs(m - expect) < K * se, (R, m, se, expect)


def test_free_exponents_of_synthetic_runs(analyses):
    for _, a in analyses.values():
        for f, m in ((a.v0_power, 0.5), (a.w_phi0_power, 2.5)):
            assert abs(f["m"] - m) < K * f.err("m"), (f.model, f["m"], f.err("m"))


def test_every_claim_holds_for_runs_made_with_the_papers_laws(analyses):
    _, a = analyses["paper"]
    vs = {v.claim: v for v in A.verdicts(a)}
    assert len(vs) == 9
    for v in vs.values():
        assert v.holds is True, v
        if math.isfinite(v.z) and v.claim != "phi(0) grows with R":
            assert abs(v.z) < K, v


def test_claims_that_the_runs_break_fail_and_the_others_hold(analyses):
    _, a = analyses["other"]
    vs = {v.claim: v for v in A.verdicts(a)}
    failing = {c for c, v in vs.items() if v.holds is False}
    assert failing == {"v(0) within 10 % of sqrt(2gR)", "v(r)/v(0) = (1 - (r/R)^2)^(1/2)"}
    assert "5 of 5 run(s) outside" in vs["v(0) within 10 % of sqrt(2gR)"].deviation
    z = vs["v(r)/v(0) = (1 - (r/R)^2)^(1/2)"].z
    assert z > 10, z
    table = A.verdict_table(list(vs.values()))
    assert table.height == 9 and table["holds"].null_count() == 0


def test_compare_is_two_se_and_refuses_an_unknown_error():
    from siloflow.analysis.verdicts import Z_AGREE, compare

    assert Z_AGREE == 2.0
    assert compare(1.5, 0.25, 1.0) == (True, 2.0)
    assert compare(0.5, 0.25, 1.0) == (True, -2.0)
    assert compare(1.5 + 1e-12, 0.25, 1.0)[0] is False
    holds, z = compare(1.0, math.nan, 1.0)
    assert holds is None and math.isnan(z)
    assert compare(1.0, 0.0, 1.0)[0] is None


def test_phi0_with_both_prisms_from_a_published_run():
    d = Path(__file__).resolve().parents[1] / "results/paper/dt/runs/scene=stiff_R06_dt1e-6/seed=5"
    run = A.Run(d)
    p = run.phi0_prisms()
    # Our prism (centred on the plane) is the one whose innermost bin run.json reports as phi(0).
    assert p["centred"].value == run.result("phi0")
    assert p["centred"].se == run.result("phi0_se")
    # The paper's prism is the innermost bin of the table's phi_paper columns.
    t = pl.read_parquet(d / "profiles.parquet").sort("bin")
    assert (p["paper"].value, p["paper"].se) == (t["phi_paper_mean"][0], t["phi_paper_se"][0])
    assert p["paper"].value != p["centred"].value


def test_phi0_prisms_are_nan_without_the_prism_columns(analyses):
    _, a = analyses["paper"]
    assert a.sweep["phi0_paper"].is_nan().all() and a.sweep["phi0_centred"].is_nan().all()


def test_the_saturation_table_refits_phi0_with_and_without_the_extra_radii(tmp_path, readme_tables):
    """scripts/readme_tables.py's saturation table (item 4: R = 5 and 15 r_p beside the paper's
    7-13 r_p) on synthetic runs whose φ(0)(R) follows φ∞ (1 − α e^(−R/β)): two rows, each the
    report's analysis of its own runs, with φ∞ within 3 quoted SEs of the truth, and the wider
    range of R constraining φ∞ better."""
    rt = readme_tables
    ks = (5, 7, 9, 11, 13, 15)
    dirs = make_sweep(tmp_path, ks)
    runs = pl.DataFrame({"R_over_d": [k / 2 for k in ks], "R": [k * R_P for k in ks], "path": [str(d) for d in dirs], "scene": [f"R{k:02d}" for k in ks]})
    assert rt.saturation(runs.filter(pl.col("R_over_d").is_between(3.5, 6.5))) == []  # the paper's radii alone: no table
    rows = rt.saturation(runs)[2:]
    assert [r.split(" | ")[0] for r in rows] == ["| R = 7–13 r_p (the paper's)", "| R = 5–15 r_p (all)"]
    errs = []
    for row, sub in zip(rows, (runs.filter(pl.col("R_over_d").is_between(3.5, 6.5)), runs)):
        a = A.analyze([A.Run(p) for p in sub["path"]], groups=sub["scene"].to_list())
        pf = a.phi0_fit
        assert row.split(" | ")[2] == rt.pm(pf["phi_inf"], pf.err("phi_inf"))
        assert abs(pf["phi_inf"] - Truth().phi_inf) < 3 * pf.err("phi_inf")
        errs.append(pf.err("phi_inf"))
    assert errs[1] < errs[0]
    # The all-radii row read from the report's fits.json is the row redone from the runs.
    from siloflow.report import report

    doc = report(dirs, tmp_path / "report", stream=io.StringIO())
    doc = json.loads(Path(doc["files"]["fits"]).read_text())
    assert rt.saturation(runs, doc) == rt.saturation(runs)


def test_the_paper_tables_name_the_flagged_runs_they_use(readme_tables):
    """Every table that uses a run with steadiness flags says so (item 3 of the paper's issue):
    the line under the fits and the verdicts names each flagged run and its flags."""
    runs = pl.DataFrame(
        {
            "scene": ["paper_R07", "paper_R09", "paper_R11"],
            "seed": [1, 1, 1],
            "R_over_d": [3.5, 4.5, 5.5],
            "flags": ["", "transient_at_bound,window_slope", ""],
            "flagged": [False, True, False],
        }
    )
    assert readme_tables.flagged_note(runs)[1] == (
        "Runs these use that carry steadiness flags (1 of 3): paper_R09 seed 1 (transient_at_bound,window_slope)."
    )
    assert readme_tables.flagged_note(runs.filter(~pl.col("flagged")))[1] == "None of the 2 runs these use carries a steadiness flag."
