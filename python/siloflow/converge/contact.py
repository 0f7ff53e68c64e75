"""The single-contact study: time-step convergence of one head-on impact of two paper spheres,
where the exact answer (the restitution coefficient and the contact duration of the linear
spring–dashpot) is known."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Optional

import numpy as np
import polars as pl

from siloflow._core import Material, SceneConfig
from siloflow._typing import PathLike
from siloflow.atomic import atomic_path
from siloflow.converge.expansion import contact_error_bounds
from siloflow.converge.plots import contact_order_plot
from siloflow.simulation import Simulation

__all__ = ["CONTACT_STEPS", "contact_study"]

#: The single-contact study's default ladder of steps per contact (about √2 apart).
CONTACT_STEPS = (10, 14, 20, 28, 40, 56, 80, 113, 160)


def _impact(mat: Any, radius: float, dt: float, v0: float, phase: float) -> tuple[float, float, float]:
    """A head-on impact of two equal spheres at relative speed ``v0`` without gravity, the
    contact starting ``phase`` of a step after the first step. Returns the restitution
    coefficient (relative velocity after / before, one step after the release: the step in which
    the overlap closes applies its force in two half kicks), the contact duration (the zero
    crossings of the overlap, each interpolated linearly between the bracketing steps: exact on
    entry, where the motion is uniform) and the wall time."""
    scene = SceneConfig(mat, dt=dt, gravity=(0.0, 0.0, 0.0))
    sim = Simulation(scene)
    gap = (1.0 + phase) * v0 * dt
    sim.add_particles([[-radius - 0.5 * gap, 0.0, 0.0], [radius + 0.5 * gap, 0.0, 0.0]], radius=radius,
                      velocities=[[0.5 * v0, 0.0, 0.0], [-0.5 * v0, 0.0, 0.0]])

    def overlap() -> float:
        x = sim.particles().column("x").to_numpy()
        return float(2.0 * radius - (x[1] - x[0]))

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
    if not (isinstance(phases, int) and phases >= 1):
        raise ValueError(f"invalid phases = {phases!r}: allowed an integer >= 1")
    rows = []
    for e in restitutions:
        mat = Material(restitution=float(e))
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
                "e_err_bound": bounds.e,
                "t_c_measured": float(np.mean(tcs)),
                "tc_err": float(np.max(np.abs(dtc))),
                "tc_err_mean": float(np.mean(dtc)),
                "tc_err_bound": bounds.t_c,
                "tc_err_pred": bounds.t_c_mean,
                "wall_time_s": float(np.mean(walls)),
            })
    df = pl.DataFrame(rows)
    if out_dir is not None:
        d = Path(out_dir)
        d.mkdir(parents=True, exist_ok=True)
        with atomic_path(d / "contact.parquet") as tmp:
            df.write_parquet(tmp)
        contact_order_plot(df, d / "contact_order.png")
    return df
