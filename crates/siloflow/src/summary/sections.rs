//! The parts of `run.json` and `fill.json` beside the results: the build, the phases, the
//! costs, the guard, the error budget, the steadiness flags and the energy at the end.
//!
//! A value that can be undefined (an SE of too few samples, an energy after a non-finite
//! state) is an `Option` and is written as null.

use crate::guard::{Action, GuardEvent};
use crate::run::fill::StageLog;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What built the program that wrote the file ([`crate::provenance`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Build {
    /// The package version.
    pub version: String,
    /// The git commit, or "unknown" outside a git checkout.
    pub commit: String,
    /// Whether the Rust code differed from `commit` (None: unknown).
    pub code_modified: Option<bool>,
}

impl Default for Build {
    /// The build of a file that names none (written before builds were recorded).
    fn default() -> Self {
        Build {
            version: "unknown".into(),
            commit: "unknown".into(),
            code_modified: None,
        }
    }
}

/// Where the wall time went, summed over a run's segments.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TimingRecord {
    /// Seconds per stage, keyed `pairs_s`, `neighbor_s`, `walls_s`, `integrate_s`,
    /// `crossings_s`, `reinsertion_s`, `packing_s`, `guard_s`, `output_s`, `other_s`.
    pub seconds: BTreeMap<String, f64>,
    /// Each stage's share of the wall time, keyed by the stage (`pairs`, …).
    pub fraction_of_wall: BTreeMap<String, f64>,
    /// Re-inserted spheres placed into the neighbour lists in place.
    pub relocations_in_place: u64,
    /// Re-insertions that rebuilt the neighbour lists.
    pub relocations_rebuilt: u64,
}

/// The run-time guard: its settings and what it saw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GuardRecord {
    /// Steps between two checks.
    pub interval_steps: u64,
    /// Overlap threshold, as a fraction of the smaller radius.
    pub max_overlap: f64,
    /// What an overlap beyond it does.
    pub on_overlap: Action,
    /// Energy-growth threshold, as a fraction of N m g d.
    pub energy_growth: f64,
    /// What a growth beyond it does.
    pub on_energy_growth: Action,
    /// Checks done.
    pub checks: u64,
    /// Events, one per kind.
    pub events: Vec<GuardEvent>,
}

/// Which rule ended each phase, and the wall time of each.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Phases {
    /// The fill's stages, in order.
    pub fill_stages: Vec<StageLog>,
    /// Why the transient ended.
    pub transient_ended_by: Option<String>,
    /// Why the sampling ended.
    pub sampling_ended_by: Option<String>,
    /// Wall time of each phase.
    pub wall_time_s: PhaseWallTimes,
    /// Particle-steps per second of wall time over the discharge (None before the opening).
    pub discharge_particle_steps_per_s: Option<f64>,
}

/// Wall time of the fill, the transient and the sampling, s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PhaseWallTimes {
    pub fill: f64,
    pub transient: f64,
    pub sampling: f64,
}

/// What a cheaper setting may cost: the time step against the contact, the overlaps, the
/// relative SEs and the energy bookkeeping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorBudget {
    /// Δt over the particle–particle contact time (None: overdamped, no contact time).
    pub dt_over_tc: Option<f64>,
    /// Steps per particle–particle contact.
    pub steps_per_contact: Option<f64>,
    /// Largest overlap seen, over the smaller radius.
    pub max_overlap_over_radius: f64,
    /// SE over value of W, v(0) and φ(0).
    pub w_relative_se: Option<f64>,
    pub v0_relative_se: Option<f64>,
    pub phi0_relative_se: Option<f64>,
    /// The energy bookkeeping.
    pub energy: EnergyBudget,
}

/// The energy bookkeeping of a run, J.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnergyBudget {
    /// Total energy at the guard's first check.
    pub first_check_j: Option<f64>,
    /// Energy booked in by re-inserting spheres at the top.
    pub injected_by_reinsertion_j: f64,
    /// Total energy at the end.
    pub at_end_j: Option<f64>,
    /// First check + injected − end.
    pub dissipated_j: Option<f64>,
    /// Largest growth between two checks beyond the booked input.
    pub largest_unexplained_growth_j: f64,
    /// Elastic over kinetic energy at the end.
    pub elastic_over_kinetic_at_end: Option<f64>,
}

/// The energy at the end of the run, J (None where not finite).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnergyAtEnd {
    pub kinetic_j: Option<f64>,
    pub gravitational_j: Option<f64>,
    pub elastic_j: Option<f64>,
}

/// A reason to doubt that the sampling window is steady (docs/physics.md §9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SteadinessFlag {
    /// The transient ended at its upper bound without the online test passing.
    TransientAtBound,
    /// The window's own flow series has a slope at z > the threshold.
    WindowSlope,
    /// The window's two halves differ at z > the threshold.
    WindowHalves,
    /// The window has fewer than 4 flow intervals.
    WindowTooShort,
    /// The test of the whole series since the opening fails.
    SeriesNotSteady,
    /// That test's truncation point lies after the sampling began.
    SteadyStartAfterSampling,
}

impl SteadinessFlag {
    /// The word `run.json` writes.
    pub fn as_str(self) -> &'static str {
        match self {
            SteadinessFlag::TransientAtBound => "transient_at_bound",
            SteadinessFlag::WindowSlope => "window_slope",
            SteadinessFlag::WindowHalves => "window_halves",
            SteadinessFlag::WindowTooShort => "window_too_short",
            SteadinessFlag::SeriesNotSteady => "series_not_steady",
            SteadinessFlag::SteadyStartAfterSampling => "steady_start_after_sampling",
        }
    }
}

/// `steadiness`: the flags and the numbers behind them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Steadiness {
    /// The threshold of every test, in standard errors.
    pub z: f64,
    /// Intervals the whole-series test needs.
    pub min_intervals: u64,
    /// Whether the scene asked for fixed windows (no online test).
    pub fixed_windows: bool,
    /// The flags raised.
    pub flags: Vec<SteadinessFlag>,
    /// Whether any flag is raised.
    pub flagged: bool,
    /// Whether the transient ended at its bound.
    pub transient_at_bound: bool,
    /// The window's own tests (None: fewer than 4 intervals).
    pub window: Option<WindowSteadiness>,
    /// The whole series' verdict and truncation point, s (None: too short a series).
    pub series_steady: Option<bool>,
    pub series_steady_start_s: Option<f64>,
}

/// The sampling window's own flow series: its slope and halves tests.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindowSteadiness {
    /// Whole flow intervals in the window.
    pub intervals: u64,
    /// Least-squares slope of W(t) and its SE, kg/s², and slope/SE.
    pub slope_kg_s2: Option<f64>,
    pub slope_se_kg_s2: Option<f64>,
    pub slope_z: Option<f64>,
    /// First half's mean W minus the second's, its SE (kg/s), and their ratio.
    pub halves_difference_kg_s: Option<f64>,
    pub halves_se_kg_s: Option<f64>,
    pub halves_z: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flag_writes_its_word() {
        for f in [
            SteadinessFlag::TransientAtBound,
            SteadinessFlag::WindowSlope,
            SteadinessFlag::WindowHalves,
            SteadinessFlag::WindowTooShort,
            SteadinessFlag::SeriesNotSteady,
            SteadinessFlag::SteadyStartAfterSampling,
        ] {
            assert_eq!(serde_json::to_value(f).unwrap(), f.as_str());
        }
    }
}
