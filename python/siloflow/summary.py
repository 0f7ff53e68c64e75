"""``run.json`` and ``fill.json`` as typed classes: :class:`RunSummary` (a discharge) and
:class:`FillSummary` (a fill), how each ended (:class:`RunStatus`) and their parts.

The files are read by the engine's own reader (``siloflow::summary`` in Rust), which also reads the
files of earlier formats and hands over the current format; the dataclasses here mirror that format
field for field and refuse a key they do not know, so a change on one side cannot pass unnoticed.
A value the engine leaves undefined (an SE from too few samples, v(0) without an outlet) is
``None``. SI units throughout; each field's unit is in its name (``_kg_s``, ``_m_s``, ``_s``, ...).

Reading a summary like the dict it used to be (``summary["status"]``, ``summary.get(...)``) still
works, with a :class:`DeprecationWarning`: use the attributes.
"""

from __future__ import annotations

import enum
import json
import os
from dataclasses import dataclass, field
from typing import Any, Optional

from siloflow import _core
from siloflow._records import DictAccess as _DictAccess
from siloflow._records import from_json as _dataclass
from siloflow._typing import PathLike

__all__ = [
    "FORMAT",
    "Build",
    "BulkRegion",
    "EnergyAtEnd",
    "EnergyBudget",
    "ErrorBudget",
    "FillReport",
    "FillSummary",
    "FluxDecomposition",
    "GuardEvent",
    "GuardRecord",
    "PhaseWallTimes",
    "Phases",
    "ProfileSe",
    "Results",
    "RunStatus",
    "RunSummary",
    "StageLog",
    "Steadiness",
    "SteadinessFlag",
    "SteadyState",
    "Term",
    "TimingRecord",
    "WindowSteadiness",
    "read_fill_summary",
    "read_run_summary",
]

#: The format of the summaries this siloflow writes.
FORMAT: int = _core.SUMMARY_FORMAT


class _Word(str, enum.Enum):
    """A word of the summary: a ``str`` that prints as itself."""

    def __str__(self) -> str:
        return str(self.value)


class RunStatus(_Word):
    """How a run or a fill ended. A ``str``: ``status == "finished"`` holds for ``FINISHED``."""

    #: A discharge reached the end of its sampling window.
    FINISHED = "finished"
    #: A fill settled.
    SETTLED = "settled"
    #: Stopped at ``until``, with a checkpoint; resume continues it.
    STOPPED_EARLY = "stopped_early"
    #: Stopped by an interrupt, with a checkpoint; resume continues it.
    INTERRUPTED = "interrupted"
    #: The outlet clogged (the run is complete); the detail says when.
    CLOGGED = "clogged"
    #: Stopped by the run-time guard or an engine failure; the detail says why.
    STOPPED = "stopped"

    @property
    def resumable(self) -> bool:
        """Whether resuming continues the run from its checkpoint."""
        return self in (RunStatus.STOPPED_EARLY, RunStatus.INTERRUPTED)

    def sentence(self, detail: Optional[str]) -> str:
        """The status as one sentence, as the command line prints it."""
        head = {RunStatus.STOPPED_EARLY: "stopped early (--until)", RunStatus.STOPPED: "stopped by the guard"}.get(self, self.value)
        sep = ";" if self is RunStatus.STOPPED_EARLY else ":"
        return f"{head}{sep} {detail}" if detail else head


class SteadinessFlag(_Word):
    """A reason to doubt that the sampling window is steady (docs/physics.md §9)."""

    TRANSIENT_AT_BOUND = "transient_at_bound"
    WINDOW_SLOPE = "window_slope"
    WINDOW_HALVES = "window_halves"
    WINDOW_TOO_SHORT = "window_too_short"
    SERIES_NOT_STEADY = "series_not_steady"
    STEADY_START_AFTER_SAMPLING = "steady_start_after_sampling"


@dataclass(frozen=True)
class Build:
    """What built the program that wrote the file."""

    version: str
    commit: str
    code_modified: Optional[bool]


@dataclass(frozen=True)
class TimingRecord:
    """Where the wall time went: seconds per stage (``pairs_s``, ...) and each stage's share."""

    seconds: dict[str, float]
    fraction_of_wall: dict[str, float]
    relocations_in_place: int
    relocations_rebuilt: int


@dataclass(frozen=True)
class GuardEvent:
    """One kind of guard event: its first occurrence, its count and its worst value."""

    kind: str
    action: str
    first_time_s: float
    first_step: int
    count: int
    worst_value: Optional[float]
    threshold: Optional[float]
    message: str


@dataclass(frozen=True)
class GuardRecord:
    """The run-time guard's settings and events."""

    interval_steps: int
    max_overlap: float
    on_overlap: str
    energy_growth: float
    on_energy_growth: str
    checks: int
    events: list[GuardEvent]


@dataclass(frozen=True)
class StageLog:
    """One finished stage of the fill: k_n (N/m), Δt (s), its times (s), kinetic energy per
    particle (J), fastest layer (m/s), largest overlap over the radius, wall time (s)."""

    stage: int
    kn: float
    dt: float
    t_start: float
    t_end: float
    ke_per_particle: float
    layer_speed_m_s: float
    max_overlap_over_radius: float
    wall_time_s: float


@dataclass(frozen=True)
class PhaseWallTimes:
    """Wall time of the fill, the transient and the sampling, s."""

    fill: float
    transient: float
    sampling: float


@dataclass(frozen=True)
class Phases:
    """Which rule ended each phase, and what each cost."""

    fill_stages: list[StageLog]
    transient_ended_by: Optional[str]
    sampling_ended_by: Optional[str]
    wall_time_s: PhaseWallTimes
    discharge_particle_steps_per_s: Optional[float]


@dataclass(frozen=True)
class BulkRegion:
    """The core of the packing where the bulk φ is measured: radius and [bottom, top], m."""

    radius_m: float
    z_m: list[float]


@dataclass(frozen=True)
class FillReport:
    """The settled packing's check: column top (m), bulk φ, coordination, largest overlap, plate
    pressure against Janssen's and the column's weight (Pa)."""

    warnings: list[str]
    column_top_m: float
    bulk_phi: Optional[float]
    bulk_region: Optional[BulkRegion]
    coordination_number: float
    max_overlap_over_radius: float
    layer_speed_m_s: Optional[float]
    bottom_pressure_pa: float
    janssen_k: float
    janssen_saturation_pa: Optional[float]
    janssen_pressure_pa: Optional[float]
    bottom_over_janssen: Optional[float]
    weight_over_area_pa: Optional[float]
    bottom_over_weight: Optional[float]


@dataclass(frozen=True)
class Term:
    """One term of the flux decomposition ± its batch-means SE, kg/s."""

    kg_s: Optional[float]
    se_kg_s: Optional[float]


@dataclass(frozen=True)
class FluxDecomposition:
    """W counted against W from the profiles, and the terms that part them."""

    w_counted: Term
    w_paper_estimate: Term
    w_centred_estimate: Term
    position: Term
    weighting: Term
    correlation: Term
    residual: Term
    covariance_per_bin: list[Optional[float]]
    phi_plane_per_bin: list[Optional[float]]
    intervals: int
    batches: int
    interval_s: float


@dataclass(frozen=True)
class ProfileSe:
    """How the profiles' SEs were estimated: ``"batch means"`` (with the batches) or
    ``"independent samples"``."""

    method: str
    batch_length_s: Optional[float] = None
    v_batches: Optional[int] = None
    phi_batches: Optional[int] = None


@dataclass(frozen=True)
class SteadyState:
    """The steady-state check of the flow series since the opening."""

    steady: bool
    detected_start_time_s: Optional[float]
    sampling_starts_after_transient: bool
    mean_w_kg_s: Optional[float]
    se_w_kg_s: Optional[float]
    slope_kg_s2: Optional[float]
    slope_se_kg_s2: Optional[float]


@dataclass(frozen=True)
class Results:
    """``results``: W, v(0) (m/s, negative downwards), φ(0) and W from the profiles, each with
    its SE, the flux decomposition and the steady-state check."""

    w_kg_s: Optional[float]
    w_se_kg_s: Optional[float]
    w_down_only_kg_s: Optional[float]
    upward_crossings: int
    w_block_length_s: Optional[float]
    w_from_profiles_kg_s: Optional[float]
    w_from_profiles_se_kg_s: Optional[float]
    w_from_profiles_paper_prism_kg_s: Optional[float]
    w_from_profiles_paper_prism_se_kg_s: Optional[float]
    w_from_profiles_centred_prism_kg_s: Optional[float]
    w_from_profiles_centred_prism_se_kg_s: Optional[float]
    flux_decomposition: Optional[FluxDecomposition]
    profile_se: Optional[ProfileSe]
    v0_m_s: Optional[float]
    v0_se_m_s: Optional[float]
    v0_source: Optional[str]
    v0_pooled_m_s: Optional[float]
    v0_pooled_se_m_s: Optional[float]
    v0_pooled_r_max_m: Optional[float]
    v0_shape_factor: Optional[float]
    v0_nu_v: Optional[float]
    v0_nu_v_source: Optional[str]
    v0_nu_v_fit_chi2_dof: Optional[float]
    phi0: Optional[float]
    phi0_se: Optional[float]
    packing_snapshots: int
    sqrt_2gR_m_s: Optional[float]
    v0_over_sqrt_2gR: Optional[float]
    v0_within_10pct_of_sqrt_2gR: Optional[bool]
    beverloo_w_kg_s: Optional[float]
    steady_state: Optional[SteadyState]


@dataclass(frozen=True)
class EnergyBudget:
    """The energy bookkeeping of a run, J."""

    first_check_j: Optional[float]
    injected_by_reinsertion_j: float
    at_end_j: Optional[float]
    dissipated_j: Optional[float]
    largest_unexplained_growth_j: float
    elastic_over_kinetic_at_end: Optional[float]


@dataclass(frozen=True)
class ErrorBudget:
    """What a cheaper setting may cost: Δt against the contact, overlaps, relative SEs, energy."""

    dt_over_tc: Optional[float]
    steps_per_contact: Optional[float]
    max_overlap_over_radius: float
    w_relative_se: Optional[float]
    v0_relative_se: Optional[float]
    phi0_relative_se: Optional[float]
    energy: EnergyBudget


@dataclass(frozen=True)
class EnergyAtEnd:
    """The energy at the end of the run, J."""

    kinetic_j: Optional[float]
    gravitational_j: Optional[float]
    elastic_j: Optional[float]


@dataclass(frozen=True)
class WindowSteadiness:
    """The sampling window's own flow series: slope and halves tests."""

    intervals: int
    slope_kg_s2: Optional[float]
    slope_se_kg_s2: Optional[float]
    slope_z: Optional[float]
    halves_difference_kg_s: Optional[float]
    halves_se_kg_s: Optional[float]
    halves_z: Optional[float]


@dataclass(frozen=True)
class Steadiness:
    """The steadiness flags and the numbers behind them."""

    z: float
    min_intervals: int
    fixed_windows: bool
    flags: list[SteadinessFlag]
    flagged: bool
    transient_at_bound: bool
    window: Optional[WindowSteadiness]
    series_steady: Optional[bool]
    series_steady_start_s: Optional[float]


@dataclass(frozen=True)
class _Header(_DictAccess):
    """What both files begin with: the format, the program that wrote it, how the run ended."""

    format: int
    siloflow_version: str
    build: Build
    #: Whether the run reached its end (a discharge finished or clogged, a fill settled).
    complete: bool
    status: RunStatus
    status_detail: Optional[str]

    @property
    def status_sentence(self) -> str:
        """The status as one sentence ("clogged: no sphere left ...")."""
        return self.status.sentence(self.status_detail)


@dataclass(frozen=True)
class RunSummary(_Header):
    """``run.json``: what a discharge run measured and what it cost."""

    #: The scene as run, in the scene file's schema.
    scene: dict[str, Any]
    seed: int
    threads: int
    wall_time_s: float
    particle_steps: float
    particle_steps_per_s: float
    timing: TimingRecord
    simulated_time_s: float
    t_open_s: Optional[float]
    sampling_window_s: tuple[Optional[float], Optional[float]]
    phases: Phases
    fill: Optional[FillReport]
    opened_from: Optional[str]
    fill_wall_time_s: float
    fill_particle_steps: float
    crossings_in_window: int
    upward_crossings_in_window: int
    net_crossings_in_window: int
    reinsertions: int
    particles_at_end: int
    distinct_ids_at_end: int
    results: Results
    steadiness: Optional[Steadiness]
    error_budget: Optional[ErrorBudget]
    guard: Optional[GuardRecord]
    energy_at_end: Optional[EnergyAtEnd]
    _raw: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def finished(self) -> bool:
        """Complete with status ``finished`` (not clogged)."""
        return self.complete and self.status is RunStatus.FINISHED


@dataclass(frozen=True)
class FillSummary(_Header):
    """``fill.json``: what a fill left and what it cost."""

    seed: int
    threads: int
    simulated_time_s: float
    wall_time_s: float
    particle_steps: float
    particle_steps_per_s: float
    stages: list[StageLog]
    timing: TimingRecord
    report: Optional[FillReport]
    guard: Optional[GuardRecord]
    _raw: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)


def run_summary_from_json(doc: dict[str, Any], where: str = "run.json") -> RunSummary:
    """A current-format ``run.json`` document as a :class:`RunSummary`."""
    return _dataclass(RunSummary, doc, where)


def read_run_summary(path: PathLike) -> RunSummary:
    """Reads a ``run.json`` of any format (ValueError naming the file and the field otherwise)."""
    p = os.fspath(path)
    return run_summary_from_json(json.loads(_core.read_summary(p)), p)


def read_fill_summary(path: PathLike) -> FillSummary:
    """Reads a ``fill.json`` of any format (ValueError naming the file and the field otherwise)."""
    p = os.fspath(path)
    return _dataclass(FillSummary, json.loads(_core.read_summary(p, fill=True)), p)
