"""Paired studies (siloflow.converge.paired): exact statistics on constructed differences, and the
plumbing from run directories."""

from __future__ import annotations

import math

import numpy as np
import polars as pl
import pytest

from siloflow.converge import paired as pr


def _pairs(ref, test, ref_se, test_se, q="W"):
    return pl.DataFrame(
        {"seed": list(range(1, len(ref) + 1)), f"ref_{q}": ref, f"test_{q}": test, f"ref_{q}_se": ref_se, f"test_{q}_se": test_se}
    )


def test_the_paired_difference_its_ensemble_se_and_the_students_bound_are_exact():
    # d = 1, 2, 3, 4: mean 2.5, sample SD sqrt(5/3), SE sqrt(5/3)/2, t(0.975, 3) = 3.182446305.
    df = pr.paired_differences(_pairs([10.0] * 4, [11.0, 12.0, 13.0, 14.0], [1.0] * 4, [1.0] * 4), ["W"])
    row = df.row(0, named=True)
    se = math.sqrt(5.0 / 3.0) / 2.0
    assert row["n"] == 4 and row["diff"] == pytest.approx(2.5, rel=1e-15)
    assert row["diff_se"] == pytest.approx(se, rel=1e-14)
    assert row["t_975"] == pytest.approx(3.182446305284263, rel=1e-12)
    assert row["bound_95"] == pytest.approx(2.5 + 3.182446305284263 * se, rel=1e-12)
    assert row["z"] == pytest.approx(2.5 / se, rel=1e-14) and row["significant"] is True
    # Quoted SEs of 1 on both runs of 4 independent pairs: sqrt(8)/4.
    assert row["quoted_se"] == pytest.approx(math.sqrt(8.0) / 4.0, rel=1e-15)
    assert row["diff_rel"] == pytest.approx(0.25, rel=1e-15)
    assert row["bound_95_rel"] == pytest.approx(row["bound_95"] / 10.0, rel=1e-15)


def test_a_difference_inside_two_ses_is_not_significant_and_non_finite_seeds_are_left_out():
    df = pr.paired_differences(_pairs([5.0, 5.0, 5.0, math.nan], [5.1, 4.9, 5.3, 1.0], [0.1] * 4, [0.1] * 4), ["W"])
    row = df.row(0, named=True)
    d = np.array([0.1, -0.1, 0.3])
    assert row["n"] == 3
    assert row["diff"] == pytest.approx(d.mean(), rel=1e-12)
    assert row["diff_se"] == pytest.approx(d.std(ddof=1) / math.sqrt(3), rel=1e-12)
    assert abs(row["z"]) < 2 and row["significant"] is False


def test_one_seed_gives_a_difference_without_an_error():
    row = pr.paired_differences(_pairs([1.0], [2.0], [0.1], [0.1]), ["W"]).row(0, named=True)
    assert row["diff"] == 1.0 and math.isnan(row["diff_se"]) and row["significant"] is None


def test_a_run_paired_with_itself_differs_by_nothing(micro_run):
    run = micro_run
    pairs = pr.pair_runs({1: run, 2: run}, {1: run, 3: run})
    assert pairs["seed"].to_list() == [1]
    q = pr.run_quantities(run)
    for name in ("W", "v0", "nu_v", "phi0", "nu_phi"):
        assert math.isfinite(q[name]) and q[name + "_se"] > 0, (name, q)
    pairs = pr.pair_runs({1: run, 2: run}, {1: run, 2: run})
    df = pr.paired_differences(pairs)
    assert df["quantity"].to_list() == list(pr.PAIRED_QUANTITIES)
    assert (df["diff"] == 0.0).all() and (df["bound_95"] == 0.0).all()
    costs = pr.paired_costs(pairs)
    assert costs["discharge_wall_ratio"].to_list() == [1.0, 1.0]
    assert costs["particle_steps"][0] == run.summary.particle_steps


def test_no_common_seed_is_an_error(micro_run):
    run = micro_run
    with pytest.raises(ValueError, match="no seed has both"):
        pr.pair_runs({1: run}, {2: run})


def test_the_command_says_in_one_line_when_no_seed_is_paired(tmp_path, capsys):
    assert pr.main([str(tmp_path), "--ref", "a", "--test", "b", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: paired study: no seed has both") and err.count("\n") == 1


def test_earlier_pairs_join_the_seeds_whose_runs_are_gone(micro_run):
    """``merge_pairs``: an earlier table's seeds are added where no run of them is found, a seed
    with runs keeps its runs' row, and a table of another layout is refused."""
    run = micro_run
    now = pr.pair_runs({2: run, 3: run}, {2: run, 3: run})
    two = now.filter(pl.col("seed") == 2)
    earlier = pl.concat([two.with_columns(pl.lit(1, dtype=pl.Int64).alias("seed")), two.with_columns(pl.col("ref_W") + 1)])
    merged = pr.merge_pairs(now, earlier)
    assert merged["seed"].to_list() == [1, 2, 3]
    assert merged.filter(pl.col("seed") == 2)["ref_W"].to_list() == now.filter(pl.col("seed") == 2)["ref_W"].to_list()
    with pytest.raises(ValueError, match="other columns"):
        pr.merge_pairs(now, earlier.drop("ref_W"))


def test_an_earlier_tables_references_stand_in_for_runs_that_are_gone(micro_run):
    """``pair_runs(..., known_ref)``: a seed with a test run but no reference run takes the
    earlier table's ref_* values; a seed with both must agree with its run (counted quantities
    exactly, fitted ones within FIT_RTOL, timings not at all), and a table that does not is
    refused, naming the quantity and the seed."""
    run = micro_run
    table = pr.pair_runs({2: run}, {2: run})
    earlier = pl.concat([table, table.with_columns(pl.lit(5, dtype=pl.Int64).alias("seed"), pl.col("ref_W") * 2)])
    pairs = pr.pair_runs({2: run}, {2: run, 5: run, 7: run}, earlier)
    assert pairs["seed"].to_list() == [2, 5]  # seed 7 has neither a reference run nor a row
    five = pairs.filter(pl.col("seed") == 5).row(0, named=True)
    assert five["ref_W"] == 2 * table["ref_W"][0] and five["test_W"] == table["test_W"][0]
    assert five["ref_v0_se"] == table["ref_v0_se"][0]
    # Another timing of the same reference run is the same run.
    retimed = earlier.with_columns(pl.col("ref_wall_time_s") + 100.0)
    assert pr.pair_runs({2: run}, {2: run}, retimed)["ref_wall_time_s"][0] == table["ref_wall_time_s"][0]
    # A fit's endpoint moved within the optimizer's tolerance is the same fit; beyond it, or any
    # change of a counted quantity, is another run or another analysis.
    def at_seed_2(col, factor):
        return earlier.with_columns(pl.when(pl.col("seed") == 2).then(pl.col(col) * factor).otherwise(pl.col(col)))

    assert pr.pair_runs({2: run}, {2: run}, at_seed_2("ref_nu_phi_se", 1 + 0.5 * pr.FIT_RTOL)).height == 1
    with pytest.raises(ValueError, match="ref_phi0 for seed 2"):
        pr.pair_runs({2: run}, {2: run, 5: run}, at_seed_2("ref_phi0", 1 + 2 * pr.FIT_RTOL))
    with pytest.raises(ValueError, match="ref_W for seed 2"):
        pr.pair_runs({2: run}, {2: run}, at_seed_2("ref_W", 1 + 1e-15))
    with pytest.raises(ValueError, match="lacks ref_W_se"):
        pr.pair_runs({}, {5: run}, earlier.drop("ref_W_se"))


def test_two_settings_against_each_other_share_the_reference_that_is_checked(micro_run, tmp_path):
    """``tests_against_each_other``: the finer setting's test values become the reference, the
    coarser's the test; tables of other seeds or of another reference are refused."""
    base = pr.pair_runs({1: micro_run, 2: micro_run}, {1: micro_run, 2: micro_run})
    finer = base.with_columns(pl.col("test_W") + 1.0)
    coarser = base.with_columns(pl.col("test_W") + 3.0)
    both = pr.tests_against_each_other(finer, coarser)
    assert both["seed"].to_list() == [1, 2]
    assert both["ref_W"].to_list() == finer["test_W"].to_list()
    assert both["test_W"].to_list() == coarser["test_W"].to_list()
    row = pr.paired_differences(both, ["W"]).row(0, named=True)
    # (W + 3) − (W + 1) in floats: 2 to within the rounding of W ≈ 50.
    assert row["diff"] == pytest.approx(2.0, abs=1e-12) and row["diff_se"] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="other seeds"):
        pr.tests_against_each_other(finer, coarser.filter(pl.col("seed") == 1))
    with pytest.raises(ValueError, match="ref_v0 for seed 1"):
        pr.tests_against_each_other(finer, coarser.with_columns(pl.col("ref_v0") + 1e-3))
    # The command writes the tables.
    finer.write_parquet(tmp_path / "a.parquet")
    coarser.write_parquet(tmp_path / "b.parquet")
    assert pr.main(["--between", str(tmp_path / "a.parquet"), str(tmp_path / "b.parquet"), "--out", str(tmp_path / "ab")]) == 0
    assert pl.read_parquet(tmp_path / "ab" / "pairs.parquet").equals(both)


def test_the_joint_test_maps_students_t_to_the_normal_deviate_of_the_same_tail():
    # t = t(0.975, 3) at n = 4 has the one-sided tail 0.025, the normal deviate's 1.959964; with
    # a second quantity at t = 0, chi2 = 1.959964^2 on 2 degrees of freedom, whose tail is
    # exp(-chi2/2) exactly. A quantity with a NaN z is left out of the degrees of freedom.
    diff = pl.DataFrame({"quantity": ["W", "v0", "nu_v"], "n": [4, 4, 4], "z": [-3.182446305284263, 0.0, math.nan]})
    j = pr.joint_test(diff)
    assert j["dof"] == 2 and set(j["z"]) == {"W", "v0"}
    assert j["z"]["W"] == pytest.approx(-1.959963984540054, rel=1e-9)
    assert j["chi2"] == pytest.approx(1.959963984540054**2, rel=1e-9)
    assert j["p"] == pytest.approx(math.exp(-(1.959963984540054**2) / 2.0), rel=1e-9)
    empty = pr.joint_test(diff.filter(pl.col("quantity") == "nu_v"))
    assert empty["dof"] == 0 and math.isnan(empty["chi2"]) and math.isnan(empty["p"])


def test_the_joint_test_rejects_true_agreement_at_its_nominal_rate():
    # Five independent quantities, 4 seeds of normal differences with mean zero: t has exactly 3
    # degrees of freedom, so the mapped chi2 is exactly chi2_5 and p < 0.05 happens in 5 % of the
    # trials. Over 1000 trials that is 50 with a binomial SD of sqrt(1000 * 0.05 * 0.95) = 6.89;
    # the band is 4 SD. Summing t^2 directly against chi2_5 (ignoring the n - 1 degrees of
    # freedom) would reject about a third of them.
    rng = np.random.default_rng(20261222)
    n, trials, k = 4, 1000, len(pr.PAIRED_QUANTITIES)
    d = rng.normal(size=(trials, n, k))
    z = d.mean(axis=1) / (d.std(axis=1, ddof=1) / math.sqrt(n))
    rejected = naive = 0
    for row in z:
        diff = pl.DataFrame({"quantity": list(pr.PAIRED_QUANTITIES), "n": [n] * k, "z": row})
        rejected += pr.joint_test(diff)["p"] < 0.05
        naive += float(np.sum(row**2)) > 11.070497693516351  # chi2_5's 95th percentile
    assert abs(rejected - 50) <= 4 * 6.89, rejected
    assert naive > 50 + 4 * 6.89, naive
