"""The error expansion of an isolated head-on contact of the engine's linear spring–dashpot: the
phase-dependent error terms, their second-order bounds, and the error orders of a single-contact
study table against the ones the expansion predicts."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import polars as pl

from siloflow._typing import Array

__all__ = ["ContactErrorBounds", "contact_error_bounds", "contact_error_terms", "error_orders"]


@dataclass(frozen=True)
class ContactErrorBounds:
    """Second-order error bounds of an isolated head-on contact (:func:`contact_error_bounds`):
    ``e`` bounds |Δe|, ``t_c`` the relative duration error |Δt_c|/t_c, and ``t_c_mean`` is the
    relative duration error's mean over uniformly spread phases (signed)."""

    e: float
    t_c: float
    t_c_mean: float


def _damping_ratio(e: float) -> float:
    """ζ = −ln e/√(π² + ln² e) of the linear spring–dashpot (0 for e = 1)."""
    ln_e = -math.log(e) if e < 1.0 else 0.0
    return ln_e / math.sqrt(math.pi**2 + ln_e * ln_e)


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


def contact_error_terms(zeta: float, f: Any, g: Any) -> tuple[Array, Array, Array]:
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


def contact_error_bounds(restitution: float, omega0_dt: float) -> ContactErrorBounds:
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
    return ContactErrorBounds(
        e=e * math.expm1(ln_bound),
        t_c=max(abs(shift - c), abs(shift + c / 4.0)) * (1.0 + w),
        t_c_mean=shift - c / 6.0,
    )


def _slope(x: Array, y: Array) -> tuple[float, float]:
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
