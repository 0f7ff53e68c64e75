"""siloflow.analysis: profiles, collapses and fits recover known parameters (Maza et al. 2013).

Tolerances are derived from each fit's own reported uncertainty (|p − p_true| < 4 σ_p), and the
uncertainties themselves are checked with repeated seeds (pull distributions with std ≈ 1).
"""

from __future__ import annotations

import json
import math

import numpy as np
import polars as pl
import pytest

from siloflow import analysis as A

from synthetic_runs import G, R_P, RHO, Truth, make_run, make_sweep

RADII = [k * R_P for k in (7, 9, 11, 13)]


# ------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------


def crossings(R, n, rng, *, sigma_rel=0.08, nu=2.0, c=1.0, r_max=None, t=(0.0, 1.0)):
    """Crossings uniform in area over r < r_max with v = c √(2gR)(1 − (r/R)²)^(1/ν) + noise."""
    r_max = R if r_max is None else r_max
    r = r_max * np.sqrt(rng.random(n))
    th = 2 * np.pi * rng.random(n)
    v0 = c * math.sqrt(2 * G * R)
    v = v0 * (1 - (r / R) ** 2) ** (1 / nu) + sigma_rel * v0 * rng.standard_normal(n)
    return pl.DataFrame(
        {
            "time": t[0] + (t[1] - t[0]) * rng.random(n),
            "x": r * np.cos(th),
            "y": r * np.sin(th),
            "vz": -v,
        }
    )


def binned_profile(R, rng, *, amp, nu, sigma, nbins, col="v"):
    """A profile table with the exact bin averages of amp (1 − x²)^(1/ν) plus N(0, σ) noise."""
    e = np.linspace(0, R, nbins + 1)
    mean = amp * A.profile_shape(nu, x_lo=e[:-1] / R, x_hi=e[1:] / R)
    return pl.DataFrame(
        {
            "r_lo": e[:-1],
            "r_hi": e[1:],
            "r_mid": 0.5 * (e[:-1] + e[1:]),
            col: mean + sigma * rng.standard_normal(nbins),
            f"{col}_se": np.full(nbins, sigma),
        }
    )


def within(fit, name, truth, k=4.0):
    v, e = fit[name], fit.err(name)
    assert np.isfinite(e) and e > 0, (name, v, e)
    assert abs(v - truth) < k * e, f"{name} = {v} ± {e}, truth {truth}"


# ------------------------------------------------------------------------------------------
# profile shape
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("nu", [2.0, 4.0, 1.3])
def test_profile_shape_bin_average_is_the_area_weighted_mean(nu):
    lo, hi = np.array([0.0, 0.3, 0.9]), np.array([0.1, 0.45, 1.0])
    got = A.profile_shape(nu, x_lo=lo, x_hi=hi)
    for a, b, g in zip(lo, hi, got):
        x = np.linspace(a, b, 200_001)
        f = np.clip(1 - x**2, 0, None) ** (1 / nu) * x
        num = np.trapezoid(f, x) / np.trapezoid(x, x)
        assert g == pytest.approx(num, rel=1e-4)
    assert A.profile_shape(2.0, x=np.array([0.0, 0.6, 1.0, 1.5])) == pytest.approx([1.0, 0.8, 0.0, 0.0])


# ------------------------------------------------------------------------------------------
# velocity_profile and packing_profile
# ------------------------------------------------------------------------------------------


def test_velocity_profile_recovers_bin_averages_within_their_se():
    rng = np.random.default_rng(1)
    R, nb, sigma_rel = 9 * R_P, 18, 0.08
    # Sphere centres cross only at r < R - r_p (bins 16 and 17 stay empty).
    good = crossings(R, 20_000, rng, sigma_rel=sigma_rel, r_max=R - R_P, t=(1.0, 2.0))
    # Crossings outside the window, upward ones and ones outside the outlet must be ignored.
    junk = pl.concat(
        [
            crossings(R, 500, rng, t=(0.0, 0.99)).with_columns(pl.col("vz") * 3),
            crossings(R, 300, rng, t=(1.0, 2.0)).with_columns(-pl.col("vz")),
            crossings(R, 50, rng, t=(1.0, 2.0)).with_columns(pl.col("x") + 2 * R),
        ]
    )
    prof = A.velocity_profile(pl.concat([good, junk]), R, bins=nb, window=(1.0, 2.0))
    assert prof.columns == ["bin", "r_lo", "r_hi", "r_mid", "r_mean", "v", "v_se", "count"]
    assert prof.height == nb and int(prof["count"].sum()) == good.height
    assert prof["count"].to_list()[16:] == [0, 0] and prof["v"][16:].is_nan().all()
    prof = prof.head(16)
    v0 = math.sqrt(2 * G * R)
    x0, x1 = prof["r_lo"].to_numpy() / R, prof["r_hi"].to_numpy() / R
    expect = v0 * A.profile_shape(2.0, x_lo=x0, x_hi=x1)
    pulls = (prof["v"].to_numpy() - expect) / prof["v_se"].to_numpy()
    assert np.all(np.abs(pulls) < 4), pulls
    assert np.sum(pulls**2) < 42  # chi2 with 16 dof: p ~ 4e-4
    # The SE is the per-bin spread / sqrt(n): noise plus the profile's variation over the bin.
    ev2 = v0**2 * (1 - (x0**2 + x1**2) / 2)
    sd = np.sqrt((sigma_rel * v0) ** 2 + ev2 - expect**2)
    ratio = prof["v_se"].to_numpy() / (sd / np.sqrt(prof["count"].to_numpy()))
    assert np.all(np.abs(ratio - 1) < 0.35), ratio


def test_velocity_profile_empty_bins_and_pyarrow_input():
    R = 6 * R_P
    df = pl.DataFrame({"x": [0.001, 0.002, 0.08], "y": [0.0, 0.0, 0.0], "vz": [-1.0, -1.2, -0.5], "time": [0.0] * 3})
    prof = A.velocity_profile(df.to_arrow(), R, bins=4)
    assert prof["count"].to_list() == [2, 0, 0, 1]
    assert prof["v"][0] == pytest.approx(1.1)
    assert math.isnan(prof["v"][1]) and math.isnan(prof["v_se"][3])  # empty bin; one crossing
    assert prof["v_se"][0] == pytest.approx(np.std([1.0, 1.2], ddof=1) / math.sqrt(2))
    with pytest.raises(ValueError, match="missing column"):
        A.velocity_profile(df.drop("vz"), R)
    with pytest.raises(ValueError, match="time"):
        A.velocity_profile(df.drop("time"), R, window=(0.0, 1.0))
    with pytest.raises(ValueError, match="R must be > 0"):
        A.velocity_profile(df, 0.0)


def test_packing_profile_is_the_mean_and_se_over_snapshots():
    rng = np.random.default_rng(2)
    nb, ns = 6, 25
    phi = rng.random((ns, nb))
    e = np.linspace(0, 0.1, nb + 1)
    df = pl.DataFrame(
        {
            "snapshot": np.repeat(np.arange(ns), nb).astype(np.uint32),
            "time": np.repeat(np.arange(ns) * 0.1, nb),
            "bin": np.tile(np.arange(nb), ns).astype(np.uint32),
            "r_lo": np.tile(e[:-1], ns),
            "r_hi": np.tile(e[1:], ns),
            "r_mid": np.tile(0.5 * (e[:-1] + e[1:]), ns),
            "phi": phi.ravel(),
        }
    )
    prof = A.packing_profile(df.to_arrow())
    assert prof["phi"].to_numpy() == pytest.approx(phi.mean(axis=0))
    assert prof["phi_se"].to_numpy() == pytest.approx(phi.std(axis=0, ddof=1) / math.sqrt(ns))
    assert prof["snapshots"].to_list() == [ns] * nb
    win = A.packing_profile(df, window=(0.0, 0.95))  # snapshots 0..9
    assert win["phi"].to_numpy() == pytest.approx(phi[:10].mean(axis=0))
    # NaN marks an empty bin in a snapshot: skipped, as in the engine.
    holed = df.with_columns(pl.when((pl.col("snapshot") == 0) & (pl.col("bin") == 1)).then(math.nan).otherwise(pl.col("phi")).alias("phi"))
    h = A.packing_profile(holed)
    assert h["snapshots"].to_list() == [ns, ns - 1] + [ns] * (nb - 2)
    assert h["phi"][1] == pytest.approx(phi[1:, 1].mean())
    with pytest.raises(ValueError, match="missing column"):
        A.packing_profile(df.drop("phi"))


# ------------------------------------------------------------------------------------------
# collapses (Eqs. 1 and 2, Figs. 2b and 3b)
# ------------------------------------------------------------------------------------------


def test_collapse_velocity_recovers_nu_and_v0_from_crossings():
    rng = np.random.default_rng(3)
    profs = []
    for R in RADII:
        c = crossings(R, 6000, rng, r_max=R - R_P)  # sphere centres cross only at r < R - r_p
        profs.append((R, A.velocity_profile(c, R, bins=int(round(3 * R / R_P)))))  # bins not aligned with R - r_p
    fit = A.collapse_velocity(profs, r_p=R_P)
    within(fit, "nu", 2.0)
    assert fit.err("nu") < 0.1
    per_r = fit.tables["per_R"]
    for R, v0, se in per_r.select("R", "v0", "v0_se").iter_rows():
        assert abs(v0 - math.sqrt(2 * G * R)) < 4 * se
    assert 0.5 < fit.chi2_dof < 1.6
    col = fit.tables["collapsed"]
    assert set(col.columns) == {"profile", "R", "r_over_R", "v_over_v0", "err", "used"}
    assert col["profile"].unique().sort().to_list() == list(range(per_r.height))
    used = col.filter(pl.col("used"))
    assert used.height == fit.n
    assert used["r_over_R"].max() < 1.0


def test_collapse_velocity_uncertainty_matches_the_scatter_over_seeds():
    """Pulls (ν_fit − 2)/σ_ν over independent samples have mean ≈ 0 and std ≈ 1."""
    pulls, nus, errs = [], [], []
    for seed in range(60):
        rng = np.random.default_rng(100 + seed)
        profs = []
        for R in RADII:
            c = crossings(R, 1500, rng, r_max=R - R_P)
            profs.append((R, A.velocity_profile(c, R, bins=int(round(2 * R / R_P)))))
        f = A.collapse_velocity(profs, r_p=R_P)
        pulls.append((f["nu"] - 2.0) / f.err("nu"))
        nus.append(f["nu"])
        errs.append(f.err("nu"))
    pulls = np.array(pulls)
    # With 60 samples the std of the pulls is known to ~9 % and the mean to ~0.13.
    assert abs(pulls.mean()) < 0.45
    assert 0.7 < pulls.std(ddof=1) < 1.35
    assert 0.5 < np.std(nus, ddof=1) / np.mean(errs) < 2.0


def test_collapse_packing_recovers_nu_4():
    rng = np.random.default_rng(4)
    truth = Truth()
    profs = [
        (R, binned_profile(R, rng, amp=truth.phi0(R), nu=4.0, sigma=0.004, nbins=int(round(2 * R / R_P)), col="phi"))
        for R in RADII
    ]
    fit = A.collapse_packing(profs)
    within(fit, "nu", 4.0)
    for R, p0, se in fit.tables["per_R"].select("R", "phi0", "phi0_se").iter_rows():
        assert abs(p0 - truth.phi0(R)) < 4 * se
    assert "phi_over_phi0" in fit.tables["collapsed"].columns
    # Leaving the border bins out (the paper: the scaling fails very close to the border).
    cut = A.collapse_packing(profs, r_max_over_R=0.9)
    assert cut.n < fit.n
    within(cut, "nu", 4.0)


def test_collapse_packing_pulls():
    pulls = []
    for seed in range(60):
        rng = np.random.default_rng(200 + seed)
        profs = [(R, binned_profile(R, rng, amp=0.5, nu=4.0, sigma=0.01, nbins=14, col="phi")) for R in RADII]
        f = A.collapse_packing(profs)
        pulls.append((f["nu"] - 4.0) / f.err("nu"))
    pulls = np.array(pulls)
    assert abs(pulls.mean()) < 0.45
    assert 0.7 < pulls.std(ddof=1) < 1.35


def test_fit_profile_single_radius_free_and_fixed_nu():
    rng = np.random.default_rng(5)
    R = 9 * R_P
    prof = binned_profile(R, rng, amp=1.5, nu=2.0, sigma=0.01, nbins=18)
    free = A.fit_profile(R, prof, "v")
    within(free, "nu", 2.0)
    within(free, "A", 1.5)
    fixed = A.fit_profile(R, prof, "v", nu=2.0)
    assert set(fixed.params) == {"A"} and fixed.dof == 17
    within(fixed, "A", 1.5)
    assert fixed.err("A") < free.err("A")  # fixing ν removes its correlation with A


def test_collapse_errors():
    R = 7 * R_P
    one = pl.DataFrame({"r_lo": [0.0], "r_hi": [R], "r_mid": [R / 2], "v": [1.0], "v_se": [0.1]})
    with pytest.raises(ValueError, match="needs at least 2 bins"):
        A.collapse_velocity([(R, one)], min_count=0)
    with pytest.raises(ValueError, match="no profiles"):
        A.collapse_velocity([])
    with pytest.raises(ValueError, match="missing column"):
        A.collapse_packing([(R, one)])
    nan = one.with_columns(pl.lit(float("nan")).alias("v"))
    with pytest.raises(ValueError, match="no usable bins"):
        A.collapse_velocity([(R, nan)], min_count=0)


# ------------------------------------------------------------------------------------------
# scalings with R
# ------------------------------------------------------------------------------------------


def test_v0_vs_sqrt2gR_recovers_c():
    rng = np.random.default_rng(6)
    R = np.array(RADII)
    se = np.full(R.size, 0.01)
    v0 = 0.95 * np.sqrt(2 * G * R) + se * rng.standard_normal(R.size)
    fit = A.v0_vs_sqrt2gR(R, -v0, se, G)  # the sign of v(0) does not matter
    within(fit, "c", 0.95)
    assert fit.err_unscaled("c") == pytest.approx(1 / math.sqrt(np.sum(2 * G * R / se**2)), rel=1e-6)
    assert fit.err("c") == fit.err_unscaled("c") * math.sqrt(max(1.0, fit.chi2_dof))  # quoted: scaled
    t = fit.tables["per_R"]
    assert t["ratio"].to_numpy() == pytest.approx(v0 / np.sqrt(2 * G * R))
    assert t["within_10pct"].all()
    with pytest.raises(ValueError, match="same length"):
        A.v0_vs_sqrt2gR(R, v0[:2], se, G)


def test_fit_phi0_recovers_phi_inf_alpha_beta():
    truth = Truth()
    R = np.linspace(5, 20, 8) * R_P
    se = np.full(R.size, 0.002)
    rng = np.random.default_rng(7)
    y = np.array([truth.phi0(r) for r in R]) + se * rng.standard_normal(R.size)
    fit = A.fit_phi0(R, y, se)
    within(fit, "phi_inf", truth.phi_inf)
    within(fit, "alpha", truth.alpha)
    within(fit, "beta", truth.beta)
    assert fit.dof == 5 and fit.cov.shape == (3, 3)


def test_fit_phi0_pulls():
    truth = Truth()
    R = np.linspace(5, 20, 8) * R_P
    se = np.full(R.size, 0.002)
    base = np.array([truth.phi0(r) for r in R])
    pulls = {"phi_inf": [], "alpha": [], "beta": []}
    for seed in range(60):
        rng = np.random.default_rng(300 + seed)
        f = A.fit_phi0(R, base + se * rng.standard_normal(R.size), se)
        for k, true in (("phi_inf", truth.phi_inf), ("alpha", truth.alpha), ("beta", truth.beta)):
            pulls[k].append((f[k] - true) / f.err(k))
    for k, p in pulls.items():
        p = np.array(p)
        assert abs(p.mean()) < 0.5, k
        assert 0.65 < p.std(ddof=1) < 1.4, k


def test_fit_phi0_needs_three_radii():
    with pytest.raises(ValueError, match="at least 3 distinct radii, got 2"):
        A.fit_phi0([0.1, 0.2], [0.5, 0.55], [0.01, 0.01])
    # Several seeds at two radii are as many points as three radii, but the three parameters
    # are not determined by two radii.
    with pytest.raises(ValueError, match="at least 3 distinct radii, got 2"):
        A.fit_phi0([0.1, 0.1, 0.2, 0.2], [0.5, 0.51, 0.55, 0.56], [0.01] * 4)
    with pytest.raises(ValueError, match="> 0"):
        A.fit_phi0([0.1, 0.2, 0.3], [0.5, 0.55, 0.56], [0.01, 0.0, 0.01])


def test_eq3_constant_is_the_integral_of_phi_v():
    # W = rho ∫ phi v 2πr dr for the paper's profiles against C rho sqrt(g) phi0 R^(5/2).
    R, phi0 = 0.15, 0.55
    r = np.linspace(0, R, 400_001)
    v = math.sqrt(2 * G * R) * np.sqrt(1 - (r / R) ** 2)
    phi = phi0 * (1 - (r / R) ** 2) ** 0.25
    W = RHO * np.trapezoid(phi * v * 2 * np.pi * r, r)
    C = A.eq3_constant(2.0, 4.0)
    assert C == pytest.approx(math.pi * math.sqrt(2) / 1.75)
    assert float(A.w_eq3_model(R, C, RHO, G, phi0)) == pytest.approx(W, rel=1e-5)


def test_fit_w_eq3_recovers_C():
    truth = Truth()
    R = np.array(RADII + [15 * R_P, 17 * R_P])
    W = np.array([truth.W(r) for r in R])
    se = 0.01 * W
    rng = np.random.default_rng(8)
    Wn = W + se * rng.standard_normal(R.size)
    fit = A.fit_w_eq3(R, Wn, se, RHO, G, truth.phi_inf, truth.alpha, truth.beta)
    within(fit, "C", truth.C())
    assert fit.dof == R.size - 1
    # Errors of φ∞, α, β propagate into C.
    cov = np.diag([0.01, 0.02, 0.005]) ** 2
    fit2 = A.fit_w_eq3(R, Wn, se, RHO, G, truth.phi_inf, truth.alpha, truth.beta, phi0_cov=cov)
    assert fit2["C"] == pytest.approx(fit["C"])
    assert fit2.extra["C_err_phi0"] > 0
    assert fit2.extra["C_err_total"] == pytest.approx(math.hypot(fit.err("C"), fit2.extra["C_err_phi0"]))
    # Measured φ(0) instead of the φ(0)(R) fit.
    phi0 = np.array([truth.phi0(r) for r in R])
    f3 = A.fit_w_eq3_measured_phi0(R, Wn, se, RHO, G, phi0, np.full(R.size, 1e-4))
    within(f3, "C", truth.C())
    assert f3.tables["per_R"]["reduced"].to_numpy() == pytest.approx(truth.C(), rel=0.05)


def test_fit_w_eq3_pulls():
    truth = Truth()
    R = np.array(RADII)
    W = np.array([truth.W(r) for r in R])
    se = 0.02 * W
    pulls = []
    for seed in range(100):
        rng = np.random.default_rng(400 + seed)
        f = A.fit_w_eq3(R, W + se * rng.standard_normal(R.size), se, RHO, G, truth.phi_inf, truth.alpha, truth.beta)
        pulls.append((f["C"] - truth.C()) / f.err("C"))
    pulls = np.array(pulls)
    assert abs(pulls.mean()) < 0.35 and 0.75 < pulls.std(ddof=1) < 1.3


def test_fit_beverloo_recovers_C_and_k():
    C, k, phi_b, d = 0.58, 1.5, 0.64, 2 * R_P
    R = np.linspace(4, 16, 7) * R_P
    W = A.beverloo_model(R, C, k, RHO, phi_b, G, d)
    se = 0.01 * W
    pulls_c, pulls_k = [], []
    for seed in range(60):
        rng = np.random.default_rng(500 + seed)
        f = A.fit_beverloo(R, W + se * rng.standard_normal(R.size), se, RHO, phi_b, G, d)
        if seed == 0:
            within(f, "C", C)
            within(f, "k", k)
            assert f.dof == R.size - 2
        pulls_c.append((f["C"] - C) / f.err("C"))
        pulls_k.append((f["k"] - k) / f.err("k"))
    for p in (np.array(pulls_c), np.array(pulls_k)):
        assert abs(p.mean()) < 0.45 and 0.7 < p.std(ddof=1) < 1.35
    with pytest.raises(ValueError, match="at least 2 distinct radii, got 1"):
        A.fit_beverloo(R[:1], W[:1], se[:1], RHO, phi_b, G, d)
    # Two seeds at one radius: two points, one radius; C and k are not both determined.
    with pytest.raises(ValueError, match="at least 2 distinct radii, got 1"):
        A.fit_beverloo(np.repeat(R[:1], 2), np.repeat(W[:1], 2), np.repeat(se[:1], 2), RHO, phi_b, G, d)


def test_fit_to_dict_is_json_ready():
    f = A.v0_vs_sqrt2gR([0.1], [1.4], [0.01], G)
    d = f.to_dict()
    assert d["dof"] == 0 and d["chi2_dof"] is None  # NaN becomes null
    json.dumps(d, allow_nan=False)
    assert d["tables"]["per_R"][0]["within_10pct"] is True


# ------------------------------------------------------------------------------------------
# run directories
# ------------------------------------------------------------------------------------------


def test_load_run_and_sweep_table(tmp_path):
    dirs = make_sweep(tmp_path, ks=(11, 7, 9))
    runs = A.load_runs(dirs)
    assert [round(r.R / R_P) for r in runs] == [7, 9, 11]
    run = runs[0]
    assert run.complete and run.g == pytest.approx(G) and run.d == pytest.approx(2 * R_P)
    assert run.window == (1.0, 2.0) and run.radial_bins == 14
    assert run.has("crossings") and run.frame("crossings")["time"].min() < 1.0
    vp = run.velocity_profile()
    assert vp.height == 14 and int(vp["count"].sum()) == run.frame("crossings").filter(pl.col("time") >= 1.0).height
    sw = A.sweep_table(runs)
    assert sw.columns[:11] == ["R", "R_over_d", "W", "W_se", "W_prof", "W_prof_se", "v0", "v0_se", "phi0", "phi0_se", "sqrt_2gR"]
    assert sw["R"].is_sorted() and (sw["v0"] > 0).all()
    assert sw["R_over_d"].to_list() == pytest.approx([3.5, 4.5, 5.5])
    v, phi = A.split_profiles(run.profiles())
    assert (v["v"] > 0).all() and "phi" in phi.columns


def test_run_errors(tmp_path):
    with pytest.raises(ValueError, match="not a run directory"):
        A.Run(tmp_path / "nope")
    with pytest.raises(ValueError, match="no run.json"):
        A.Run(tmp_path)
    d = make_run(tmp_path / "inc", 7 * R_P, complete=False)
    assert not A.Run(d).complete
    with pytest.raises(ValueError, match=r"inc: run is not complete"):
        A.Run(d, require_complete=True)
    js = json.loads((d / "run.json").read_text())
    del js["scene"]["outlet"]
    (d / "run.json").write_text(json.dumps(js))
    with pytest.raises(ValueError, match="scene.outlet.radius"):
        A.Run(d)


def test_the_old_ways_to_open_a_run_still_open_it_and_warn(tmp_path):
    d = make_run(tmp_path / "r", 7 * R_P)
    for open_ in (A.load_run, A.read_run, A.Run.open):
        with pytest.warns(DeprecationWarning, match="use Run"):
            assert open_(d).summary == A.Run(d).summary


def test_analyze_synthetic_sweep_recovers_the_paper_scalings(tmp_path):
    truth = Truth()
    runs = A.load_runs(make_sweep(tmp_path, ks=(5, 7, 9, 11, 13)))
    a = A.analyze(runs)
    assert a.skipped == {}
    within(a.v_collapse, "nu", truth.nu_v)
    within(a.phi_collapse, "nu", truth.nu_phi)
    within(a.v0_scaling, "c", truth.c_v)
    within(a.w_eq3_measured_phi0, "C", truth.C())
    for name in ("phi_inf", "alpha", "beta"):
        assert np.isfinite(a.phi0_fit.err(name))
    within(a.phi0_fit, "phi_inf", truth.phi_inf, k=5)
    C, Ce = a.w_eq3["C"], a.w_eq3.extra["C_err_total"]
    assert abs(C - truth.C()) < 4 * Ce
    cp, ce = a.eq3_constant_from_profiles.value, a.eq3_constant_from_profiles.se
    assert abs(cp - truth.C()) < 4 * ce
    assert {"v0_fit", "phi0_fit", "nu_v_R", "nu_phi_R"} <= set(a.sweep.columns)


def test_a_runs_profiles_carry_the_engines_batch_means_errors(micro_run):
    """The fits read v(r) and φ(r) through ``Run.velocity_profile``/``packing_profile``: with the
    run's own bins their SEs are the engine's batch means over time (``profiles.parquet``), the
    means the engine's too; other bins keep the independent-sample s/√n."""
    run = A.Run(micro_run.out)
    v_eng, phi_eng = A.split_profiles(run.profiles())
    v = run.velocity_profile()
    np.testing.assert_array_equal(v["v_se"].to_numpy(), v_eng["v_se"].to_numpy())
    np.testing.assert_allclose(v["v"].to_numpy(), v_eng["v"].to_numpy(), rtol=1e-12)
    phi = run.packing_profile()
    np.testing.assert_array_equal(phi["phi_se"].to_numpy(), phi_eng["phi_se"].to_numpy())
    np.testing.assert_allclose(phi["phi"].to_numpy(), phi_eng["phi"].to_numpy(), rtol=1e-12)
    other = run.velocity_profile(bins=run.radial_bins + 1)
    independent = A.velocity_profile(run.frame("crossings"), run.R, bins=run.radial_bins + 1, window=run.window)
    np.testing.assert_array_equal(other["v_se"].to_numpy(), independent["v_se"].to_numpy())


# ------------------------------------------------------------------------------------------
# quoted errors: scaled by √(χ²/dof) where it exceeds 1 (PDG/Birge); p-value and model_rejected
# ------------------------------------------------------------------------------------------


def _residuals_orthogonal_to(u, sum_sq, seed):
    """A fixed residual pattern e with Σ e u = 0 and Σ e² = ``sum_sq``: for a weighted
    proportional fit y = c x with u = x/σ and y = c x + σ e, the fitted c is exactly c and
    χ² = Σ e² exactly."""
    e = np.random.default_rng(seed).standard_normal(u.size)
    e -= (e @ u) / (u @ u) * u
    return e * math.sqrt(sum_sq / (e @ e))


def test_quoted_errors_are_scaled_by_sqrt_chi2_dof():
    from scipy.stats import chi2 as chi2_dist

    # v(0) = c √(2gR) with known σ, data made with residuals of 3σ: χ²/dof = 9 exactly.
    R = np.linspace(5, 24, 20) * R_P
    x = np.sqrt(2 * G * R)
    se = np.linspace(0.005, 0.02, R.size)
    dof = R.size - 1
    e = _residuals_orthogonal_to(x / se, 9.0 * dof, seed=11)
    fit = A.v0_vs_sqrt2gR(R, 0.95 * x + se * e, se, G)
    assert fit["c"] == pytest.approx(0.95, rel=1e-9)
    assert fit.dof == dof and fit.chi2 == pytest.approx(9.0 * dof, rel=1e-9)
    # Unscaled: the analytic weighted-least-squares error of a proportional fit.
    sigma_c = 1.0 / math.sqrt(np.sum(x**2 / se**2))
    assert fit.err_unscaled("c") == pytest.approx(sigma_c, rel=1e-6)
    assert fit.errors_unscaled["c"] == fit.err_unscaled("c")
    # Quoted: × √(χ²/dof), exactly; the covariance carries the square of the scale.
    assert fit.error_scale == math.sqrt(fit.chi2 / fit.dof) == pytest.approx(3.0, rel=1e-9)
    assert fit.err("c") == fit.err_unscaled("c") * fit.error_scale
    assert fit.errors["c"] == fit.err("c") and fit.estimate("c").se == fit.err("c")
    np.testing.assert_allclose(fit.cov, fit.cov_unscaled * fit.chi2_dof, rtol=1e-15)
    assert fit.p_value == chi2_dist.sf(fit.chi2, fit.dof)
    # The model is right but the errors are 3× too small: χ² = 171 with 19 dof, p ~ 1e-26.
    assert fit.model_rejected
    d = fit.to_dict()
    assert d["errors"]["c"] == fit.err("c") and d["errors_unscaled"]["c"] == fit.err_unscaled("c")
    assert d["error_scale"] == fit.error_scale and d["p_value"] == fit.p_value
    assert d["model_rejected"] is True and d["dof"] == dof and d["chi2_dof"] == pytest.approx(9.0)
    json.dumps(d, allow_nan=False)


def test_errors_are_not_scaled_where_chi2_dof_is_at_most_1():
    from scipy.stats import chi2 as chi2_dist

    R = np.linspace(5, 24, 20) * R_P
    x = np.sqrt(2 * G * R)
    se = np.full(R.size, 0.01)
    dof = R.size - 1
    # χ² = 0.8 dof exactly, so p = chi2.sf(15.2, 19) ≈ 0.71, far above 0.001 by construction
    # (no seed can make it fail): a correct model with correct errors.
    fit = A.v0_vs_sqrt2gR(R, 1.02 * x + se * _residuals_orthogonal_to(x / se, 0.8 * dof, seed=12), se, G)
    assert fit.chi2_dof == pytest.approx(0.8, rel=1e-9)
    assert fit.error_scale == 1.0
    assert fit.err("c") == fit.err_unscaled("c") == pytest.approx(1 / math.sqrt(np.sum(x**2 / se**2)), rel=1e-6)
    np.testing.assert_array_equal(fit.cov, fit.cov_unscaled)
    assert fit.p_value == pytest.approx(chi2_dist.sf(0.8 * dof, dof), rel=1e-6) and fit.p_value > 0.5
    assert not fit.model_rejected
    # dof = 0: no test, no scale.
    one = A.v0_vs_sqrt2gR([0.1], [1.4], [0.01], G)
    assert one.dof == 0 and one.error_scale == 1.0 and math.isnan(one.p_value) and not one.model_rejected
    d = one.to_dict()
    assert d["error_scale"] == 1.0 and d["p_value"] is None and d["model_rejected"] is False
    assert d["errors"] == d["errors_unscaled"]


def test_a_line_fitted_to_a_parabola_is_rejected():
    from scipy.stats import chi2 as chi2_dist

    from siloflow.analysis.fitting import _fit, _make_fit

    x = np.linspace(0.0, 1.0, 11)
    y = x**2
    s = np.full(x.size, 0.01)
    popt, pcov, chi2 = _fit("line", "y = a + b x", lambda i, a, b: a + b * x[i], y, s, ["a", "b"], [0.0, 1.0])
    fit = _make_fit("y = a + b x", ["a", "b"], popt, pcov, chi2, x.size)
    # The exact weighted least squares of the line (equal σ: ordinary least squares).
    X = np.stack([np.ones_like(x), x], axis=1)
    coef, res, *_ = np.linalg.lstsq(X, y, rcond=None)
    assert fit["a"] == pytest.approx(coef[0], abs=1e-9) and fit["b"] == pytest.approx(coef[1], rel=1e-9)
    assert fit.chi2 == pytest.approx(float(res[0]) / 0.01**2, rel=1e-8)  # ≈ 172 with 9 dof
    assert fit.p_value == chi2_dist.sf(fit.chi2, 9) and fit.p_value < 1e-20
    assert fit.model_rejected
    assert fit.error_scale == pytest.approx(math.sqrt(fit.chi2 / 9))
    for k in ("a", "b"):
        assert fit.err(k) == fit.err_unscaled(k) * fit.error_scale
    # The parabola itself, with the same errors and χ² = dof (residuals orthogonal to the model's
    # columns): not rejected, p = chi2.sf(8, 8) ≈ 0.43.
    X3 = np.stack([np.ones_like(x), x, x**2], axis=1)
    e = np.random.default_rng(13).standard_normal(x.size)
    e -= X3 @ np.linalg.lstsq(X3, e, rcond=None)[0]
    e *= math.sqrt(8 / (e @ e))
    y3 = y + 0.01 * e
    popt, pcov, chi2 = _fit("parabola", "y = a + b x + c x^2", lambda i, a, b, c: a + b * x[i] + c * x[i] ** 2,
                            y3, s, ["a", "b", "c"], [0.0, 0.0, 1.0])
    good = _make_fit("y = a + b x + c x^2", ["a", "b", "c"], popt, pcov, chi2, x.size)
    assert good.chi2 == pytest.approx(8.0, rel=1e-6) and good["c"] == pytest.approx(1.0, rel=1e-9)
    assert good.p_value == pytest.approx(chi2_dist.sf(8.0, 8), rel=1e-5) and good.p_value > 0.4
    assert not good.model_rejected


def test_propagated_errors_use_the_quoted_covariance():
    truth = Truth()
    R = np.array(RADII + [15 * R_P, 17 * R_P])
    W = np.array([truth.W(r) for r in R])
    se = 0.01 * W
    base = W / truth.C()
    dof = R.size - 1
    # W with residuals of 2σ (χ²/dof = 4 exactly, C exactly the truth): the quoted error is 2× the
    # unscaled one, and C_err_total adds the quoted one to the φ(0)(R) part in quadrature.
    Wn = W + se * _residuals_orthogonal_to(base / se, 4.0 * dof, seed=14)
    cov = np.diag([0.01, 0.02, 0.005]) ** 2
    f = A.fit_w_eq3(R, Wn, se, RHO, G, truth.phi_inf, truth.alpha, truth.beta, phi0_cov=cov)
    assert f["C"] == pytest.approx(truth.C(), rel=1e-9)
    assert f.error_scale == pytest.approx(2.0, rel=1e-9)
    assert f.extra["C_err_total"] == pytest.approx(math.hypot(f.err("C"), f.extra["C_err_phi0"]), rel=1e-12)
    assert f.extra["C_err_total"] > math.hypot(f.err_unscaled("C"), f.extra["C_err_phi0"])
    # φ(0)(R)'s covariance scaled by s² propagates s × the error into C.
    f9 = A.fit_w_eq3(R, Wn, se, RHO, G, truth.phi_inf, truth.alpha, truth.beta, phi0_cov=9 * cov)
    assert f9.extra["C_err_phi0"] == pytest.approx(3 * f.extra["C_err_phi0"], rel=1e-6)
    # fit_phi0's quoted covariance is the unscaled one × χ²/dof when χ²/dof > 1.
    Rp = np.linspace(5, 20, 8) * R_P
    sp = np.full(Rp.size, 0.002)
    y = np.array([truth.phi0(r) for r in Rp]) + 3 * sp * np.random.default_rng(15).standard_normal(Rp.size)
    pf = A.fit_phi0(Rp, y, sp)
    assert pf.chi2_dof > 1
    np.testing.assert_allclose(pf.cov, pf.cov_unscaled * pf.chi2_dof, rtol=1e-12)
    for k in ("phi_inf", "alpha", "beta"):
        assert pf.err(k) == pytest.approx(math.sqrt(pf.cov[list(pf.params).index(k), list(pf.params).index(k)]), rel=1e-12)


def test_collapse_quotes_nu_with_the_scaled_error():
    # Profiles with 2σ noise but σ stated: χ²/dof ≈ 4, the quoted error of ν ≈ 2× the unscaled.
    rng = np.random.default_rng(16)
    profs = []
    for R in RADII:
        p = binned_profile(R, rng, amp=0.5, nu=4.0, sigma=0.02, nbins=14, col="phi")
        profs.append((R, p.with_columns(pl.col("phi_se") / 2)))
    f = A.collapse_packing(profs)
    assert f.chi2_dof > 2.5
    assert f.error_scale == math.sqrt(f.chi2_dof)
    assert f.err("nu") == f.err_unscaled("nu") * f.error_scale
    np.testing.assert_allclose(f.cov, f.cov_unscaled * f.chi2_dof, rtol=1e-15)
    # The per-R amplitudes stay unscaled (inputs of the φ(0)(R) fit, which tests them itself).
    t = f.tables["per_R"]
    assert np.all(t["phi0_se"].to_numpy() == np.sqrt(np.diag(f.cov_unscaled))[:-1])
