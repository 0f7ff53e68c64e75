"""The convergence study's figures: work–precision (error against wall time) and the
single-contact error orders, drawn on a bare matplotlib Figure (the Agg canvas; pyplot's global
state and the user's backend are left alone)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import numpy as np
import polars as pl

from siloflow._typing import PathLike
from siloflow.atomic import atomic_path
from siloflow.converge.errors import QUANTITIES
from siloflow.converge.expansion import error_orders
from siloflow.converge.ladder import KNOBS, _finest_to_cheapest, _fmt_level

__all__ = ["contact_order_plot", "work_precision_plot"]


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
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    return path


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
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    return path
