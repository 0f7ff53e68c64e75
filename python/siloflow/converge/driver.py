"""Runs the convergence study: the reference, every variant of the ladder (reusing finished runs
and resuming interrupted ones), the window variants from the reference's tables, and writes
convergence.parquet, the figures and the verdict."""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np
import polars as pl

from siloflow._typing import PathLike
from siloflow.atomic import atomic_path, write_text
from siloflow.cmdline import one_line
from siloflow.converge.contact import contact_study
from siloflow.converge.errors import QUANTITIES, _profile_rms, error_parts
from siloflow.converge.expansion import error_orders
from siloflow.converge.ladder import KNOBS, Variant, _normalise_ladder, build_variants
from siloflow.converge.plots import work_precision_plot
from siloflow.converge.verdict import DEFAULT_TOLERANCE, _verdict, verdict_text
from siloflow.converge.window import WindowResult, window_results
from siloflow.silo import Silo
from siloflow.summary import RunSummary, read_run_summary

__all__ = ["ConvergenceStudy", "converge", "study"]


def _log(quiet: bool, msg: str) -> None:
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def _run_variant(silo: Any, out: Path, threads: Optional[int], quiet: bool) -> tuple[RunSummary, str]:
    """Runs ``silo`` into ``out``, reusing a finished run of the same scene there (and resuming
    an interrupted one). Returns run.json's summary and how it was obtained."""
    path = out / "run.json"
    if path.is_file():
        old: Optional[RunSummary]
        try:
            old = read_run_summary(path)
        except (OSError, ValueError):
            old = None
        if old is not None and old.scene == silo.scene:
            if old.complete:
                return old, "reused"
            if (out / "checkpoint.bin").is_file():
                try:
                    run = silo.run(out=out, threads=threads, resume=True)
                    return run.summary, "resumed"
                except KeyboardInterrupt:
                    raise
                except Exception as e:  # a checkpoint that cannot be read: start again
                    _log(quiet, f"  could not resume ({one_line(e)}); starting again")
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    run = silo.run(out=out, threads=threads)
    return run.summary, "run"


def _load_base(scene: Any, overrides: Optional[Mapping[str, Any]], threads: Optional[int]) -> tuple[Any, Optional[Path]]:
    path: Optional[Path] = None
    if isinstance(scene, (str, os.PathLike)):
        path = Path(scene)
        if not path.is_file():
            raise ValueError(f"invalid scene {str(path)!r}: no such file")
        base = Silo.from_toml(path)
    elif hasattr(scene, "replace") and hasattr(scene, "check"):
        base = scene
    else:
        raise ValueError(f"invalid scene {scene!r}: allowed a scene file or a siloflow.Silo")
    if overrides:
        base = base.replace(dict(overrides))
    # The window ladder cuts the reference's sampling window at T/k: the windows must be fixed,
    # not ended by the stop rules, for a run of duration T/k to be the reference's first part.
    base = base.replace({"discharge.fixed_windows": True})
    if threads is not None:
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ValueError(f"invalid threads = {threads!r}: allowed an integer >= 1")
        base = base.replace({"run.threads": threads})
    return base, path


def _default_paper(scene_path: Optional[Path]) -> Optional[Path]:
    cands = []
    if scene_path is not None:
        cands.append(scene_path.resolve().parent / "paper_R09.toml")
    cands.append(Path.cwd() / "scenes" / "paper_R09.toml")
    cands.append(Path(__file__).resolve().parents[3] / "scenes" / "paper_R09.toml")
    for c in cands:
        if c.is_file():
            # Shown in the verdict: relative to the working directory when it lies below it.
            try:
                return c.resolve().relative_to(Path.cwd().resolve())
            except ValueError:
                return c
    return None


_NUM_COLS = (
    "wall_time_s", "particle_steps_per_s", "simulated_time_s", "threads", "dt_s", "steps_per_contact",
    "dt_over_tc", "max_overlap_ratio", "particles", "w", "w_se", "w_block_length_s", "w_prof", "w_prof_se",
    "v0", "v0_se", "phi0", "phi0_se", "crossings_in_window", "packing_snapshots", "v_profile_rms",
    "phi_profile_rms", "cost_factor", "speedup",
)


def _row(v: Variant, **kw: Any) -> dict[str, Any]:
    row: dict[str, Any] = {
        "knob": v.knob,
        "level": float(v.level),
        "name": v.name,
        "overrides": json.dumps(v.overrides, sort_keys=True),
        "status": "",
        "source": "",
        "run_dir": "",
        "wall_prorated": False,
        "w_se_method": "",
        "note": "",
    }
    for c in _NUM_COLS:
        row[c] = math.nan
    for q in QUANTITIES:
        for suffix in ("err", "err_stat", "err_sys"):
            row[f"{q}_{suffix}"] = math.nan
    row["cost_factor"] = v.cost_factor
    row.update(kw)
    return row


def _fill_from_run(row: dict[str, Any], summary: RunSummary, wr: Optional[WindowResult]) -> None:
    eb = summary.error_budget
    row.update(
        wall_time_s=summary.wall_time_s,
        particle_steps_per_s=summary.particle_steps_per_s,
        simulated_time_s=summary.simulated_time_s,
        threads=float(summary.threads),
        dt_s=float(summary.scene["run"]["dt"]),
        particles=float(summary.scene["particles"]["count"]),
        steps_per_contact=_num(eb.steps_per_contact if eb else None),
        dt_over_tc=_num(eb.dt_over_tc if eb else None),
        max_overlap_ratio=_num(eb.max_overlap_over_radius if eb else None),
    )
    if wr is not None:
        sc = wr.scalars()
        row.update({k: sc[k] for k in sc})


def _num(x: Any) -> float:
    try:
        return float(x) if x is not None else math.nan
    except (TypeError, ValueError):
        return math.nan


def _errors(row: dict[str, Any], ref: dict[str, Any], nested: bool) -> None:
    for q in QUANTITIES:
        e = error_parts(row[q], row[f"{q}_se"], ref[q], ref[f"{q}_se"], nested=nested)
        row[f"{q}_err"], row[f"{q}_err_stat"], row[f"{q}_err_sys"] = e.total, e.stat, e.sys


@dataclass(frozen=True)
class ConvergenceStudy:
    """What :func:`converge` returns: the table (convergence.parquet), the verdict
    (verdict.json), its text, the single-contact table (or None) and the files written."""

    table: pl.DataFrame
    verdict: dict[str, Any]
    text: str
    contact: Optional[pl.DataFrame]
    files: dict[str, str]


def converge(
    scene: Any,
    out: PathLike,
    *,
    knobs: Sequence[str] = KNOBS,
    ladder: Optional[Mapping[str, Iterable[float]]] = None,
    tolerance: float = DEFAULT_TOLERANCE,
    threads: Optional[int] = None,
    paper: Optional[PathLike] = None,
    contact: bool = True,
    contact_kw: Optional[Mapping[str, Any]] = None,
    overrides: Optional[Mapping[str, Any]] = None,
    quiet: bool = False,
) -> ConvergenceStudy:
    """Runs the convergence study of ``scene`` (a scene file or a :class:`siloflow.Silo`, with
    optional ``overrides``) into the directory ``out``; see the module documentation.

    ``knobs`` picks among ``dt``, ``stiffness``, ``size``, ``window``; ``ladder`` replaces the
    levels of some knobs (e.g. ``{"dt": [20, 12], "window": [1, 2, 4]}``); ``threads`` overrides
    the scene's thread count for every run (the wall times are measured with it); ``paper`` is
    the scene whose cost is predicted (default ``paper_R09.toml`` next to the scene, or
    ``scenes/paper_R09.toml``); ``contact`` also runs :func:`contact_study` (``contact_kw`` its
    arguments) and puts its error orders in the verdict. A finished variant directory of the same
    scene is reused and an interrupted one resumed, so an interrupted study continues where it
    stopped. A variant that clogs, is refused or fails is recorded with its status, not fatal;
    a reference that does not finish is (``RuntimeError``)."""
    t_start = time.perf_counter()
    knobs = list(dict.fromkeys(knobs))
    for k in knobs:
        if k not in KNOBS:
            raise ValueError(f"invalid knob {k!r}: allowed {', '.join(KNOBS)}")
    if not knobs:
        raise ValueError("invalid knobs: allowed at least one of " + ", ".join(KNOBS))
    tolerance = float(tolerance)
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"invalid tolerance = {tolerance!r}: allowed a finite number > 0")
    lad = _normalise_ladder(ladder)
    base, scene_path = _load_base(scene, overrides, threads)
    paper_path = Path(paper) if paper is not None else _default_paper(scene_path)
    if paper is not None and not Path(paper).is_file():
        raise ValueError(f"invalid paper scene {str(paper_path)!r}: no such file")
    out = Path(out)
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    variants = build_variants(base, knobs, lad)
    n_runs = 1 + sum(1 for v in variants if v.knob != "window" and v.skip is None)

    # Reference.
    ref_v = Variant("reference", 1.0, "reference", {})
    _log(quiet, f"[1/{n_runs}] reference: {base!r}")
    t0 = time.perf_counter()
    try:
        ref_summary, how = _run_variant(base, runs / "reference", threads, quiet)
    except KeyboardInterrupt:
        raise
    except Exception as e:
        raise RuntimeError(f"the reference run failed: {one_line(e)}") from e
    status = ref_summary.status_sentence
    if not ref_summary.finished:
        raise RuntimeError(f"the reference run did not finish ({status}); the study needs a finished reference")
    ref_dir = runs / "reference"
    ref_wr = window_results(ref_dir)
    ref_row = _row(ref_v, status=status, source=how, run_dir=str(ref_dir))
    _fill_from_run(ref_row, ref_summary, ref_wr)
    for q in QUANTITIES:
        ref_row[f"{q}_err"], ref_row[f"{q}_err_stat"], ref_row[f"{q}_err_sys"] = 0.0, 0.0, 0.0
    ref_row["v_profile_rms"] = 0.0
    ref_row["phi_profile_rms"] = 0.0
    ref_row["speedup"] = 1.0
    _log(quiet, f"  {how} in {time.perf_counter() - t0:.1f} s: W = {ref_row['w']:.4g} ± {ref_row['w_se']:.2g} kg/s, "
                f"wall {ref_row['wall_time_s']:.3g} s")
    v0_ref = ref_row["v0"]
    rows = [ref_row]
    i_run = 1
    T = ref_wr.t1 - ref_wr.t0
    sim_ref = ref_row["simulated_time_s"]
    for v in variants:
        if v.skip is not None:
            rows.append(_row(v, status=v.skip, source="skipped", note=v.skip))
            _log(quiet, f"  {v.name}: {v.skip}")
            continue
        if v.knob == "window":
            k_win = v.level
            wr = window_results(ref_dir, ref_wr.t0, ref_wr.t0 + T / k_win)
            row = _row(v, status=status, source="reference tables", run_dir=str(ref_dir), wall_prorated=True)
            _fill_from_run(row, ref_summary, wr)
            frac = (sim_ref - T + T / k_win) / sim_ref
            row.update(
                wall_time_s=ref_row["wall_time_s"] * frac,
                simulated_time_s=sim_ref - T + T / k_win,
                cost_factor=frac,
                overrides=json.dumps({"discharge.duration": T / k_win}),
                note="prorated: wall(T/k) = wall_fill+transient + wall_sampling/k (split by simulated time); "
                     "results from the reference's tables over the shortened window",
            )
            v.cost_factor = frac
            _errors(row, ref_row, nested=True)
        else:
            i_run += 1
            _log(quiet, f"[{i_run}/{n_runs}] {v.name}: {json.dumps(v.overrides)}")
            d = runs / v.name
            try:
                silo = base.replace(v.overrides)
            except ValueError as e:
                msg = one_line(e)
                rows.append(_row(v, status=f"refused: {msg}", source="refused"))
                _log(quiet, f"  refused: {msg}")
                continue
            t0 = time.perf_counter()
            try:
                summary, how = _run_variant(silo, d, threads, quiet)
            except KeyboardInterrupt:
                raise
            except Exception as e:  # a failed variant is a result of the study
                msg = one_line(e)
                rows.append(_row(v, status=f"failed: {msg}", source="run", run_dir=str(d)))
                _log(quiet, f"  failed: {msg}")
                continue
            st = summary.status_sentence
            wr = None
            note = ""
            try:
                wr = window_results(d)
            except (ValueError, OSError, KeyError) as e:
                note = f"no window results: {one_line(e)}"
            row = _row(v, status=st, source=how, run_dir=str(d), note=note)
            _fill_from_run(row, summary, wr)
            _errors(row, ref_row, nested=False)
            if wr is not None:
                _log(quiet, f"  {st}, {how} in {time.perf_counter() - t0:.1f} s: W = {row['w']:.4g} ± {row['w_se']:.2g} kg/s "
                            f"(error {100 * row['w_err']:.2f}%), wall {row['wall_time_s']:.3g} s")
            else:
                _log(quiet, f"  {st}: {note}")
        if wr is not None:  # the profiles against the reference's
            row["v_profile_rms"] = _profile_rms(wr.v_mean, ref_wr.v_mean, v0_ref)
            row["phi_profile_rms"] = _profile_rms(wr.phi_mean, ref_wr.phi_mean, ref_row["phi0"])
        if math.isfinite(row["wall_time_s"]) and row["wall_time_s"] > 0:
            row["speedup"] = ref_row["wall_time_s"] / row["wall_time_s"]
        rows.append(row)
    table = pl.DataFrame(rows, infer_schema_length=None)
    files: dict[str, str] = {}
    p = out / "convergence.parquet"
    with atomic_path(p) as tmp:
        table.write_parquet(tmp)
    files["convergence"] = str(p)
    files["work_precision"] = str(work_precision_plot(table, out / "work_precision.png", tolerance))
    contact_df = None
    orders = None
    if contact:
        _log(quiet, "single-contact study")
        contact_df = contact_study(out, **dict(contact_kw or {}))
        orders = error_orders(contact_df).to_dicts()
        files["contact"] = str(out / "contact.parquet")
        files["contact_order"] = str(out / "contact_order.png")
    verdict = _verdict(table, tolerance, paper_path, orders, time.perf_counter() - t_start)
    text = verdict_text(verdict, table)
    vj = out / "verdict.json"
    write_text(vj, json.dumps(_jsonable(verdict), indent=2, allow_nan=False) + "\n")
    vt = out / "verdict.txt"
    write_text(vt, text + "\n")
    files["verdict_json"] = str(vj)
    files["verdict_txt"] = str(vt)
    return ConvergenceStudy(table=table, verdict=verdict, text=text, contact=contact_df, files=files)


#: The study under its descriptive name.
study = converge


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    return x
