"""The profile shape (1 − (r/R)²)^(1/ν) of paper Eqs. 1 and 2, the fit of one profile to it,
and the self-similar collapses of v(r) and φ(r) over several outlet radii (Figs. 2b and 3b)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Union

import numpy as np
import polars as pl

from siloflow._typing import Array
from siloflow.analysis.fitting import _errors, _fit, _make_fit
from siloflow.analysis.frames import Table, _frame, _require
from siloflow.analysis.results import Fit, Profile

__all__ = ["ProfilesLike", "collapse_packing", "collapse_velocity", "fit_profile", "profile_shape"]

#: The profiles of a collapse: :class:`Profile` values or (R, table) pairs.
ProfilesLike = Sequence[Union[Profile, "tuple[float, Table]"]]


def profile_shape(
    nu: float,
    x: Array | None = None,
    x_lo: Array | None = None,
    x_hi: Array | None = None,
) -> Array:
    """Scaling function f(x) = (1 − x²)^(1/ν), x = r/R (paper Eqs. 1 and 2; f = 0 for x ≥ 1).

    With ``x`` the function is evaluated at the points. With ``x_lo``/``x_hi`` it is the
    area-weighted average over the annuli x ∈ [x_lo, x_hi] (what a bin samples when its samples
    are uniform in area, as the prism columns are):

        ⟨f⟩ = [(1 − x_lo²)^(a+1) − (1 − x_hi²)^(a+1)] / ((a + 1)(x_hi² − x_lo²)),   a = 1/ν.
    """
    a = 1.0 / nu
    if x is not None:
        return np.clip(1.0 - np.asarray(x, dtype=float) ** 2, 0.0, None) ** a
    if x_lo is None or x_hi is None:
        raise ValueError("profile_shape needs x, or x_lo and x_hi")
    lo = np.clip(np.asarray(x_lo, dtype=float), 0.0, 1.0)
    hi = np.clip(np.asarray(x_hi, dtype=float), 0.0, 1.0)
    u_lo, u_hi = 1.0 - lo**2, 1.0 - hi**2
    den = (a + 1.0) * (u_lo - u_hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        avg = (u_lo ** (a + 1.0) - u_hi ** (a + 1.0)) / den
    pt = np.clip(1.0 - (0.5 * (lo + hi)) ** 2, 0.0, None) ** a
    shape: Array = np.where(u_lo - u_hi > 1e-12, avg, pt)
    return shape


@dataclass(frozen=True)
class _Prepared:
    R: float
    y: Array
    se: Array
    x: Array | None  # point positions r/R (mode "point")
    x_lo: Array | None  # bin edges r/R (mode "bin")
    x_hi: Array | None
    x_plot: Array  # r/R shown in the collapse
    used: Array  # which rows of the input enter the fit
    rows: pl.DataFrame  # the input rows, in order

    @property
    def positions(self) -> Array:
        """The fitted points' r/R (mode "point") or lower bin edges r/R (mode "bin")."""
        pos = self.x if self.x is not None else self.x_lo
        assert pos is not None
        return pos


def _prepare(
    R: float,
    df: pl.DataFrame,
    value: str,
    se: str,
    at: str,
    r_max_over_R: float,
    min_count: int,
    name: str,
    r_access: float | None = None,
) -> _Prepared:
    df = _frame(df, name)
    _require(df, [value, se], name)
    if R <= 0 or not math.isfinite(R):
        raise ValueError(f"{name}: outlet radius R must be > 0, got {R}")
    if at == "r_mean" and "r_mean" not in df.columns:
        at = "r_mid"
    if at == "bin":
        _require(df, ["r_lo", "r_hi"], name)
        pos = 0.5 * (df["r_lo"].to_numpy() + df["r_hi"].to_numpy())
    elif at in ("r_mid", "r_mean"):
        _require(df, [at], name)
        pos = df[at].to_numpy().astype(float)
    else:
        raise ValueError(f"{name}: at must be 'bin', 'r_mid' or 'r_mean', got {at!r}")
    y = df[value].to_numpy().astype(float)
    s = df[se].to_numpy().astype(float)
    used = np.isfinite(y) & np.isfinite(s) & (s > 0) & np.isfinite(pos) & (pos / R <= r_max_over_R)
    if min_count > 0 and "count" in df.columns:
        used &= df["count"].to_numpy() >= min_count
    x_plot = pos / R
    if at == "bin":
        lo = df["r_lo"].to_numpy().astype(float)
        hi = df["r_hi"].to_numpy().astype(float)
        if r_access is not None:
            # Samples exist only at r <= r_access: average over the accessible part of the bin; a
            # bin beyond it (samples just past r_access) is evaluated at its mean sample radius.
            hi = np.minimum(hi, r_access)
            beyond = hi <= lo
            if beyond.any():
                rm = df["r_mean"].to_numpy().astype(float) if "r_mean" in df.columns else 0.5 * (lo + hi)
                lo = np.where(beyond, rm, lo)
                hi = np.where(beyond, rm, hi)
        x_plot = 0.5 * (lo + hi) / R
        x_lo = lo[used] / R
        x_hi = hi[used] / R
        x = None
    else:
        x_lo = x_hi = None
        x = x_plot[used]
    return _Prepared(R, y[used], s[used], x, x_lo, x_hi, x_plot, used, df)


def _shape_of(p: _Prepared, nu: float) -> Array:
    if p.x is not None:
        return profile_shape(nu, x=p.x)
    return profile_shape(nu, x_lo=p.x_lo, x_hi=p.x_hi)


def fit_profile(
    R: float,
    profile: Table,
    value: str = "v",
    se: str | None = None,
    *,
    nu: float | None = None,
    nu0: float = 2.0,
    at: str = "bin",
    r_max_over_R: float = 1.0,
    min_count: int = 0,
    r_access: float | None = None,
) -> Fit:
    """Fit one radial profile to y(r) = A (1 − (r/R)²)^(1/ν) (paper Eqs. 1 and 2).

    ``value``/``se`` name the columns (``se`` defaults to ``value + "_se"``); ``nu`` fixes ν
    (then only A is fitted), otherwise ν is fitted from ``nu0``. ``at`` chooses how the model
    meets a bin: ``"bin"`` (area-weighted average over [r_lo, min(r_hi, r_access)], see
    :func:`profile_shape`), ``"r_mid"`` or ``"r_mean"`` (evaluated at that radius; ``"r_mean"``
    falls back to ``"r_mid"`` when absent). Bins with r/R above ``r_max_over_R``, a ``count``
    below ``min_count``, or no finite positive SE are left out.
    Parameters: A (the profile's value at r = 0, i.e. v(0) or φ(0)) and nu.
    """
    se = se or f"{value}_se"
    p = _prepare(R, _frame(profile, "profile"), value, se, at, r_max_over_R, min_count, "profile", r_access)
    what = f"profile fit at R = {R:g} m"
    a0 = float(p.y[np.argmin(p.positions)]) if p.y.size else 1.0
    if nu is not None:
        text = f"y = A (1 - (r/R)^2)^(1/{nu:g})"
        popt, pcov, chi2 = _fit(
            what, text, lambda i, A: A * _shape_of(p, nu)[i], p.y, p.se, ["A"], [a0], points="bins"
        )
        return _make_fit(text, ["A"], popt, pcov, chi2, p.y.size, extra={"nu_fixed": nu})
    text = "y = A (1 - (r/R)^2)^(1/nu)"
    popt, pcov, chi2 = _fit(
        what,
        text,
        lambda i, A, n_: A * _shape_of(p, n_)[i],
        p.y,
        p.se,
        ["A", "nu"],
        [a0, nu0],
        bounds=([0.0, 0.05], [np.inf, 1e3]),
        points="bins",
    )
    return _make_fit(text, ["A", "nu"], popt, pcov, chi2, p.y.size)


def _pair(p: Union[Profile, tuple[float, Table]]) -> tuple[float, Table]:
    if isinstance(p, Profile):
        return p.R, p.table
    R, table = p
    return R, table


def _collapse(
    profiles: ProfilesLike,
    value: str,
    se: str,
    nu0: float,
    at: str,
    r_max_over_R: float,
    min_count: int,
    label: str,
    r_p: float | None = None,
) -> Fit:
    if len(profiles) == 0:
        raise ValueError(f"{label} collapse: no profiles")
    preps = [
        _prepare(
            float(R),
            _frame(df, f"{label} profile"),
            value,
            se,
            at,
            r_max_over_R,
            min_count,
            f"{label} profile at R = {R}",
            None if r_p is None else float(R) - r_p,
        )
        for R, df in (_pair(p) for p in profiles)
    ]
    for p in preps:
        if p.y.size == 0:
            raise ValueError(f"{label} collapse: the profile at R = {p.R:g} m has no usable bins")
    m = len(preps)
    y = np.concatenate([p.y for p in preps])
    s = np.concatenate([p.se for p in preps])
    sizes = [p.y.size for p in preps]
    starts = np.cumsum([0] + sizes)

    def model(i: Array, *par: float) -> Array:
        nu = par[-1]
        out = np.concatenate([par[j] * _shape_of(p, nu) for j, p in enumerate(preps)])
        return out[i]

    a0 = []
    for p in preps:
        order = np.argsort(p.positions)
        a0.append(float(np.mean(p.y[order[: min(3, order.size)]])) or 1.0)
    text = f"{label}(r) = A_R (1 - (r/R)^2)^(1/nu), one nu shared by all R"
    names = [f"A{j}" for j in range(m)] + ["nu"]
    popt, pcov, chi2 = _fit(
        f"{label} collapse",
        text,
        model,
        y,
        s,
        names,
        a0 + [nu0],
        bounds=([0.0] * m + [0.05], [np.inf] * m + [1e3]),
        points="bins (over all radii)",
    )
    e = _errors(pcov)
    nu, nu_se = float(popt[-1]), float(e[-1])
    # Per-R table: amplitude from the joint fit and ν from each profile alone.
    pulls = (y - model(np.arange(y.size), *popt)) / s
    nu_i, nu_i_se, chi_i = [], [], []
    for j, p in enumerate(preps):
        try:
            sub = _fit(
                f"{label} profile at R = {p.R:g} m",
                f"{label}(r) = A (1 - (r/R)^2)^(1/nu)",
                lambda i, A, n_, p=p: A * _shape_of(p, n_)[i],
                p.y,
                p.se,
                ["A", "nu"],
                [popt[j], nu],
                bounds=([0.0, 0.05], [np.inf, 1e3]),
            )
            se_sub = _errors(sub[1])
            nu_i.append(float(sub[0][1]))
            nu_i_se.append(float(se_sub[1]))
        except ValueError:
            nu_i.append(math.nan)
            nu_i_se.append(math.nan)
        chi_i.append(float(np.sum(pulls[starts[j] : starts[j + 1]] ** 2)))
    z = f"{label}0"
    per_r = pl.DataFrame(
        {
            "R": [p.R for p in preps],
            z: popt[:m],
            f"{z}_se": e[:m],
            f"nu_{label}_R": nu_i,
            f"nu_{label}_R_se": nu_i_se,
            "bins_used": pl.Series(sizes, dtype=pl.UInt32),
            "chi2": chi_i,
        }
    )
    rows = []
    for j, p in enumerate(preps):
        yy = p.rows[value].to_numpy().astype(float)
        ss = p.rows[se].to_numpy().astype(float)
        rows.append(
            pl.DataFrame(
                {
                    "profile": pl.Series(np.full(yy.size, j), dtype=pl.UInt32),
                    "R": np.full(yy.size, p.R),
                    "r_over_R": p.x_plot,
                    f"{label}_over_{z}": yy / popt[j],
                    "err": ss / popt[j],
                    "used": p.used,
                }
            )
        )
    collapsed = pl.concat(rows)
    return Fit(
        model=text,
        params={"nu": nu},
        errors_unscaled={"nu": nu_se},
        chi2=chi2,
        dof=y.size - len(names),
        n=int(y.size),
        cov_unscaled=pcov,
        extra={"radii": float(m)},
        tables={"per_R": per_r, "collapsed": collapsed},
    )


def collapse_velocity(
    profiles: ProfilesLike,
    *,
    r_p: float | None = None,
    at: str = "bin",
    r_max_over_R: float = 1.0,
    min_count: int = 10,
    nu0: float = 2.0,
) -> Fit:
    """Collapse of v(r) (paper Eq. 1, Fig. 2b): v(r)/v(0) = (1 − (r/R)²)^(1/ν_v); paper ν_v = 2.

    ``profiles`` is a list of :class:`Profile` (or (R, table) pairs) with columns v, v_se, r_lo,
    r_hi (and r_mean, count), as from :func:`velocity_profile`. One joint weighted fit of all
    profiles with one amplitude v(0)_R per radius and one shared ν: v(0) per R is this fit's
    amplitude (it uses every bin, so it is better determined than the innermost bins alone). The model of a bin is the area-weighted
    average of the scaling function over the bin (``at="bin"``; exact when crossings are uniform
    in area within a bin, unbiased where evaluating at the bin centre or mean radius is not).
    A sphere's centre crosses only at r ≤ R − r_p: with the particle radius ``r_p`` each bin is
    averaged over its part below R − r_p, and a bin beyond it (spheres squeezing past the rim) is
    evaluated at its mean crossing radius. Bins with fewer than ``min_count`` crossings are left
    out.

    Returns a :class:`Fit` with params ``nu``; tables ``per_R`` (R, v0, v0_se from the joint fit,
    nu_v_R ± nu_v_R_se from each profile fitted alone, bins_used, chi2; one row per profile, in
    the order given) and ``collapsed`` (profile, the row of ``per_R`` it belongs to; R, r_over_R,
    v_over_v0, err = v_se/v(0), used). The errors on v/v(0) leave out the error of v(0),
    which is common to a whole profile. The errors in ``per_R`` (v0_se, nu_v_R_se) are unscaled,
    from the profiles' standard errors alone: they are the inputs of the v(0) = c √(2gR) fit, whose
    own χ² tests them; the quoted error of ν (``errors``) is scaled by the collapse's √(χ²/dof)
    (:class:`Fit`).
    """
    return _collapse(profiles, "v", "v_se", nu0, at, r_max_over_R, min_count, "v", r_p)


def collapse_packing(
    profiles: ProfilesLike,
    *,
    at: str = "bin",
    r_max_over_R: float = 1.0,
    min_count: int = 0,
    nu0: float = 4.0,
) -> Fit:
    """Collapse of φ(r) (paper Eq. 2, Fig. 3b): φ(r)/φ(0) = (1 − (r/R)²)^(1/ν_φ); paper ν_φ = 4.

    ``profiles`` is a list of :class:`Profile` (or (R, table) pairs) with columns phi, phi_se,
    r_lo, r_hi, as from :func:`packing_profile`. Same joint fit as :func:`collapse_velocity` (amplitudes φ(0)_R, one
    shared ν). The prism columns are uniform in area, so the model of a bin is the exact
    area-weighted average of the scaling function over the bin (``at="bin"``). The paper notes the
    scaling fails very close to the border; ``r_max_over_R`` < 1 leaves those bins out.

    Returns a :class:`Fit` with params ``nu``; tables ``per_R`` (R, phi0, phi0_se, nu_phi_R,
    nu_phi_R_se, bins_used, chi2) and ``collapsed`` (profile, R, r_over_R, phi_over_phi0, err, used). As
    for :func:`collapse_velocity`, the errors in ``per_R`` are unscaled (the inputs of the
    φ(0)(R) fit) and the quoted error of ν is scaled by √(χ²/dof).
    """
    return _collapse(profiles, "phi", "phi_se", nu0, at, r_max_over_R, min_count, "phi")
