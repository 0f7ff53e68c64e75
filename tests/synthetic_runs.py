"""Synthetic run directories with the layout and schemas of `siloflow run` output.

The profiles follow Maza et al. (2013): v(r) = c √(2gR) (1 − (r/R)²)^(1/ν_v) (Eq. 1),
φ(r) = φ∞ (1 − α e^(−R/β)) (1 − (r/R)²)^(1/ν_φ) (Eq. 2), and W from the 3D Eq. 3 with the constant
the profiles imply, W = C ρ √g φ(0) R^(5/2), C = π √2 c / (1 + 1/ν_v + 1/ν_φ).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

R_P = 1.0 / 64.0
RHO = 7520.0
G = 10.0


@dataclass(frozen=True)
class Truth:
    c_v: float = 1.0
    nu_v: float = 2.0
    nu_phi: float = 4.0
    phi_inf: float = 0.6
    alpha: float = 0.8
    beta: float = 0.08
    sigma_v_rel: float = 0.08  # per-crossing velocity noise / v(0)
    sigma_phi: float = 0.04  # per-snapshot, per-bin noise of φ
    w_rel_se: float = 0.01

    def phi0(self, R: float) -> float:
        return self.phi_inf * (1.0 - self.alpha * math.exp(-R / self.beta))

    def C(self) -> float:
        return math.pi * math.sqrt(2.0) * self.c_v / (1.0 + 1.0 / self.nu_v + 1.0 / self.nu_phi)

    def W(self, R: float) -> float:
        return self.C() * RHO * math.sqrt(G) * self.phi0(R) * R**2.5


def _field(name: str, typ: pa.DataType, unit: str) -> pa.Field:
    return pa.field(name, typ, nullable=False, metadata={"unit": unit})


def _write(path: Path, cols: dict[str, tuple[np.ndarray, pa.DataType, str]]) -> None:
    schema = pa.schema([_field(k, t, u) for k, (_, t, u) in cols.items()])
    arrays = [pa.array(v, type=t) for (v, t, _) in cols.values()]
    pq.write_table(pa.Table.from_arrays(arrays, schema=schema), path)


def make_run(
    out: Path,
    R: float,
    *,
    truth: Truth = Truth(),
    seed: int = 0,
    window: tuple[float, float] = (1.0, 2.0),
    snapshots: int = 21,
    complete: bool = True,
    max_crossings: int = 4000,
) -> Path:
    """Write a synthetic run directory for outlet radius R; returns its path."""
    rng = np.random.default_rng(seed)
    out.mkdir(parents=True, exist_ok=True)
    nb = int(round(2 * R / R_P))
    edges = np.linspace(0.0, R, nb + 1)
    t0, t1 = window
    m = RHO * 4.0 / 3.0 * math.pi * R_P**3
    W = truth.W(R)
    n_in = min(int(W * (t1 - t0) / m), max_crossings)
    n_out = n_in // 5  # before the window (transient): different velocities, must be ignored
    n = n_in + n_out
    # Sphere centres cross only at r < R - r_p; uniform in area there.
    r = (R - R_P) * np.sqrt(rng.random(n))
    th = 2 * np.pi * rng.random(n)
    v0 = truth.c_v * math.sqrt(2 * G * R)
    v = v0 * (1 - (r / R) ** 2) ** (1 / truth.nu_v) + truth.sigma_v_rel * v0 * rng.standard_normal(n)
    t = np.concatenate([t0 + (t1 - t0) * rng.random(n_in), t0 * rng.random(n_out)])
    v[n_in:] *= 0.5
    order = np.argsort(t)
    vz = -v
    _write(
        out / "crossings.parquet",
        {
            "time": (t[order], pa.float64(), "s"),
            "id": (rng.integers(0, 100_000, n)[order].astype(np.uint32), pa.uint32(), "1"),
            "x": ((r * np.cos(th))[order], pa.float64(), "m"),
            "y": ((r * np.sin(th))[order], pa.float64(), "m"),
            "r": (r[order], pa.float64(), "m"),
            "vx": (0.05 * rng.standard_normal(n), pa.float64(), "m/s"),
            "vy": (0.05 * rng.standard_normal(n), pa.float64(), "m/s"),
            "vz": (vz[order], pa.float64(), "m/s"),
        },
    )
    # Packing snapshots: area-averaged (1 - x^2)^(1/nu) per bin times phi(0), plus noise.
    x0, x1 = edges[:-1] / R, edges[1:] / R
    a = 1 / truth.nu_phi
    shape = ((1 - x0**2) ** (a + 1) - (1 - x1**2) ** (a + 1)) / ((a + 1) * (x1**2 - x0**2))
    phi_true = truth.phi0(R) * shape
    times = t0 + (t1 - t0) * np.arange(snapshots) / max(snapshots - 1, 1)
    snap = np.repeat(np.arange(snapshots), nb)
    phi = np.tile(phi_true, snapshots) + truth.sigma_phi * rng.standard_normal(snapshots * nb)
    _write(
        out / "packing.parquet",
        {
            "snapshot": (snap.astype(np.uint32), pa.uint32(), "1"),
            "time": (np.repeat(times, nb), pa.float64(), "s"),
            "bin": (np.tile(np.arange(nb), snapshots).astype(np.uint32), pa.uint32(), "1"),
            "r_lo": (np.tile(edges[:-1], snapshots), pa.float64(), "m"),
            "r_hi": (np.tile(edges[1:], snapshots), pa.float64(), "m"),
            "r_mid": (np.tile(0.5 * (edges[:-1] + edges[1:]), snapshots), pa.float64(), "m"),
            "phi": (phi, pa.float64(), "1"),
            "columns": (np.full(snapshots * nb, 100, dtype=np.uint32), pa.uint32(), "1"),
        },
    )
    fl_t = np.arange(0.0, t1, 0.1)
    counts = rng.poisson(W * 0.1 / m, fl_t.size).astype(np.uint64)
    _write(
        out / "flow.parquet",
        {
            "t_start": (fl_t, pa.float64(), "s"),
            "t_end": (fl_t + 0.1, pa.float64(), "s"),
            "count": (counts, pa.uint64(), "1"),
            "w": (counts * m / 0.1, pa.float64(), "kg/s"),
        },
    )
    # A profiles table as the Rust side writes it. The synthetic noise is independent between
    # crossings and between snapshots, so the independent-sample SEs of the analysis profiles are
    # what the engine's batch means would estimate; they go in as the table's SEs.
    from siloflow.analysis import packing_profile, velocity_profile

    vp = velocity_profile(pq.read_table(out / "crossings.parquet"), R, bins=nb, window=(t0, t1))
    pp = packing_profile(pq.read_table(out / "packing.parquet"), window=(t0, t1))
    mids = 0.5 * (edges[:-1] + edges[1:])
    _write(
        out / "profiles.parquet",
        {
            "bin": (np.arange(nb).astype(np.uint32), pa.uint32(), "1"),
            "r_lo": (edges[:-1], pa.float64(), "m"),
            "r_hi": (edges[1:], pa.float64(), "m"),
            "r_mid": (mids, pa.float64(), "m"),
            "v_mean": (-vp["v"].to_numpy(), pa.float64(), "m/s"),
            "v_se": (vp["v_se"].to_numpy(), pa.float64(), "m/s"),
            "v_count": (vp["count"].to_numpy().astype(np.uint64), pa.uint64(), "1"),
            "phi_mean": (pp["phi"].to_numpy(), pa.float64(), "1"),
            "phi_se": (pp["phi_se"].to_numpy(), pa.float64(), "1"),
            "phi_snapshots": (pp["snapshots"].to_numpy().astype(np.uint64), pa.uint64(), "1"),
        },
    )
    w_se = truth.w_rel_se * W
    results = {
        "w_kg_s": W + w_se * rng.standard_normal(),
        "w_se_kg_s": w_se,
        "w_from_profiles_kg_s": W,
        "w_from_profiles_se_kg_s": w_se,
        "v0_m_s": -v0,
        "v0_se_m_s": 0.01 * v0,
        "phi0": float(phi_true[0]),
        "phi0_se": 0.01,
        "sqrt_2gR_m_s": math.sqrt(2 * G * R),
    }
    scene = {
        "gravity": [0.0, 0.0, -G],
        "material": {"density": RHO},
        "outlet": {"radius": R},
        "particles": {"radius": R_P, "count": 1000},
        "sampling": {"radial_bins": nb},
    }
    summary = run_json(scene, results, (t0, t1), complete=complete)
    (out / "run.json").write_text(json.dumps(summary, indent=1))
    return out


def run_json(scene: dict, results: dict, window: tuple[float, float], *, complete: bool = True) -> dict:
    """A ``run.json`` of the current format with ``scene``, ``results`` (the other results
    null) and ``window``, and placeholder costs: what the engine writes, minus the physics."""
    all_results = {k: None for k in RESULT_KEYS}
    all_results.update(upward_crossings=0, packing_snapshots=0)
    all_results.update(results)
    return {
        "format": 2,
        "siloflow_version": "0.1.0",
        "build": {"version": "0.1.0", "commit": "unknown", "code_modified": None},
        "complete": complete,
        "status": "finished" if complete else "stopped_early",
        "status_detail": None if complete else "continue with --resume",
        "scene": scene,
        "seed": 0,
        "threads": 1,
        "wall_time_s": 1.0,
        "particle_steps": 1.0,
        "particle_steps_per_s": 1.0,
        "timing": {"seconds": {}, "fraction_of_wall": {}, "relocations_in_place": 0, "relocations_rebuilt": 0},
        "simulated_time_s": window[1],
        "t_open_s": 0.0,
        "sampling_window_s": list(window),
        "phases": {
            "fill_stages": [],
            "transient_ended_by": None,
            "sampling_ended_by": None,
            "wall_time_s": {"fill": 0.0, "transient": 0.5, "sampling": 0.5},
            "discharge_particle_steps_per_s": None,
        },
        "fill": None,
        "opened_from": None,
        "fill_wall_time_s": 0.0,
        "fill_particle_steps": 0.0,
        "crossings_in_window": 0,
        "upward_crossings_in_window": 0,
        "net_crossings_in_window": 0,
        "reinsertions": 0,
        "particles_at_end": scene["particles"]["count"],
        "distinct_ids_at_end": scene["particles"]["count"],
        "results": all_results,
        "steadiness": None,
        "error_budget": None,
        "guard": None,
        "energy_at_end": None,
    }


#: The keys of ``run.json``'s ``results``.
RESULT_KEYS = (
    "w_kg_s w_se_kg_s w_down_only_kg_s upward_crossings w_block_length_s w_from_profiles_kg_s "
    "w_from_profiles_se_kg_s w_from_profiles_paper_prism_kg_s w_from_profiles_paper_prism_se_kg_s "
    "w_from_profiles_centred_prism_kg_s w_from_profiles_centred_prism_se_kg_s flux_decomposition "
    "profile_se v0_m_s v0_se_m_s v0_source v0_pooled_m_s v0_pooled_se_m_s v0_pooled_r_max_m "
    "v0_shape_factor v0_nu_v v0_nu_v_source v0_nu_v_fit_chi2_dof phi0 phi0_se packing_snapshots "
    "sqrt_2gR_m_s v0_over_sqrt_2gR v0_within_10pct_of_sqrt_2gR beverloo_w_kg_s steady_state"
).split()


def make_sweep(base: Path, ks: tuple[int, ...] = (7, 9, 11, 13), **kw) -> list[Path]:
    """Synthetic runs with R = k r_p, one directory each (named R07, R09, ...)."""
    return [make_run(base / f"R{k:02d}", k * R_P, seed=k, **kw) for k in ks]
