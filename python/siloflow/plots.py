"""Figures in the style of Maza et al., AIP Conf. Proc. 1542, 674 (2013), Figs. 2 and 3, and W(R).

The figures are drawn with matplotlib's Agg canvas (no display, no change to the global
backend). Each function takes an :class:`siloflow.analysis.Analysis`, a list of
:class:`siloflow.Run`, or a list of run directories, writes one PNG and returns its path.
Velocities are drawn as the downward speed −v_z (the paper's Fig. 2 keeps the sign).
A legend that quotes a fitted parameter gives its quoted error (scaled by √(χ²/dof) where that
exceeds 1, "errors × s"), the fit's χ²/dof with its dof, and "model rejected (p < 0.001)" where
the p-value of χ² is below 0.001.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Union

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FormatStrFormatter, NullFormatter

from . import analysis as an
from .atomic import atomic_path

__all__ = ["fig2", "fig3", "fig_w", "as_analysis"]

RunsLike = Union[an.Analysis, Sequence[an.Run], Sequence[Union[str, Path]]]

#: Paper exponents (Figs. 2b and 3b).
NU_V_PAPER = 2.0
NU_PHI_PAPER = 4.0


def as_analysis(runs: RunsLike) -> an.Analysis:
    """An :class:`~siloflow.analysis.Analysis` from an Analysis, Runs or run directories."""
    if isinstance(runs, an.Analysis):
        return runs
    items = list(runs)
    if not items:
        raise ValueError("no runs to plot")
    loaded = [r if isinstance(r, an.Run) else an.Run(r) for r in items]
    return an.analyze(loaded)


def _new(ncols: int, width: float = 11.0, height: float = 4.6) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, i + 1) for i in range(ncols)]
    return fig, axes


def _save(fig: Figure, path: str | Path) -> Path:
    p = Path(path)
    with atomic_path(p) as tmp:
        fig.savefig(tmp, dpi=120)
    return p


def _colors(radii: Sequence[float]) -> list[Any]:
    """One colour per run, the same for runs at the same radius (seeds), ordered by R."""
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    distinct = sorted(set(radii))
    n = len(distinct)
    shade = dict(zip(distinct, np.linspace(0.0, 0.85, n) if n > 1 else [0.3]))
    return [cmap(shade[R]) for R in radii]


def _first_at_radius(radii: Sequence[float]) -> list[bool]:
    """Whether each run is the first at its radius: only that one gets a legend entry."""
    seen: set[float] = set()
    out = []
    for R in radii:
        out.append(R not in seen)
        seen.add(R)
    return out


def _r_label(R: float, d: float) -> str:
    return f"R = {R / (d / 2):.3g} r_p ({R:.4g} m)"


def _panel_tag(ax: Axes, tag: str) -> None:
    ax.set_title(tag, loc="left", fontweight="bold")


def _fmt(v: float, e: float) -> str:
    return f"{v:.3g} ± {e:.2g}"


def _quality(f: an.Fit) -> str:
    """A fit's quality for its legend label: χ²/dof with its dof, the factor √(χ²/dof) of the
    quoted errors where it exceeds 1, and a model the data reject (p < 0.001)."""
    if f.dof <= 0 or not np.isfinite(f.chi2):
        return "dof 0, no χ² test"
    def num(x: float) -> str:
        return f"{x:.3g}" if abs(x) < 1000 else f"{x:.0f}"

    q = f"χ²/dof = {num(f.chi2_dof)} (dof {f.dof})"
    if f.error_scale > 1.0:
        q += f", errors × {num(f.error_scale)}"
    if f.model_rejected:
        q += ", model rejected (p < 0.001)"
    return q


def fig2(runs: RunsLike, path: str | Path) -> Path:
    """Paper Fig. 2: (a) v(r) per R with standard errors; (b) the collapse v/v(0) against r/R with
    the fitted (1 − (r/R)²)^(1/ν_v) and the paper's √(1 − (r/R)²) (Eq. 1); inset, as the paper's:
    v(0) against R with √(2gR) dashed, its ±10 % band and the fitted c √(2gR)."""
    a = as_analysis(runs)
    fig, (ax1, ax2) = _new(2)
    radii = [p.R for p in a.v_profiles]
    cols = _colors(radii)
    vc = a.v_collapse
    for prof, c, first in zip(a.v_profiles, cols, _first_at_radius(radii)):
        R, df = prof.R, prof.table
        ok = np.isfinite(df["v"].to_numpy())
        r = df["r_mean"].to_numpy()[ok] if "r_mean" in df.columns else df["r_mid"].to_numpy()[ok]
        ax1.errorbar(r, df["v"].to_numpy()[ok], yerr=np.nan_to_num(df["v_se"].to_numpy()[ok]),
                     fmt="o", ms=4, capsize=2, color=c, label=_r_label(R, a.d) if first else None)
    if vc is not None:
        per_r = vc.tables["per_R"]
        for (R, v0), c in zip(zip(per_r["R"], per_r["v0"]), cols):
            rr = np.linspace(0.0, R, 200)
            ax1.plot(rr, v0 * an.profile_shape(vc["nu"], x=rr / R), "-", lw=1, color=c, alpha=0.7)
    ax1.set_xlabel("r (m)")
    ax1.set_ylabel("v(r) = −v_z (m/s)")
    ax1.set_xlim(left=0.0)
    ax1.set_ylim(bottom=0.0)
    ax1.legend(fontsize=8, loc="lower left")
    _panel_tag(ax1, "(a)")

    x = np.linspace(0.0, 1.0, 400)
    if vc is not None:
        col = vc.tables["collapsed"]
        for j, c in enumerate(cols):
            sub = col.filter(col["profile"] == j)
            used = sub["used"].to_numpy()
            xs, ys, es = (sub[k].to_numpy() for k in ("r_over_R", "v_over_v0", "err"))
            ax2.errorbar(xs[used], ys[used], yerr=es[used], fmt="o", ms=4, capsize=2, color=c)
            ok = ~used & np.isfinite(ys)
            if ok.any():
                ax2.errorbar(xs[ok], ys[ok], yerr=np.nan_to_num(es[ok]), fmt="o", ms=4, capsize=2,
                             mfc="none", color=c)
        ax2.plot(x, an.profile_shape(vc["nu"], x=x), "k-",
                 label=f"(1 − (r/R)²)^(1/ν), ν = {_fmt(vc['nu'], vc.err('nu'))}\n{_quality(vc)}")
    else:
        ax2.text(0.5, 0.5, "collapse fit skipped:\n" + a.skipped.get("v_collapse", ""),
                 transform=ax2.transAxes, ha="center", fontsize=8, wrap=True)
    ax2.plot(x, an.profile_shape(NU_V_PAPER, x=x), "--", color="0.5", label="paper: √(1 − (r/R)²)")
    ax2.set_xlabel("r / R")
    ax2.set_ylabel("v(r) / v(0)")
    ax2.set_xlim(0.0, 1.02)
    ax2.set_ylim(0.0, 1.25)
    ax2.legend(fontsize=8, loc="upper right")
    _panel_tag(ax2, "(b)")

    if a.v0_scaling is not None:
        # As the paper's inset: v(0) against R, with √(2gR) dashed.
        t = a.v0_scaling.tables["per_R"]
        ins = ax2.inset_axes((0.1, 0.1, 0.38, 0.36))
        R_pts = t["R"].to_numpy()
        rr = np.linspace(0.85 * R_pts.min(), 1.15 * R_pts.max(), 100)
        free_fall = np.sqrt(2.0 * a.g * rr)
        ins.fill_between(rr, 0.9 * free_fall, 1.1 * free_fall, color="0.85", label="±10 %")
        ins.plot(rr, free_fall, "k--", lw=1, label="v(0) = √(2gR)")
        cfit = a.v0_scaling
        ins.plot(rr, cfit["c"] * free_fall, "-", color="tab:red", lw=1,
                 label=f"c √(2gR), c = {_fmt(cfit['c'], cfit.err('c'))}\n{_quality(cfit)}")
        ins.errorbar(R_pts, t["v0"].to_numpy(), yerr=t["v0_se"].to_numpy(), fmt="o", ms=3, color="k")
        ins.set_xlim(rr[0], rr[-1])
        # The data in the upper half, the legend below it.
        lo_y, hi_y = 0.9 * free_fall.min(), 1.1 * free_fall.max()
        ins.set_ylim(lo_y - 1.1 * (hi_y - lo_y), hi_y)
        ins.set_xlabel("R (m)", fontsize=7)
        ins.set_ylabel("v(0) (m/s)", fontsize=7)
        ins.tick_params(labelsize=6)
        ins.legend(fontsize=6, loc="lower right")
    return _save(fig, path)


def fig3(runs: RunsLike, path: str | Path) -> Path:
    """Paper Fig. 3: (a) φ(r) per R; (b) the collapse φ/φ(0) against r/R with the fitted
    (1 − (r/R)²)^(1/ν_φ) and the paper's ν_φ = 4 (Eq. 2); inset: φ(0)(R) with the fit
    φ∞ (1 − α e^(−R/β)) when it could be done."""
    a = as_analysis(runs)
    fig, (ax1, ax2) = _new(2)
    radii = [p.R for p in a.phi_profiles]
    cols = _colors(radii)
    pc = a.phi_collapse
    for prof, c, first in zip(a.phi_profiles, cols, _first_at_radius(radii)):
        R, df = prof.R, prof.table
        ok = np.isfinite(df["phi"].to_numpy())
        ax1.errorbar(df["r_mid"].to_numpy()[ok], df["phi"].to_numpy()[ok],
                     yerr=np.nan_to_num(df["phi_se"].to_numpy()[ok]), fmt="s", ms=4, capsize=2,
                     color=c, label=_r_label(R, a.d) if first else None)
    ax1.set_xlabel("r (m)")
    ax1.set_ylabel("φ(r)")
    ax1.set_xlim(left=0.0)
    ax1.set_ylim(bottom=0.0)
    ax1.legend(fontsize=8, loc="lower left")
    _panel_tag(ax1, "(a)")

    x = np.linspace(0.0, 1.0, 400)
    if pc is not None:
        col = pc.tables["collapsed"]
        for j, c in enumerate(cols):
            sub = col.filter(col["profile"] == j)
            used = sub["used"].to_numpy()
            xs, ys, es = (sub[k].to_numpy() for k in ("r_over_R", "phi_over_phi0", "err"))
            ax2.errorbar(xs[used], ys[used], yerr=es[used], fmt="s", ms=4, capsize=2, color=c)
            ok = ~used & np.isfinite(ys)
            if ok.any():
                ax2.errorbar(xs[ok], ys[ok], yerr=np.nan_to_num(es[ok]), fmt="s", ms=4, capsize=2,
                             mfc="none", color=c)
        ax2.plot(x, an.profile_shape(pc["nu"], x=x), "k-",
                 label=f"(1 − (r/R)²)^(1/ν), ν = {_fmt(pc['nu'], pc.err('nu'))}\n{_quality(pc)}")
    else:
        ax2.text(0.5, 0.5, "collapse fit skipped:\n" + a.skipped.get("phi_collapse", ""),
                 transform=ax2.transAxes, ha="center", fontsize=8, wrap=True)
    ax2.plot(x, an.profile_shape(NU_PHI_PAPER, x=x), "--", color="0.5", label="paper: (1 − (r/R)²)^(1/4)")
    ax2.set_xlabel("r / R")
    ax2.set_ylabel("φ(r) / φ(0)")
    ax2.set_xlim(0.0, 1.02)
    ax2.set_ylim(0.0, 1.35)
    ax2.legend(fontsize=8, loc="upper right")
    _panel_tag(ax2, "(b)")

    if pc is not None:
        t = pc.tables["per_R"]
        ins = ax2.inset_axes((0.1, 0.1, 0.38, 0.36))
        R_all = t["R"].to_numpy()
        ins.errorbar(R_all, t["phi0"].to_numpy(), yerr=t["phi0_se"].to_numpy(), fmt="s", ms=3, color="k")
        pf = a.phi0_fit
        if pf is not None:
            rr = np.linspace(0.8 * R_all.min(), 1.2 * R_all.max(), 200)
            ins.plot(rr, an.phi0_model(rr, pf["phi_inf"], pf["alpha"], pf["beta"]), "-", color="tab:red",
                     lw=1, label=f"φ∞ = {_fmt(pf['phi_inf'], pf.err('phi_inf'))}\n{_quality(pf)}")
            ins.legend(fontsize=6, loc="lower right")
        else:
            ins.set_title("φ(0)(R) fit skipped", fontsize=6)
        ins.set_xlabel("R (m)", fontsize=7)
        ins.set_ylabel("φ(0)", fontsize=7)
        ins.tick_params(labelsize=6)
    return _save(fig, path)


def fig_w(runs: RunsLike, path: str | Path) -> Path:
    """W(R): (a) the counted flow rate (and ρ ∫ φ v 2πr dr from the profiles) on log–log axes with
    the fits of Eq. 3 in 3D form, W = C ρ √g φ∞ (1 − α e^(−R/β)) R^(5/2), and of Beverloo's law,
    W = C ρ φ_b √g (2R − k d)^(5/2); (b) W / (ρ √g φ(0) R^(5/2)) against R, constant (= C) when
    W ∝ R^(5/2) once the φ(0)(R) factor is taken out."""
    a = as_analysis(runs)
    fig, (ax1, ax2) = _new(2)
    sw = a.sweep
    R = sw["R"].to_numpy()
    W, W_se = sw["W"].to_numpy(), sw["W_se"].to_numpy()
    ax1.errorbar(R, W, yerr=W_se, fmt="o", color="k", capsize=2, label="W, counted crossings")
    wp = sw["W_prof"].to_numpy()
    if np.isfinite(wp).any():
        ax1.errorbar(R, wp, yerr=np.nan_to_num(sw["W_prof_se"].to_numpy()), fmt="o", mfc="none",
                     color="0.4", capsize=2, label="ρ ∫ φ v 2πr dr (profiles)")
    rr = np.geomspace(0.8 * R.min(), 1.25 * R.max(), 200)
    if a.w_eq3 is not None and a.phi0_fit is not None:
        pf, f = a.phi0_fit, a.w_eq3
        ax1.plot(rr, an.w_eq3_model(rr, f["C"], a.rho, a.g, an.phi0_model(rr, pf["phi_inf"], pf["alpha"], pf["beta"])),
                 "-", color="tab:red", label=f"Eq. 3 (3D): C = {_fmt(f['C'], f.err('C'))}\n{_quality(f)}")
    elif a.w_eq3_measured_phi0 is not None:
        f = a.w_eq3_measured_phi0
        phi0 = a.phi_collapse.tables["per_R"]["phi0"].to_numpy() if a.phi_collapse is not None else None
        if phi0 is not None:
            ax1.plot(R, an.w_eq3_model(R, f["C"], a.rho, a.g, phi0), "x", ms=9, color="tab:red",
                     label=f"Eq. 3 with measured φ(0): C = {_fmt(f['C'], f.err('C'))}\n{_quality(f)}")
    if a.beverloo is not None:
        b = a.beverloo
        ok = 2 * rr > b["k"] * a.d
        ax1.plot(rr[ok], an.beverloo_model(rr[ok], b["C"], b["k"], a.rho, a.phi_b, a.g, a.d), "--",
                 color="tab:blue",
                 label=f"Beverloo (φ_b = {a.phi_b:g}): C = {_fmt(b['C'], b.err('C'))}, k = {_fmt(b['k'], b.err('k'))}"
                 f"\n{_quality(b)}")
    ax1.set_xscale("log")
    ax1.set_yscale("log")
    ax1.set_xlim(rr[0], rr[-1])
    finite = W[np.isfinite(W) & (W > 0)]
    if finite.size:
        ax1.set_ylim(0.5 * finite.min(), 2.0 * finite.max())
    for axis, (lo, hi) in ((ax1.xaxis, ax1.get_xlim()), (ax1.yaxis, ax1.get_ylim())):
        axis.set_major_formatter(FormatStrFormatter("%g"))
        # Label the minor ticks only where the axis spans less than about a decade.
        axis.set_minor_formatter(FormatStrFormatter("%g") if hi / lo < 12 else NullFormatter())
    ax1.tick_params(which="minor", labelsize=7)
    ax1.set_xlabel("R (m)")
    ax1.set_ylabel("W (kg/s)")
    ax1.legend(fontsize=7, loc="upper left")
    _panel_tag(ax1, "(a)")
    ax1.text(0.98, 0.02, "skipped: " + ", ".join(sorted(an.FIT_NAMES.get(k, k) for k in a.skipped)) if a.skipped else "",
             transform=ax1.transAxes, ha="right", va="bottom", fontsize=6, color="0.4")

    fm = a.w_eq3_measured_phi0
    if fm is not None:
        t = fm.tables["per_R"]
        ax2.errorbar(t["R"].to_numpy(), t["reduced"].to_numpy(), yerr=t["reduced_se"].to_numpy(), fmt="o",
                     color="k", capsize=2, label="measured φ(0)")
        ax2.axhline(fm["C"], color="tab:red", lw=1, label=f"C = {_fmt(fm['C'], fm.err('C'))}\n{_quality(fm)}")
    if a.eq3_constant_from_profiles is not None:
        cp, ce = a.eq3_constant_from_profiles.value, a.eq3_constant_from_profiles.se
        ax2.axhspan(cp - ce, cp + ce, color="tab:green", alpha=0.25,
                    label=f"π√2 c / (1 + 1/ν_v + 1/ν_φ) = {_fmt(cp, ce)}")
    ax2.axhline(an.eq3_constant(NU_V_PAPER, NU_PHI_PAPER), color="0.5", ls="--", lw=1,
                label=f"paper shapes (ν_v = 2, ν_φ = 4, c = 1): {an.eq3_constant(2.0, 4.0):.3f}")
    ax2.set_xlabel("R (m)")
    ax2.set_ylabel("W / (ρ √g φ(0) R^(5/2))")
    ax2.legend(fontsize=7, loc="best")
    _panel_tag(ax2, "(b)")
    return _save(fig, path)
