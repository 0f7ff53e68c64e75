"""The error of a variant's result against the reference run, split into a statistical part (what
the two standard errors explain) and a systematic part (the rest)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from siloflow._typing import Array

__all__ = ["QUANTITIES", "ErrorParts", "error_parts"]

#: Quantities whose error against the reference is decomposed.
QUANTITIES = ("w", "v0", "phi0")


@dataclass(frozen=True)
class ErrorParts:
    """The relative error of a result against the reference (:func:`error_parts`): the ``total``,
    its statistical part ``stat`` and its systematic part ``sys`` (NaN where unknown)."""

    total: float
    stat: float
    sys: float


def error_parts(q: float, se: float, q_ref: float, se_ref: float, nested: bool = False) -> ErrorParts:
    """Relative error of ``q`` (standard error ``se``) against the reference ``q_ref``
    (``se_ref``), split into a statistical and a systematic part:

    * total ε = |q − q_ref|/|q_ref|;
    * statistical σ = √(se² + se_ref²)/|q_ref| for independent runs, the standard deviation of
      q − q_ref from noise alone; for a nested window (``nested=True``: the variant's samples are
      a subset of the reference's, so the two estimates are correlated) it is √|se² − se_ref²|/|q_ref|,
      the standard deviation of the difference of a sub-window mean and the full-window mean;
    * systematic √max(0, ε² − σ²): the part of the difference beyond what noise explains.

    So ε² = σ² + sys² whenever sys > 0. NaN where q, q_ref or a standard error is not finite
    (the total alone is kept when only the SEs are missing)."""
    if not (math.isfinite(q) and math.isfinite(q_ref)) or q_ref == 0.0:
        return ErrorParts(math.nan, math.nan, math.nan)
    total = abs(q - q_ref) / abs(q_ref)
    if not (math.isfinite(se) and math.isfinite(se_ref)):
        return ErrorParts(total, math.nan, math.nan)
    var = abs(se * se - se_ref * se_ref) if nested else se * se + se_ref * se_ref
    stat = math.sqrt(var) / abs(q_ref)
    sys_ = math.sqrt(max(0.0, total * total - stat * stat))
    return ErrorParts(total, stat, sys_)


def _profile_rms(a: Array, b: Array, scale: float) -> float:
    """RMS over the bins where both are finite of (a − b)/scale."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or not (math.isfinite(scale) and scale != 0.0):
        return math.nan
    ok = np.isfinite(a) & np.isfinite(b)
    if not ok.any():
        return math.nan
    return float(np.sqrt(np.mean(((a[ok] - b[ok]) / scale) ** 2)))
