"""Each claim of the paper tested against an :class:`~siloflow.analysis.Analysis`: our number,
whether the claim holds, and by how much.

The claims (Maza et al., AIP Conf. Proc. 1542, 674 (2013)) and the test applied to each:

* ``v0_within_10pct``: "for each radius, the maximum velocity differs less than 10 % than the
  velocity predicted by" √(2gR). Holds when every run's measured v(0)/√(2gR) lies within
  [0.9, 1.1]; the deviation is the worst run's.
* ``v0_sqrt_R``: v(0) ∝ √R (Eq. 1). The free exponent m of v(0) = A (R/R_ref)^m against 1/2.
* ``nu_v``: v(r)/v(0) = (1 − (r/R)²)^(1/2), i.e. ν_v = 2 in the joint collapse.
* ``nu_phi``: φ(r)/φ(0) = (1 − (r/R)²)^(1/4), i.e. ν_φ = 4.
* ``phi_mean_below_bulk``: the mean φ over the outlet lies below the bulk φ = 0.64. Holds when
  every run's ⟨φ⟩ + 2 SE < 0.64.
* ``phi0_grows``: φ(0) grows with R. The slope of a weighted straight line φ(0) = a + b R through
  the per-run φ(0) (the packing collapse's amplitudes), b > 2 SE.
* ``phi0_saturation``: φ(0)(R) = φ∞ (1 − α e^(−R/β)) converges to a finite φ∞ (the paper: it
  "needs confirming"). Decided only where the fit constrains it: φ∞ known to 10 % and the largest
  R at least 2β (φ(0) within α e^(−2) of φ∞). Otherwise "not constrained" (``holds`` null).
* ``w_r52``: W ∝ R^(5/2) once φ(0)(R) is factored out (Eq. 3). The free exponent m of
  W/φ(0) = A (R/R_ref)^m against 5/2.
* ``eq3_constant``: the constant of Eq. 3 is the one the profile shapes predict,
  C = π√2 c/(1 + 1/ν_v + 1/ν_φ) (the paper's W = ⟨φ⟩⟨v⟩A with φ and v uncorrelated): the
  fitted C (measured φ(0)) against the predicted one.

A comparison of a value with a number holds when they differ by at most 2 of its quoted
(χ²-scaled) errors: ``z`` is (ours − paper)/error. Where the fit behind a number is rejected by
its χ² (p < 0.001), ``note`` says so: the number is the best description's, and the shape
itself does not describe the data to their errors.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import polars as pl

from siloflow.analysis.pipeline import Analysis
from siloflow.analysis.results import Fit
from siloflow.analysis.scaling import PHI_BULK, eq3_constant

__all__ = ["Z_AGREE", "Verdict", "compare", "verdicts", "verdict_table"]

#: Two numbers agree when they differ by at most this many standard errors.
Z_AGREE = 2.0


@dataclass(frozen=True)
class Verdict:
    """One claim of the paper against our number.

    ``holds`` is True, False, or None where the data cannot decide; ``z`` is the difference in
    standard errors where the test is a comparison (NaN otherwise); ``deviation`` says by how
    much (relative difference, worst run, or margin); ``test`` the criterion applied.
    """

    claim: str
    paper: str
    ours: str
    holds: bool | None
    deviation: str
    z: float
    test: str
    note: str = ""

    def to_dict(self) -> dict[str, object]:
        """The fields by name, ``z`` None where it is not a number."""
        return {**asdict(self), "z": self.z if math.isfinite(self.z) else None}


def compare(value: float, error: float, target: float) -> tuple[bool | None, float]:
    """(holds, z): z = (value − target)/error, holds when |z| <= :data:`Z_AGREE` (None when the
    error is not a finite positive number)."""
    if not (math.isfinite(value) and math.isfinite(error) and error > 0):
        return None, math.nan
    z = (value - target) / error
    return abs(z) <= Z_AGREE, z


def _g(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}g}"


def _pm(value: float, error: float) -> str:
    if not math.isfinite(error):
        return _g(value, 4)
    digits = max(0, -int(math.floor(math.log10(abs(error)))) + 1) if error > 0 else 3
    return f"{value:.{digits}f} ± {error:.{digits}f}"


def _fit_note(f: Fit) -> str:
    if f.dof <= 0:
        return ""
    text = f"chi2/dof = {f.chi2_dof:.2f} ({f.dof} dof)"
    if f.model_rejected:
        return f"{text}: the model is rejected (p = {f.p_value:.1e}); the number is its best description"
    return text


def _against(claim: str, paper: str, f: Fit | None, param: str, target: float, test: str, skipped: str) -> Verdict:
    if f is None:
        return Verdict(claim, paper, "not fitted", None, skipped, math.nan, test)
    v, e = f[param], f.err(param)
    holds, z = compare(v, e, target)
    rel = (v - target) / target
    dev = f"{rel:+.1%} ({z:+.1f} SE)" if math.isfinite(z) else f"{rel:+.1%}"
    return Verdict(claim, paper, _pm(v, e), holds, dev, z, test, _fit_note(f))


def _slope(R: np.ndarray, y: np.ndarray, s: np.ndarray) -> tuple[float, float, float]:
    """Weighted straight line y = a + b R: (b, SE of b scaled by √max(1, χ²/dof), χ²/dof)."""
    w = 1.0 / s**2
    X = np.stack([np.ones_like(R), R], axis=1)
    A = X.T @ (X * w[:, None])
    cov = np.linalg.inv(A)
    coef = cov @ (X.T @ (w * y))
    dof = R.size - 2
    chi2 = float(np.sum(w * (y - X @ coef) ** 2))
    scale = math.sqrt(max(1.0, chi2 / dof)) if dof > 0 else 1.0
    return float(coef[1]), float(math.sqrt(cov[1, 1]) * scale), chi2 / dof if dof > 0 else math.nan


def verdicts(a: Analysis) -> list[Verdict]:
    """Every claim of the module docstring, in that order."""
    out: list[Verdict] = []
    sw = a.sweep
    r_p = a.d / 2.0

    # v(0) within 10 % of sqrt(2gR), run by run (the measured estimator).
    ratio = sw["v0_over_sqrt_2gR"].to_numpy().astype(float)
    ok = np.isfinite(ratio)
    if ok.any():
        dev = np.abs(ratio - 1.0)
        worst = int(np.nanargmax(np.where(ok, dev, -1.0)))
        outside = int(np.sum(dev[ok] > 0.10))
        out.append(
            Verdict(
                "v(0) within 10 % of sqrt(2gR)",
                "within 10 % at every R",
                f"{np.min(ratio[ok]):.3f} to {np.max(ratio[ok]):.3f} sqrt(2gR) over {int(ok.sum())} run(s)",
                outside == 0,
                f"worst {ratio[worst] - 1.0:+.1%} (R = {sw['R'][worst] / r_p:.3g} r_p); {outside} of {int(ok.sum())} run(s) outside",
                math.nan,
                "every run's measured v(0)/sqrt(2gR) in [0.9, 1.1]",
            )
        )
    sk = a.skipped
    out.append(
        _against(
            "v(0) grows as sqrt(R)",
            "exponent 1/2 (Eq. 1)",
            a.v0_power,
            "m",
            0.5,
            f"free exponent m of v(0) = A (R/R_ref)^m within {Z_AGREE:g} SE of 1/2",
            sk.get("v0_power", ""),
        )
    )
    out.append(
        _against(
            "v(r)/v(0) = (1 - (r/R)^2)^(1/2)",
            "nu_v = 2",
            a.v_collapse,
            "nu",
            2.0,
            f"nu_v of the joint collapse within {Z_AGREE:g} SE of 2",
            sk.get("v_collapse", ""),
        )
    )
    out.append(
        _against(
            "phi(r)/phi(0) = (1 - (r/R)^2)^(1/4)",
            "nu_phi = 4",
            a.phi_collapse,
            "nu",
            4.0,
            f"nu_phi of the joint collapse within {Z_AGREE:g} SE of 4",
            sk.get("phi_collapse", ""),
        )
    )

    # Mean phi over the outlet below the bulk 0.64.
    if "phi_mean" in sw.columns:
        m, s = sw["phi_mean"].to_numpy().astype(float), sw["phi_mean_se"].to_numpy().astype(float)
        good = np.isfinite(m)
        if good.any():
            top = m + Z_AGREE * np.where(np.isfinite(s), s, 0.0)
            i = int(np.nanargmax(np.where(good, top, -np.inf)))
            out.append(
                Verdict(
                    "mean phi at the exit below the bulk",
                    f"below phi_bulk = {PHI_BULK:g}",
                    f"{np.min(m[good]):.3f} to {np.max(m[good]):.3f} over {int(good.sum())} run(s)",
                    bool(np.all(top[good] < PHI_BULK)),
                    f"largest {m[i]:.3f} ± {s[i]:.3f} ({m[i] / PHI_BULK - 1.0:+.0%} of the bulk; R = {sw['R'][i] / r_p:.3g} r_p)",
                    math.nan,
                    f"every run's area-weighted mean phi over the outlet + {Z_AGREE:g} SE below {PHI_BULK:g}",
                )
            )

    # phi(0) grows with R: the weighted slope through the packing collapse's amplitudes.
    pc = a.phi_collapse
    if pc is not None:
        t = pc.tables["per_R"]
        R, y, s = (t[c].to_numpy().astype(float) for c in ("R", "phi0", "phi0_se"))
        if np.unique(R).size >= 2 and np.all(np.isfinite(s)) and np.all(s > 0):
            b, be, c2 = _slope(R, y, s)
            z = b / be
            span = float(np.max(R) - np.min(R))
            out.append(
                Verdict(
                    "phi(0) grows with R",
                    "grows, nonlinearly (Fig. 3a)",
                    f"d phi(0)/dR = {_pm(b * r_p, be * r_p)} per r_p",
                    z > Z_AGREE,
                    f"{b * span:+.3f} in phi(0) over R = {np.min(R) / r_p:.3g}-{np.max(R) / r_p:.3g} r_p ({z:+.1f} SE)",
                    z,
                    f"slope of a weighted straight line through the per-run phi(0) > {Z_AGREE:g} SE",
                    f"line chi2/dof = {c2:.2f}" if math.isfinite(c2) else "",
                )
            )
    pf = a.phi0_fit
    if pf is None:
        out.append(
            Verdict(
                "phi(0) saturates with R",
                "converges to a finite value (needs confirming)",
                "not fitted",
                None,
                sk.get("phi0_fit", ""),
                math.nan,
                "phi_inf to 10 % and max R >= 2 beta",
            )
        )
    else:
        pi, pie, beta = pf["phi_inf"], pf.err("phi_inf"), pf["beta"]
        rmax = float(a.sweep["R"].max())  # type: ignore[arg-type]
        rel = pie / pi if pi > 0 else math.inf
        decided = math.isfinite(rel) and rel <= 0.10 and rmax >= 2.0 * beta
        out.append(
            Verdict(
                "phi(0) saturates with R",
                "converges to a finite value (needs confirming)",
                f"phi_inf = {_pm(pi, pie)}, beta = {beta / r_p:.3g} r_p",
                True if decided else None,
                f"phi_inf known to {rel:.0%}; max R = {rmax / beta:.2g} beta" if math.isfinite(rel) else "phi_inf unconstrained",
                math.nan,
                "phi_inf known to 10 % and max R >= 2 beta; otherwise not constrained",
                _fit_note(pf),
            )
        )
    out.append(
        _against(
            "W grows as R^(5/2) once phi(0)(R) is factored out",
            "exponent 5/2 (Eq. 3)",
            a.w_phi0_power,
            "m",
            2.5,
            f"free exponent m of W/phi(0) = A (R/R_ref)^m within {Z_AGREE:g} SE of 5/2",
            sk.get("w_phi0_power", ""),
        )
    )
    pred = a.eq3_constant_from_profiles
    fm = a.w_eq3_measured_phi0
    if pred is not None and fm is not None:
        e = math.hypot(fm.err("C"), pred.se)
        holds, z = compare(fm["C"], e, pred.value)
        out.append(
            Verdict(
                "Eq. 3's constant follows from the profile shapes",
                f"C = pi sqrt(2) c/(1 + 1/nu_v + 1/nu_phi) (= {eq3_constant(2.0, 4.0):.3f} for the paper's shapes)",
                f"fitted {_pm(fm['C'], fm.err('C'))}, from our profiles {_pm(pred.value, pred.se)}",
                holds,
                f"{fm['C'] / pred.value - 1.0:+.1%} ({z:+.1f} SE)",
                z,
                f"fitted C (measured phi(0)) within {Z_AGREE:g} SE of the profiles' C (errors in quadrature)",
                _fit_note(fm),
            )
        )
    return out


def verdict_table(vs: list[Verdict]) -> pl.DataFrame:
    """The verdicts as a table: claim, paper, ours, holds (null: undecided), deviation, z, test,
    note."""
    return pl.DataFrame(
        [v.to_dict() for v in vs],
        schema={
            "claim": pl.String,
            "paper": pl.String,
            "ours": pl.String,
            "holds": pl.Boolean,
            "deviation": pl.String,
            "z": pl.Float64,
            "test": pl.String,
            "note": pl.String,
        },
    )
