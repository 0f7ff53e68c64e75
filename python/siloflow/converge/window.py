"""Window statistics of a finished run: W with its blocking-analysis standard error, W from the
profiles, v(0) and φ(0), over the run's own sampling window [t0, t1) or any part of it. The
numbers come from the engine's own code (``siloflow._core.window_results``, the function that
writes run.json's ``results``), so on the run's own window they are run.json's, bit for bit."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np
import pyarrow.parquet as pq

from siloflow import _core
from siloflow._typing import Array, PathLike

__all__ = ["BASE_BLOCKS", "MIN_BLOCKS", "Blocking", "WindowResult", "blocking_analysis", "window_results"]

#: The engine's blocking analysis of W (dem-sampling's ``stats``, through ``siloflow._core``): 64
#: base blocks halved down to 4, and only when the window holds at least 64 crossings.
BASE_BLOCKS: int = _core.BLOCKING_BASE_BLOCKS
MIN_BLOCKS: int = _core.BLOCKING_MIN_BLOCKS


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
    """Flyvbjerg–Petersen blocking analysis of the net W = m·Σd/(t1 − t0) over the crossings with
    t0 ≤ t < t1: dem-sampling's ``blocking_analysis`` (through ``siloflow._core``).
    ``base_blocks`` equal blocks are merged pairwise down to ``min_blocks`` (powers of two,
    4 ≤ min_blocks ≤ base_blocks); at each level se = s(W_b)/√n_b with uncertainty
    se/√(2(n_b − 1)); the chosen level is the first one that no later level exceeds by more than
    twice their combined uncertainty. ``direction`` (+1 down, −1 up per crossing, default all +1)
    weights each crossing. A bad argument is a ValueError naming it."""
    t = np.asarray(times, dtype=np.float64).ravel()
    d = None if direction is None else np.asarray(direction).astype(np.int64).ravel().tolist()
    b = _core.blocking_analysis(t.tolist(), float(mass), float(t0), float(t1), int(base_blocks), int(min_blocks), d)
    return Blocking(
        w=float(b["w"]),
        se=float(b["se"]),
        block_len=float(b["block_len"]),
        n_blocks=int(b["n_blocks"]),
        plateau=bool(b["plateau"]),
        count=int(b["count"]),
    )


def _num(x: Any) -> float:
    """A JSON number of the engine (None for NaN) as a float."""
    return math.nan if x is None else float(x)


def _floats(x: Any) -> Array:
    out: Array = np.array([math.nan if v is None else v for v in x], dtype=np.float64)
    return out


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
    crossings.parquet and packing.parquet, by the engine's own function (the one that writes
    run.json; definitions in ``siloflow::run::window`` and docs/physics.md, statistics):

    * W = m·Σd/(t1 − t0) over the crossings with t0 ≤ t < t1, net (d = +1 down, −1 up; all +1 in
      a table without the ``direction`` column); its SE from the blocking analysis with 64 base
      blocks when the window holds ≥ 64 crossings (as run.json). With 4 to 63, where run.json has
      no SE, the base is the largest power of two ≤ the crossings, marked in ``w_se_method``.
    * v(r) (negative downwards): the direction-weighted mean v_z per equal-width radial bin over
      [0, R]; v(0) the pooled mean of the innermost ``v0_bins`` bins (the smallest number holding
      ≥ 50 net crossings, at most max(1, nbins/4)).
    * φ(r): mean over the packing snapshots with t0 − 1e-9 ≤ time ≤ t1 + 1e-9; φ(0) its central
      bin.
    * SEs of v(r), v(0) and φ(r): batch means over the window when W has a blocking length, as
      many batches as blocking lengths fit (2 to 32); otherwise those of independent samples.
    * W from the profiles: −ρ Σ_k φ_k v_k π (r_{k+1}² − r_k²) with the propagated SE.

    A run without a sampling window (and no t0, t1 given), a missing table or column, or a bad
    value is a ValueError naming it. The tables are read by pyarrow (any Parquet compression)
    and handed to the engine as Arrow record batches.
    """
    run_dir = Path(run_dir)
    r = _core.window_results(
        (run_dir / "run.json").read_text(),
        pq.read_table(run_dir / "crossings.parquet").to_batches(),
        pq.read_table(run_dir / "packing.parquet").to_batches(),
        None if t0 is None else float(t0),
        None if t1 is None else float(t1),
    )
    res = r["results"]
    w_se, block_len = _num(res["w_se_kg_s"]), _num(res["w_block_length_s"])
    rows = int(r["crossings_in_window"])
    if math.isfinite(w_se):
        method = f"blocking {BASE_BLOCKS}"
    elif r["w_se_few_crossings_kg_s"] is not None:
        w_se, block_len = _num(r["w_se_few_crossings_kg_s"]), _num(r["w_block_length_few_crossings_s"])
        method = f"blocking {int(r['w_base_blocks_few_crossings'])} (fewer than {BASE_BLOCKS} crossings)"
    else:
        method = f"none (fewer than {MIN_BLOCKS} crossings)" if rows < MIN_BLOCKS else "none"
    p = r["profiles"]
    edges, v_mean, phi_mean = _floats(p["edges"]), _floats(p["v_mean"]), _floats(p["phi_mean"])
    return WindowResult(
        t0=float(r["t0_s"]),
        t1=float(r["t1_s"]),
        count=int(r["net_crossings_in_window"]),
        w=_num(res["w_kg_s"]),
        w_se=w_se,
        w_se_method=method,
        w_block_len=block_len,
        w_prof=_num(res["w_from_profiles_kg_s"]),
        w_prof_se=_num(res["w_from_profiles_se_kg_s"]),
        v0=_num(res["v0_m_s"]),
        v0_se=_num(res["v0_se_m_s"]),
        v0_bins=int(r["v0_bins"]),
        phi0=_num(res["phi0"]),
        phi0_se=_num(res["phi0_se"]),
        packing_snapshots=int(res["packing_snapshots"]),
        edges=edges,
        v_mean=v_mean,
        phi_mean=phi_mean,
    )
