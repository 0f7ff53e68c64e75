"""Error against run time: how coarse can a silo run be before its results move?

``siloflow converge SCENE --out DIR`` (and :func:`converge` here) runs one scene over a ladder of
cheaper settings, each knob varied alone from the reference (the scene as given, taken as the
finest setting):

* ``dt``: the time step as a fraction of the particle–particle contact duration, Δt = t_c/s for s
  steps per contact (the engine refuses s < 10);
* ``stiffness``: k_n/f with Δt·√f, which keeps the steps per contact (t_c ∝ 1/√k_n) and so costs
  √f times fewer steps;
* ``size``: container radius × s and particle count × s² (the same column height) with the outlet
  unchanged; a level where the container is not wider than outlet + 2 r_p is skipped;
* ``window``: the sampling window shortened to T/k. This is not rerun: a run is deterministic, so
  a run with ``discharge.duration = T/k`` is bit-identical to the reference up to its end, and its
  results are those of the reference's tables restricted to [t0, t0 + T/k). Its wall time is
  prorated from the reference: wall(T/k) = wall_fill+transient + wall_sampling/k, the two parts
  split by simulated time.

Every variant's W (with its blocking-analysis standard error, computed exactly as the engine does),
W from the profiles, v(0), φ(0), the shapes of v(r) and φ(r), the time-step numbers of run.json's
error budget and its wall time go to ``convergence.parquet``, with the error against the reference
split into a statistical and a systematic part (:func:`error_parts`). ``work_precision.png`` plots
the errors against wall time; ``verdict.txt``/``verdict.json`` give, for a tolerance, the cheapest
acceptable level of each knob, the combined setting, its predicted speed-up and the predicted cost
of the paper scene at that setting.

:func:`contact_study` measures the same question on a single head-on contact, where the exact
answer is known: the restitution coefficient and the contact duration against Δt, and their
orders of convergence.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Sequence, Union

import numpy as np
import polars as pl

from siloflow import analysis as an
from siloflow.cli import ArgumentParser, UsageError

PathLike = Union[str, "os.PathLike[str]"]

__all__ = [
    "DEFAULT_LADDER",
    "KNOBS",
    "ConvergenceStudy",
    "Variant",
    "blocking_analysis",
    "build_variants",
    "choose_levels",
    "contact_error_bounds",
    "contact_error_terms",
    "contact_order_plot",
    "contact_study",
    "converge",
    "error_orders",
    "error_parts",
    "main",
    "study",
    "table_text",
    "verdict_text",
    "window_results",
    "work_precision_plot",
]

#: The knobs, in the order they are run and reported.
KNOBS = ("dt", "stiffness", "size", "window")

#: Default levels of each knob (the reference level — the scene's own steps per contact, f = 1,
#: s = 1, k = 1 — is always included and need not be listed).
DEFAULT_LADDER: dict[str, tuple[float, ...]] = {
    "dt": (40, 20, 12),
    "stiffness": (4, 16, 64),
    "size": (0.85, 0.7),
    "window": (1, 2, 4, 8),
}

#: What a knob's level means, for the tables and the verdict.
LEVEL_MEANING = {
    "dt": "steps per contact t_c/dt",
    "stiffness": "k_n divided by f (dt times sqrt f)",
    "size": "container radius times s, particle count times s^2",
    "window": "sampling window T/k",
}

#: The engine's blocking analysis (flow_rate::blocking_analysis as called by the run driver):
#: 64 base blocks halved down to 4, and only when the window holds at least 64 crossings.
BASE_BLOCKS = 64
MIN_BLOCKS = 4

#: Quantities whose error against the reference is decomposed.
QUANTITIES = ("w", "v0", "phi0")

DEFAULT_TOLERANCE = 0.02

#: The single-contact study's default ladder of steps per contact (about √2 apart).
CONTACT_STEPS = (10, 14, 20, 28, 40, 56, 80, 113, 160)


# --------------------------------------------------------------------------------------------
# Window statistics, computed from a run's tables exactly as the engine computes run.json


def blocking_analysis(
    times: np.ndarray,
    mass: float,
    t0: float,
    t1: float,
    base_blocks: int = BASE_BLOCKS,
    min_blocks: int = MIN_BLOCKS,
    direction: Optional[np.ndarray] = None,
) -> dict[str, Any]:
    """Flyvbjerg–Petersen blocking analysis of the net W = m·count/(t1 − t0) over [t0, t1), the
    same arithmetic as dem-sampling's ``blocking_analysis`` with ``Masses::Directed``:
    ``base_blocks`` equal blocks merged pairwise down to ``min_blocks``; at each level
    se = s(W_b)/√n_b with uncertainty se/√(2(n_b − 1)); the chosen level is the first one that no
    later level exceeds by more than twice their combined uncertainty (the SE has stopped
    growing). ``direction`` (+1 down, −1 up per crossing, default all +1) weights each crossing,
    so count and W are down minus up.

    Returns ``w``, ``se``, ``block_len``, ``n_blocks``, ``plateau`` and ``count`` (net)."""
    if not (t1 > t0):
        raise ValueError(f"invalid window [{t0}, {t1}): allowed t1 > t0")
    for name, b in (("min_blocks", min_blocks), ("base_blocks", base_blocks)):
        if b < 4 or b & (b - 1):
            raise ValueError(f"invalid {name} = {b}: allowed a power of two >= 4")
    if base_blocks < min_blocks:
        raise ValueError(f"invalid base_blocks = {base_blocks}: allowed >= min_blocks = {min_blocks}")
    times = np.asarray(times, dtype=np.float64)
    d = np.ones(times.size) if direction is None else np.asarray(direction, dtype=np.float64)
    if d.shape != times.shape:
        raise ValueError(f"direction has {d.size} entries, times {times.size}: allowed the same")
    in_w = (times >= t0) & (times < t1)
    sel, d = times[in_w], d[in_w]
    span = t1 - t0
    scale = base_blocks / span
    k = np.minimum(((sel - t0) * scale).astype(np.int64), base_blocks - 1)
    m = np.bincount(k, weights=d, minlength=base_blocks).astype(np.float64) * mass
    w = float(m.sum()) / span
    levels = []
    nb = base_blocks
    while True:
        tau = span / nb
        wb = m[:nb] / tau
        shift = wb[0]
        mean = float(np.sum(wb - shift)) / nb
        sd = math.sqrt(float(np.sum((wb - shift - mean) ** 2)) / (nb - 1))
        se = sd / math.sqrt(nb)
        levels.append((tau, nb, se, se / math.sqrt(2.0 * (nb - 1))))
        if nb == min_blocks:
            break
        m[: nb // 2] = m[0:nb:2] + m[1:nb:2]
        nb //= 2
    chosen = len(levels) - 1
    for i, (_, _, se_i, d_i) in enumerate(levels):
        if all(se_j <= se_i + 2.0 * math.hypot(d_i, d_j) for (_, _, se_j, d_j) in levels[i + 1 :]):
            chosen = i
            break
    tau, nb, se, _ = levels[chosen]
    return {
        "w": w,
        "se": se,
        "block_len": tau,
        "n_blocks": nb,
        "plateau": chosen + 1 < len(levels),
        "count": int(round(float(d.sum()))),
    }


def _directed_mean_se(vz: np.ndarray, d: np.ndarray) -> tuple[float, float]:
    """The direction-weighted mean of v_z (negative downwards) and its SE, as dem-sampling's
    ``velocity_profile``: v = Σ v_z / N with N = Σ d the net count (= Σ d u / Σ d for the
    downward velocity u = −|v_z|, so an upward crossing cancels a downward one), and the
    ratio-estimator SE √(n/(n − 1) Σ (v_z − v d)²) / N; NaN without a net downward crossing (SE
    also with fewer than two crossings). With every d = +1 this is the mean and s/√n."""
    vz = np.asarray(vz, dtype=np.float64)
    d = np.asarray(d, dtype=np.float64)
    ok = np.isfinite(vz)
    vz, d = vz[ok], d[ok]
    net = float(d.sum())
    if net <= 0:
        return math.nan, math.nan
    mean = float(vz.sum()) / net
    n = vz.size
    if n < 2:
        return mean, math.nan
    ss = float(np.sum((vz - mean * d) ** 2))
    return mean, math.sqrt(n / (n - 1) * ss) / net


def _mean_se(x: np.ndarray) -> tuple[float, float]:
    """Mean and standard error s/√n (n − 1 in s) of the finite values of ``x``."""
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan
    mean = float(x.mean())
    se = float(x.std(ddof=1) / math.sqrt(x.size)) if x.size >= 2 else math.nan
    return mean, se


@dataclass
class WindowResult:
    """The results of one sampling window of a run (the same definitions as run.json)."""

    t0: float
    t1: float
    count: int
    w: float
    w_se: float
    w_se_method: str
    w_block_len: float
    w_prof: float
    w_prof_se: float
    v0: float
    v0_se: float
    v0_bins: int
    phi0: float
    phi0_se: float
    packing_snapshots: int
    edges: np.ndarray
    v_mean: np.ndarray
    phi_mean: np.ndarray

    def scalars(self) -> dict[str, Any]:
        return {
            "w": self.w,
            "w_se": self.w_se,
            "w_se_method": self.w_se_method,
            "w_block_length_s": self.w_block_len,
            "w_prof": self.w_prof,
            "w_prof_se": self.w_prof_se,
            "v0": self.v0,
            "v0_se": self.v0_se,
            "v0_bins": self.v0_bins,
            "phi0": self.phi0,
            "phi0_se": self.phi0_se,
            "crossings_in_window": self.count,
            "packing_snapshots": self.packing_snapshots,
        }


def window_results(run_dir: PathLike, t0: Optional[float] = None, t1: Optional[float] = None) -> WindowResult:
    """W ± SE, W from the profiles, v(0) ± SE and φ(0) ± SE of the run in ``run_dir`` over the
    sampling window [t0, t1) (default: the run's own window from run.json), from its
    crossings.parquet and packing.parquet, with the engine's definitions:

    * W = m·count/(t1 − t0) over the crossings with t0 ≤ t < t1, count net (down − up, from the
      ``direction`` column; all +1 in a table without it); its SE from the blocking analysis
      with 64 base blocks when the window holds ≥ 64 crossings (as run.json). With fewer, where
      run.json has no SE, the base is the largest power of two ≤ the crossings (at least 4
      blocks), marked in ``w_se_method``.
    * v(r): the direction-weighted mean vz (negative downwards) of the crossings per equal-width
      radial bin over [0, R] (:func:`_directed_mean_se`); v(0) the pooled mean and SE of the
      innermost k bins, k the smallest number holding ≥ 50 net crossings, at most
      max(1, nbins/4).
    * φ(r): mean and SE over the packing snapshots with t0 − 1e-9 ≤ time ≤ t1 + 1e-9; φ(0) its
      central bin.
    * W from the profiles: −ρ Σ_k φ_k v_k π (r_{k+1}² − r_k²) with the propagated SE (empty bins
      count as zero).
    """
    run_dir = Path(run_dir)
    summary = json.loads((run_dir / "run.json").read_text())
    scene = summary["scene"]
    w0, w1 = summary["sampling_window_s"]
    t0 = float(w0) if t0 is None else float(t0)
    t1 = float(w1) if t1 is None else float(t1)
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise ValueError(f"invalid sampling window [{t0}, {t1}) of {run_dir}: the run has no sampling window")
    radius = float(scene["particles"]["radius"])
    density = float(scene["material"]["density"])
    mass = density * 4.0 / 3.0 * math.pi * radius**3
    R = float(scene["outlet"]["radius"])
    nb = int(scene["sampling"]["radial_bins"])
    cr = pl.read_parquet(run_dir / "crossings.parquet")
    times = cr["time"].to_numpy()
    direction = an.crossing_directions(cr)
    in_w = (times >= t0) & (times < t1)
    rows = int(in_w.sum())
    count = int(direction[in_w].sum())
    # W (net) and its standard error.
    w = mass * count / (t1 - t0)
    w_se, block_len, method = math.nan, math.nan, "none (fewer than 4 crossings)"
    if rows >= BASE_BLOCKS:
        b = blocking_analysis(times, mass, t0, t1, BASE_BLOCKS, MIN_BLOCKS, direction)
        w, w_se, block_len, method = b["w"], b["se"], b["block_len"], f"blocking {BASE_BLOCKS}"
    elif rows >= MIN_BLOCKS:
        base = 1 << int(math.floor(math.log2(rows)))
        b = blocking_analysis(times, mass, t0, t1, base, MIN_BLOCKS, direction)
        w, w_se, block_len, method = b["w"], b["se"], b["block_len"], f"blocking {base} (fewer than {BASE_BLOCKS} crossings)"
    # v(r) and v(0).
    edges = R * (np.arange(nb + 1, dtype=np.float64) / nb)
    edges[nb] = R
    r = cr["r"].to_numpy()[in_w]
    vz = cr["vz"].to_numpy()[in_w]
    d = direction[in_w]
    ok = (r >= 0.0) & (r <= R)
    k_of = np.minimum(np.searchsorted(edges, r[ok], side="right") - 1, nb - 1)
    vz_in, d_in = vz[ok], d[ok]
    counts = np.rint(np.bincount(k_of, weights=d_in, minlength=nb)).astype(np.int64)
    v_mean = np.full(nb, math.nan)
    v_se = np.full(nb, math.nan)
    for k in range(nb):
        v_mean[k], v_se[k] = _directed_mean_se(vz_in[k_of == k], d_in[k_of == k])
    kmax = max(nb // 4, 1)
    kc = 1
    while kc < kmax and counts[:kc].sum() < 50:
        kc += 1
    inner = k_of < kc
    v0, v0_se = _directed_mean_se(vz_in[inner], d_in[inner]) if inner.any() else (math.nan, math.nan)
    # φ(r) and φ(0).
    pk = pl.read_parquet(run_dir / "packing.parquet")
    pk = pk.filter((pl.col("time") >= t0 - 1e-9) & (pl.col("time") <= t1 + 1e-9))
    n_snap = pk["snapshot"].n_unique() if pk.height else 0
    phi_mean = np.full(nb, math.nan)
    phi_se = np.full(nb, math.nan)
    for k in range(nb):
        phi_mean[k], phi_se[k] = _mean_se(pk.filter(pl.col("bin") == k)["phi"].to_numpy())
    # W from the profiles.
    w_prof, w_prof_se = math.nan, math.nan
    if count and n_snap:
        z = lambda a: np.where(np.isfinite(a), a, 0.0)  # noqa: E731
        area = math.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
        pm, ps, vm, vs = z(phi_mean), z(phi_se), z(v_mean), z(v_se)
        w_prof = density * float(-np.sum(pm * vm * area))
        w_prof_se = density * math.sqrt(float(np.sum(area**2 * (vm**2 * ps**2 + pm**2 * vs**2 + ps**2 * vs**2))))
    return WindowResult(
        t0=t0,
        t1=t1,
        count=count,
        w=w,
        w_se=w_se,
        w_se_method=method,
        w_block_len=block_len,
        w_prof=w_prof,
        w_prof_se=w_prof_se,
        v0=v0,
        v0_se=v0_se,
        v0_bins=kc,
        phi0=phi_mean[0],
        phi0_se=phi_se[0],
        packing_snapshots=int(n_snap),
        edges=edges,
        v_mean=v_mean,
        phi_mean=phi_mean,
    )


# --------------------------------------------------------------------------------------------
# Error against the reference


def error_parts(q: float, se: float, q_ref: float, se_ref: float, nested: bool = False) -> tuple[float, float, float]:
    """Relative error of ``q`` (standard error ``se``) against the reference ``q_ref``
    (``se_ref``), split into a statistical and a systematic part:

    * total ε = |q − q_ref|/|q_ref|;
    * statistical σ = √(se² + se_ref²)/|q_ref| for independent runs, the standard deviation of
      q − q_ref from noise alone; for a nested window (``nested=True``: the variant's samples are
      a subset of the reference's, so the two estimates are correlated) it is √|se² − se_ref²|/|q_ref|,
      the standard deviation of the difference of a sub-window mean and the full-window mean;
    * systematic √max(0, ε² − σ²): the part of the difference beyond what noise explains.

    So ε² = σ² + sys² whenever sys > 0. NaN where q, q_ref or a standard error is not finite
    (the total alone is kept when only the SEs are missing)."""
    if not (math.isfinite(q) and math.isfinite(q_ref)) or q_ref == 0.0:
        return math.nan, math.nan, math.nan
    total = abs(q - q_ref) / abs(q_ref)
    if not (math.isfinite(se) and math.isfinite(se_ref)):
        return total, math.nan, math.nan
    var = abs(se * se - se_ref * se_ref) if nested else se * se + se_ref * se_ref
    stat = math.sqrt(var) / abs(q_ref)
    sys_ = math.sqrt(max(0.0, total * total - stat * stat))
    return total, stat, sys_


def _profile_rms(a: np.ndarray, b: np.ndarray, scale: float) -> float:
    """RMS over the bins where both are finite of (a − b)/scale."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or not (math.isfinite(scale) and scale != 0.0):
        return math.nan
    ok = np.isfinite(a) & np.isfinite(b)
    if not ok.any():
        return math.nan
    return float(np.sqrt(np.mean(((a[ok] - b[ok]) / scale) ** 2)))


# --------------------------------------------------------------------------------------------
# The ladder of variants


@dataclass
class Variant:
    """One setting of the study: a knob at one level, as overrides of the reference scene."""

    knob: str
    level: float
    name: str
    overrides: dict[str, Any] = field(default_factory=dict)
    cost_factor: float = 1.0  # modelled cost relative to the reference (particle-steps)
    skip: Optional[str] = None  # why the level is not run


def _level_name(knob: str, level: float) -> str:
    s = f"{level:g}"
    return f"{knob}_{s}"


def _fmt_level(level: float) -> str:
    return f"{level:g}"


def _normalise_ladder(ladder: Optional[Mapping[str, Iterable[float]]]) -> dict[str, list[float]]:
    out = {k: list(v) for k, v in DEFAULT_LADDER.items()}
    for k, v in (ladder or {}).items():
        if k not in KNOBS:
            raise ValueError(f"invalid ladder knob {k!r}: allowed {', '.join(KNOBS)}")
        levels = []
        for x in v:
            try:
                xf = float(x)
            except (TypeError, ValueError):
                raise ValueError(f"invalid {k} level {x!r}: allowed a number") from None
            if not (math.isfinite(xf) and xf > 0):
                raise ValueError(f"invalid {k} level {x!r}: allowed a finite number > 0")
            levels.append(xf)
        out[k] = levels
    return out


def build_variants(base: Any, knobs: Sequence[str], ladder: Mapping[str, Sequence[float]]) -> list[Variant]:
    """The non-reference variants of ``knobs`` (the window ones included, even k = 1) for the
    reference scene ``base`` (a :class:`siloflow.Silo`)."""
    scene = base.scene
    derived = base.check()
    dt = float(scene["run"]["dt"])
    tc = float(derived["t_c_pp"])
    s_ref = tc / dt
    kn = float(scene["material"]["kn"])
    rc = float(scene["container"]["radius"])
    n = int(scene["particles"]["count"])
    rp = float(scene["particles"]["radius"])
    ro = float(scene["outlet"]["radius"])
    out: list[Variant] = []
    for knob in knobs:
        levels = sorted(set(ladder[knob]))
        if knob == "dt":
            for s in sorted(levels, reverse=True):
                v = Variant("dt", s, _level_name("dt", s), {"run.dt": tc / s}, cost_factor=s / s_ref)
                if s >= s_ref * (1 - 1e-9):
                    v.skip = f"skipped: {s:g} steps per contact is not coarser than the reference's {s_ref:.4g}"
                out.append(v)
        elif knob == "stiffness":
            for f in levels:
                if f == 1.0:
                    continue
                v = Variant("stiffness", f, _level_name("stiffness", f),
                            {"material.kn": kn / f, "run.dt": dt * math.sqrt(f)}, cost_factor=1.0 / math.sqrt(f))
                if f < 1.0:
                    v.skip = f"skipped: f = {f:g} < 1 stiffens the contact (not cheaper than the reference)"
                out.append(v)
        elif knob == "size":
            for s in sorted(levels, reverse=True):
                if s == 1.0:
                    continue
                rc_s = rc * s
                n_s = max(1, int(round(n * s * s)))
                v = Variant("size", s, _level_name("size", s),
                            {"container.radius": rc_s, "particles.count": n_s}, cost_factor=n_s / n)
                if s > 1.0:
                    v.skip = f"skipped: s = {s:g} > 1 enlarges the silo (not cheaper than the reference)"
                elif not rc_s > ro + 2.0 * rp:
                    v.skip = (f"skipped: container radius {rc_s:.4g} m is not larger than outlet + 2 r_p = "
                              f"{ro + 2 * rp:.4g} m")
                out.append(v)
        elif knob == "window":
            for k in sorted(set(levels) | {1.0}):
                v = Variant("window", k, _level_name("window", k), {})
                if k < 1.0:
                    v.skip = f"skipped: k = {k:g} < 1 would lengthen the window beyond the reference run"
                out.append(v)
        else:  # pragma: no cover - validated before
            raise ValueError(f"invalid knob {knob!r}")
    return out


# --------------------------------------------------------------------------------------------
# Running variants


def _log(quiet: bool, msg: str) -> None:
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def _run_variant(silo: Any, out: Path, threads: Optional[int], quiet: bool) -> tuple[dict[str, Any], str]:
    """Runs ``silo`` into ``out``, reusing a finished run of the same scene there (and resuming
    an interrupted one). Returns run.json's summary and how it was obtained."""
    path = out / "run.json"
    if path.is_file():
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError):
            old = None
        if old is not None and old.get("scene") == silo.scene:
            if old.get("complete"):
                return old, "reused"
            if (out / "checkpoint.bin").is_file():
                try:
                    run = silo.run(out=out, threads=threads, resume=True)
                    return run.summary, "resumed"
                except KeyboardInterrupt:
                    raise
                except Exception as e:  # a checkpoint that cannot be read: start again
                    _log(quiet, f"  could not resume ({' '.join(str(e).split())}); starting again")
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    run = silo.run(out=out, threads=threads)
    return run.summary, "run"


def _load_base(scene: Any, overrides: Optional[Mapping[str, Any]], threads: Optional[int]) -> tuple[Any, Optional[Path]]:
    import siloflow as sf

    path: Optional[Path] = None
    if isinstance(scene, (str, os.PathLike)):
        path = Path(scene)
        if not path.is_file():
            raise ValueError(f"invalid scene {str(path)!r}: no such file")
        base = sf.Silo.from_toml(path)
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
    cands.append(Path(__file__).resolve().parents[2] / "scenes" / "paper_R09.toml")
    for c in cands:
        if c.is_file():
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


def _fill_from_run(row: dict[str, Any], summary: dict[str, Any], wr: Optional[WindowResult]) -> None:
    eb = summary.get("error_budget", {}) or {}
    row.update(
        wall_time_s=float(summary.get("wall_time_s", math.nan)),
        particle_steps_per_s=float(summary.get("particle_steps_per_s", math.nan)),
        simulated_time_s=float(summary.get("simulated_time_s", math.nan)),
        threads=float(summary.get("threads", math.nan)),
        dt_s=float(summary["scene"]["run"]["dt"]),
        particles=float(summary["scene"]["particles"]["count"]),
        steps_per_contact=_num(eb.get("steps_per_contact")),
        dt_over_tc=_num(eb.get("dt_over_tc")),
        max_overlap_ratio=_num(eb.get("max_overlap_over_radius")),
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
        t, s, y = error_parts(row[q], row[f"{q}_se"], ref[q], ref[f"{q}_se"], nested=nested)
        row[f"{q}_err"], row[f"{q}_err_stat"], row[f"{q}_err_sys"] = t, s, y


# --------------------------------------------------------------------------------------------
# Verdict


def _finest_to_cheapest(knob: str, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    rev = knob in ("dt", "size")
    return sorted(rows, key=lambda r: r["level"], reverse=rev)


def _ok(row: dict[str, Any]) -> bool:
    return row["status"] == "finished"


def choose_levels(table: pl.DataFrame, tolerance: float, quantity: str = "w") -> dict[str, dict[str, Any]]:
    """For each knob of ``table`` (convergence.parquet), the cheapest level whose systematic
    ``quantity`` error is within ``tolerance``.

    The rule: walking from the reference (the finest level) towards cheaper levels, a level is
    accepted while its run finished (not clogged, failed or skipped) and its systematic error
    (:func:`error_parts`) is ≤ ``tolerance``; the first level that fails stops the walk, so a
    level that passes only by chance beyond a failing one is not taken. The chosen level is
    *resolved* when twice its statistical error is ≤ ``tolerance``; otherwise the noise is too
    large to tell a systematic error of size ``tolerance`` from zero and the verdict says so."""
    out: dict[str, dict[str, Any]] = {}
    rows = table.to_dicts()
    ref = next(r for r in rows if r["knob"] == "reference")
    for knob in [k for k in KNOBS if any(r["knob"] == k for r in rows)]:
        ladder = [r for r in _finest_to_cheapest(knob, [r for r in rows if r["knob"] == knob]) if not r["status"].startswith("skipped")]
        chosen = None
        stop = None
        for r in ladder:
            if knob == "window" and r["level"] == 1.0:
                continue
            sys_ = r[f"{quantity}_err_sys"]
            if not _ok(r):
                stop = f"{r['name']}: {r['status']}"
                break
            if not (math.isfinite(sys_) and sys_ <= tolerance):
                stat_r = r[f"{quantity}_err_stat"]
                stop = (f"{r['name']}: systematic error {sys_:.3g} > {tolerance:g}" if math.isfinite(sys_)
                        else f"{r['name']}: systematic error unknown (no standard error)")
                if math.isfinite(stat_r) and 2.0 * stat_r > tolerance:
                    stop += f", itself uncertain (2 sigma = {2.0 * stat_r:.3g} > tolerance)"
                break
            chosen = r
        if chosen is None:
            level = {"dt": ref["steps_per_contact"], "stiffness": 1.0, "size": 1.0, "window": 1.0}[knob]
            out[knob] = {
                "level": level, "name": "reference", "is_reference": True, "err": 0.0, "err_stat": 0.0,
                "err_sys": 0.0, "err_upper": 0.0, "resolved": True, "speedup": 1.0, "cost_factor": 1.0,
                "stopped_by": stop,
            }
            continue
        stat = chosen[f"{quantity}_err_stat"]
        out[knob] = {
            "level": chosen["level"],
            "name": chosen["name"],
            "is_reference": False,
            "err": chosen[f"{quantity}_err"],
            "err_stat": stat,
            "err_sys": chosen[f"{quantity}_err_sys"],
            "err_upper": chosen[f"{quantity}_err_sys"] + 2.0 * stat,
            "resolved": bool(2.0 * stat <= tolerance),
            "speedup": chosen["speedup"],
            "cost_factor": chosen["cost_factor"],
            "stopped_by": stop,
        }
    return out


def _paper_cost(paper: Optional[Path], choice: Mapping[str, Mapping[str, Any]], pps: float, threads: float) -> dict[str, Any]:
    import siloflow as sf

    if paper is None:
        return {"available": False, "note": "no paper scene found (pass --paper SCENE)"}
    try:
        p = sf.Silo.from_toml(paper)
        d = p.check()
    except Exception as e:  # a paper scene that does not parse is reported, not fatal
        return {"available": False, "scene": str(paper), "note": f"cannot read the paper scene: {' '.join(str(e).split())}"}
    sc = p.scene
    steps = float(d["particle_steps"]) * 1e6  # check() reports millions
    s_own = float(d["steps_per_contact"])
    sim = float(d["simulated_time"])  # fill.max_time + transient + duration (fill bounded above)
    dur = float(sc["discharge"]["duration"])
    f_dt = 1.0
    if "dt" in choice and not choice["dt"]["is_reference"]:
        f_dt = float(choice["dt"]["level"]) / s_own
    f_k = 1.0
    if "stiffness" in choice:
        f_k = 1.0 / math.sqrt(float(choice["stiffness"]["level"]))
    f_size = 1.0
    if "size" in choice:
        s = float(choice["size"]["level"])
        f_size = max(1, round(int(sc["particles"]["count"]) * s * s)) / int(sc["particles"]["count"])
    f_win = 1.0
    if "window" in choice:
        k = float(choice["window"]["level"])
        f_win = (sim - dur + dur / k) / sim
    factor = f_dt * f_k * f_size * f_win
    own_s = steps / pps
    return {
        "available": True,
        "scene": str(paper),
        "particle_steps_own": steps,
        "steps_per_contact_own": s_own,
        "simulated_time_s_bound": sim,
        "factors": {"dt": f_dt, "stiffness": f_k, "size": f_size, "window": f_win},
        "factor": factor,
        "particle_steps_per_s": pps,
        "threads": threads,
        "cost_own_s": own_s,
        "cost_own_h": own_s / 3600.0,
        "cost_dt_only_s": own_s * f_dt * f_k,
        "cost_dt_only_h": own_s * f_dt * f_k / 3600.0,
        "cost_s": own_s * factor,
        "cost_h": own_s * factor / 3600.0,
        "note": ("particle steps from `siloflow check` (fill counted at fill.max_time, an upper bound) "
                 "rescaled by the chosen setting, divided by the particle-steps/s of the reference run "
                 "(per-particle cost assumed independent of the particle count); the stiffness, size and "
                 "window factors are relative to the paper scene's own k_n, container and window, accepted "
                 "on the study scene"),
    }


def _verdict(table: pl.DataFrame, tolerance: float, paper: Optional[Path], contact_orders: Optional[list[dict[str, Any]]],
             study_wall: float) -> dict[str, Any]:
    rows = table.to_dicts()
    ref = next(r for r in rows if r["knob"] == "reference")
    per_q = {q: choose_levels(table, tolerance, q) for q in QUANTITIES}
    choice = per_q["w"]
    speed = 1.0
    model = 1.0
    for c in choice.values():
        if math.isfinite(c["speedup"]):
            speed *= c["speedup"]
        model *= c["cost_factor"]
    sys_sum = sum(c["err_sys"] for c in choice.values())
    unresolved = [k for k, c in choice.items() if not c["resolved"]]
    ref_stat = ref["w_se"] / abs(ref["w"]) if math.isfinite(ref["w_se"]) and ref["w"] else math.nan
    # The other quantities at the W-chosen combined setting (their own errors per knob).
    at_choice = {}
    by_name = {r["name"]: r for r in rows}
    for q in ("v0", "phi0"):
        at_choice[q] = {
            k: {"err_sys": (by_name[c["name"]][f"{q}_err_sys"] if c["name"] in by_name and not c["is_reference"] else 0.0),
                "err_stat": (by_name[c["name"]][f"{q}_err_stat"] if c["name"] in by_name and not c["is_reference"] else 0.0)}
            for k, c in choice.items()
        }
    return {
        "tolerance": tolerance,
        "rule": ("per knob, the cheapest level reached from the reference through levels that all finished and "
                 "have a systematic error (|q - q_ref| beyond its statistical part) <= tolerance; 'resolved' "
                 "when 2 sigma <= tolerance, else the statistics cannot resolve the tolerance; the combined "
                 "setting takes every knob's level at once and assumes their errors add"),
        "reference": {
            "w": ref["w"], "w_se": ref["w_se"], "w_relative_se": ref_stat, "v0": ref["v0"], "v0_se": ref["v0_se"],
            "phi0": ref["phi0"], "phi0_se": ref["phi0_se"], "wall_time_s": ref["wall_time_s"],
            "particle_steps_per_s": ref["particle_steps_per_s"], "threads": ref["threads"],
            "steps_per_contact": ref["steps_per_contact"],
            "statistics_resolve_tolerance": bool(math.isfinite(ref_stat) and 2.0 * math.sqrt(2.0) * ref_stat <= tolerance),
        },
        "choice": choice,
        "choice_v0": per_q["v0"],
        "choice_phi0": per_q["phi0"],
        "v0_phi0_at_choice": at_choice,
        "combined": {
            "setting": {k: c["level"] for k, c in choice.items()},
            "speedup_measured": speed,
            "speedup_model": 1.0 / model if model > 0 else math.nan,
            "w_err_sys_sum": sys_sum,
            "within_tolerance_if_additive": bool(sys_sum <= tolerance),
            "unresolved_knobs": unresolved,
        },
        "paper": _paper_cost(paper, choice, ref["particle_steps_per_s"], ref["threads"]),
        "contact_orders": contact_orders,
        "study_wall_time_s": study_wall,
    }


def _fmt(x: Any, spec: str = ".4g") -> str:
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return str(x)
    return "-" if not math.isfinite(xf) else format(xf, spec)


def _pct(x: Any) -> str:
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return str(x)
    return "-" if not math.isfinite(xf) else f"{100 * xf:.2f}%"


def table_text(table: pl.DataFrame) -> str:
    """The study's table as aligned text."""
    head = ["knob", "level", "wall s", "W kg/s", "W se", "err W", "stat W", "sys W", "err v0", "sys v0",
            "err phi0", "sys phi0", "dt/tc", "ovl max", "status"]
    lines = [head]
    for r in table.to_dicts():
        wall = _fmt(r["wall_time_s"], ".3g") + (" (prorated)" if r["wall_prorated"] else "")
        lines.append([
            r["knob"], "" if r["knob"] == "reference" else _fmt(r["level"], "g"), wall, _fmt(r["w"], ".4g"),
            _fmt(r["w_se"], ".2g"), _pct(r["w_err"]), _pct(r["w_err_stat"]), _pct(r["w_err_sys"]), _pct(r["v0_err"]),
            _pct(r["v0_err_sys"]), _pct(r["phi0_err"]), _pct(r["phi0_err_sys"]), _fmt(r["dt_over_tc"], ".3g"),
            _fmt(r["max_overlap_ratio"], ".3g"), r["status"][:60],
        ])
    widths = [max(len(str(row[i])) for row in lines) for i in range(len(head))]
    return "\n".join("  ".join(str(c).ljust(w) for c, w in zip(row, widths)).rstrip() for row in lines)


def verdict_text(verdict: Mapping[str, Any], table: pl.DataFrame) -> str:
    tol = verdict["tolerance"]
    ref = verdict["reference"]
    out = []
    out.append(f"Convergence study: error against run time (tolerance {100 * tol:g}% on W)")
    out.append("")
    out.append(table_text(table))
    out.append("")
    out.append(f"Reference: W = {_fmt(ref['w'])} ± {_fmt(ref['w_se'], '.2g')} kg/s (relative SE {_pct(ref['w_relative_se'])}), "
               f"v(0) = {_fmt(ref['v0'])} ± {_fmt(ref['v0_se'], '.2g')} m/s, phi(0) = {_fmt(ref['phi0'])} ± {_fmt(ref['phi0_se'], '.2g')}, "
               f"{_fmt(ref['steps_per_contact'], '.3g')} steps per contact, wall {_fmt(ref['wall_time_s'], '.3g')} s "
               f"on {_fmt(ref['threads'], 'g')} thread(s) ({_fmt(ref['particle_steps_per_s'], '.3g')} particle-steps/s).")
    if not ref["statistics_resolve_tolerance"]:
        out.append(f"  Note: two independent runs differ by 2 sigma = {_pct(2 * math.sqrt(2) * ref['w_relative_se'])} from noise alone, "
                   f"more than the tolerance: the statistics cannot resolve {100 * tol:g}% systematic errors; lengthen the window.")
    out.append("")
    out.append(f"Rule: {verdict['rule']}.")
    out.append("")
    out.append("Cheapest acceptable level per knob (W):")
    for k, c in verdict["choice"].items():
        lvl = "reference" if c["is_reference"] else f"{_fmt(c['level'], 'g')}"
        s = (f"  {k:10s} {lvl:>10s}  ({LEVEL_MEANING[k]})  systematic {_pct(c['err_sys'])}, statistical {_pct(c['err_stat'])}, "
             f"speed-up x{_fmt(c['speedup'], '.3g')}")
        if not c["resolved"]:
            s += "  [not resolved: 2 sigma > tolerance]"
        if c.get("stopped_by"):
            s += f"; next level rejected ({c['stopped_by']})"
        out.append(s)
    for q, label in (("choice_v0", "v(0)"), ("choice_phi0", "phi(0)")):
        parts = []
        for k, c in verdict[q].items():
            lvl = "reference" if c["is_reference"] else _fmt(c["level"], "g")
            parts.append(f"{k} {lvl}" + ("" if c["resolved"] else " (unresolved)"))
        out.append(f"  same rule on {label}: " + ", ".join(parts))
    cmb = verdict["combined"]
    out.append("")
    setting = ", ".join(f"{k} = " + ("reference" if verdict["choice"][k]["is_reference"] else _fmt(v, "g"))
                        for k, v in cmb["setting"].items())
    out.append(f"Combined cheapest setting: {setting}")
    out.append(f"  predicted speed-up x{_fmt(cmb['speedup_measured'], '.3g')} (product of the measured per-knob wall-time ratios; "
               f"x{_fmt(cmb['speedup_model'], '.3g')} from the particle-step count)")
    out.append(f"  predicted systematic W error if the knobs' errors add: {_pct(cmb['w_err_sys_sum'])}"
               + ("" if cmb["within_tolerance_if_additive"] else " (exceeds the tolerance: take a finer level of one knob)"))
    if cmb["unresolved_knobs"]:
        out.append(f"  unresolved knobs (statistical error too large for the tolerance): {', '.join(cmb['unresolved_knobs'])}")
    p = verdict["paper"]
    out.append("")
    if p.get("available"):
        f = p["factors"]
        out.append(f"Paper scene {p['scene']}: {p['particle_steps_own']:.4g} particle-steps at its own "
                   f"{p['steps_per_contact_own']:.3g} steps per contact (fill bounded by fill.max_time)")
        out.append(f"  at {_fmt(p['particle_steps_per_s'], '.3g')} particle-steps/s ({_fmt(p['threads'], 'g')} thread(s)): "
                   f"own setting {p['cost_own_s']:.4g} s = {p['cost_own_h']:.3g} h; "
                   f"dt and stiffness of the chosen setting {p['cost_dt_only_s']:.4g} s = {p['cost_dt_only_h']:.3g} h; "
                   f"full chosen setting {p['cost_s']:.4g} s = {p['cost_h']:.3g} h "
                   f"(factors dt {f['dt']:.3g}, stiffness {f['stiffness']:.3g}, size {f['size']:.3g}, window {f['window']:.3g})")
    else:
        out.append(f"Paper scene: {p.get('note')}")
    if verdict.get("contact_orders"):
        out.append("")
        out.append("Single head-on contact (paper spheres), error order p (|error| ~ dt^p, worst case over the contact's phase):")
        for o in verdict["contact_orders"]:
            model = o.get("order_model")
            expected = (f"; error expansion: {model:.3f} ± {o['order_model_tol']:.3f}"
                        if model is not None and math.isfinite(model) else "")
            out.append(f"  e = {o['restitution']:g}, {o['quantity']:4s}: p = {o['order']:.3f} ± {o['order_se']:.3f} "
                       f"(finest half: {o['order_fine']:.3f} ± {o['order_fine_se']:.3f}, {o['levels']} levels{expected})")
    out.append("")
    out.append(f"Study wall time {verdict['study_wall_time_s']:.1f} s.")
    return "\n".join(out)


# --------------------------------------------------------------------------------------------
# Plot


def work_precision_plot(table: pl.DataFrame, path: PathLike, tolerance: Optional[float] = None) -> Path:
    """Log–log error against wall time for W, v(0) and φ(0): one curve per knob (total error,
    solid, with the systematic part as open markers and the statistical part dashed), the
    reference marked at its wall time with its own relative standard error."""
    from matplotlib.figure import Figure

    rows = table.to_dicts()
    ref = next(r for r in rows if r["knob"] == "reference")
    # A bare Figure draws with the Agg canvas and leaves pyplot's global state (and the user's
    # backend) alone.
    fig = Figure(figsize=(15, 4.8))
    axes = fig.subplots(1, 3)
    colors = {"dt": "C0", "stiffness": "C1", "size": "C2", "window": "C3"}
    for ax, q, label in zip(axes, QUANTITIES, ("W", "v(0)", "φ(0)")):
        floor = []
        for knob in KNOBS:
            rs = [r for r in _finest_to_cheapest(knob, [r for r in rows if r["knob"] == knob])
                  if r["status"] == "finished" or r["status"].startswith("clogged")]
            rs = [r for r in rs if math.isfinite(r["wall_time_s"]) and math.isfinite(r[f"{q}_err"])]
            if not rs:
                continue
            c = colors[knob]
            x = np.array([r["wall_time_s"] for r in rs])
            tot = np.array([r[f"{q}_err"] for r in rs])
            stat = np.array([r[f"{q}_err_stat"] for r in rs])
            sys_ = np.array([r[f"{q}_err_sys"] for r in rs])
            pos = tot > 0
            lab = f"{knob} ({', '.join(_fmt_level(r['level']) for r in rs)})" + (" prorated" if knob == "window" else "")
            ax.plot(x[pos], tot[pos], "-o", color=c, label=lab)
            okst = np.isfinite(stat) & (stat > 0)
            ax.plot(x[okst], stat[okst], "--x", color=c, alpha=0.7)
            oks = np.isfinite(sys_) & (sys_ > 0)
            ax.plot(x[oks], sys_[oks], "s", mfc="none", color=c, ms=9)
            for r, xi, yi in zip(rs, x, tot):
                if yi > 0:
                    ax.annotate(_fmt_level(r["level"]), (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=7, color=c)
            floor += list(tot[pos]) + list(stat[okst])
        rse = ref[f"{q}_se"] / abs(ref[q]) if math.isfinite(ref[f"{q}_se"]) and ref[q] else math.nan
        if math.isfinite(ref["wall_time_s"]):
            ax.axvline(ref["wall_time_s"], color="k", lw=0.8, alpha=0.5)
            if math.isfinite(rse) and rse > 0:
                ax.plot([ref["wall_time_s"]], [rse], "k*", ms=14, label="reference (its relative SE)")
                floor.append(rse)
        if tolerance is not None and q == "w":
            ax.axhline(tolerance, color="k", ls=":", label=f"tolerance {100 * tolerance:g}%")
            floor.append(tolerance)
        ax.set_xscale("log")
        if any(v > 0 for v in floor):
            ax.set_yscale("log")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel(f"relative error of {label}")
        ax.set_title(f"{label}: total (solid), statistical (dashed), systematic (□)", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path


# --------------------------------------------------------------------------------------------
# The study


@dataclass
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
    if paper is not None and not paper_path.is_file():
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
        raise RuntimeError(f"the reference run failed: {' '.join(str(e).split())}") from e
    status = str(ref_summary.get("status", ""))
    if not ref_summary.get("complete") or status != "finished":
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
            k = v.level
            wr = window_results(ref_dir, ref_wr.t0, ref_wr.t0 + T / k)
            row = _row(v, status=status, source="reference tables", run_dir=str(ref_dir), wall_prorated=True)
            _fill_from_run(row, ref_summary, wr)
            frac = (sim_ref - T + T / k) / sim_ref
            row.update(
                wall_time_s=ref_row["wall_time_s"] * frac,
                simulated_time_s=sim_ref - T + T / k,
                cost_factor=frac,
                overrides=json.dumps({"discharge.duration": T / k}),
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
                msg = " ".join(str(e).split())
                rows.append(_row(v, status=f"refused: {msg}", source="refused"))
                _log(quiet, f"  refused: {msg}")
                continue
            t0 = time.perf_counter()
            try:
                summary, how = _run_variant(silo, d, threads, quiet)
            except KeyboardInterrupt:
                raise
            except Exception as e:  # a failed variant is a result of the study
                msg = " ".join(str(e).split())
                rows.append(_row(v, status=f"failed: {msg}", source="run", run_dir=str(d)))
                _log(quiet, f"  failed: {msg}")
                continue
            st = str(summary.get("status", ""))
            wr = None
            note = ""
            try:
                wr = window_results(d)
            except (ValueError, OSError, KeyError) as e:
                note = f"no window results: {' '.join(str(e).split())}"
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
    table.write_parquet(p)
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
    vj.write_text(json.dumps(_jsonable(verdict), indent=2, allow_nan=False) + "\n")
    vt = out / "verdict.txt"
    vt.write_text(text + "\n")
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


# --------------------------------------------------------------------------------------------
# Single-contact study


def _impact(mat: Any, radius: float, dt: float, v0: float, phase: float) -> tuple[float, float, float]:
    """A head-on impact of two equal spheres at relative speed ``v0`` without gravity, the
    contact starting ``phase`` of a step after the first step. Returns the restitution
    coefficient (relative velocity after / before, one step after the release: the step in which
    the overlap closes applies its force in two half kicks), the contact duration (the zero
    crossings of the overlap, each interpolated linearly between the bracketing steps: exact on
    entry, where the motion is uniform) and the wall time."""
    import siloflow as sf

    scene = sf.Scene(mat, dt=dt, gravity=(0.0, 0.0, 0.0))
    sim = sf.Simulation(scene)
    gap = (1.0 + phase) * v0 * dt
    sim.add_particles([[-radius - 0.5 * gap, 0.0, 0.0], [radius + 0.5 * gap, 0.0, 0.0]], radius=radius,
                      velocities=[[0.5 * v0, 0.0, 0.0], [-0.5 * v0, 0.0, 0.0]])

    def overlap() -> float:
        x = sim.particles().column("x").to_numpy()
        return 2.0 * radius - (x[1] - x[0])

    t_wall = time.perf_counter()
    t_prev, d_prev = sim.time, overlap()
    t_in = math.nan
    max_steps = 100_000
    for _ in range(max_steps):
        sim.step(1)
        t, d = sim.time, overlap()
        if math.isnan(t_in):
            if d > 0.0:
                t_in = t_prev + (t - t_prev) * (0.0 - d_prev) / (d - d_prev)
        elif d <= 0.0:
            t_out = t_prev + (t - t_prev) * (0.0 - d_prev) / (d - d_prev)
            break
        t_prev, d_prev = t, d
    else:  # pragma: no cover - a contact that never ends
        raise RuntimeError(f"the contact did not end within {max_steps} steps (dt = {dt} s)")
    sim.step(1)
    vx = sim.particles().column("vx").to_numpy()
    return float((vx[1] - vx[0]) / v0), float(t_out - t_in), time.perf_counter() - t_wall


def _damping_ratio(e: float) -> float:
    """ζ = −ln e/√(π² + ln² e) of the linear spring–dashpot (0 for e = 1)."""
    l = -math.log(e) if e < 1.0 else 0.0
    return l / math.sqrt(math.pi**2 + l * l)


def _discrete_root(zeta: float, w: float) -> tuple[float, float]:
    """The physical root −b + iω_d (units of ω₀) of the engine's discrete contact at w = ω₀Δt:
    λ = exp((−b + iω_d) w) is a root of λ³ + (w² + 3ζw − 2)λ² + (1 − 4ζw)λ + ζw, the recurrence of
    velocity Verlet with the extrapolated dashpot velocity (dem-core ``contact::normal``); the
    third root is real in (−1, 0]. Returns (b, ω_d)."""
    a2, a1, a0 = w * w + 3.0 * zeta * w - 2.0, 1.0 - 4.0 * zeta * w, zeta * w
    lo, hi = -1.0, 0.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if ((mid + a2) * mid + a1) * mid + a0 < 0.0:
            lo = mid
        else:
            hi = mid
    mu = 0.5 * (lo + hi)
    c1 = a2 + mu
    c0 = a1 + mu * c1
    disc = c1 * c1 - 4.0 * c0
    if disc >= 0.0:
        raise ValueError(f"the discrete contact does not oscillate at zeta = {zeta}, w = {w}")
    re, im = -0.5 * c1, 0.5 * math.sqrt(-disc)
    return -math.log(math.hypot(re, im)) / w, math.atan2(im, re) / w


def contact_error_terms(zeta: float, f: Any, g: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Phase-dependent error coefficients of an isolated unclipped contact (derived in dem-core's
    ``tests/restitution.rs``): for a touch a fraction ``f`` of a step before the first step in
    contact and an end a fraction ``g`` of a step after the last one, ln(e_measured/e) is
    [bulk] + C₂ w² + C₃ w³ + O(w⁴) and the relative duration error (touch to the linearly
    interpolated end) is [bulk] + D₂ w² + O(w³), w = ω₀Δt. Returns (C₂, C₃, D₂), broadcast."""
    f = np.asarray(f, dtype=float)
    g = np.asarray(g, dtype=float)
    z2 = zeta * zeta
    c2 = (3 * f * f - 3 * f + 1 - 10 * z2) / 6 - (3 * g * g - 3 * g + 1 + 8 * z2 - 12 * g * z2) / 6
    c3 = (zeta * (4 * f**3 - f) / 6 + zeta / 2 - 2 * zeta * z2
          - zeta * (2 * g**3 + 3 * g * g - 2 * g + z2 * (-12 * g * g + 4 * g - 2)) / 6)
    d2 = zeta * math.sqrt(1.0 - z2) / math.pi * (g * (1 - g) - f * f)
    return c2, c3, d2


def contact_error_bounds(restitution: float, omega0_dt: float) -> dict[str, float]:
    """Second-order error bounds of an isolated unclipped head-on contact at w = ω₀Δt, whatever
    the phases of its touch and end on the step grid: ``e`` bounds |Δe|, ``t_c`` the relative
    duration error |Δt_c|/t_c (touch to the linearly interpolated end), and ``t_c_mean`` is its
    mean over uniformly spread phases. The bulk of the contact (the discrete root) is exact; the
    phase terms are maximised over both phases; (1 + w) allows the neglected higher orders."""
    e, w = float(restitution), float(omega0_dt)
    zeta = _damping_ratio(e)
    q = math.sqrt(1.0 - zeta * zeta)
    b, wd = _discrete_root(zeta, w)
    ph = np.linspace(0.0, 1.0, 201)
    c2, c3, _ = contact_error_terms(zeta, ph[:, None], ph[None, :])
    bulk = -math.pi * b / wd + math.pi * zeta / q
    ln_bound = float(np.max(np.abs(bulk + c2 * w * w + c3 * w**3))) * (1.0 + w)
    shift = q / wd - 1.0  # the bulk's duration π/ω_d against t_c = π/q
    c = zeta * q * w * w / math.pi  # the ends' offsets lie in c·[−1, 1/4], mean −c/6
    return {
        "e": e * math.expm1(ln_bound),
        "t_c": max(abs(shift - c), abs(shift + c / 4.0)) * (1.0 + w),
        "t_c_mean": shift - c / 6.0,
    }


def contact_study(
    out_dir: Optional[PathLike] = None,
    restitutions: Sequence[float] = (0.9, 1.0),
    steps_per_contact: Sequence[float] = CONTACT_STEPS,
    phases: int = 32,
    radius: float = 1.0 / 64.0,
    v0: float = 1.0,
) -> pl.DataFrame:
    """Time-step convergence of one head-on particle–particle impact of two paper spheres
    (radius 1/64 m, :class:`siloflow.Material` defaults with the given restitution, no gravity)
    against the exact linear spring–dashpot: e by construction, t_c from
    ``Material.contact_times(m_eff)``.

    For each restitution and Δt = t_c/s the impact is repeated for ``phases`` contact onsets
    spread over one step ((j + ½)/phases of a step): the errors of the steps in which the overlap
    opens and closes depend on where the contact falls between steps, and their worst case over
    the phases is what scales with Δt (as Δt², the engine's dashpot being second order).
    One row per (restitution, s): dt, dt/t_c, ω₀Δt, the worst-case |Δe| (``e_err``), its RMS and
    signed mean over the phases, the second-order bound (:func:`contact_error_bounds`), the
    worst-case relative contact-duration error (``tc_err``) with its signed mean, its bound and
    the predicted mean (``tc_err_pred``: the discrete bulk's π/ω_d against t_c plus the mean
    offset of the ends), and the wall time per impact.

    With ``out_dir``, writes ``contact.parquet`` and ``contact_order.png`` (log–log error
    against Δt with slopes 1 and 2 for reference) there. :func:`error_orders` fits the orders and
    gives the ones the error expansion predicts for the same steps and phases."""
    import siloflow as sf

    if not (isinstance(phases, int) and phases >= 1):
        raise ValueError(f"invalid phases = {phases!r}: allowed an integer >= 1")
    rows = []
    for e in restitutions:
        mat = sf.Material(restitution=float(e))
        m_eff = mat.sphere_mass(radius) / 2.0
        gamma, tc, _ = mat.contact_times(m_eff)
        if tc is None:
            raise ValueError(f"invalid restitution = {e}: the contact does not rebound")
        omega0 = math.sqrt(mat.kn / m_eff)
        for s in steps_per_contact:
            s = float(s)
            dt = tc / s
            if s == 10.0:
                dt *= 1.0 - 1e-12  # the engine accepts at least 10 steps per contact; stay clear of rounding
            es, tcs, walls = [], [], []
            for j in range(phases):
                em, tm, wall = _impact(mat, radius, dt, v0, (j + 0.5) / phases)
                es.append(em)
                tcs.append(tm)
                walls.append(wall)
            de = np.array(es) - e
            dtc = (np.array(tcs) - tc) / tc
            bounds = contact_error_bounds(e, omega0 * dt)
            rows.append({
                "restitution": float(e),
                "steps_per_contact": s,
                "dt": dt,
                "dt_over_tc": dt / tc,
                "omega0_dt": omega0 * dt,
                "t_c": tc,
                "m_eff": m_eff,
                "gamma_n": gamma,
                "phases": phases,
                "e_measured": float(np.mean(es)),
                "e_err": float(np.max(np.abs(de))),
                "e_err_rms": float(np.sqrt(np.mean(de**2))),
                "e_err_mean": float(np.mean(de)),
                "e_err_bound": bounds["e"],
                "t_c_measured": float(np.mean(tcs)),
                "tc_err": float(np.max(np.abs(dtc))),
                "tc_err_mean": float(np.mean(dtc)),
                "tc_err_bound": bounds["t_c"],
                "tc_err_pred": bounds["t_c_mean"],
                "wall_time_s": float(np.mean(walls)),
            })
    df = pl.DataFrame(rows)
    if out_dir is not None:
        d = Path(out_dir)
        d.mkdir(parents=True, exist_ok=True)
        df.write_parquet(d / "contact.parquet")
        contact_order_plot(df, d / "contact_order.png")
    return df


def _slope(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares slope of y against x and its standard error."""
    n = x.size
    if n < 2:
        return math.nan, math.nan
    xm, ym = x.mean(), y.mean()
    sxx = float(np.sum((x - xm) ** 2))
    b = float(np.sum((x - xm) * (y - ym))) / sxx
    if n < 3:
        return b, math.nan
    res = y - ym - b * (x - xm)
    return b, math.sqrt(float(np.sum(res**2)) / (n - 2) / sxx)


def _model_worst(e: float, w: float, phases: int, quantity: str) -> float:
    """The worst case over ``phases`` touch phases ((j + ½)/phases) of the leading terms of the
    error expansion at w = ω₀Δt = t_c/s, where the end phase of each touch phase f follows from
    the discrete duration: g = frac(π/(ω_d w) − f − ζ f² w) (the zero of the discrete motion lies
    ζf²w² after its virtual start, in units of 1/ω₀)."""
    zeta = _damping_ratio(e)
    q = math.sqrt(1.0 - zeta * zeta)
    b, wd = _discrete_root(zeta, w)
    f = (np.arange(phases) + 0.5) / phases
    g = np.mod(math.pi / (wd * w) - f - zeta * f * f * w, 1.0)
    c2, _, d2 = contact_error_terms(zeta, f, g)
    if quantity == "e":
        bulk = -math.pi * b / wd + math.pi * zeta / q
        return float(np.max(np.abs(np.expm1(bulk + c2 * w * w)))) * e
    return float(np.max(np.abs(q / wd - 1.0 + d2 * w * w)))


def error_orders(contact: pl.DataFrame) -> pl.DataFrame:
    """The error order p (|error| ∝ Δt^p, the least-squares slope of log |error| against log Δt,
    with its standard error) of the restitution (``e``) and of the contact duration (``t_c``)
    for each restitution of a :func:`contact_study` table, over all levels and over the finest
    half (the asymptotic range), and ``order_model``, the slope of the leading terms of the error
    expansion (:func:`contact_error_terms`, exact bulk) at the same steps and phases, with
    ``order_model_tol``, the largest change of that slope the neglected next order can make:
    the next term changes log |error| by at most ρw at each level (for e, ρ = max|C₃| over the
    smallest worst-case C₂ of the levels; for t_c, whose next term is not derived, ρ = 1), and
    a least-squares slope of values that move within ±ρw_max moves by at most
    ρ w_max Σ|x − x̄|/Σ(x − x̄)² (x = log Δt). For e = 1 the leading terms of e cancel (third
    order) and no model is given."""
    out = []
    for e in sorted(set(contact["restitution"].to_list())):
        sub = contact.filter(pl.col("restitution") == e).sort("dt")
        for q, col in (("e", "e_err"), ("t_c", "tc_err")):
            dt = sub["dt"].to_numpy()
            err = sub[col].to_numpy()
            ok = np.isfinite(err) & (err > 0)
            x, y = np.log(dt[ok]), np.log(err[ok])
            p, p_se = _slope(x, y)
            nf = max(3, (x.size + 1) // 2)
            pf, pf_se = _slope(x[:nf], y[:nf])
            model, tol = math.nan, math.nan
            if "omega0_dt" in sub.columns and x.size >= 2 and not (q == "e" and e >= 1.0):
                ws = sub["omega0_dt"].to_numpy()[ok]
                phases = int(sub["phases"][0])
                worst = np.array([_model_worst(float(e), float(w), phases, q) for w in ws])
                model = _slope(x, np.log(worst))[0]
                if q == "e":
                    zeta = _damping_ratio(float(e))
                    ph = np.linspace(0.0, 1.0, 201)
                    _, c3, _ = contact_error_terms(zeta, ph[:, None], ph[None, :])
                    rho = float(np.max(np.abs(c3))) / float(np.min(worst / (float(e) * ws * ws)))
                else:
                    rho = 1.0
                xc = x - x.mean()
                tol = rho * float(ws.max()) * float(np.sum(np.abs(xc))) / float(np.sum(xc * xc))
            out.append({"restitution": float(e), "quantity": q, "order": p, "order_se": p_se,
                        "order_fine": pf, "order_fine_se": pf_se, "levels": int(x.size),
                        "order_model": model, "order_model_tol": tol})
    return pl.DataFrame(out)


def contact_order_plot(contact: pl.DataFrame, path: PathLike) -> Path:
    """Log–log worst-case errors of e and t_c against Δt for each restitution, with their
    second-order bounds and lines of slope 1 and 2 for reference."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    orders = {(o["restitution"], o["quantity"]): o for o in error_orders(contact).to_dicts()}
    fig = Figure(figsize=(11, 4.6))
    axes = fig.subplots(1, 2)
    for ax, (q, col, label) in zip(axes, (("e", "e_err", "|Δe|"), ("t_c", "tc_err", "|Δt_c|/t_c"))):
        for i, e in enumerate(sorted(set(contact["restitution"].to_list()))):
            sub = contact.filter(pl.col("restitution") == e).sort("dt")
            dt, err = sub["dt"].to_numpy(), sub[col].to_numpy()
            o = orders[(e, q)]
            ax.loglog(dt, err, "o-", color=f"C{i}", label=f"e = {e:g}: p = {o['order']:.2f} ± {o['order_se']:.2f}")
            if q == "e" and e < 1.0:
                ax.loglog(dt, sub["e_err_bound"].to_numpy(), ":", color=f"C{i}", label=f"second-order bound, e = {e:g}")
            if q == "t_c":
                ax.loglog(dt, sub["tc_err_bound"].to_numpy(), ":", color=f"C{i}", label=f"second-order bound, e = {e:g}")
        dt_all = contact["dt"].to_numpy()
        x0, x1 = dt_all.min(), dt_all.max()
        y0 = float(np.nanmin(contact[col].to_numpy()[contact[col].to_numpy() > 0]))
        for p, ls in ((1, "--"), (2, "-.")):
            ax.loglog([x0, x1], [y0, y0 * (x1 / x0) ** p], ls, color="gray", lw=1, label=f"slope {p}")
        ax.set_xlabel("Δt (s)")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_ylabel(f"{label} (worst over the contact phase)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Head-on contact of two paper spheres: error against the time step", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path


# --------------------------------------------------------------------------------------------
# Command line


def _parser() -> ArgumentParser:
    p = ArgumentParser(
        prog="siloflow converge",
        description="Error against run time: run SCENE over a ladder of cheaper settings (time step, "
        "stiffness, silo size, sampling window; each alone from the scene as given), measure the error "
        "of W, v(0), phi(0) against it, and say which setting meets a tolerance and what the paper "
        "scene would then cost.",
    )
    p.add_argument("scene", metavar="SCENE", help="scene file (the reference: the finest setting)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (variant runs under DIR/runs)")
    p.add_argument("--knobs", default=",".join(KNOBS), help=f"comma-separated subset of {','.join(KNOBS)} (default all)")
    p.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE,
                   help=f"relative tolerance on the systematic error of W (default {DEFAULT_TOLERANCE})")
    p.add_argument("--threads", type=int, default=None, help="worker threads for every run (default the scene's)")
    p.add_argument("--paper", default=None, metavar="SCENE", help="scene whose cost is predicted (default paper_R09.toml)")
    p.add_argument("--contact", dest="contact", action="store_true", default=True,
                   help="also run the single-contact time-step study (default)")
    p.add_argument("--no-contact", dest="contact", action="store_false", help="skip the single-contact study")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``siloflow converge``: prints the verdict and returns 0; 2 with a one-line
    ``error: ...`` on stderr for bad input (missing scene, unknown knob, tolerance <= 0, bad
    arguments); 1 when the reference run does not finish."""
    try:
        args = _parser().parse_args(list(sys.argv[1:] if argv is None else argv))
        knobs = [k.strip() for k in args.knobs.split(",") if k.strip()]
        bad = [k for k in knobs if k not in KNOBS]
        if bad or not knobs:
            raise UsageError(f"invalid --knobs {args.knobs!r}: allowed a comma-separated subset of {','.join(KNOBS)}")
        if not (math.isfinite(args.tolerance) and args.tolerance > 0):
            raise UsageError(f"invalid --tolerance {args.tolerance!r}: allowed a number > 0")
        if args.threads is not None and args.threads < 1:
            raise UsageError(f"invalid --threads {args.threads}: allowed an integer >= 1")
        if not Path(args.scene).is_file():
            raise UsageError(f"invalid scene {args.scene!r}: no such file")
        if args.paper is not None and not Path(args.paper).is_file():
            raise UsageError(f"invalid --paper {args.paper!r}: no such file")
        res = converge(args.scene, args.out, knobs=knobs, tolerance=args.tolerance, threads=args.threads,
                       paper=args.paper, contact=args.contact, quiet=args.quiet)
    except SystemExit as e:  # --help
        return int(e.code or 0) if not isinstance(e.code, str) else 2
    except (UsageError, ValueError, OSError) as e:
        print(f"error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except RuntimeError as e:
        print(f"error: {' '.join(str(e).split())}", file=sys.stderr)
        return 1
    print(res.text)
    return 0


# The package exports the study function as ``siloflow.converge``, which shadows this module as an
# attribute of the package, so that ``import siloflow.converge as cv`` then binds the function. The
# function therefore also carries this module's public names: ``cv.contact_study``, ``cv.main`` …
# work with either binding.
for _name in __all__:
    setattr(converge, _name, globals()[_name])
del _name


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
