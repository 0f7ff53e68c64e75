"""Outlet profiles, self-similar collapses and flow-rate fits (docs/physics.md, analysis).

The package's modules, one concern each (every public name is importable from here):

* :mod:`~siloflow.analysis.run`: :class:`Run`, a run directory (run.json and its tables);
* :mod:`~siloflow.analysis.frames`: table and array inputs, the direction of a crossing;
* :mod:`~siloflow.analysis.profiles`: v(r) and φ(r) from a run's raw tables;
* :mod:`~siloflow.analysis.collapse`: the profile shape, profile fits and the collapses;
* :mod:`~siloflow.analysis.scaling`: v(0), φ(0), W against R (Eqs. 1–3, Beverloo);
* :mod:`~siloflow.analysis.pipeline`: the sweep table and :func:`analyze`;
* :mod:`~siloflow.analysis.verdicts`: each claim of the paper against an analysis;
* :mod:`~siloflow.analysis.results` and :mod:`~siloflow.analysis.fitting`: the typed results
  and the weighted least squares behind every fit.

Everything here follows Maza, Janda, Rubio-Largo, Zuriguel & Hidalgo, AIP Conf. Proc. 1542, 674
(2013) ("the paper"):

* Eq. 1: v(r) = √(2gR) √(1 − (r/R)²), the vertical velocity across the outlet of radius R;
* Eq. 2: φ(r) = φ∞ [1 − α e^(−R/β)] [1 − (r/R)²]^(1/ν), the volume fraction;
* Eq. 3 (3D form): W = C ρ √g φ∞ [1 − α e^(−R/β)] R^(5/2);
* Beverloo's law: W = C ρ φ_b √g (2R − k d)^(5/2).

Conventions
-----------
* Units are SI throughout (m, s, kg, m/s, kg/s); φ is dimensionless.
* ``v`` is the downward speed, v = −v_z > 0 (gravity along −z). The Rust side and the paper's
  Fig. 2 keep the sign (v_z < 0); the shapes and fits are the same.
* Crossings are counted net, down minus up: ``crossings.parquet`` has a ``direction`` column
  (+1 downward, −1 upward crossing), counts are sums of it and means over crossings are
  direction-weighted (:func:`crossing_directions`). A table written before the column existed
  holds downward crossings only and is read as all +1.
* Every table is a :class:`polars.DataFrame`; functions that take a table also accept a
  :class:`pyarrow.Table` (converted with :func:`polars.from_arrow`).
* Results are frozen dataclasses: :class:`Estimate` (a value with its standard error),
  :class:`Profile` (one radius's profile table), :class:`RunResults` (a run's measured results)
  and :class:`Analysis` (everything :func:`analyze` finds).
* Every fit returns a :class:`Fit`: a frozen dataclass with the parameters, their one-standard-error
  uncertainties from the covariance matrix (``scipy.optimize.curve_fit`` with
  ``absolute_sigma=True``, i.e. from the data's standard errors: ``errors_unscaled``; the quoted
  ``errors`` and ``cov`` are scaled by √(χ²/dof) where χ²/dof > 1, the PDG/Birge convention), χ²,
  the degrees of freedom, the p-value of χ² (``model_rejected`` below 0.001) and the number of
  points, plus named tables where a fit produces per-point or per-radius results.
* Bad input (too few points for the number of parameters, missing columns, missing keys in
  ``run.json``) raises :class:`ValueError` with a message that names what is wrong.
"""

from __future__ import annotations

from siloflow.analysis.collapse import ProfilesLike, collapse_packing, collapse_velocity, fit_profile, profile_shape
from siloflow.analysis.frames import ArrayLike, Table, crossing_directions
from siloflow.analysis.pipeline import (
    DECOMPOSITION_ESTIMATES,
    DECOMPOSITION_TERMS,
    FIT_NAMES,
    STEADINESS_FLAGS,
    SWEEP_SCHEMA,
    Analysis,
    analyze,
    steadiness_flags,
    sweep_row,
    sweep_table,
)
from siloflow.analysis.profiles import bin_edges, outlet_mean_phi, packing_profile, split_profiles, velocity_profile
from siloflow.analysis.results import Estimate, Fit, Profile, json_num
from siloflow.analysis.run import Run, RunResults, load_run, load_runs, read_run
from siloflow.analysis.scaling import (
    PHI_BULK,
    beverloo_model,
    eq3_constant,
    fit_beverloo,
    fit_phi0,
    fit_power_law,
    fit_v0_power,
    fit_w_eq3,
    fit_w_eq3_measured_phi0,
    fit_w_over_phi0_power,
    phi0_model,
    v0_vs_sqrt2gR,
    w_eq3_model,
)
from siloflow.analysis.verdicts import Verdict, verdict_table, verdicts

__all__ = [
    "DECOMPOSITION_ESTIMATES",
    "DECOMPOSITION_TERMS",
    "STEADINESS_FLAGS",
    "steadiness_flags",
    "PHI_BULK",
    "FIT_NAMES",
    "Analysis",
    "ArrayLike",
    "Estimate",
    "Fit",
    "Profile",
    "ProfilesLike",
    "Run",
    "RunResults",
    "Table",
    "analyze",
    "bin_edges",
    "beverloo_model",
    "collapse_packing",
    "collapse_velocity",
    "crossing_directions",
    "eq3_constant",
    "fit_beverloo",
    "fit_phi0",
    "fit_power_law",
    "fit_profile",
    "fit_v0_power",
    "fit_w_over_phi0_power",
    "fit_w_eq3",
    "fit_w_eq3_measured_phi0",
    "json_num",
    "load_run",
    "load_runs",
    "outlet_mean_phi",
    "packing_profile",
    "phi0_model",
    "profile_shape",
    "read_run",
    "split_profiles",
    "sweep_table",
    "sweep_row",
    "SWEEP_SCHEMA",
    "v0_vs_sqrt2gR",
    "velocity_profile",
    "Verdict",
    "verdict_table",
    "verdicts",
    "w_eq3_model",
]
