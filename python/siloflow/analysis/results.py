"""Typed results of the analysis: a value with its standard error (:class:`Estimate`), one
least-squares fit (:class:`Fit`) and one radius's profile table (:class:`Profile`).

All are frozen dataclasses; :func:`json_num` turns their numbers into JSON (NaN and ±inf become
``None``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import polars as pl

from siloflow._typing import Array

__all__ = ["Estimate", "Fit", "Profile", "json_num"]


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

    ``params`` and ``errors`` map parameter names to values and one-standard-error
    uncertainties (square roots of the covariance diagonal). ``chi2`` is Σ ((y − f)/σ)², ``dof``
    is n − (number of fitted parameters) and ``n`` the number of data points. ``extra`` holds
    derived numbers (e.g. propagated errors, predictions); ``tables`` holds per-point or
    per-radius results as polars DataFrames.
    """

    model: str
    params: dict[str, float]
    errors: dict[str, float]
    chi2: float
    dof: int
    n: int
    cov: Array = field(repr=False, compare=False)
    extra: dict[str, float] = field(default_factory=dict)
    tables: dict[str, pl.DataFrame] = field(default_factory=dict, repr=False, compare=False)

    @property
    def chi2_dof(self) -> float:
        """χ²/dof (NaN when dof = 0)."""
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    def __getitem__(self, name: str) -> float:
        return self.params[name]

    def err(self, name: str) -> float:
        """Standard error of parameter ``name``."""
        return self.errors[name]

    def estimate(self, name: str) -> Estimate:
        """Parameter ``name`` with its standard error."""
        return Estimate(self.params[name], self.errors[name])

    def to_dict(self, *, with_tables: bool = True) -> dict[str, Any]:
        """JSON-ready dictionary (NaN and ±inf become ``None``)."""
        d: dict[str, Any] = {
            "model": self.model,
            "params": {k: json_num(v) for k, v in self.params.items()},
            "errors": {k: json_num(v) for k, v in self.errors.items()},
            "chi2": json_num(self.chi2),
            "dof": self.dof,
            "chi2_dof": json_num(self.chi2_dof),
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
