"""Window statistics, computed from a run's tables exactly as the engine computes run.json: W with
its blocking-analysis standard error, W from the profiles, v(0) and φ(0), over the run's own
sampling window or any part of it."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np
import polars as pl

from siloflow._typing import Array, PathLike
from siloflow.analysis import crossing_directions

__all__ = ["BASE_BLOCKS", "MIN_BLOCKS", "Blocking", "WindowResult", "blocking_analysis", "window_results"]

#: The engine's blocking analysis (flow_rate::blocking_analysis as called by the run driver):
#: 64 base blocks halved down to 4, and only when the window holds at least 64 crossings.
BASE_BLOCKS = 64
MIN_BLOCKS = 4


@dataclass(frozen=True)
class Blocking:
    """The result of :func:`blocking_analysis`: the net W (kg/s) and its standard error ``se``, the
    block length (s) and number of blocks of the chosen level, whether the SE reached a plateau
    before the last level, and the net count (down − up) in the window."""

    w: float
    se: float
    block_len: float
    n_blocks: int
    plateau: bool
    count: int


def blocking_analysis(
    times: Array,
    mass: float,
    t0: float,
    t1: float,
    base_blocks: int = BASE_BLOCKS,
    min_blocks: int = MIN_BLOCKS,
    direction: Optional[Array] = None,
) -> Blocking:
    """Flyvbjerg–Petersen blocking analysis of the net W = m·count/(t1 − t0) over [t0, t1), the
    same arithmetic as dem-sampling's ``blocking_analysis`` with ``Masses::Directed``:
    ``base_blocks`` equal blocks merged pairwise down to ``min_blocks``; at each level
    se = s(W_b)/√n_b with uncertainty se/√(2(n_b − 1)); the chosen level is the first one that no
    later level exceeds by more than twice their combined uncertainty (the SE has stopped
    growing). ``direction`` (+1 down, −1 up per crossing, default all +1) weights each crossing,
    so count and W are down minus up.

    Returns a :class:`Blocking` (``w``, ``se``, ``block_len``, ``n_blocks``, ``plateau`` and the net
    ``count``)."""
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
    return Blocking(
        w=w,
        se=se,
        block_len=tau,
        n_blocks=nb,
        plateau=chosen + 1 < len(levels),
        count=int(round(float(d.sum()))),
    )


def _directed_mean_se(vz: Array, d: Array) -> tuple[float, float]:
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


def _mean_se(x: Array) -> tuple[float, float]:
    """Mean and standard error s/√n (n − 1 in s) of the finite values of ``x``."""
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan
    mean = float(x.mean())
    se = float(x.std(ddof=1) / math.sqrt(x.size)) if x.size >= 2 else math.nan
    return mean, se


def _profile_batches(t0: float, t1: float, block_len: float) -> Optional[int]:
    """The profiles' batch count, as the engine's: the window over W's blocking length, 2 to 32
    batches; None without a blocking length (then the SEs treat the samples as independent)."""
    if not (math.isfinite(block_len) and block_len > 0.0 and t1 > t0):
        return None
    return int(min(max(math.floor((t1 - t0) / block_len), 2), 32))


def _batched_velocity_se(t: Array, vz: Array, d: Array, t0: float, t1: float, batches: int) -> float:
    """dem-sampling's ``BatchedVelocity::se`` for one pool of crossings: the ratio v = S/N over
    ``batches`` equal batches of [t0, t1), SE² = B/(B − 1) Σ_b (S_b − v N_b)² / N²; NaN when the
    net count is not positive or fewer than two batches hold a crossing."""
    if t.size == 0:
        return math.nan
    b = np.minimum(((t - t0) / (t1 - t0) * batches).astype(np.int64), batches - 1)
    if np.unique(b).size < 2:
        return math.nan
    s_b = np.bincount(b, weights=vz, minlength=batches)
    n_b = np.bincount(b, weights=d, minlength=batches)
    net = float(n_b.sum())
    if net <= 0:
        return math.nan
    v = float(s_b.sum()) / net
    ss = float(np.sum((s_b - v * n_b) ** 2))
    return math.sqrt(batches / (batches - 1) * ss) / net


def _snapshot_batch_se(values: Array, batches: int) -> float:
    """dem-sampling's ``snapshot_batch_se`` for one bin: the means of ``batches`` runs of
    consecutive snapshots (NaN values skipped), SE = s(means)/√m over the m batches with a value;
    NaN for m < 2."""
    k = values.size
    means = []
    for j in range(batches):
        chunk = values[j * k // batches : (j + 1) * k // batches]
        chunk = chunk[~np.isnan(chunk)]
        if chunk.size:
            means.append(float(chunk.mean()))
    if len(means) < 2:
        return math.nan
    m = np.asarray(means)
    return float(m.std(ddof=1) / math.sqrt(m.size))


@dataclass(frozen=True)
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
    edges: Array
    v_mean: Array
    phi_mean: Array

    def scalars(self) -> dict[str, Any]:
        """The scalar results under their column names in convergence.parquet."""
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
    * The SEs of v(r), v(0) and φ(r) are batch means over the window when it has a blocking
      length (≥ 64 crossings): as many batches as blocking lengths fit in the window, 2 to 32
      (:func:`_batched_velocity_se`, :func:`_snapshot_batch_se`); otherwise those of
      independent samples.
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
    direction = crossing_directions(cr)
    in_w = (times >= t0) & (times < t1)
    rows = int(in_w.sum())
    count = int(direction[in_w].sum())
    # W (net) and its standard error.
    w = mass * count / (t1 - t0)
    w_se, block_len, method = math.nan, math.nan, "none (fewer than 4 crossings)"
    if rows >= BASE_BLOCKS:
        b = blocking_analysis(times, mass, t0, t1, BASE_BLOCKS, MIN_BLOCKS, direction)
        w, w_se, block_len, method = b.w, b.se, b.block_len, f"blocking {BASE_BLOCKS}"
    elif rows >= MIN_BLOCKS:
        base = 1 << int(math.floor(math.log2(rows)))
        b = blocking_analysis(times, mass, t0, t1, base, MIN_BLOCKS, direction)
        w, w_se, block_len, method = b.w, b.se, b.block_len, f"blocking {base} (fewer than {BASE_BLOCKS} crossings)"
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
    # Batch-means SEs when the window has a blocking length (as the engine's).
    batches = _profile_batches(t0, t1, block_len) if rows >= BASE_BLOCKS else None
    t_in = times[in_w][ok]
    if batches is not None:
        for k in range(nb):
            sel = k_of == k
            v_se[k] = _batched_velocity_se(t_in[sel], vz_in[sel], d_in[sel], t0, t1, batches)
    kmax = max(nb // 4, 1)
    kc = 1
    while kc < kmax and counts[:kc].sum() < 50:
        kc += 1
    inner = k_of < kc
    v0, v0_se = _directed_mean_se(vz_in[inner], d_in[inner]) if inner.any() else (math.nan, math.nan)
    if batches is not None and inner.any():
        v0_se = _batched_velocity_se(t_in[inner], vz_in[inner], d_in[inner], t0, t1, batches)
    # φ(r) and φ(0).
    pk = pl.read_parquet(run_dir / "packing.parquet")
    pk = pk.filter((pl.col("time") >= t0 - 1e-9) & (pl.col("time") <= t1 + 1e-9))
    n_snap = pk["snapshot"].n_unique() if pk.height else 0
    phi_mean = np.full(nb, math.nan)
    phi_se = np.full(nb, math.nan)
    for k in range(nb):
        values = pk.filter(pl.col("bin") == k).sort("snapshot")["phi"].to_numpy()
        phi_mean[k], phi_se[k] = _mean_se(values)
        if batches is not None and n_snap:
            phi_se[k] = _snapshot_batch_se(values, min(batches, n_snap))
    # W from the profiles.
    w_prof, w_prof_se = math.nan, math.nan
    if count and n_snap:

        def z(a: Array) -> Array:
            finite: Array = np.where(np.isfinite(a), a, 0.0)
            return finite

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
