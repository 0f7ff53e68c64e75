"""The convergence study (``siloflow converge``) on the micro silo, and the single-contact
time-step study.

The silo study runs once per module on the micro silo with a reduced ladder (two time steps, a
size level the micro container cannot take, three windows) and a sampling window of 0.8 s, so that
the reference holds more than the 64 crossings the engine's blocking analysis needs.
"""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import polars as pl
import pytest

import siloflow as sf
import siloflow.converge as cv
from conftest import MICRO, SCENES
from siloflow.converge import contact_study, converge, error_orders, error_parts, main, study, window_results

STUDY_OVERRIDES = {**MICRO, "discharge.duration": 0.8}
# The coarsest dt level keeps the fill (restitution 0.3) within the engine's stability limits for
# its damping (0.2 of Δt_crit: 16.4 steps per contact for the normal spring and 18 for the
# tangential one at e = 0.3, with the second-order dashpot; the fill has 82.5/77 times the
# steps per contact of the discharge).
LADDER = {"dt": [20, 18], "size": [0.85], "window": [1, 2, 4]}


@pytest.fixture(scope="module")
def micro_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("converge")
    res = converge(
        SCENES / "tiny_R04.toml",
        out,
        knobs=("dt", "size", "window"),
        ladder=LADDER,
        overrides=STUDY_OVERRIDES,
        threads=1,
        contact=False,
        quiet=True,
    )
    return res, out


def _row(table: pl.DataFrame, knob: str, level: float | None = None) -> dict:
    rows = [r for r in table.to_dicts() if r["knob"] == knob and (level is None or r["level"] == level)]
    assert len(rows) == 1, (knob, level, rows)
    return rows[0]


def test_names_import_both_ways():
    # `siloflow.converge` is the package (not a function shadowing it), and calling it runs the
    # study: `siloflow.converge(scene, out, ...)` and `import siloflow.converge as cv` both work.
    import types

    assert isinstance(cv, types.ModuleType) and sf.converge is cv
    assert study is converge and cv.converge is converge
    assert callable(sf.converge)
    for name in ("contact_study", "main", "window_results", "error_parts", "converge"):
        assert getattr(cv, name) is getattr(sf.converge, name)
    assert sf.contact_study is contact_study
    with pytest.raises(ValueError, match="invalid knob"):
        sf.converge(SCENES / "tiny_R04.toml", "unused", knobs=("colour",))


def test_study_writes_its_files_and_table(micro_study):
    res, out = micro_study
    for name in ("convergence.parquet", "work_precision.png", "verdict.txt", "verdict.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert (out / "runs" / "reference" / "run.json").is_file()
    assert (out / "runs" / "dt_20" / "run.json").is_file()
    table = pl.read_parquet(out / "convergence.parquet")
    assert table.height == res.table.height == 1 + 2 + 1 + 3
    for col in ("knob", "level", "overrides", "wall_time_s", "particle_steps_per_s", "simulated_time_s", "w", "w_se",
                "w_prof", "v0", "v0_se", "phi0", "phi0_se", "v_profile_rms", "phi_profile_rms", "max_overlap_ratio",
                "dt_over_tc", "w_err", "w_err_stat", "w_err_sys", "v0_err_sys", "phi0_err_sys", "status"):
        assert col in table.columns, col
    ref = _row(table, "reference")
    assert ref["status"] == "finished" and ref["w_err"] == 0.0
    dt20 = _row(table, "dt", 20.0)
    assert json.loads(dt20["overrides"])["run.dt"] == pytest.approx(sf.Silo.from_toml(SCENES / "tiny_R04.toml").check().t_c_pp / 20)
    assert dt20["dt_over_tc"] == pytest.approx(1 / 20, rel=1e-9)
    # (Its wall time is measured, not asserted: speed belongs in the benches.)
    assert dt20["wall_time_s"] > 0
    # The micro container (0.1 m) scaled by 0.85 is narrower than outlet + 2 r_p: skipped, noted.
    size = _row(table, "size", 0.85)
    assert size["status"].startswith("skipped") and "outlet + 2 r_p" in size["status"]
    # Windows are prorated, not run: the same run directory, shorter simulated time and wall time.
    w2 = _row(table, "window", 2.0)
    assert w2["wall_prorated"] and w2["run_dir"] == ref["run_dir"]
    assert w2["wall_time_s"] < ref["wall_time_s"]
    t_sample = ref["simulated_time_s"] - 0.8
    assert w2["simulated_time_s"] == pytest.approx(t_sample + 0.4)
    assert w2["wall_time_s"] == pytest.approx(ref["wall_time_s"] * (t_sample + 0.4) / ref["simulated_time_s"])


def test_window_k1_reproduces_run_json(micro_study):
    res, out = micro_study
    run = json.loads((out / "runs" / "reference" / "run.json").read_text())["results"]
    k1 = _row(res.table, "window", 1.0)
    assert run["w_se_kg_s"] is not None  # the reference has the engine's blocking SE
    for col, key in (("w", "w_kg_s"), ("w_se", "w_se_kg_s"), ("w_block_length_s", "w_block_length_s"),
                     ("w_prof", "w_from_profiles_kg_s"), ("w_prof_se", "w_from_profiles_se_kg_s"),
                     ("v0", "v0_m_s"), ("v0_se", "v0_se_m_s"), ("phi0", "phi0"), ("phi0_se", "phi0_se")):
        assert k1[col] == pytest.approx(run[key], rel=1e-12, abs=1e-15), col
    assert k1["w_err"] == 0.0 and k1["v_profile_rms"] == 0.0
    # Every real variant's numbers come from the same code path, so they match its run.json too.
    d = json.loads((out / "runs" / "dt_18" / "run.json").read_text())["results"]
    dt18 = _row(res.table, "dt", 18.0)
    assert dt18["w"] == pytest.approx(d["w_kg_s"], rel=1e-12)
    assert dt18["v0"] == pytest.approx(d["v0_m_s"], rel=1e-12)


def test_a_shorter_run_is_the_window_of_the_longer_one(micro_study, micro_run):
    # The premise of the window knob: a run with duration T/2 is bit-identical to the reference up
    # to its end, so its results are the reference's tables restricted to the shorter window.
    _, out = micro_study
    short = window_results(micro_run.out)
    assert micro_run.summary.scene["discharge"]["duration"] == pytest.approx(0.4)
    nested = window_results(out / "runs" / "reference", short.t0, short.t1)
    assert nested.scalars() == short.scalars()


def test_error_decomposition():
    # Independent runs: sigma = sqrt(se^2 + se_ref^2); nested: sqrt(|se^2 - se_ref^2|).
    e = error_parts(10.5, 0.3, 10.0, 0.4)
    assert e.total == pytest.approx(0.05) and e.stat == pytest.approx(0.05) and e.sys == 0.0
    e = error_parts(11.0, 0.3, 10.0, 0.4)
    assert e.total == pytest.approx(0.1) and e.stat == pytest.approx(0.05)
    assert e.sys == pytest.approx(math.sqrt(0.1**2 - 0.05**2))
    e = error_parts(11.0, 0.5, 10.0, 0.4, nested=True)
    assert e.stat == pytest.approx(0.03)
    assert e.total**2 == pytest.approx(e.stat**2 + e.sys**2)
    assert error_parts(-1.1, 0.01, -1.0, 0.01).total == pytest.approx(0.1)  # relative to |q_ref|
    e = error_parts(math.nan, 0.1, 1.0, 0.1)
    assert all(math.isnan(v) for v in (e.total, e.stat, e.sys))
    e = error_parts(1.1, math.nan, 1.0, 0.1)
    assert e.total == pytest.approx(0.1) and math.isnan(e.stat) and math.isnan(e.sys)


def test_error_identities_hold_in_the_table(micro_study):
    res, _ = micro_study
    checked = 0
    for r in res.table.to_dicts():
        for q in ("w", "v0", "phi0"):
            t, s, y = r[f"{q}_err"], r[f"{q}_err_stat"], r[f"{q}_err_sys"]
            if not all(math.isfinite(v) for v in (t, s, y)):
                continue
            checked += 1
            if y > 0:
                assert t**2 == pytest.approx(s**2 + y**2, rel=1e-9)
            else:
                assert t <= s * (1 + 1e-12)
            assert y <= t * (1 + 1e-12)
    assert checked >= 10
    # The nested window's statistical part uses the difference of the variances.
    ref, w2 = _row(res.table, "reference"), _row(res.table, "window", 2.0)
    assert w2["w_err_stat"] == pytest.approx(math.sqrt(abs(w2["w_se"] ** 2 - ref["w_se"] ** 2)) / ref["w"])
    dt20 = _row(res.table, "dt", 20.0)
    assert dt20["w_err_stat"] == pytest.approx(math.hypot(dt20["w_se"], ref["w_se"]) / ref["w"])


def test_verdict(micro_study):
    res, out = micro_study
    v = json.loads((out / "verdict.json").read_text())
    assert v["tolerance"] == 0.02
    assert set(v["choice"]) == {"dt", "size", "window"}
    assert v["choice"]["size"]["is_reference"]  # its only level was skipped
    typed = cv.choose_levels(res.table, 0.02)
    assert isinstance(typed["size"], cv.LevelChoice) and typed["size"].is_reference
    assert (typed["dt"].name, typed["dt"].level) == (v["choice"]["dt"]["name"], v["choice"]["dt"]["level"])
    for c in v["choice"].values():
        assert c["is_reference"] or c["err_sys"] <= 0.02
    table = res.table.to_dicts()
    # The rule: every level between the reference and the chosen one passes as well.
    for knob, finer in (("dt", lambda lvl, c: lvl > c), ("window", lambda lvl, c: 1.0 < lvl < c)):
        c = v["choice"][knob]
        if not c["is_reference"]:
            between = [r for r in table if r["knob"] == knob and finer(r["level"], c["level"])]
            assert all(r["w_err_sys"] <= 0.02 for r in between), between
    cmb = v["combined"]
    assert cmb["speedup_measured"] >= 1.0 and cmb["speedup_model"] >= 1.0
    p = v["paper"]
    assert p["available"] and p["scene"].endswith("paper_R09.toml")
    own = sf.Silo.from_toml(SCENES / "paper_R09.toml").check().particle_steps * 1e6
    assert p["cost_own_s"] == pytest.approx(own / v["reference"]["particle_steps_per_s"])
    assert p["cost_s"] == pytest.approx(p["cost_own_s"] * p["factor"])
    assert p["cost_h"] == pytest.approx(p["cost_s"] / 3600)
    text = (out / "verdict.txt").read_text()
    assert "Combined cheapest setting" in text and "Paper scene" in text and "prorated" in text


def test_study_is_resumable(micro_study, tmp_path):
    # A finished variant of the same scene is reused, not rerun.
    _, out = micro_study
    again = converge(SCENES / "tiny_R04.toml", out, knobs=("dt", "window"), ladder=LADDER,
                     overrides=STUDY_OVERRIDES, threads=1, contact=False, quiet=True)
    sources = {r["name"]: r["source"] for r in again.table.to_dicts()}
    assert sources["reference"] == "reused" and sources["dt_20"] == "reused" and sources["dt_18"] == "reused"


def test_cli(micro_study, tmp_path, capsys):
    _, out = micro_study
    scene = tmp_path / "micro.toml"
    scene.write_text(sf.Silo.from_toml(SCENES / "tiny_R04.toml").replace(STUDY_OVERRIDES).to_toml())
    # Bad input: exit 2 with one line `error: ...`.
    for argv, pattern in (
        ([str(tmp_path / "missing.toml"), "--out", str(tmp_path / "x")], "no such file"),
        ([str(scene), "--out", str(tmp_path / "x"), "--knobs", "dt,colour"], "--knobs"),
        ([str(scene), "--out", str(tmp_path / "x"), "--tolerance", "0"], "--tolerance"),
        ([str(scene), "--out", str(tmp_path / "x"), "--tolerance", "-0.1"], "--tolerance"),
        ([str(scene), "--out", str(tmp_path / "x"), "--threads", "0"], "--threads"),
        ([str(scene)], "--out"),
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and pattern in err[0], err
    # The console command dispatches to it.
    from siloflow.cli import main as cli_main

    assert cli_main(["converge", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "x")]) == 2
    capsys.readouterr()
    # Success on a window-only study, reusing the reference run of the same scene.
    dest = tmp_path / "cli"
    shutil.copytree(out / "runs" / "reference", dest / "runs" / "reference")
    assert main([str(scene), "--out", str(dest), "--knobs", "window", "--no-contact", "--quiet", "--tolerance", "0.05"]) == 0
    printed = capsys.readouterr().out
    assert "tolerance 5%" in printed and "window" in printed
    t = pl.read_parquet(dest / "convergence.parquet")
    assert t.filter(pl.col("knob") == "reference")["source"].item() == "reused"
    assert set(t["knob"]) == {"reference", "window"}


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="invalid knob"):
        converge(SCENES / "tiny_R04.toml", "unused", knobs=("dt", "colour"))
    with pytest.raises(ValueError, match="invalid tolerance"):
        converge(SCENES / "tiny_R04.toml", "unused", tolerance=0.0)
    with pytest.raises(ValueError, match="invalid ladder knob"):
        converge(SCENES / "tiny_R04.toml", "unused", ladder={"colour": [1]})
    with pytest.raises(ValueError, match="no such file"):
        converge(SCENES / "missing.toml", "unused")


@pytest.fixture(scope="module")
def contact(tmp_path_factory):
    out = tmp_path_factory.mktemp("contact")
    return contact_study(out), out


def test_contact_study_files_and_orders(contact):
    df, out = contact
    assert (out / "contact.parquet").is_file() and (out / "contact_order.png").stat().st_size > 0
    assert df.height == 2 * 9
    assert np.allclose(df["dt_over_tc"].to_numpy(), 1 / df["steps_per_contact"].to_numpy(), rtol=1e-9)
    orders = {(o["restitution"], o["quantity"]): o for o in error_orders(df).to_dicts()}
    # The dashpot uses the velocity extrapolated to the force evaluation and the steps in which
    # the overlap opens and closes are weighted by their fraction in contact, so with damping
    # the restitution and the contact duration are of second order (dem-core contact::normal).
    # Their worst case over the contact's phase is C₂ w² + O(w³) with C₂ depending on where the
    # contact's touch and end fall between steps; error_orders gives the slope of those leading
    # terms at the study's steps and phases (order_model) and the most the next order can change
    # it (order_model_tol; derived in its docstring). The measured slope must be within that.
    for key in ((0.9, "e"), (0.9, "t_c"), (1.0, "t_c")):
        o = orders[key]
        assert 1.8 <= o["order_model"] <= 2.3, o
        assert abs(o["order"] - o["order_model"]) <= o["order_model_tol"], o
    # Without damping the entry and exit terms of e cancel for the symmetric impact (the scheme
    # is time-reversible): the error is of third order (the fit sees it above 1.7).
    assert orders[(1.0, "e")]["order"] >= 1.7, orders[(1.0, "e")]


def test_contact_errors_within_their_bounds(contact):
    df, _ = contact
    for r in df.to_dicts():
        w = r["omega0_dt"]
        # |Δe| and |Δt_c|/t_c within the second-order bounds (contact_error_bounds: the discrete
        # bulk exactly, the phase terms at their worst, (1 + w) for the higher orders).
        assert r["e_err"] <= r["e_err_bound"], r
        assert r["tc_err"] <= r["tc_err_bound"], r
        # The mean duration error over the phases: the bulk plus the ends' mean offset; the
        # neglected third order is allowed as w times the prediction.
        assert abs(r["tc_err_mean"] - r["tc_err_pred"]) <= w * abs(r["tc_err_pred"]), r
        assert np.sign(r["tc_err_mean"]) == np.sign(r["tc_err_pred"]) == -1.0  # contacts end early
        # Second order: e = 0.9 is within 0.3 % at 20 steps per contact.
        if r["restitution"] == 0.9 and r["steps_per_contact"] >= 20:
            assert r["e_err"] <= 0.003 * 0.9, r