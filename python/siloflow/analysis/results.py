"""Typed results of the analysis: a value with its standard error (:class:`Estimate`), one
least-squares fit (:class:`Fit`) and one radius's profile table (:class:`Profile`).

All are frozen dataclasses; :func:`json_num` turns their numbers into JSON (NaN and ±inf become
``None``).

A fit's quoted errors follow the PDG (Birge) convention: the errors from the data's standard
errors are scaled by √(χ²/dof) where χ²/dof > 1 (:func:`error_scale`), and a fit whose χ² has a
p-value below :data:`P_REJECT` is marked as one the model does not describe
(:attr:`Fit.model_rejected`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import polars as pl
from scipy.stats import chi2 as _chi2_dist

from siloflow._typing import Array

__all__ = ["P_REJECT", "Estimate", "Fit", "Profile", "chi2_p_value", "error_scale", "json_num"]

#: A fit whose χ² has a p-value P(χ²_dof ≥ χ²) below this is one the model does not describe.
P_REJECT = 1e-3


def error_scale(chi2: float, dof: int) -> float:
    """The factor √max(1, χ²/dof) that the quoted errors of a fit carry (PDG/Birge convention);
    1 where dof = 0 or χ² is not finite."""
    if dof <= 0 or not math.isfinite(chi2):
        return 1.0
    return math.sqrt(max(1.0, chi2 / dof))


def chi2_p_value(chi2: float, dof: int) -> float:
    """P(χ²_dof ≥ ``chi2``), the probability of a χ² at least this large for a correct model with
    correct errors (``scipy.stats.chi2.sf``); NaN where dof = 0 or χ² is not finite."""
    if dof <= 0 or not math.isfinite(chi2):
        return math.nan
    return float(_chi2_dist.sf(chi2, dof))


@dataclass(frozen=True)
class Estimate:
    """A measured or fitted value with its one-standard-error uncertainty ``se`` (NaN when it is
    not known)."""

    value: float
    se: float = math.nan

    @property
    def relative_se(self) -> float:
        """se/|value| (NaN for a zero or non-finite value)."""
        if not (math.isfinite(self.value) and self.value != 0.0):
            return math.nan
        return self.se / abs(self.value)

    def to_dict(self) -> dict[str, Any]:
        """``{"value": ..., "error": ...}``, JSON-ready (NaN becomes ``None``)."""
        return {"value": json_num(self.value), "error": json_num(self.se)}

    def __str__(self) -> str:
        return f"{self.value:.4g} ± {self.se:.2g}"


@dataclass(frozen=True)
class Profile:
    """One radial profile of one run: the outlet radius ``R`` (m) and the table (one row per radial
    bin, as from :func:`siloflow.analysis.velocity_profile` or
    :func:`siloflow.analysis.packing_profile`)."""

    R: float
    table: pl.DataFrame = field(repr=False)


@dataclass(frozen=True)
class Fit:
    """Result of one least-squares fit.

    ``params`` maps parameter names to values; ``errors_unscaled`` to the one-standard-error
    uncertainties that follow from the data's standard errors (square roots of the diagonal of
    ``cov_unscaled``, the covariance of ``curve_fit`` with ``absolute_sigma=True``). ``chi2`` is
    Σ ((y − f)/σ)², ``dof`` is n − (number of fitted parameters) and ``n`` the number of data
    points. ``extra`` holds derived numbers (e.g. propagated errors, predictions); ``tables`` holds
    per-point or per-radius results as polars DataFrames.

    The quoted errors, :attr:`errors` (and :meth:`err`, :meth:`estimate`), are the unscaled ones
    times :attr:`error_scale` = √max(1, χ²/dof) (PDG/Birge: where χ²/dof > 1 the scatter is larger
    than the errors say, and the errors are widened to match it); :attr:`cov` is ``cov_unscaled``
    times error_scale², so that anything propagated from it carries the same scale.
    :attr:`model_rejected` says the model does not describe the data: the p-value of χ² with dof
    degrees of freedom is below :data:`P_REJECT`.
    """

    model: str
    params: dict[str, float]
    errors_unscaled: dict[str, float]
    chi2: float
    dof: int
    n: int
    cov_unscaled: Array = field(repr=False, compare=False)
    extra: dict[str, float] = field(default_factory=dict)
    tables: dict[str, pl.DataFrame] = field(default_factory=dict, repr=False, compare=False)

    @property
    def chi2_dof(self) -> float:
        """χ²/dof (NaN when dof = 0)."""
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    @property
    def error_scale(self) -> float:
        """√max(1, χ²/dof), the factor of the quoted errors over the unscaled ones (1 when
        dof = 0)."""
        return error_scale(self.chi2, self.dof)

    @property
    def p_value(self) -> float:
        """P(χ²_dof ≥ χ²) (``scipy.stats.chi2.sf``; NaN when dof = 0)."""
        return chi2_p_value(self.chi2, self.dof)

    @property
    def model_rejected(self) -> bool:
        """Whether the model does not describe the data: p-value below :data:`P_REJECT` (False
        when dof = 0, where there is no test)."""
        p = self.p_value
        return math.isfinite(p) and p < P_REJECT

    @property
    def errors(self) -> dict[str, float]:
        """The quoted one-standard-error uncertainties: ``errors_unscaled`` × :attr:`error_scale`."""
        s = self.error_scale
        return {k: v * s for k, v in self.errors_unscaled.items()}

    @property
    def cov(self) -> Array:
        """The quoted covariance: ``cov_unscaled`` × error_scale²."""
        c: Array = np.asarray(self.cov_unscaled, dtype=float) * self.error_scale**2
        return c

    def __getitem__(self, name: str) -> float:
        return self.params[name]

    def err(self, name: str) -> float:
        """Quoted standard error of parameter ``name`` (scaled by :attr:`error_scale`)."""
        return self.errors_unscaled[name] * self.error_scale

    def err_unscaled(self, name: str) -> float:
        """Standard error of parameter ``name`` from the data's standard errors alone."""
        return self.errors_unscaled[name]

    def estimate(self, name: str) -> Estimate:
        """Parameter ``name`` with its quoted standard error."""
        return Estimate(self.params[name], self.err(name))

    def to_dict(self, *, with_tables: bool = True) -> dict[str, Any]:
        """JSON-ready dictionary (NaN and ±inf become ``None``): ``errors`` are the quoted
        (scaled) errors, ``errors_unscaled`` the ones from the data's standard errors alone, with
        ``error_scale``, ``chi2``, ``dof``, ``chi2_dof``, ``p_value`` and ``model_rejected``."""
        d: dict[str, Any] = {
            "model": self.model,
            "params": {k: json_num(v) for k, v in self.params.items()},
            "errors": {k: json_num(v) for k, v in self.errors.items()},
            "errors_unscaled": {k: json_num(v) for k, v in self.errors_unscaled.items()},
            "error_scale": json_num(self.error_scale),
            "chi2": json_num(self.chi2),
            "dof": self.dof,
            "chi2_dof": json_num(self.chi2_dof),
            "p_value": json_num(self.p_value),
            "model_rejected": self.model_rejected,
            "n": self.n,
        }
        if self.extra:
            d["extra"] = {k: json_num(v) for k, v in self.extra.items()}
        if with_tables and self.tables:
            d["tables"] = {
                k: [{c: json_num(v) for c, v in row.items()} for row in t.to_dicts()]
                for k, t in self.tables.items()
            }
        return d


def json_num(v: Any) -> Any:
    """``v`` as a JSON value: numpy scalars become Python ones, NaN and ±inf ``None``; anything
    else is returned unchanged."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return v if math.isfinite(v) else None
    return v
