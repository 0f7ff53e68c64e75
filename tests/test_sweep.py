"""``siloflow sweep`` on a 2-worker Dask LocalCluster with the micro silo: Hive-partitioned
tables and runs.parquet, crossings bit for bit those of a single run, one fill per settled state,
a bad scene recorded while the others finish, an idempotent rerun, a worker killed after a
checkpoint whose run resumes, and the ensemble SE of the report against a hand computation."""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from siloflow import analysis as an
from siloflow.report import main as report_main
from siloflow.report import report
from siloflow.sweep import KILL_ENV, TABLES, _cores
from siloflow.sweep import main as sweep_main
from siloflow.sweep import sweep as run_sweep

SEEDS = [1, 2]
#: The second scene differs from the micro silo in the outlet only, so both share each seed's
#: fill. (An outlet of 3.84 r_p arches in this silo; 4.8 r_p flows.)
WIDER = {"outlet.radius": 0.075}


@pytest.fixture(scope="module")
def scenes(micro_silo, tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep_scenes")
    (d / "micro.toml").write_text(micro_silo.to_toml())
    (d / "wider.toml").write_text(micro_silo.replace(WIDER).to_toml())
    # A scene that does not validate: a negative outlet radius.
    bad = micro_silo.to_toml().replace("[outlet]\nradius = 0.07", "[outlet]\nradius = -0.07")
    assert bad != micro_silo.to_toml()
    (d / "bad.toml").write_text(bad)
    # A valid scene whose column cannot settle in its fill.max_time: its runs fail at run time.
    (d / "unsettled.toml").write_text(micro_silo.replace({"fill.max_time": 0.1}).to_toml())
    return d


@pytest.fixture(scope="module")
def swept(scenes, tmp_path_factory):
    """One sweep of micro, wider, bad and unsettled × seeds 1, 2 on two workers."""
    root = tmp_path_factory.mktemp("sweep_root")
    paths = [scenes / "micro.toml", scenes / "wider.toml", scenes / "bad.toml", scenes / "unsettled.toml"]
    df = run_sweep(paths, root, seed_list=SEEDS, workers=2, threads_per_worker=1)
    return root, df


def _part(root: Path, table: str, scene: str, seed: int) -> Path:
    return root / table / f"scene={scene}" / f"seed={seed}" / "part-0.parquet"


def _read(path: Path) -> pa.Table:
    """One partition file as the engine wrote it (polars would drop the fields' non-null flag)."""
    return pq.ParquetFile(path).read()


def test_a_two_worker_sweep_writes_partitions_and_runs_parquet(swept):
    root, df = swept
    assert df.height == 8
    assert df.columns[: len(an.SWEEP_SCHEMA)] == list(an.SWEEP_SCHEMA)
    on_disk = pl.read_parquet(root / "runs.parquet")
    assert on_disk.equals(df)
    ok = df.filter(pl.col("status") == "finished")
    assert sorted(zip(ok["scene"], ok["seed"])) == [("micro", 1), ("micro", 2), ("wider", 1), ("wider", 2)]
    assert ok["W"].is_not_null().all() and (ok["wall_time_s"] > 0).all() and (ok["particle_steps_per_s"] > 0).all()
    assert not ok["skipped"].any()
    # One fill per seed for micro and wider (they differ only in the outlet), one per seed for
    # unsettled (another fill.max_time).
    assert len(list((root / "fills").iterdir())) == 4
    # The whole sweep's crossings read lazily with the partitions as columns.
    lazy = pl.scan_parquet(str(root) + "/crossings/**/*.parquet", hive_partitioning=True)
    counts = lazy.group_by("scene", "seed").agg(pl.len()).collect()
    assert sorted(counts["scene"].unique()) == ["micro", "wider"]
    for row in counts.iter_rows(named=True):
        one = pl.read_parquet(_part(root, "crossings", row["scene"], row["seed"]))
        assert row["len"] == one.height > 0
    for name in TABLES:
        for scene, seed in zip(ok["scene"], ok["seed"]):
            assert _part(root, name, scene, seed).is_file()


def test_sweep_crossings_are_bit_identical_to_a_single_run(swept, micro_silo, micro_run, tmp_path):
    root, _ = swept
    a = _read(_part(root, "crossings", "micro", 1))
    assert a.equals(micro_run.crossings())
    # The other scene and seed, on the fill it shared: as a single run of that scene and seed.
    single = micro_silo.replace({**WIDER, "run.seed": 2}).run(out=tmp_path / "wider2")
    b = _read(_part(root, "crossings", "wider", 2))
    assert b.equals(single.crossings())


def test_failing_runs_are_recorded_and_the_others_finish(swept):
    root, df = swept
    bad = df.filter(pl.col("scene") == "bad")
    assert bad.height == 2 and (bad["status"] == "failed").all()
    assert all("outlet.radius" in r and "-0.07" in r for r in bad["reason"])
    assert bad["W"].is_null().all()
    assert not (root / "crossings" / "scene=bad").exists()
    unsettled = df.filter(pl.col("scene") == "unsettled")
    assert unsettled.height == 2 and (unsettled["status"] == "failed").all()
    assert all(r.startswith("fill: the column did not settle") and "fill.max_time = 0.1 s" in r for r in unsettled["reason"])
    assert not (root / "crossings" / "scene=unsettled").exists()
    assert (df.filter(~pl.col("scene").is_in(["bad", "unsettled"]))["status"] == "finished").all()


def test_a_rerun_skips_finished_runs_and_changes_nothing(swept, scenes, tmp_path):
    root0, df0 = swept
    root = tmp_path / "root"
    shutil.copytree(root0, root)
    before = {p.relative_to(root): p.read_bytes() for p in root.glob("*/scene=*/seed=*/part-0.parquet")}
    df = run_sweep([scenes / "micro.toml", scenes / "wider.toml"], root, seed_list=SEEDS, workers=1, threads_per_worker=1)
    assert df["skipped"].all() and (df["status"] == "finished").all()
    cols = [c for c in df.columns if c not in ("skipped", "path")]
    # runs.parquet keeps the earlier sweep's rows of the scenes this one did not run.
    assert pl.read_parquet(root / "runs.parquet").select(cols).equals(df0.select(cols))
    after = {p.relative_to(root): p.read_bytes() for p in root.glob("*/scene=*/seed=*/part-0.parquet")}
    assert after == before
    assert df.select(cols).equals(df0.filter(pl.col("status") == "finished").select(cols))
    # Another text of the scene file (a comment only) is another run: rerun, not skipped.
    changed = tmp_path / "wider.toml"
    changed.write_text((scenes / "wider.toml").read_text() + "# edited\n")
    # Through a client of one's own, with the engine threads left to the worker: its cores.
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster) as client:
        df2 = run_sweep([changed], root, seed_list=[2], client=client)
    assert df2["status"].to_list() == ["finished"] and not df2["skipped"].any()
    summary = json.loads((root / "runs" / "scene=wider" / "seed=2" / "run.json").read_text())
    assert summary["threads"] == _cores()
    assert after[Path("crossings/scene=wider/seed=2/part-0.parquet")] == _part(root, "crossings", "wider", 2).read_bytes()


def test_a_worker_killed_after_a_checkpoint_is_retried_and_resumes(scenes, micro_silo, micro_run, tmp_path, monkeypatch):
    marker = tmp_path / "killed"
    monkeypatch.setenv(KILL_ENV, str(marker))
    root = tmp_path / "root"
    df = run_sweep([scenes / "micro.toml"], root, seed_list=[1], workers=2, threads_per_worker=1)
    assert marker.is_file(), "the hook did not kill the worker"
    assert df["status"].to_list() == ["finished"]
    run_dir = root / "runs" / "scene=micro" / "seed=1"
    task = json.loads((run_dir / "task.json").read_text())
    d = micro_silo.scene["discharge"]
    t_open = micro_run.summary.t_open_s
    # The retry continued from the checkpoint the killed attempt wrote halfway through.
    assert task["resumed_at_s"] == [pytest.approx(t_open + 0.5 * (d["transient"] + d["duration"]), abs=1e-9)]
    a = _read(_part(root, "crossings", "micro", 1))
    assert a.equals(micro_run.crossings())


def test_the_report_of_a_sweep_gives_the_ensemble_se(swept, tmp_path):
    root, df = swept
    res = report([root], tmp_path / "png", stream=io.StringIO())
    ens = {r["scene"]: r for r in res["ensemble"]}
    assert res["w_errors"] == "ensemble"
    assert sorted(ens) == ["micro", "wider"]
    for scene in ("micro", "wider"):
        rows = df.filter(pl.col("scene") == scene)
        w, se = rows["W"].to_numpy(), rows["W_se"].to_numpy()
        n = w.size
        sd = np.sqrt(((w - w.mean()) ** 2).sum() / (n - 1))
        e = ens[scene]
        assert e["n_seeds"] == n == 2
        assert e["W_mean"] == pytest.approx(w.mean(), rel=1e-12)
        assert e["W_seed_sd"] == pytest.approx(sd, rel=1e-12)
        assert e["W_mean_se"] == pytest.approx(sd / np.sqrt(n), rel=1e-12)
        assert e["W_blocking_se"] == pytest.approx(se.mean(), rel=1e-12)
        assert e["seed_sd_over_blocking_se"] == pytest.approx(sd / se.mean(), rel=1e-12)
    assert pl.read_parquet(tmp_path / "png" / "ensemble.parquet").height == 2
    assert "W across seeds" in res["summary"]
    # Every quoted SE against the scatter: for W, two seeds per scene give chi^2 = z^2 of their
    # difference, one degree of freedom per scene.
    cal = {r["quantity"]: r for r in res["se_calibration"]}
    z2 = 0.0
    for scene in ("micro", "wider"):
        rows = df.filter(pl.col("scene") == scene)
        w, se = rows["W"].to_numpy(), rows["W_se"].to_numpy()
        z2 += (w[1] - w[0]) ** 2 / (se[0] ** 2 + se[1] ** 2)
    assert (cal["W"]["dof"], cal["W"]["groups"]) == (2, 2)
    assert cal["W"]["chi2"] == pytest.approx(z2, rel=1e-12)
    assert {"v0", "phi0", "v(r)", "phi(r)"} <= set(cal)
    assert pl.read_parquet(tmp_path / "png" / "se_calibration.parquet").height == len(cal)
    assert "quoted SEs against the scatter across seeds" in res["summary"]
    # The command with the sweep root alone writes ROOT/report.
    copy = tmp_path / "root"
    shutil.copytree(root, copy)
    assert report_main([str(copy)]) == 0
    assert (copy / "report" / "fits.json").is_file()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--seeds", "0"], "invalid seeds = 0: allowed an integer 1 <= seeds <= 100000"),
        (["--workers", "0"], "invalid workers = 0: allowed an integer 1 <= workers <= 1024"),
        (["--seed-list", "3", "3"], "invalid seed_list: seed 3 is given twice"),
        (["--seeds", "2", "--seed-list", "1"], "not allowed with argument"),
        (["--threads-per-worker", "0"], "invalid threads_per_worker = 0"),
    ],
)
def test_bad_sweep_input_is_one_line_and_exit_code_2(scenes, tmp_path, capsys, args, message):
    code = sweep_main([str(scenes / "micro.toml"), "--out", str(tmp_path / "o"), *args])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and message in err and err.count("\n") == 1


def test_a_missing_scene_file_is_refused(tmp_path, capsys):
    code = sweep_main([str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and f"invalid scene {tmp_path / 'nope.toml'}: no such file" in err


def test_the_command_exits_1_when_a_run_failed_and_names_it(swept, scenes, tmp_path, capsys):
    root0, _ = swept
    root = tmp_path / "root"
    shutil.copytree(root0, root)
    argv = [str(scenes / "micro.toml"), str(scenes / "bad.toml"), "--out", str(root), "--seed-list", "1", "--workers", "1"]
    assert sweep_main(argv) == 1
    out = capsys.readouterr().out
    assert "siloflow sweep: 1 of 2 run(s) finished (1 skipped as done before)" in out
    assert "failed: scene=bad seed=1: invalid outlet.radius" in out
    assert sweep_main(argv[:1] + argv[2:]) == 0


def test_a_run_whose_worker_dies_too_often_is_recorded(scenes, tmp_path, monkeypatch):
    import dask

    monkeypatch.setenv(KILL_ENV, str(tmp_path / "killed"))
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        df = run_sweep([scenes / "micro.toml"], tmp_path / "root", seed_list=[1], workers=1, threads_per_worker=1)
    assert df["status"].to_list() == ["failed"]
    assert df["reason"][0].startswith("KilledWorker: ")
    assert df["W"].is_null().all()


def test_scenes_that_differ_in_the_discharge_dt_share_a_fill_with_its_own_steps(micro_silo, tmp_path):
    """With ``fill.steps_per_contact`` every fill stage runs at its own Δt, so the settled state
    does not depend on run.dt: the sweep's fill key leaves run.dt out, and the two fills are
    indeed the same bits. Without it the stages follow run.dt, and the keys differ."""
    from siloflow.sweep import _fill_key

    dt = micro_silo.scene["run"]["dt"]
    own = micro_silo.replace({"fill.steps_per_contact": 20})
    finer = own.replace({"run.dt": dt / 2})
    assert _fill_key(own) == _fill_key(finer)
    assert _fill_key(micro_silo) != _fill_key(micro_silo.replace({"run.dt": dt / 2}))
    assert _fill_key(own) != _fill_key(own.replace({"material.friction": 0.4}))
    own.fill(out=tmp_path / "a")
    finer.fill(out=tmp_path / "b")
    a, b = (pq.read_table(tmp_path / d / "settled.parquet") for d in ("a", "b"))
    assert a.num_rows == micro_silo.scene["particles"]["count"]
    assert a.equals(b)


def test_index_runs_rebuilds_runs_parquet_from_the_run_directories(swept, tmp_path, readme_tables):
    """A copy of the sweep's run directories without runs.parquet (a sweep still running, or a
    published part of one) indexed anew: the same rows for the finished runs, a run not yet
    complete left out, a folder that is not a seed refused by name; the report and the paper's
    tables read the copy as a sweep root."""
    from siloflow.sweep import index_runs

    root, df = swept
    copy = tmp_path / "copy"
    shutil.copytree(root / "runs", copy / "runs")
    # A run that has started but not finished: a task file and no run.json.
    (copy / "runs" / "scene=micro" / "seed=7").mkdir()
    (copy / "runs" / "scene=micro" / "seed=7" / "task.json").write_text("{}")
    idx = index_runs(copy)
    assert (copy / "runs.parquet").is_file()
    done = df.filter(pl.col("status") == "finished")
    assert idx.select("scene", "seed", "status").rows() == done.select("scene", "seed", "status").rows()
    assert idx["skipped"].all()
    same = [c for c in an.SWEEP_SCHEMA if c != "path"] + ["wall_time_s", "particle_steps_per_s"]
    assert idx.select(same).equals(done.select(same))
    assert [Path(p).relative_to(copy) for p in idx["path"]] == [Path(p).relative_to(root) for p in done["path"]]
    # The report of the indexed copy has the sweep's ensemble table.
    res = report([copy], tmp_path / "png", stream=io.StringIO())
    assert res["w_errors"] == "ensemble"
    # The paper's tables: a row per run with its own W ± SE, and the seeds of each scene
    # compared by chi^2 about their weighted mean.
    rt = readme_tables
    (copy / "report").mkdir()
    for f in ("sweep.parquet", "fits.json"):
        shutil.copy(tmp_path / "png" / f, copy / "report" / f)
    runs = rt.paper_runs(copy)
    rows = rt.paper_per_run(copy, runs)[2:]
    assert len(rows) == done.height
    for line, r in zip(rows, runs.iter_rows(named=True)):
        assert line.split(" | ")[2] == rt.pm(r["W"], r["W_se"])
    agree = rt.seed_agreement(runs)[2:]
    assert len(agree) == 2 * len(rt.SEED_QUANTITIES)
    for scene in ("micro", "wider"):
        g = runs.filter(pl.col("scene") == scene)
        x, se = g["W"].to_numpy(), g["W_se"].to_numpy()
        z = (x[1] - x[0]) / np.hypot(se[0], se[1])
        line = next(a for a in agree if a.startswith(f"| {scene} |") and "W (kg/s)" in a)
        assert f"| {z:+.2f} | {z**2:.2f} (1) |" in line
    # Refused: a run folder whose name is not a seed.
    bad = copy / "runs" / "scene=micro" / "seed=x"
    bad.mkdir()
    shutil.copy(copy / "runs" / "scene=micro" / "seed=1" / "run.json", bad / "run.json")
    with pytest.raises(ValueError, match="seed=x is not a seed"):
        index_runs(copy)


def test_paper_report_publishes_a_sweep_root_with_its_report_and_tables(swept, tmp_path):
    """`scripts/paper_study.sh paper-report DIR`, the paper study's publication step, on the test
    sweep: the complete runs' small outputs under DIR/runs/ (no checkpoint), DIR/runs.parquet
    with the finished runs, the report and the README's tables."""
    import os
    import subprocess

    root, df = swept
    src = tmp_path / "src"
    shutil.copytree(root / "runs", src / "runs")
    (src / "machines.log").write_text('2026-01-01T00:00:00Z\tpaper 1e-6\tcpu="Test CPU" family 1 model 2, 1000 MHz, 2 logical CPUs\n')
    out = tmp_path / "published"
    script = Path(__file__).resolve().parents[1] / "scripts" / "paper_study.sh"
    res = subprocess.run(
        ["bash", str(script), "paper-report", str(out)],
        env={**os.environ, "PAPER_RUNS": str(src)},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    done = df.filter(pl.col("status") == "finished")
    assert pl.read_parquet(out / "runs.parquet").select("scene", "seed").rows() == done.select("scene", "seed").rows()
    for r in done.iter_rows(named=True):
        d = out / "runs" / f"scene={r['scene']}" / f"seed={r['seed']}"
        assert (d / "run.json").is_file() and (d / "crossings.parquet").is_file()
        assert not (d / "checkpoint.bin").exists()
    assert (out / "report" / "fits.json").is_file() and (out / "report" / "fig2.png").is_file()
    tables = (out / "tables.md").read_text()
    assert "### Per radius" in tables and "Test CPU family 1 model 2, 2 logical CPUs" in tables


def test_paper_study_status_reads_a_checkpoint_and_the_flow_since_the_opening(micro_silo, tmp_path):
    """`scripts/paper_study.sh status ROOT` on a run stopped mid-discharge (`run --until`): the
    simulated time, phase and particle-steps of its checkpoint; the net mass flow in every
    complete flow interval since the opening, which must be the one counted from the run's own
    crossings table (downward minus upward crossings, each a grain's mass, per interval); and how
    the transient ended, with the packing snapshots taken since."""
    import math
    import subprocess

    root = tmp_path / "root"
    d = root / "runs" / "scene=micro" / "seed=1"
    part = micro_silo.run(until=0.8, out=d)
    assert not part.complete and (d / "checkpoint.bin").is_file()
    script = Path(__file__).resolve().parents[1] / "scripts" / "paper_study.sh"
    res = subprocess.run(["bash", str(script), "status", str(root)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    summary = json.loads((d / "run.json").read_text())
    head = f"{d}: checkpoint at t = {summary['simulated_time_s']:.3f} s simulated (Sampling)"
    assert lines[0].startswith(head) and f"{summary['particle_steps']:.3e} particle-steps" in lines[0]
    sc = micro_silo.scene
    dt_f = sc["sampling"]["flow_interval"]
    m = sc["material"]["density"] * 4.0 / 3.0 * math.pi * sc["particles"]["radius"] ** 3
    t0 = summary["t_open_s"]
    n = int((summary["simulated_time_s"] - t0) / dt_f + 1e-9)
    assert n >= 2
    c = pl.read_parquet(d / "crossings.parquet").with_columns(k=((pl.col("time") - t0) / dt_f).floor().cast(pl.Int64))
    net = dict(c.group_by("k").agg(pl.col("direction").cast(pl.Int64).sum()).rows())
    expected = " ".join(f"{net.get(k, 0) * m / dt_f:.1f}" for k in range(n))
    assert lines[2] == f"    flow so far, kg/s per {dt_f:g} s interval since the opening: {expected}"
    # How the transient ended, as the run.json records it, and the packing snapshots taken so far
    # (those of the partial packing table) against the sampling's minimum.
    snapshots = pl.read_parquet(d / "packing.parquet")["snapshot"].n_unique()
    assert snapshots >= 2
    assert lines[3] == (
        f"    transient: {summary['phases']['transient_ended_by']}; {snapshots} packing snapshot(s) "
        f"of at least {sc['sampling']['min_configurations']}"
    )
