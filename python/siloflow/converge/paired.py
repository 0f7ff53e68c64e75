"""Paired runs: what a cheaper setting changes, measured seed by seed against the reference.

The ladder of :mod:`~siloflow.converge.driver` runs one seed per level and splits each error into
what the two runs' own standard errors explain and the rest. Where a setting must be decided on
a small effect (the time step at the paper's stiffness), one seed is not enough: a *paired*
study opens the same settled state (one fill per seed) once with the reference setting and once
with the cheaper one, over the same fixed windows, for n seeds. For each quantity q and seed i
the difference is d_i = q_test,i − q_ref,i, and:

* d̄ = Σ d_i / n, its ensemble SE s_d/√n with s_d the sample SD of the d_i (n − 1 degrees of
  freedom): the error of d̄ measured from the scatter itself, whatever the runs' correlations;
* ``quoted_se`` = √(Σ (se_test,i² + se_ref,i²))/n, what the runs' quoted SEs would give for
  independent runs (an ensemble SE well below it says the pair's runs are correlated, which
  makes the paired difference more sensitive than two independent ensembles);
* ``z`` = d̄ / SE; the difference is significant when |z| > 2 (the rule of the study);
* ``bound_95`` = |d̄| + t(0.975, n − 1) · SE, the 95 % upper bound on |E[d]| that the data set
  (Student's t, since SE is estimated from n − 1 degrees of freedom: 3.18 at n = 4);
* the same relative to the reference's ensemble mean (``*_rel``).

All the quantities at once (:func:`joint_test`): testing five quantities at 2 SE each, one
false alarm among them is likely (≈ 1 in 3 for independent ones at n = 6), so the study also
reports one test of "every difference is zero". Each quantity's t = d̄/SE (n − 1 degrees of
freedom) is mapped to the normal deviate z of the same tail probability, z = Φ⁻¹(F_t(|t|)),
so that z² is χ²(1) under that hypothesis whatever n; χ² = Σ z² over the k quantities, with
p = P(χ²_k > χ²). It treats the quantities as independent. They are not (W, φ(0) and v(0) move
together), and positive correlation makes large χ² more frequent than χ²_k says, so the p-value
is too small: a test that rejects agreement too readily, never too rarely.

A run's quantities (:func:`run_quantities`): W (the counted flow rate of run.json, blocking SE),
v(0) (the measured estimator of docs/physics.md §8), and from the run's own profile fits
(:func:`~siloflow.analysis.collapse_velocity`, :func:`~siloflow.analysis.collapse_packing`
with one profile each) ν_v, φ(0) and ν_φ; then its wall time and particle-steps per second.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import polars as pl
from scipy import stats

__all__ = [
    "PAIRED_QUANTITIES",
    "joint_test",
    "merge_pairs",
    "pair_runs",
    "paired_costs",
    "paired_differences",
    "run_quantities",
    "sweep_runs",
    "tests_against_each_other",
]

#: The quantities of a paired study, in the order of its table.
PAIRED_QUANTITIES = ("W", "v0", "nu_v", "phi0", "nu_phi")

#: |z| above this is a significant difference.
SIGNIFICANT_Z = 2.0


def run_quantities(run: Any, *, v_min_count: int = 10) -> dict[str, float]:
    """W, v(0), ν_v, φ(0), ν_φ of one finished run (with ``*_se``), its wall time (s) and its
    particle-steps per second. ν_v, φ(0) and ν_φ come from the run's own profile fits (every
    bin, not the central bin alone); a fit that cannot be made gives NaN."""
    from siloflow.analysis import Profile, collapse_packing, collapse_velocity, sweep_row

    row = sweep_row(run)
    out: dict[str, float] = {
        "W": float(row["W"]),
        "W_se": float(row["W_se"]),
        "v0": float(row["v0"]),
        "v0_se": float(row["v0_se"]),
    }
    for name in ("nu_v", "phi0", "nu_phi"):
        out[name] = out[name + "_se"] = math.nan
    try:
        vc = collapse_velocity([Profile(run.R, run.velocity_profile())], r_p=run.r_p, min_count=v_min_count)
        t = vc.tables["per_R"]
        out["nu_v"], out["nu_v_se"] = float(t["nu_v_R"][0]), float(t["nu_v_R_se"][0])
    except ValueError:
        pass
    try:
        pc = collapse_packing([Profile(run.R, run.packing_profile())])
        t = pc.tables["per_R"]
        out["phi0"], out["phi0_se"] = float(t["phi0"][0]), float(t["phi0_se"][0])
        out["nu_phi"], out["nu_phi_se"] = float(t["nu_phi_R"][0]), float(t["nu_phi_R_se"][0])
    except ValueError:
        pass
    s = run.summary
    out["wall_time_s"] = s.wall_time_s
    out["particle_steps"] = s.particle_steps
    out["particle_steps_per_s"] = s.particle_steps_per_s
    # The discharge's wall time: the transient's and the sampling's.
    w = s.phases.wall_time_s
    out["discharge_wall_s"] = w.transient + w.sampling
    return out


def pair_runs(
    ref: Mapping[int, Any], test: Mapping[int, Any], known_ref: pl.DataFrame | None = None
) -> pl.DataFrame:
    """One row per seed present in both ``ref`` and ``test`` (seed → finished run): the seed and
    every quantity of :func:`run_quantities` of each, as ``ref_<name>`` and ``test_<name>``.

    ``known_ref`` (an earlier pairs table with the same reference scene) stands in for reference
    runs that are gone: a seed with a test run but no reference run takes its ``ref_<name>``
    values from that table's row. Where a seed has both a reference run and a row, the two must
    agree (the same fill, build and analysis): the counted quantities to the last bit, the fitted
    ones within :data:`FIT_RTOL`, the timings not at all. A table that disagrees is refused,
    since its other rows could not be trusted either."""
    known = _references(known_ref) if known_ref is not None else {}
    rows = []
    for seed in sorted(set(test) & (set(ref) | set(known))):
        b = run_quantities(test[seed])
        if seed in ref:
            a = run_quantities(ref[seed])
            if seed in known:
                _check_known_reference(seed, a, known[seed])
        else:
            missing = sorted(set(b) - set(known[seed]))
            if missing:
                raise ValueError(f"the earlier pairs table lacks ref_{missing[0]} (seed {seed})")
            a = {k: known[seed][k] for k in b}
        rows.append({"seed": int(seed), **{f"ref_{k}": v for k, v in a.items()}, **{f"test_{k}": v for k, v in b.items()}})
    if not rows:
        raise ValueError("paired study: no seed has both a reference and a test run")
    return pl.DataFrame(rows)


#: A run's quantities that describe its cost rather than its physics: a reference run and an
#: earlier table's row of it may differ in these (the same run timed again, or resumed).
_COST_QUANTITIES = frozenset({"wall_time_s", "particle_steps_per_s", "discharge_wall_s"})

#: Quantities from the profile fits (with their SEs). ``curve_fit`` fixes a parameter only to
#: its stopping tolerance (xtol = ftol = √ε ≈ 1.5e-8 relative) and its SE through a
#: finite-difference Jacobian (steps of √ε relative), so another numpy/scipy build reaches an
#: endpoint a few 1e-8 away (up to 2e-7 seen on the SEs); the same quantity of another run
#: differs by about its SE, ≥ 1e-3 relative. An earlier table's row must match its run within
#: FIT_RTOL, between the two; every other quantity (counted, not fitted) to the last bit.
_FITTED_QUANTITIES = frozenset({"nu_v", "nu_v_se", "phi0", "phi0_se", "nu_phi", "nu_phi_se"})
FIT_RTOL = 1e-5


def _references(table: pl.DataFrame) -> dict[int, dict[str, float]]:
    """A pairs table's reference side: seed → {name: value} of its ``ref_<name>`` columns."""
    names = [c for c in table.columns if c.startswith("ref_")]
    return {
        int(row["seed"]): {c[4:]: float(row[c]) for c in names}
        for row in table.select(["seed", *names]).iter_rows(named=True)
    }


def _check_known_reference(seed: int, run: Mapping[str, float], row: Mapping[str, float]) -> None:
    """Refuses an earlier table whose reference row for ``seed`` is not this run's: counted
    quantities equal to the last bit, fitted ones within :data:`FIT_RTOL` (NaN equals NaN; the
    timings may differ)."""
    for k, v in run.items():
        if k in _COST_QUANTITIES or k not in row:
            continue
        w = row[k]
        if math.isnan(v) and math.isnan(w):
            continue
        same = math.isclose(v, w, rel_tol=FIT_RTOL, abs_tol=0.0) if k in _FITTED_QUANTITIES else v == w
        if not same:
            raise ValueError(
                f"the earlier pairs table's ref_{k} for seed {seed} is {w!r}, its reference run "
                f"gives {v!r}: the table was made from other runs or another analysis"
            )


def paired_differences(pairs: pl.DataFrame, quantities: Sequence[str] = PAIRED_QUANTITIES) -> pl.DataFrame:
    """The paired differences (module docstring) of a table with ``ref_<q>``, ``ref_<q>_se``,
    ``test_<q>``, ``test_<q>_se`` per quantity q, one row per seed. One row per quantity:
    quantity, n, ref_mean, test_mean, diff, diff_se (ensemble), quoted_se, z, significant,
    t_975, bound_95, diff_rel, diff_se_rel, bound_95_rel. Seeds where either value is not finite
    are left out of that quantity; with fewer than 2 the SEs and bounds are NaN."""
    out = []
    for q in quantities:
        a = pairs[f"ref_{q}"].to_numpy().astype(float)
        b = pairs[f"test_{q}"].to_numpy().astype(float)
        sa = pairs[f"ref_{q}_se"].to_numpy().astype(float)
        sb = pairs[f"test_{q}_se"].to_numpy().astype(float)
        ok = np.isfinite(a) & np.isfinite(b)
        a, b, sa, sb = a[ok], b[ok], sa[ok], sb[ok]
        n = int(a.size)
        d = b - a
        mean = float(d.mean()) if n else math.nan
        ref_mean = float(a.mean()) if n else math.nan
        if n >= 2:
            se = float(d.std(ddof=1) / math.sqrt(n))
            t975 = float(stats.t.ppf(0.975, n - 1))
            quoted = float(math.sqrt(np.sum(sa**2 + sb**2)) / n)
        else:
            se = t975 = quoted = math.nan
        z = mean / se if se > 0 else math.nan
        bound = abs(mean) + t975 * se
        rel = 1.0 / abs(ref_mean) if ref_mean else math.nan
        out.append(
            {
                "quantity": q,
                "n": n,
                "ref_mean": ref_mean,
                "test_mean": float(b.mean()) if n else math.nan,
                "diff": mean,
                "diff_se": se,
                "quoted_se": quoted,
                "z": z,
                "significant": bool(abs(z) > SIGNIFICANT_Z) if math.isfinite(z) else None,
                "t_975": t975,
                "bound_95": bound,
                "diff_rel": mean * rel,
                "diff_se_rel": se * rel,
                "bound_95_rel": bound * rel,
            }
        )
    return pl.DataFrame(out, schema_overrides={"significant": pl.Boolean})


def joint_test(differences: pl.DataFrame) -> dict[str, Any]:
    """One test that every difference of ``differences`` (a :func:`paired_differences` table) is
    zero (module docstring): ``chi2`` = Σ z_q², ``dof`` = the number k of quantities with a
    finite z, ``p`` = P(χ²_k > chi2), and ``z`` per quantity. With no finite z, chi2 and p are
    NaN and dof is 0."""
    z_of: dict[str, float] = {}
    for row in differences.iter_rows(named=True):
        n, z = row["n"], row["z"]
        if z is None or not math.isfinite(z) or n < 2:
            continue
        # The normal deviate with the same one-sided tail as Student's t with n − 1 degrees of
        # freedom (isf/sf keep the precision far into the tail).
        z_of[row["quantity"]] = math.copysign(float(stats.norm.isf(stats.t.sf(abs(z), n - 1))), z)
    k = len(z_of)
    chi2 = float(sum(v * v for v in z_of.values())) if k else math.nan
    p = float(stats.chi2.sf(chi2, k)) if k else math.nan
    return {"chi2": chi2, "dof": k, "p": p, "z": z_of}


def paired_costs(pairs: pl.DataFrame) -> pl.DataFrame:
    """The cost of each setting over the seeds of ``pairs``: one row each for ``ref`` and
    ``test`` with the mean wall time of the whole run and of the discharge alone (s), the mean
    particle-steps and particle-steps per second, and the discharge's wall-time ratio to the
    reference's."""
    rows: list[dict[str, Any]] = []
    for side in ("ref", "test"):
        rows.append(
            {
                "setting": side,
                "n": pairs.height,
                "wall_time_s": float(pairs[f"{side}_wall_time_s"].mean()),  # type: ignore[arg-type]
                "discharge_wall_s": float(pairs[f"{side}_discharge_wall_s"].mean()),  # type: ignore[arg-type]
                "particle_steps": float(pairs[f"{side}_particle_steps"].mean()),  # type: ignore[arg-type]
                "particle_steps_per_s": float(pairs[f"{side}_particle_steps_per_s"].mean()),  # type: ignore[arg-type]
            }
        )
    # The ratio in Python floats: polars may divide a column by a scalar as a product with its
    # reciprocal, which makes x / x = 0.9999999999999999 for some x.
    ref_wall = float(rows[0]["discharge_wall_s"])
    for row in rows:
        row["discharge_wall_ratio"] = float(row["discharge_wall_s"]) / ref_wall
    return pl.DataFrame(rows)


def merge_pairs(pairs: pl.DataFrame, earlier: pl.DataFrame) -> pl.DataFrame:
    """``pairs`` with the rows of ``earlier`` (a pairs table of the same two scenes) whose seed it
    lacks, sorted by seed. The columns must be the same: a table of another layout is refused."""
    if set(earlier.columns) != set(pairs.columns):
        missing = sorted(set(pairs.columns) ^ set(earlier.columns))
        raise ValueError(f"the earlier pairs table has other columns ({', '.join(missing)})")
    extra = earlier.filter(~pl.col("seed").is_in(pairs["seed"].to_list())).select(pairs.columns)
    return pl.concat([pairs, extra.cast(pairs.schema)]).sort("seed")


def sweep_runs(root: Any, scene: str) -> dict[int, Any]:
    """The finished runs of ``scene`` (its file stem) in the sweep root ``root``, by seed."""
    from pathlib import Path

    from siloflow.analysis import Run

    base = Path(root) / "runs" / f"scene={scene}"
    out: dict[int, Any] = {}
    if base.is_dir():
        for d in sorted(base.glob("seed=*")):
            try:
                run = Run(d, require_complete=True)
            except ValueError:
                continue
            out[int(d.name.split("=", 1)[1])] = run
    return out


def tests_against_each_other(finer: pl.DataFrame, coarser: pl.DataFrame) -> pl.DataFrame:
    """Two cheaper settings against each other, from their pairs tables against one reference:
    a pairs table whose ``ref_*`` are ``finer``'s ``test_*`` and whose ``test_*`` are
    ``coarser``'s, seed by seed. Both tables must hold the same seeds with the same reference
    (the same runs, checked as :func:`pair_runs` checks an earlier table). Their differences
    against the reference share that reference's noise; this one does not, so it says whether
    the two settings differ from each other (a time-step error shrinks from the coarser step to
    the finer one; a shift that comes from the reference runs' own scatter does not)."""
    ref_f, ref_c = _references(finer), _references(coarser)
    if sorted(ref_f) != sorted(ref_c):
        raise ValueError(f"the two pairs tables hold other seeds: {sorted(ref_f)} and {sorted(ref_c)}")
    for seed, values in ref_f.items():
        _check_known_reference(seed, values, ref_c[seed])
    names = [col[4:] for col in finer.columns if col.startswith("ref_")]
    f, c = finer.sort("seed"), coarser.sort("seed")
    return pl.DataFrame(
        {
            "seed": f["seed"],
            **{f"ref_{k}": f[f"test_{k}"] for k in names},
            **{f"test_{k}": c[f"test_{k}"] for k in names},
        }
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m siloflow.converge.paired ROOT --ref SCENE --test SCENE --out DIR``: the paired
    study of two scenes of one sweep; writes pairs.parquet, differences.parquet, costs.parquet
    and joint.json (:func:`joint_test`) and prints the differences. ``--with-pairs FILE`` adds the seeds of an earlier pairs.parquet
    whose runs are not under ROOT (a seed found in both is taken from its runs). ``--ref-from
    FILE`` takes the reference values of an earlier pairs.parquet for seeds with a test run but
    no reference run (:func:`pair_runs`'s ``known_ref``). Exit 2 with a one-line reason when no
    seed can be paired or the earlier table disagrees with a run.

    ``python -m siloflow.converge.paired --between FINER COARSER --out DIR``: two pairs.parquet
    of one reference, their test settings against each other (:func:`tests_against_each_other`;
    FINER's test is the new reference); writes pairs, differences and joint.json."""
    import argparse
    import sys
    from pathlib import Path

    p = argparse.ArgumentParser(prog="python -m siloflow.converge.paired", description=main.__doc__)
    p.add_argument("root", nargs="?", help="sweep root")
    p.add_argument("--ref", help="the reference scene (file stem)")
    p.add_argument("--test", help="the cheaper scene (file stem)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--between", nargs=2, metavar=("FINER", "COARSER"), help="two pairs.parquet of one reference")
    p.add_argument("--with-pairs", help="an earlier pairs.parquet: its seeds without runs under ROOT are added")
    p.add_argument(
        "--ref-from",
        help="an earlier pairs.parquet with the same reference scene: its ref_* values stand in for "
        "the reference runs of seeds that have a test run under ROOT but no reference run",
    )
    a = p.parse_args(argv)
    import json

    from siloflow.atomic import atomic_path, write_text

    costs: pl.DataFrame | None = None
    if a.between:
        try:
            pairs = tests_against_each_other(pl.read_parquet(a.between[0]), pl.read_parquet(a.between[1]))
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        ref, test = a.between
    else:
        if not (a.root and a.ref and a.test):
            p.error("ROOT, --ref and --test are needed (or --between FINER COARSER)")
        try:
            known = pl.read_parquet(a.ref_from) if a.ref_from else None
            pairs = pair_runs(sweep_runs(a.root, a.ref), sweep_runs(a.root, a.test), known)
        except ValueError as e:
            print(f"error: {e} (finished runs of {a.ref} and {a.test} under {a.root}/runs/)", file=sys.stderr)
            return 2
        if a.with_pairs:
            pairs = merge_pairs(pairs, pl.read_parquet(a.with_pairs))
        # The timings of --between's tables are their own runs', so only a study of runs has costs.
        costs = paired_costs(pairs)
        ref, test = a.ref, a.test
    diff = paired_differences(pairs)
    joint = joint_test(diff)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    tables = [("pairs", pairs), ("differences", diff)] + ([("costs", costs)] if costs is not None else [])
    for name, df in tables:
        with atomic_path(out / f"{name}.parquet") as tmp:
            df.write_parquet(tmp)
    doc = {"ref": ref, "test": test, "seeds": pairs["seed"].to_list(), **joint}
    write_text(out / "joint.json", json.dumps(doc, indent=2) + "\n")
    with pl.Config(tbl_rows=-1, tbl_cols=-1, tbl_width_chars=200):
        print(f"{pairs.height} seed(s): {pairs['seed'].to_list()}")
        print(diff)
        if costs is not None:
            print(costs)
    print(f"all differences zero: chi2 = {joint['chi2']:.2f} on {joint['dof']} degrees of freedom, p = {joint['p']:.3g}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    import sys

    sys.exit(main())
