"""siloflow.plots and siloflow.report on synthetic run directories (Maza et al. 2013 scalings)."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest
from matplotlib import image as mpimg

from siloflow import analysis as A
from siloflow import plots, report

from synthetic_runs import R_P, Truth, make_run, make_sweep

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def assert_png(path):
    data = path.read_bytes()
    assert len(data) > 5000, path
    assert data[:8] == PNG_SIGNATURE, path
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
    rgb = img[..., :3]
    assert rgb.std() > 0.02  # not blank
    assert (rgb < 0.5).mean() > 0.002  # some dark ink (axes, labels, points)


@pytest.fixture(scope="module")
def sweep_dirs(tmp_path_factory):
    return make_sweep(tmp_path_factory.mktemp("sweep"), ks=(5, 7, 9, 11, 13))


@pytest.fixture(scope="module")
def full_report(sweep_dirs, tmp_path_factory):
    out = tmp_path_factory.mktemp("png")
    res = report.report([str(d) for d in sweep_dirs], out, stream=io.StringIO())
    return out, res


def test_report_writes_figures_tables_and_fits(full_report):
    out, res = full_report
    for name in ("fig2.png", "fig3.png", "w_of_R.png"):
        assert_png(out / name)
    assert set(res["files"]) == {"fig2", "fig3", "w_of_R", "sweep", "fits", "verdicts"}
    t = pq.read_table(out / "sweep.parquet")
    assert t.num_rows == 5
    assert t.schema.field("R").metadata[b"unit"] == b"m"
    assert t.schema.field("W").metadata[b"unit"] == b"kg/s"
    assert t.column("R").to_pylist() == sorted(t.column("R").to_pylist())
    doc = json.loads((out / "fits.json").read_text())
    assert doc["skipped"] == {}
    assert set(doc["fits"]) >= {"velocity_collapse", "packing_collapse", "v0_vs_sqrt_2gR", "phi0_of_R", "w_eq3", "beverloo"}
    for f in doc["fits"].values():
        assert f is not None


def test_report_recovers_the_synthetic_truth(full_report):
    _, res = full_report
    truth = Truth()
    fits = res["fits"]

    def close(key, name, value, k=4.0):
        p, e = fits[key]["params"][name], fits[key]["errors"][name]
        assert abs(p - value) < k * e, (key, name, p, e, value)

    close("velocity_collapse", "nu", truth.nu_v)
    close("packing_collapse", "nu", truth.nu_phi)
    close("v0_vs_sqrt_2gR", "c", truth.c_v)
    close("w_eq3_measured_phi0", "C", truth.C())
    assert fits["eq3_constant_from_profiles"]["value"] == pytest.approx(truth.C(), rel=0.05)
    assert "nu_v" in res["summary"] and "Beverloo" in res["summary"]


def test_report_with_two_runs_skips_the_phi0_fit(tmp_path, capsys):
    dirs = make_sweep(tmp_path / "runs", ks=(7, 11))
    res = report.report(dirs, tmp_path / "png")
    printed = capsys.readouterr().out
    assert res["fits"]["phi0_of_R"] is None and res["fits"]["w_eq3"] is None
    assert "3 distinct radii, got 2" in res["skipped"]["phi0_of_R"]
    assert "skipped phi0_of_R" in printed and "3 distinct radii, got 2" in printed
    assert res["fits"]["beverloo"] is not None  # two parameters, two radii
    for name in ("fig2.png", "fig3.png", "w_of_R.png"):
        assert_png(tmp_path / "png" / name)
    doc = json.loads((tmp_path / "png" / "fits.json").read_text())
    assert "phi0_of_R" in doc["skipped"]


def test_report_with_one_run(tmp_path, capsys):
    d = make_run(tmp_path / "R07", 7 * R_P)
    res = report.report([d], tmp_path / "png")
    assert set(res["skipped"]) == {"phi0_of_R", "w_eq3", "beverloo", "v0_power_law", "w_over_phi0_power_law"}
    assert "at least 2 distinct radii, got 1" in res["skipped"]["beverloo"]
    assert "at least 2 distinct radii, got 1" in res["skipped"]["v0_power_law"]
    undecided = {v["claim"] for v in res["verdicts"] if v["holds"] is None}
    assert undecided == {"v(0) grows as sqrt(R)", "phi(0) saturates with R", "W grows as R^(5/2) once phi(0)(R) is factored out"}
    assert res["fits"]["velocity_collapse"] is not None
    assert_png(tmp_path / "png" / "w_of_R.png")


def test_figures_accept_run_directories(sweep_dirs, tmp_path):
    runs = A.load_runs(sweep_dirs[:3])
    p = plots.fig2(runs, tmp_path / "a" / "f2.png")
    assert p == tmp_path / "a" / "f2.png"
    assert_png(p)
    assert_png(plots.fig3(sweep_dirs[:3], tmp_path / "f3.png"))
    assert_png(plots.fig_w(A.analyze(runs), tmp_path / "w.png"))


def test_main_success_and_bad_input(sweep_dirs, tmp_path, capsys):
    assert report.main([str(sweep_dirs[0]), str(sweep_dirs[2]), "--png", str(tmp_path / "ok")]) == 0
    assert (tmp_path / "ok" / "fits.json").is_file()
    capsys.readouterr()

    missing = tmp_path / "does-not-exist"
    assert report.main([str(missing), "--png", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(missing) in err and err.count("\n") == 1

    inc = make_run(tmp_path / "unfinished", 7 * R_P, complete=False)
    assert report.main([str(sweep_dirs[0]), str(inc), "--png", str(tmp_path / "y")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "unfinished" in err and "not complete" in err
    assert not (tmp_path / "y").exists()

    assert report.main([str(sweep_dirs[0])]) == 2  # --png missing
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "--png" in err and err.count("\n") == 1

    assert report.main(["--help"]) == 0
    assert "OUTDIR" in capsys.readouterr().out


def test_report_refuses_incomplete_runs_with_value_error(tmp_path):
    inc = make_run(tmp_path / "half", 9 * R_P, complete=False)
    with pytest.raises(ValueError, match=r"half: run is not complete"):
        report.report([inc], tmp_path / "png")
    with pytest.raises(ValueError, match="no run directories"):
        report.report([], tmp_path / "png")


def test_fits_json_has_no_nan(full_report):
    out, _ = full_report
    text = (out / "fits.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    doc = json.loads(text)
    assert math.isclose(doc["paper"]["eq3_constant"], math.pi * math.sqrt(2) / 1.75)
    assert np.isfinite(doc["fits"]["phi0_of_R"]["params"]["phi_inf"])


def test_report_flags_a_phi0_fit_the_radii_cannot_constrain(tmp_path, capsys):
    # β = 0.08 m (default truth) saturates within R = 7…13 r_p: constrained, no flag. With
    # β = 5 m, φ(0) is linear in R over the range and φ∞, β are degenerate: flagged.
    report.report(make_sweep(tmp_path / "good"), tmp_path / "png_good")
    assert "not constrained" not in capsys.readouterr().out
    flat = make_sweep(tmp_path / "flat", truth=Truth(alpha=0.3, beta=5.0))
    report.report(flat, tmp_path / "png_flat")
    out = capsys.readouterr().out
    assert "not constrained by these radii" in out and "phi_inf" in out.split("not constrained")[1]


def _add_prisms_and_decomposition(run_dir, paper, centred, terms):
    path = run_dir / "run.json"
    doc = json.loads(path.read_text())
    r = doc["results"]
    r["w_from_profiles_paper_prism_kg_s"], r["w_from_profiles_paper_prism_se_kg_s"] = paper
    r["w_from_profiles_centred_prism_kg_s"], r["w_from_profiles_centred_prism_se_kg_s"] = centred
    r["flux_decomposition"] = (
        {
            **{k: {"kg_s": v, "se_kg_s": se} for k, (v, se) in terms.items()},
            "covariance_per_bin": [],
            "phi_plane_per_bin": [],
            "intervals": 20,
            "batches": 10,
            "interval_s": 0.01,
        }
        if terms
        else None
    )
    path.write_text(json.dumps(doc))


def test_report_shows_the_continuity_check_for_both_prisms(tmp_path, capsys):
    dirs = make_sweep(tmp_path / "runs", ks=(7, 9, 11))
    terms = {"position": (9.125, 0.4), "weighting": (1.25, 0.1), "correlation": (-0.5, 0.2), "residual": (0.75, 0.3)}
    # The decomposition's own W_counted, W_paper and W_centred: its terms are their exact
    # differences, W_paper − W_counted = Σ terms = 10.625, W_paper − W_centred = position.
    own = {"w_counted": (50.0, 0.8), "w_paper_estimate": (60.625, 1.0), "w_centred_estimate": (51.5, 0.9)}
    _add_prisms_and_decomposition(dirs[0], (62.2, 1.0), (51.1, 1.0), {**terms, **own})
    # A run with the prisms' W from the packing snapshots but no decomposition.
    _add_prisms_and_decomposition(dirs[2], (70.5, 1.5), (60.25, 1.5), {})
    res = report.report([str(d) for d in dirs], tmp_path / "png", stream=io.StringIO())
    text = res["summary"]
    # The table's W_paper is the decomposition's, so the terms add up to its own difference.
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("R = ") and "decomposition" in ln)
    assert "W counted = 50 ± 0.8; paper's prism 60.62 ± 1 (+21.2 %), centred prism 51.5 ± 0.9" in line
    assert (
        "W_paper - W_counted = position +9.12 ± 0.4, weighting +1.25 ± 0.1, correlation -0.5 ± 0.2, "
        "residual +0.75 ± 0.3 (sum +10.62; W_paper - W_counted = +10.62)"
    ) in text
    # Without a decomposition, ρ ∫ φ v dA of the packing snapshots against the run's W.
    r11 = json.loads((dirs[2] / "run.json").read_text())["results"]["w_kg_s"]
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("R = ") and "70.5" in ln)
    assert "(the packing snapshots)" in line and "centred prism 60.25 ± 1.5" in line
    assert f"({(70.5 / r11 - 1) * 100:+.1f} %)" in line
    # The run without the new fields shows them as not available, and the sweep table carries
    # every term with its unit.
    assert "paper's prism n/a" in text
    t = pq.read_table(tmp_path / "png" / "sweep.parquet")
    assert t.column("dec_position").to_pylist()[0] == 9.125
    assert t.column("dec_w_paper").to_pylist()[0] == 60.625
    assert math.isnan(t.column("dec_position").to_pylist()[1])
    assert t.schema.field("dec_residual_se").metadata[b"unit"] == b"kg/s"
    assert t.schema.field("W_prof_centred").metadata[b"unit"] == b"kg/s"


def test_a_chi2_far_from_its_dof_is_flagged():
    # χ²/dof has standard deviation √(2/dof): with 50 dof, 1 ± 3·0.2 is plausible.
    assert report.chi2_dof_plausible(50 * 1.55, 50)
    assert not report.chi2_dof_plausible(50 * 1.65, 50)
    assert not report.chi2_dof_plausible(50 * 0.35, 50)
    assert report.chi2_dof_plausible(3.0, 0)


def test_fits_json_quotes_scaled_errors_p_values_and_rejections(full_report):
    from scipy.stats import chi2 as chi2_dist

    out, res = full_report
    doc = json.loads((out / "fits.json").read_text())
    assert "error_scale" in doc["error_convention"]
    fits = {k: f for k, f in doc["fits"].items() if k != "eq3_constant_from_profiles"}
    assert set(fits) == set(A.FIT_NAMES.values())
    for key, f in fits.items():
        assert {"errors", "errors_unscaled", "error_scale", "chi2", "dof", "chi2_dof", "p_value", "model_rejected"} <= set(f), key
        assert f["dof"] > 0, key
        assert f["error_scale"] == pytest.approx(math.sqrt(max(1.0, f["chi2"] / f["dof"])), rel=1e-12), key
        assert f["p_value"] == pytest.approx(chi2_dist.sf(f["chi2"], f["dof"]), rel=1e-9), key
        assert f["model_rejected"] is (f["p_value"] < 1e-3), key
        for name, e in f["errors"].items():
            assert e == pytest.approx(f["errors_unscaled"][name] * f["error_scale"], rel=1e-12), (key, name)
    # The synthetic truth is what every model says, with correct errors: none is rejected.
    assert not any(f["model_rejected"] for f in fits.values())
    # The text quotes χ²/dof with its dof on every fit's line.
    text = res["summary"]
    for tag in ("nu_v ", "nu_phi ", "v0/sqrt(2gR) = ", "phi(0)(R) = ", "Eq. 3 (3D) C", "Eq. 3 with measured", "Beverloo"):
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(tag.strip()))
        assert "chi2/dof = " in line and "(dof " in line, line
        assert "does not describe" not in line, line


def test_report_marks_a_model_the_data_reject(tmp_path):
    # The W errors in run.json made 100× too small: the W(R) fits with W's errors alone have
    # χ²/dof ~ 1e4, their errors are scaled and their models are marked as not describing the
    # data (Eq. 3 with the measured φ(0) is not: its σ is dominated by φ(0)'s error).
    dirs = make_sweep(tmp_path / "runs", ks=(5, 7, 9, 11, 13))
    for d in dirs:
        p = d / "run.json"
        doc = json.loads(p.read_text())
        doc["results"]["w_se_kg_s"] /= 100.0
        p.write_text(json.dumps(doc))
    res = report.report([str(d) for d in dirs], tmp_path / "png", stream=io.StringIO())
    fits = json.loads((tmp_path / "png" / "fits.json").read_text())["fits"]
    for key in ("w_eq3", "beverloo"):
        f = fits[key]
        assert f["model_rejected"] is True and f["p_value"] < 1e-3, key
        assert f["error_scale"] > 10, key
        assert f["errors"]["C"] == pytest.approx(f["errors_unscaled"]["C"] * f["error_scale"], rel=1e-12)
    for key in ("velocity_collapse", "packing_collapse", "v0_vs_sqrt_2gR"):
        assert fits[key]["model_rejected"] is False, key
    text = res["summary"]
    for tag in ("Eq. 3 (3D) C", "Beverloo"):
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(tag))
        assert "errors scaled by sqrt(chi2/dof) = " in line and "p < 0.001 (p " in line
        assert "): the model does not describe the data" in line
    a = A.analyze(A.load_runs(dirs))
    label = plots._quality(a.beverloo)
    assert f"(dof {a.beverloo.dof})" in label and "model rejected (p < 0.001)" in label
    assert f"χ²/dof = {a.beverloo.chi2_dof:.0f} (dof" in label  # > 1000: no exponent
    assert f"errors × {a.beverloo.error_scale:.3g}" in label
    assert "model rejected" not in plots._quality(a.v_collapse)
    assert_png(tmp_path / "png" / "w_of_R.png")


def test_fit_quality_wording():
    # p < 0.001 marks the model; a χ²/dof far from 1 without that only says the errors are off.
    from siloflow.analysis.results import Fit

    def fit(chi2, dof):
        return Fit("m", {"a": 1.0}, {"a": 0.1}, chi2, dof, dof + 1, np.eye(1))

    assert report.fit_quality(fit(10.0, 10)) == "chi2/dof = 1.00 (dof 10)"
    q = report.fit_quality(fit(200.0, 50))  # p ~ 1e-19
    assert "errors scaled by sqrt(chi2/dof) = 2.00" in q and "p < 0.001 (p = 7.9e-20): the model does not describe the data" in q
    q = report.fit_quality(fit(10.5, 3))  # χ²/dof = 3.5 > 1 + 3√(2/3), but p = 0.015
    assert "model not rejected" in q and "understate" in q and "does not describe" not in q
    assert "overstate" in report.fit_quality(fit(5.0, 50))
    assert report.fit_quality(fit(0.0, 0)) == "dof 0: no chi2 test, errors unscaled"
