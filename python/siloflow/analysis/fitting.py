"""Weighted least squares with covariances (``scipy.optimize.curve_fit``), shared by every fit of
the analysis.

The covariance follows from the data's standard errors (``absolute_sigma=True``); the
:class:`~siloflow.analysis.results.Fit` keeps it as ``cov_unscaled``/``errors_unscaled`` and quotes
errors scaled by √(χ²/dof) where χ²/dof > 1 (PDG/Birge convention; ``cov`` is scaled by χ²/dof),
unscaled where χ²/dof ≤ 1 or dof = 0. A fit whose χ² has a p-value below 0.001 is marked
``model_rejected``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Callable

import numpy as np
import polars as pl
from scipy.optimize import curve_fit

from siloflow._typing import Array
from siloflow.analysis.results import Fit


def _fit(
    what: str,
    model_text: str,
    f: Callable[..., Array],
    y: Array,
    sigma: Array,
    names: Sequence[str],
    p0: Sequence[float],
    bounds: tuple[Sequence[float], Sequence[float]] | None = None,
    points: str = "points",
) -> tuple[Array, Array, float]:
    """Weighted least squares of ``y`` ± ``sigma`` against ``f(idx, *p)``.

    Returns (popt, pcov, chi2). ``f`` receives the integer index array of the points.
    """
    y = np.asarray(y, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    n, k = y.size, len(names)
    if n < k:
        raise ValueError(
            f"{what}: fitting {k} parameter(s) ({', '.join(names)}) needs at least {k} {points}, "
            f"got {n}"
        )
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(sigma))):
        raise ValueError(f"{what}: values and standard errors must be finite")
    if np.any(sigma <= 0):
        raise ValueError(f"{what}: standard errors must be > 0")
    idx = np.arange(n)
    kw: dict[str, Any] = {"p0": list(p0), "sigma": sigma, "absolute_sigma": True}
    if bounds is not None:
        lo, hi = (np.asarray(b, dtype=float) for b in bounds)
        p = np.clip(np.asarray(p0, dtype=float), lo, hi)
        # curve_fit needs a start strictly inside the bounds.
        width = np.where(np.isfinite(hi - lo), hi - lo, np.maximum(np.abs(p), 1.0))
        p = np.where(p <= lo, lo + 1e-6 * width, p)
        p = np.where(p >= hi, hi - 1e-6 * width, p)
        kw.update(p0=list(p), bounds=(lo, hi), max_nfev=20000)
    else:
        kw.update(maxfev=20000)
    try:
        popt, pcov = curve_fit(lambda x, *par: f(np.asarray(x).astype(np.intp), *par), idx, y, **kw)
    except (RuntimeError, ValueError) as e:  # no convergence / degenerate problem
        raise ValueError(f"{what}: {model_text} did not converge ({e})") from e
    resid = (y - f(idx, *popt)) / sigma
    chi2 = float(np.sum(resid**2))
    pcov = np.atleast_2d(np.asarray(pcov, dtype=float))
    return np.asarray(popt, dtype=float), pcov, chi2


def _errors(pcov: Array) -> Array:
    d = np.diag(pcov).copy()
    d[~np.isfinite(d) | (d < 0)] = np.nan
    se: Array = np.sqrt(d)
    return se


def _make_fit(
    model_text: str,
    names: Sequence[str],
    popt: Array,
    pcov: Array,
    chi2: float,
    n: int,
    extra: Mapping[str, float] | None = None,
    tables: Mapping[str, pl.DataFrame] | None = None,
) -> Fit:
    """The :class:`Fit` of ``popt`` with the unscaled covariance ``pcov`` (from ``_fit``); its
    quoted errors and covariance carry the scale √max(1, χ²/dof)."""
    e = _errors(pcov)
    return Fit(
        model=model_text,
        params={k: float(v) for k, v in zip(names, popt)},
        errors_unscaled={k: float(v) for k, v in zip(names, e)},
        chi2=chi2,
        dof=n - len(names),
        n=n,
        cov_unscaled=pcov,
        extra=dict(extra or {}),
        tables=dict(tables or {}),
    )
