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
