"""How the outlet profiles and the flow rate scale with the outlet radius R: v(0) against
√(2gR) (paper Eq. 1), φ(0)(R) (Eq. 2), W(R) in the 3D form of Eq. 3, and Beverloo's law."""

from __future__ import annotations

import math

import numpy as np
import polars as pl

from siloflow._typing import Array
from siloflow.analysis.fitting import _fit, _make_fit
from siloflow.analysis.frames import ArrayLike, _arr, _same_len
from siloflow.analysis.results import Fit, error_scale

__all__ = [
    "PHI_BULK",
    "beverloo_model",
    "eq3_constant",
    "fit_beverloo",
    "fit_phi0",
    "fit_power_law",
    "fit_v0_power",
    "fit_w_over_phi0_power",
    "fit_w_eq3",
    "fit_w_eq3_measured_phi0",
    "phi0_model",
    "v0_vs_sqrt2gR",
    "w_eq3_model",
]

#: Bulk volume fraction of the random close packing quoted by the paper (φ_bulk = 0.64); the
#: default φ_b of Beverloo's law.
PHI_BULK = 0.64


def v0_vs_sqrt2gR(R: ArrayLike, v0: ArrayLike, v0_se: ArrayLike, g: float) -> Fit:
    """v(0) against the free-fall scale √(2gR) (paper Eq. 1, inset of Fig. 2b).

    Fits v(0) = c √(2gR) (weighted, one parameter c; paper: v(0) within 10 % of √(2gR), c ≈ 1).
    Table ``per_R``: R, v0, v0_se, sqrt_2gR, ratio = v0/√(2gR), ratio_se, within_10pct.
    """
    R_, v, s = _arr(R, "R"), np.abs(_arr(v0, "v0")), _arr(v0_se, "v0_se")
    _same_len(R=R_, v0=v, v0_se=s)
    if g <= 0:
        raise ValueError(f"g must be > 0, got {g}")
    scale = np.sqrt(2.0 * g * R_)
    text = "v(0) = c sqrt(2 g R)"
    popt, pcov, chi2 = _fit("v(0) vs sqrt(2gR)", text, lambda i, c: c * scale[i], v, s, ["c"], [1.0], points="radii")
    ratio = v / scale
    table = pl.DataFrame(
        {
            "R": R_,
            "v0": v,
            "v0_se": s,
            "sqrt_2gR": scale,
            "ratio": ratio,
            "ratio_se": s / scale,
            "within_10pct": np.abs(ratio - 1.0) <= 0.10,
        }
    )
    return _make_fit(text, ["c"], popt, pcov, chi2, v.size, tables={"per_R": table})


def fit_power_law(what: str, R: ArrayLike, y: ArrayLike, y_se: ArrayLike, quantity: str) -> Fit:
    """Fit y = A (R/R_ref)^m for the amplitude A and the free exponent m (weighted).

    R_ref is the weighted geometric mean of R (weights 1/(σ_y/y)²), which makes A and m nearly
    uncorrelated; it is kept in ``extra["R_ref"]`` (m). The start is the weighted straight line
    of ln y against ln R. Needs at least 2 distinct radii (the exponent is undetermined at one).
    """
    R_, v, s = _arr(R, "R"), _arr(y, quantity), _arr(y_se, f"{quantity}_se")
    _same_len(R=R_, **{quantity: v, f"{quantity}_se": s})
    if np.any(R_ <= 0) or np.any(v <= 0):
        raise ValueError(f"{what}: R and {quantity} must be > 0 for a power law")
    if np.unique(R_).size < 2:
        raise ValueError(f"{what}: the exponent needs at least 2 distinct radii, got {np.unique(R_).size}")
    if np.any(~np.isfinite(s)) or np.any(s <= 0):
        raise ValueError(f"{what}: standard errors must be finite and > 0")
    w = (v / s) ** 2  # weights of ln y
    ref = float(np.exp(np.sum(w * np.log(R_)) / np.sum(w)))
    x = np.log(R_ / ref)
    X = np.stack([np.ones_like(x), x], axis=1) * np.sqrt(w)[:, None]
    coef, *_ = np.linalg.lstsq(X, np.log(v) * np.sqrt(w), rcond=None)
    text = f"{quantity} = A (R/R_ref)^m"
    xr = R_ / ref
    start = [float(np.exp(coef[0])), float(coef[1])]
    popt, pcov, chi2 = _fit(what, text, lambda i, A, m: A * xr[i] ** m, v, s, ["A", "m"], start, points="radii")
    return _make_fit(text, ["A", "m"], popt, pcov, chi2, v.size, extra={"R_ref": ref})


def fit_v0_power(R: ArrayLike, v0: ArrayLike, v0_se: ArrayLike) -> Fit:
    """v(0) = A (R/R_ref)^m with a free exponent: Eq. 1 of the paper says m = 1/2."""
    return fit_power_law("v(0) power law", R, np.abs(_arr(v0, "v0")), v0_se, "v0")


def fit_w_over_phi0_power(
    R: ArrayLike, W: ArrayLike, W_se: ArrayLike, phi0: ArrayLike, phi0_se: ArrayLike
) -> Fit:
    """W/φ(0) = A (R/R_ref)^m with a free exponent: Eq. 3 (3D) says m = 5/2 once φ(0)(R) is
    factored out. σ of each point: (W/φ0) √((σ_W/W)² + (σ_φ0/φ0)²), as in
    :func:`fit_w_eq3_measured_phi0`."""
    R_, w, s = _arr(R, "R"), _arr(W, "W"), _arr(W_se, "W_se")
    p0, ps = _arr(phi0, "phi0"), _arr(phi0_se, "phi0_se")
    _same_len(R=R_, W=w, W_se=s, phi0=p0, phi0_se=ps)
    if np.any(p0 <= 0):
        raise ValueError("W/phi(0) power law: phi(0) must be > 0")
    y = w / p0
    return fit_power_law("W/phi(0) power law", R_, y, y * np.sqrt((s / w) ** 2 + (ps / p0) ** 2), "W_over_phi0")


def phi0_model(R: ArrayLike | float, phi_inf: float, alpha: float, beta: float) -> Array:
    """φ(0)(R) = φ∞ (1 − α e^(−R/β)) (prefactor of paper Eq. 2)."""
    return phi_inf * (1.0 - alpha * np.exp(-np.asarray(R, dtype=float) / beta))


def fit_phi0(R: ArrayLike, phi0: ArrayLike, phi0_se: ArrayLike) -> Fit:
    """Fit φ(0)(R) = φ∞ (1 − α e^(−R/β)) (paper Eq. 2) for φ∞, α, β (β in metres).

    Needs at least 3 distinct radii (several runs at one radius do not determine the shape). The
    start is found by variable projection: for β on a logarithmic grid
    the model is linear in (φ∞, φ∞ α), which is solved exactly; the best β starts the full fit.
    """
    R_, y, s = _arr(R, "R"), _arr(phi0, "phi0"), _arr(phi0_se, "phi0_se")
    _same_len(R=R_, phi0=y, phi0_se=s)
    text = "phi(0) = phi_inf (1 - alpha exp(-R/beta))"
    if np.unique(R_).size < 3:
        n_R = np.unique(R_).size
        raise ValueError(f"phi(0)(R) fit: fitting 3 parameters (phi_inf, alpha, beta) needs at least 3 distinct radii, got {n_R}")
    if np.any(~np.isfinite(s)) or np.any(s <= 0):
        raise ValueError("phi(0)(R) fit: standard errors must be finite and > 0")
    w = 1.0 / s**2
    best = (math.inf, float(np.max(y)), 0.0, float(np.median(R_)))
    span = max(float(np.max(R_)), 1e-12)
    for beta in np.geomspace(span / 200.0, span * 50.0, 400):
        e = np.exp(-R_ / beta)
        X = np.stack([np.ones_like(e), e], axis=1) * np.sqrt(w)[:, None]
        coef, *_ = np.linalg.lstsq(X, y * np.sqrt(w), rcond=None)
        chi2 = float(np.sum(w * (y - coef[0] - coef[1] * e) ** 2))
        if chi2 < best[0] and coef[0] > 0:
            best = (chi2, float(coef[0]), float(-coef[1] / coef[0]), float(beta))
    _, a, al, b = best
    popt, pcov, chi2 = _fit(
        "phi(0)(R) fit",
        text,
        lambda i, pi, al_, be: phi0_model(R_, pi, al_, be)[i],
        y,
        s,
        ["phi_inf", "alpha", "beta"],
        [a, al, b],
        bounds=([0.0, -np.inf, 1e-9 * span], [np.inf, np.inf, np.inf]),
        points="radii",
    )
    return _make_fit(text, ["phi_inf", "alpha", "beta"], popt, pcov, chi2, y.size)


def eq3_constant(nu_v: float, nu_phi: float, c: float = 1.0) -> float:
    """The constant of the 3D Eq. 3 predicted by the profile shapes.

    With v(r) = c √(2gR) (1 − x²)^(1/ν_v) and φ(r) = φ(0) (1 − x²)^(1/ν_φ), x = r/R,
    W = ρ ∫₀^R φ v 2πr dr = ρ φ(0) c √(2gR) π R² / (1 + 1/ν_v + 1/ν_φ), i.e.

        C = π √2 c / (1 + 1/ν_v + 1/ν_φ)    (= 2.539 for the paper's ν_v = 2, ν_φ = 4, c = 1).
    """
    return math.pi * math.sqrt(2.0) * c / (1.0 + 1.0 / nu_v + 1.0 / nu_phi)


def w_eq3_model(R: ArrayLike | float, C: float, rho: float, g: float, phi0: ArrayLike | float) -> Array:
    """W = C ρ √g φ(0) R^(5/2) (3D form of paper Eq. 3; φ(0) = φ∞ (1 − α e^(−R/β)))."""
    R_ = np.asarray(R, dtype=float)
    return C * rho * math.sqrt(g) * np.asarray(phi0, dtype=float) * R_**2.5


def _w_inputs(R: ArrayLike, W: ArrayLike, W_se: ArrayLike, rho: float, g: float) -> tuple[Array, Array, Array]:
    R_, w, s = _arr(R, "R"), _arr(W, "W"), _arr(W_se, "W_se")
    _same_len(R=R_, W=w, W_se=s)
    if rho <= 0 or g <= 0:
        raise ValueError(f"rho and g must be > 0, got rho = {rho}, g = {g}")
    return R_, w, s


def fit_w_eq3(
    R: ArrayLike,
    W: ArrayLike,
    W_se: ArrayLike,
    rho: float,
    g: float,
    phi_inf: float,
    alpha: float,
    beta: float,
    *,
    phi0_cov: Array | None = None,
) -> Fit:
    """Fit the 3D form of paper Eq. 3, W = C ρ √g φ∞ (1 − α e^(−R/β)) R^(5/2), for C.

    The paper's Eq. 3 is the 2D law W = C″ √g φ∞ [1 − α e^(−R/β)] R^(3/2); in 3D the integral of
    φ v over the circular outlet gives R^(5/2) (paper, Discussion). ρ is written out so that C is
    dimensionless with W in kg/s; no π is taken out of C (compare :func:`eq3_constant`).
    φ∞, α, β come from :func:`fit_phi0` and are held fixed. ``errors["C"]`` is the statistical
    error from W_se (quoted: scaled by √(χ²/dof) where it exceeds 1, see :class:`Fit`); with
    ``phi0_cov`` (the 3×3 covariance of φ∞, α, β; pass the φ(0)(R) fit's quoted ``Fit.cov``)
    ``extra`` also holds ``C_err_phi0`` (the error propagated from φ∞, α, β) and ``C_err_total``
    (the quoted ``errors["C"]`` and C_err_phi0 in quadrature).
    """
    R_, w, s = _w_inputs(R, W, W_se, rho, g)
    text = "W = C rho sqrt(g) phi_inf (1 - alpha exp(-R/beta)) R^(5/2)"

    def solve(pi: float, al: float, be: float) -> tuple[Array, Array, float]:
        base = w_eq3_model(R_, 1.0, rho, g, phi0_model(R_, pi, al, be))
        c0 = float(np.sum(w * base / s**2) / np.sum(base**2 / s**2))
        return _fit("W Eq. 3 fit", text, lambda i, C: C * base[i], w, s, ["C"], [c0], points="radii")

    popt, pcov, chi2 = solve(phi_inf, alpha, beta)
    extra: dict[str, float] = {}
    if phi0_cov is not None:
        cov = np.asarray(phi0_cov, dtype=float)
        theta = np.array([phi_inf, alpha, beta])
        jac = np.zeros(3)
        for k in range(3):
            h = 1e-6 * max(abs(theta[k]), 1e-6)
            tp, tm = theta.copy(), theta.copy()
            tp[k] += h
            tm[k] -= h
            jac[k] = (solve(*tp)[0][0] - solve(*tm)[0][0]) / (2 * h)
        var = float(jac @ cov @ jac)
        extra["C_err_phi0"] = math.sqrt(var) if var >= 0 else math.nan
        # The statistical part as quoted (scaled by this fit's √max(1, χ²/dof)); phi0_cov is the
        # quoted covariance of the φ(0)(R) fit (Fit.cov), which carries that fit's scale.
        c_err = math.sqrt(pcov[0, 0]) * error_scale(chi2, w.size - 1)
        extra["C_err_total"] = math.hypot(c_err, extra["C_err_phi0"])
    extra.update(phi_inf=phi_inf, alpha=alpha, beta=beta)
    return _make_fit(text, ["C"], popt, pcov, chi2, w.size, extra=extra)


def fit_w_eq3_measured_phi0(
    R: ArrayLike,
    W: ArrayLike,
    W_se: ArrayLike,
    rho: float,
    g: float,
    phi0: ArrayLike,
    phi0_se: ArrayLike,
) -> Fit:
    """Fit W = C ρ √g φ(0)_R R^(5/2) with the measured φ(0) of each radius instead of the
    φ∞ (1 − α e^(−R/β)) fit (usable with fewer than 3 radii).

    The error of φ(0) enters each point's σ: σ_W,eff² = W_se² + (W φ0_se/φ0)².
    """
    R_, w, s = _w_inputs(R, W, W_se, rho, g)
    p0, ps = _arr(phi0, "phi0"), _arr(phi0_se, "phi0_se")
    _same_len(R=R_, phi0=p0, phi0_se=ps)
    text = "W = C rho sqrt(g) phi(0)_R R^(5/2)"
    base = w_eq3_model(R_, 1.0, rho, g, p0)
    sig = np.sqrt(s**2 + (w * ps / p0) ** 2)
    c0 = float(np.sum(w * base / sig**2) / np.sum(base**2 / sig**2)) if base.size else 1.0
    popt, pcov, chi2 = _fit("W Eq. 3 fit (measured phi(0))", text, lambda i, C: C * base[i], w, sig, ["C"], [c0], points="radii")
    table = pl.DataFrame({"R": R_, "W": w, "W_se": s, "reduced": w / base, "reduced_se": sig / base})
    return _make_fit(text, ["C"], popt, pcov, chi2, w.size, tables={"per_R": table})


def beverloo_model(R: ArrayLike | float, C: float, k: float, rho: float, phi_b: float, g: float, d: float) -> Array:
    """Beverloo's law W = C ρ φ_b √g (2R − k d)^(5/2) (paper ref. 1; 0 where 2R ≤ k d)."""
    D = np.clip(2.0 * np.asarray(R, dtype=float) - k * d, 0.0, None)
    return C * rho * phi_b * math.sqrt(g) * D**2.5


def fit_beverloo(
    R: ArrayLike,
    W: ArrayLike,
    W_se: ArrayLike,
    rho: float,
    phi_b: float,
    g: float,
    d: float,
) -> Fit:
    """Fit Beverloo's law W = C ρ φ_b √g (2R − k d)^(5/2) for C and k (d the particle diameter;
    φ_b the bulk volume fraction, the paper's φ_bulk = 0.64 by default in :func:`analyze`).

    Needs at least 2 distinct radii; k is bounded so that 2R − k d > 0 at every R. The start is a grid over
    k with C solved linearly at each k.
    """
    R_, w, s = _w_inputs(R, W, W_se, rho, g)
    if d <= 0 or phi_b <= 0:
        raise ValueError(f"d and phi_b must be > 0, got d = {d}, phi_b = {phi_b}")
    text = "W = C rho phi_b sqrt(g) (2R - k d)^(5/2)"
    if np.unique(R_).size < 2:
        raise ValueError(f"Beverloo fit: fitting 2 parameters (C, k) needs at least 2 distinct radii, got {np.unique(R_).size}")
    k_max = float(np.min(2.0 * R_) / d) * (1.0 - 1e-6)
    best = (math.inf, 1.0, 0.0)
    for k in np.linspace(min(-5.0, k_max - 10.0), k_max * (1 - 1e-3), 600):
        base = beverloo_model(R_, 1.0, k, rho, phi_b, g, d)
        if np.any(base <= 0):
            continue
        c = float(np.sum(w * base / s**2) / np.sum(base**2 / s**2))
        chi2 = float(np.sum(((w - c * base) / s) ** 2))
        if chi2 < best[0]:
            best = (chi2, c, float(k))
    popt, pcov, chi2 = _fit(
        "Beverloo fit",
        text,
        lambda i, C, k: beverloo_model(R_, C, k, rho, phi_b, g, d)[i],
        w,
        s,
        ["C", "k"],
        [best[1], best[2]],
        bounds=([0.0, -np.inf], [np.inf, k_max]),
        points="radii",
    )
    return _make_fit(text, ["C", "k"], popt, pcov, chi2, w.size, extra={"phi_b": phi_b, "d": d})
