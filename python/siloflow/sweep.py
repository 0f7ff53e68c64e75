"""``siloflow sweep SCENE.toml... --out ROOT``: many runs (scenes × seeds) on a Dask cluster.

The sweep is a task graph on Dask distributed: one fill per distinct settled state (scenes that
differ only in the outlet, the discharge and the sampling, with the same seed, share one), then
one discharge per (scene, seed), opened on its fill (``siloflow run --from``), which gives the
crossings of a single ``siloflow run`` of that scene and seed bit for bit. ``workers=N`` starts a
``LocalCluster`` of N single-task worker processes; ``scheduler=ADDRESS`` joins a running
cluster (dask-jobqueue, Kubernetes, ``dask scheduler``).

What ROOT holds::

    ROOT/runs.parquet                       one row per run (the report's sweep schema + sweep columns),
                                            the runs of earlier sweeps into ROOT included
    ROOT/crossings/scene=<stem>/seed=<seed>/part-0.parquet    (likewise flow/, profiles/, packing/)
    ROOT/runs/scene=<stem>/seed=<seed>/     the run directory (run.json, checkpoint, tables, task.json)
    ROOT/fills/<key>/                       the settled states (fill.json, settled.bin)

Faults. A task whose worker dies is run again by Dask (up to ``distributed.scheduler.
allowed-failures`` times, then it is a failed row); the retry resumes the run (or the fill) from
its checkpoint. A rerun of the sweep skips runs whose ``run.json`` says complete and whose
``task.json`` has the same key (SHA-256 of the scene file's text and the seed). A run that fails (a bad scene, a fill that does
not settle, a guard stop) is a row with status ``failed`` and its reason; the others go on. Every
file the sweep writes is written to a temporary name and renamed.

Test hook: with the environment variable ``SILOFLOW_SWEEP_KILL_AFTER_CHECKPOINT`` set to a file
path that does not exist yet, the first discharge task to start stops its run with a checkpoint
halfway through the discharge's upper bound (``discharge.transient + discharge.duration``),
creates that file and ends its worker process (``os._exit``), as a killed worker would; the
retry resumes from that checkpoint. The test suite uses it; nothing else should set it.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import time
import traceback
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Optional

import polars as pl

from ._typing import PathLike
from .atomic import copy_file, write_text
from .silo import Run, Settled, Silo

__all__ = ["sweep", "index_runs", "main", "TABLES", "KILL_ENV"]

#: The tables published as Hive-partitioned datasets under the sweep root.
TABLES = ("crossings", "flow", "profiles", "packing")

#: The test hook's environment variable (see the module docstring).
KILL_ENV = "SILOFLOW_SWEEP_KILL_AFTER_CHECKPOINT"

#: Largest seed (the engine's seed is an unsigned 64-bit integer).
MAX_SEED = 2**64 - 1

#: Scene sections that do not change the fill: scenes differing only in these share one.
_NOT_IN_FILL = ("description", "outlet", "discharge", "sampling")


@dataclass(frozen=True)
class Task:
    """One run of the sweep: a scene file with a seed."""

    scene_path: str
    stem: str
    text: str
    seed: Optional[int]  # the --seeds value, else the scene's run.seed (None: a scene that did not parse)
    key: str  # SHA-256 of the scene text and the seed
    fill_key: Optional[str]  # None when the scene is invalid
    error: Optional[str]  # why the scene is invalid


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


def _sha(*parts: str) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode())
        h.update(b"\0")
    return h.hexdigest()


def _scene_silo(task: Task) -> Silo:
    silo = Silo.from_toml_str(task.text)
    return silo if task.seed is None else silo.replace({"run.seed": task.seed})


def _fill_key(silo: Silo) -> str:
    """The settled state's identity: the whole scene but the sections the discharge alone reads
    (the fill's checks follow the output and guard settings), threads aside (the engine gives
    the same bits for any thread count) and run.precision (the fill always runs in f64). The
    fill's stages follow run.dt, unless ``fill.steps_per_contact`` sets their own time steps: then
    run.dt is left out too, and scenes that differ only in the discharge's Δt share one fill."""
    s = {k: v for k, v in silo.scene.items() if k not in _NOT_IN_FILL}
    own_dt = (s.get("fill") or {}).get("steps_per_contact") is not None
    s["run"] = {k: v for k, v in s.get("run", {}).items() if k not in ("threads", "precision") and not (own_dt and k == "dt")}
    return _sha(json.dumps(s, sort_keys=True))


def make_tasks(scenes: Sequence[PathLike], seeds: Optional[Sequence[int]]) -> list[Task]:
    """The runs of a sweep, scene by scene and seed by seed. A missing scene file or two scenes
    with the same file name (the partition would be shared) raise ValueError; a scene that does
    not validate becomes a task carrying its error."""
    if not scenes:
        raise ValueError("no scene files given")
    stems: dict[str, str] = {}
    tasks = []
    for sp in scenes:
        p = Path(sp)
        if not p.is_file():
            raise ValueError(f"invalid scene {p}: no such file")
        stem = p.name[:-5] if p.name.endswith(".toml") else p.name
        if stem in stems:
            raise ValueError(
                f"invalid scene {p}: its name {stem!r} is also {stems[stem]}'s (the partition scene={stem} would hold both)"
            )
        stems[stem] = str(p)
        text = p.read_text()
        for seed in seeds if seeds is not None else [None]:
            error = fill_key = None
            try:
                silo = Silo.from_toml_str(text)
                if seed is None:
                    seed = int(silo.scene["run"]["seed"])
                silo = silo.replace({"run.seed": seed})
                fill_key = _fill_key(silo)
            except ValueError as e:
                error = " ".join(str(e).split())
            tasks.append(Task(str(p), stem, text, seed, _sha(text, f"seed={seed}"), fill_key, error))
    return tasks


def _run_dir(root: Path, task: Task) -> Path:
    return root / "runs" / f"scene={task.stem}" / f"seed={task.seed}"


def _threads(threads: Optional[int]) -> int:
    """Engine threads of a task: as given, else this machine's cores shared among the tasks its
    worker runs at once."""
    if threads is not None:
        return threads
    try:
        from distributed import get_worker

        n = max(1, int(get_worker().state.nthreads))
    except (ImportError, ValueError, AttributeError):
        n = 1
    return max(1, _cores() // n)


# --------------------------------------------------------------------------------------------
# The tasks (run on the workers)
# --------------------------------------------------------------------------------------------


def fill_task(root: str, task: Task, threads: Optional[int]) -> dict[str, Any]:
    """Fills ``task``'s scene into ``ROOT/fills/<fill key>`` unless a settled state is there;
    resumes a fill checkpointed there. Returns {"dir", "error"}."""
    d = Path(root) / "fills" / str(task.fill_key)
    try:
        if (d / "fill.json").is_file() and Settled(d).complete and (d / "settled.bin").is_file():
            return {"dir": str(d), "error": None}
        silo = _scene_silo(task)
        resume = (d / "checkpoint.bin").is_file()
        if not resume and d.exists():
            shutil.rmtree(d)
        settled = silo.fill(out=d, threads=_threads(threads), resume=resume)
        if not settled.complete:
            return {"dir": str(d), "error": f"fill: {settled.summary.status_sentence}"}
        return {"dir": str(d), "error": None}
    except Exception as e:  # a failing fill fails its runs, not the sweep
        return {"dir": str(d), "error": "fill: " + " ".join(str(e).split())}


def _read_task_json(run_dir: Path) -> Optional[dict[str, Any]]:
    try:
        doc = json.loads((run_dir / "task.json").read_text())
        return doc if isinstance(doc, dict) else None
    except (OSError, ValueError):
        return None


def _complete_run(run_dir: Path, key: str) -> Optional[Run]:
    """The finished run in ``run_dir`` if it is this task's (same key), else None."""
    t = _read_task_json(run_dir)
    if t is None or t.get("key") != key:
        return None
    try:
        run = Run(run_dir)
    except (ValueError, OSError):
        return None
    return run if run.complete else None


def _kill_hook(silo: Silo, run_dir: Path, fill: str, threads: int) -> None:
    marker = os.environ.get(KILL_ENV)
    if not marker or os.path.exists(marker):
        return
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    d = silo.scene["discharge"]
    t_open = float(Settled(fill).particles()["time"][0].as_py())
    silo.run(out=run_dir, settled=fill, threads=threads, until=t_open + 0.5 * (d["transient"] + d["duration"]))
    os.write(fd, str(run_dir).encode())
    os.close(fd)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(1)


def _publish(root: Path, task: Task, run_dir: Optional[Path]) -> None:
    """Copies the run's tables into the partitions (or removes them for a run without tables)."""
    seed = task.seed
    for name in TABLES:
        part = root / name / f"scene={task.stem}" / f"seed={seed}" / "part-0.parquet"
        src = None if run_dir is None else run_dir / f"{name}.parquet"
        if src is not None and src.is_file():
            copy_file(src, part)
        elif part.exists():
            part.unlink()


def run_task(root: str, task: Task, fill: Optional[dict[str, Any]], threads: Optional[int]) -> dict[str, Any]:
    """Runs one discharge of the sweep (or skips it when finished before), publishes its tables
    and returns its row of ``runs.parquet``'s sweep columns: {"task", "status", "reason", "run_dir",
    "skipped", "task_wall_s"}."""
    t0 = time.perf_counter()
    rootp = Path(root)
    seed = task.seed
    out: dict[str, Any] = {"task": asdict(task), "seed": seed, "run_dir": None, "skipped": False}

    def failed(reason: str, run_dir: Optional[Path] = None) -> dict[str, Any]:
        _publish(rootp, task, None)
        return {
            **out,
            "status": "failed",
            "reason": reason,
            "run_dir": None if run_dir is None else str(run_dir),
            "task_wall_s": time.perf_counter() - t0,
        }

    if task.error is not None:
        return failed(task.error)
    if fill is None or fill.get("error"):
        return failed(str(fill.get("error") if fill else "no fill"))
    run_dir = _run_dir(rootp, task)
    try:
        done = _complete_run(run_dir, task.key)
        if done is None:
            silo = _scene_silo(task)
            n = _threads(threads)
            t = _read_task_json(run_dir)
            resume = t is not None and t.get("key") == task.key and (run_dir / "checkpoint.bin").is_file()
            if not resume:
                if run_dir.exists():
                    shutil.rmtree(run_dir)
                run_dir.mkdir(parents=True)
                doc = {"key": task.key, "scene": task.scene_path, "stem": task.stem, "seed": seed}
                write_text(run_dir / "task.json", json.dumps(doc, indent=2) + "\n")
                _kill_hook(silo, run_dir, fill["dir"], n)
                done = silo.run(out=run_dir, settled=fill["dir"], threads=n)
            else:
                # Note the checkpoint this attempt continues from (the stopped run's run.json
                # gives its time when it wrote one).
                try:
                    t_ckpt = Run(run_dir).summary.simulated_time_s
                except ValueError:
                    t_ckpt = None
                assert t is not None  # resume needs the task file
                t = {**t, "resumed_at_s": [*t.get("resumed_at_s", []), t_ckpt]}
                write_text(run_dir / "task.json", json.dumps(t, indent=2) + "\n")
                done = silo.run(out=run_dir, threads=n, resume=True)
        else:
            out["skipped"] = True
    except Exception as e:  # a failing run is a row, not the end of the sweep
        reason = " ".join(str(e).split()) or type(e).__name__
        if not isinstance(e, (ValueError, RuntimeError, OSError)):
            reason += " (" + traceback.format_exc(limit=1).strip().splitlines()[-1] + ")"
        return failed(reason, run_dir if run_dir.exists() else None)
    _publish(rootp, task, run_dir)
    ok = done.summary.finished
    return {
        **out,
        "status": "finished" if ok else "failed",
        "reason": None if ok else done.summary.status_sentence,
        "run_dir": str(run_dir),
        "task_wall_s": time.perf_counter() - t0,
    }


# --------------------------------------------------------------------------------------------
# runs.parquet
# --------------------------------------------------------------------------------------------


def runs_frame(results: Iterable[dict[str, Any]]) -> pl.DataFrame:
    """``runs.parquet``: the report's sweep columns (:func:`siloflow.analysis.sweep_row`; null for
    a run without results), then scene, seed, status, reason, wall_time_s (the discharge's),
    fill_wall_time_s, particle_steps_per_s (the discharge's), skipped (finished by an earlier
    sweep), sorted by scene and seed."""
    from . import analysis as an

    rows = []
    for r in results:
        task = r["task"]
        row: dict[str, Any] = {c: None for c in an.SWEEP_SCHEMA}
        extra: dict[str, Any] = {"wall_time_s": None, "fill_wall_time_s": None, "particle_steps_per_s": None}
        if r.get("run_dir") is not None and (Path(r["run_dir"]) / "run.json").is_file():
            try:
                run = an.Run(r["run_dir"])
                s = run.summary
                extra = {
                    "wall_time_s": s.wall_time_s,
                    "fill_wall_time_s": s.fill_wall_time_s,
                    "particle_steps_per_s": s.particle_steps_per_s,
                }
                if r["status"] == "finished":
                    row = an.sweep_row(run)
                else:
                    row["path"] = str(run.out)
                    row["R"] = run.R
            except ValueError:
                pass
        rows.append(
            {
                **row,
                "scene": task["stem"],
                "seed": r["seed"],
                "status": r["status"],
                "reason": r["reason"],
                **extra,
                "skipped": bool(r.get("skipped", False)),
            }
        )
    schema = {
        **an.SWEEP_SCHEMA,
        "scene": pl.String,
        "seed": pl.UInt64,
        "status": pl.String,
        "reason": pl.String,
        "wall_time_s": pl.Float64,
        "fill_wall_time_s": pl.Float64,
        "particle_steps_per_s": pl.Float64,
        "skipped": pl.Boolean,
    }
    return pl.DataFrame(rows, schema=schema).sort(["scene", "seed"], nulls_last=True)


# --------------------------------------------------------------------------------------------
# The sweep
# --------------------------------------------------------------------------------------------


def _check_int(name: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ValueError(f"invalid {name} = {v!r}: allowed an integer {lo} <= {name} <= {hi}")
    return v


def _seed_values(seeds: Optional[int], seed_list: Optional[Sequence[int]]) -> Optional[list[int]]:
    if seeds is not None and seed_list is not None:
        raise ValueError("invalid seeds and seed_list: give one of them (seeds N runs seeds 1…N)")
    if seeds is not None:
        return list(range(1, _check_int("seeds", seeds, 1, 100_000) + 1))
    if seed_list is not None:
        vals = [_check_int("seed", s, 0, MAX_SEED) for s in seed_list]
        if not vals:
            raise ValueError("invalid seed_list = []: allowed one or more seeds")
        dup = sorted({s for s in vals if vals.count(s) > 1})
        if dup:
            raise ValueError(f"invalid seed_list: seed {dup[0]} is given twice")
        return vals
    return None


def sweep(
    scenes: Sequence[PathLike],
    out: PathLike,
    *,
    seeds: Optional[int] = None,
    seed_list: Optional[Sequence[int]] = None,
    workers: Optional[int] = None,
    scheduler: Optional[str] = None,
    threads_per_worker: Optional[int] = None,
    client: Any = None,
    quiet: bool = True,
) -> pl.DataFrame:
    """Runs every scene with every seed on Dask and writes the sweep root ``out`` (see the module
    docstring); returns this sweep's rows of ``runs.parquet`` as a DataFrame (the file also
    keeps the rows of earlier sweeps into ``out`` for the (scene, seed) pairs this one did not run).

    ``seeds=N`` runs seeds 1…N, ``seed_list`` the given ones, replacing each scene's run.seed
    (neither: the scenes' own seeds). ``workers=N`` starts a LocalCluster of N workers (default
    1), ``scheduler`` joins the cluster at that address, ``client`` uses a connected
    ``distributed.Client``; give at most one. ``threads_per_worker`` is the engine's threads per
    run (default: the worker machine's cores divided by its concurrent tasks).
    """
    seed_vals = _seed_values(seeds, seed_list)
    given = [n for n, v in (("workers", workers), ("scheduler", scheduler), ("client", client)) if v is not None]
    if len(given) > 1:
        raise ValueError(f"invalid {' and '.join(given)}: give one of them")
    if workers is not None:
        _check_int("workers", workers, 1, 1024)
    if threads_per_worker is not None:
        _check_int("threads_per_worker", threads_per_worker, 1, 1024)
    if scheduler is not None and not str(scheduler).strip():
        raise ValueError("invalid scheduler = '': allowed an address such as tcp://host:8786")
    tasks = make_tasks(scenes, seed_vals)
    # Absolute: the workers of a cluster run elsewhere, in another directory.
    root = Path(out).absolute()
    root.mkdir(parents=True, exist_ok=True)
    try:
        import distributed
    except ImportError as e:  # pragma: no cover (a declared dependency)
        raise ValueError("siloflow sweep needs dask[distributed] (pip install 'dask[distributed]')") from e

    cluster = None
    own_client = None
    try:
        if client is None:
            if scheduler is not None:
                try:
                    own_client = distributed.Client(scheduler, timeout="30s")
                except (OSError, TimeoutError) as e:
                    raise ValueError(f"invalid scheduler = {scheduler!r}: cannot connect ({e})") from e
            else:
                import logging

                n = workers or 1
                cluster = distributed.LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR if quiet else logging.WARNING,
                )
                own_client = distributed.Client(cluster)
                if threads_per_worker is None:
                    threads_per_worker = max(1, _cores() // n)
            client = own_client
        results = _submit(client, str(root), tasks, threads_per_worker)
    finally:
        if own_client is not None:
            own_client.close()
        if cluster is not None:
            cluster.close()
    df = runs_frame(results)
    _write_runs(root / "runs.parquet", df)
    if not quiet:
        ok = int((df["status"] == "finished").sum())
        sk = int(df["skipped"].sum())
        print(f"siloflow sweep: {ok} of {df.height} run(s) finished ({sk} skipped as done before); {root / 'runs.parquet'}")
        for row in df.filter(pl.col("status") != "finished").iter_rows(named=True):
            print(f"  failed: scene={row['scene']} seed={row['seed']}: {row['reason']}")
    return df


def index_runs(root: PathLike) -> pl.DataFrame:
    """Writes ``ROOT/runs.parquet`` anew from the run directories under ``ROOT/runs/`` and returns
    it: one row per ``runs/scene=<stem>/seed=<seed>/`` whose ``run.json`` says complete (its
    status "finished" or "failed" as the run ended), ``skipped`` true, the columns of a sweep's
    own table (:func:`runs_frame`). Directories of runs not yet complete are left out.

    This is the table of a sweep root whose sweep has not ended (its runs.parquet is written
    when every task is done), or of a published copy of some of its run directories: the report
    (``siloflow report ROOT``) reads either as a sweep root. A directory whose name does not
    parse, or whose run.json is unreadable, raises ValueError naming it."""
    rootp = Path(root)
    base = rootp / "runs"
    if not base.is_dir():
        raise ValueError(f"{rootp}: no runs/ folder to index")
    results = []
    for d in sorted(base.glob("scene=*/seed=*")):
        if not (d / "run.json").is_file():
            continue
        stem, seed_text = d.parent.name.removeprefix("scene="), d.name.removeprefix("seed=")
        if not seed_text.isdigit():
            raise ValueError(f"{d}: the folder name seed={seed_text} is not a seed (allowed 0 <= seed <= {MAX_SEED})")
        try:
            run = Run(d)
        except (ValueError, OSError) as e:
            raise ValueError(f"{d}: unreadable run.json ({e})") from e
        if not run.complete:
            continue
        ok = run.summary.finished
        results.append(
            {
                "task": {"stem": stem},
                "seed": int(seed_text),
                "status": "finished" if ok else "failed",
                "reason": None if ok else run.summary.status_sentence,
                "run_dir": str(d),
                "skipped": True,
            }
        )
    df = runs_frame(results)
    from .report import write_units_table

    write_units_table(df, rootp / "runs.parquet")
    return df


def _write_runs(path: Path, df: pl.DataFrame) -> None:
    """Writes ``runs.parquet``: this sweep's rows, and an earlier sweep's rows of the (scene,
    seed) pairs this one did not run (a sweep extended with more seeds or scenes keeps them)."""
    from .report import write_units_table

    if path.is_file():
        old = pl.read_parquet(path)
        if old.columns == df.columns:
            ran = set(zip(df["scene"].to_list(), df["seed"].to_list()))
            keep = [(sc, se) not in ran for sc, se in zip(old["scene"].to_list(), old["seed"].to_list())]
            old = old.filter(pl.Series(keep, dtype=pl.Boolean)).cast(df.schema)
            df = pl.concat([df, old]).sort(["scene", "seed"], nulls_last=True)
    write_units_table(df, path)


def _submit(client: Any, root: str, tasks: list[Task], threads: Optional[int]) -> list[dict[str, Any]]:
    """The task graph: one fill per fill key (and seed), one discharge per task on its fill."""
    fills: dict[str, Any] = {}
    futures = []
    for t in tasks:
        fut_fill = None
        if t.error is None and t.fill_key is not None:
            if t.fill_key not in fills:
                fills[t.fill_key] = client.submit(fill_task, root, t, threads, key=f"fill-{t.fill_key[:16]}-{t.key[:8]}", pure=False)
            fut_fill = fills[t.fill_key]
        futures.append(client.submit(run_task, root, t, fut_fill, threads, key=f"run-{t.stem}-{t.key[:16]}", pure=False))
    results = []
    for t, f in zip(tasks, futures):
        try:
            results.append(f.result())
        except Exception as e:  # e.g. KilledWorker: its worker died more often than allowed
            reason = f"{type(e).__name__}: " + " ".join(str(e).split())
            results.append(
                {"task": asdict(t), "seed": t.seed, "run_dir": None, "skipped": False, "status": "failed", "reason": reason}
            )
    return results


def _parser() -> Any:
    from .cmdline import ArgumentParser

    p = ArgumentParser(
        prog="siloflow sweep",
        description="Run scenes x seeds on a Dask cluster: one fill per settled state, the discharges "
        "opened on it, Hive-partitioned Parquet tables and runs.parquet under --out.",
    )
    p.add_argument("scenes", nargs="+", metavar="SCENE.toml", help="scene files (the partition is the file name)")
    p.add_argument("--out", required=True, metavar="ROOT", help="sweep root (created; a rerun skips finished runs)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--seeds", type=int, metavar="N", help="run seeds 1..N (replacing each scene's run.seed)")
    g.add_argument("--seed-list", type=int, nargs="+", metavar="SEED", help="run these seeds")
    c = p.add_mutually_exclusive_group()
    c.add_argument("--workers", type=int, metavar="N", help="start a local cluster of N workers (default 1)")
    c.add_argument("--scheduler", metavar="ADDRESS", help="join a running Dask cluster (e.g. tcp://host:8786)")
    p.add_argument(
        "--threads-per-worker", type=int, metavar="K", help="engine threads per run (default: cores / workers)"
    )
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``siloflow sweep``: 0 when every run finished, 1 when some failed (each is
    in runs.parquet with its reason), 2 with a one-line ``error: ...`` for bad input."""
    from .cmdline import run_subcommand

    failed: list[int] = []

    def work(args: Any) -> None:
        df = sweep(
            args.scenes,
            args.out,
            seeds=args.seeds,
            seed_list=args.seed_list,
            workers=args.workers,
            scheduler=args.scheduler,
            threads_per_worker=args.threads_per_worker,
            quiet=False,
        )
        failed.append(int((df["status"] != "finished").sum()))

    code = run_subcommand(_parser(), work, argv)
    if code == 0 and failed and failed[0] > 0:
        return 1
    return code


# ``import siloflow`` makes ``siloflow.sweep`` this module's :func:`sweep` (the package attribute
# replaces the submodule), so the function also carries the module's public names:
# ``siloflow.sweep.main``, ``siloflow.sweep.TABLES`` …
for _name in ("main", "TABLES", "KILL_ENV", "make_tasks", "runs_frame", "fill_task", "run_task"):
    setattr(sweep, _name, globals()[_name])

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
