//! What a run carries from phase to phase: the measurements so far (crossings, packing
//! snapshots, re-insertions), the output schedule, the costs, the guard and the log of which
//! rule ended each phase. The phase's own clock lives in its phase type ([`super::phase`]); both
//! are checkpointed together ([`super::record`]).

use super::fill::StageLog;
use super::timing::Timing;
use crate::guard::GuardState;
use crate::rng::Rng;
use crate::scene::Silo;
use crate::summary::Outcome;
use dem_sampling as ds;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// One packing snapshot (serialisable).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct SnapshotRec {
    pub time: f64,
    /// φ per bin in the scene's prism.
    pub phi: Vec<f64>,
    pub columns: Vec<u32>,
    /// φ per bin in the paper's prism (z ∈ [0, h]) and in the one centred on the plane (empty in
    /// a checkpoint of a siloflow that measured the scene's prism only).
    #[serde(default)]
    pub phi_paper: Vec<f64>,
    #[serde(default)]
    pub phi_centred: Vec<f64>,
}

/// Which rule ended each phase, and the wall time each took.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct PhaseLog {
    /// The fill's stages.
    pub fill: Vec<StageLog>,
    /// Why the transient ended.
    pub transient: Option<String>,
    /// Why the sampling ended.
    pub sampling: Option<String>,
    /// Wall time of the fill, transient and sampling, s.
    pub wall_fill_s: f64,
    pub wall_transient_s: f64,
    pub wall_sampling_s: f64,
}

/// What the fill left to the discharge that opened it.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct FillRecord {
    /// The settled column's fill report (null before the fill ends).
    pub report: serde_json::Value,
    /// Wall time (s) and particle-steps of the fill, when the discharge opened a settled state.
    pub wall_time: f64,
    pub particle_steps: f64,
}

/// Everything a run carries across its phases.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Study {
    /// Stop once the fill has settled (`siloflow fill`).
    pub fill_only: bool,
    /// The random-number state (the fill's gas, then the re-insertions).
    pub rng: [u64; 4],
    /// Every crossing of the outlet plane since the opening, in the order found.
    pub crossings: Vec<ds::Crossing>,
    /// Packing snapshots of the sampling window, one every `sampling.snapshot_interval`.
    pub snapshots: Vec<SnapshotRec>,
    /// The flux decomposition's φ snapshots, one every `sampling.correlation_interval` during
    /// sampling, at the middle of each interval.
    pub fine: Vec<SnapshotRec>,
    pub reinsertions: u64,
    /// Largest overlap over the radius seen at the fill's stage ends and the packing snapshots.
    pub max_overlap_ratio: f64,
    /// Next checkpoint by simulated time, s (used when `output.checkpoint_interval` > 0).
    pub next_checkpoint: f64,
    /// Next particle snapshot, s (None: the scene writes none).
    pub next_particle_snapshot: Option<f64>,
    pub particle_snapshots: u32,
    /// Simulated time of the last checkpoint written, s.
    pub last_checkpoint: Option<f64>,
    /// Wall time (s) and particle-steps of earlier segments of a resumed run.
    pub wall_time: f64,
    pub particle_steps: f64,
    /// Where this run's wall time went, summed over its segments.
    pub timing: Timing,
    /// What the fill left (its report and costs).
    pub fill: FillRecord,
    /// What ended the run other than its own end (a clog, the guard, an interrupt), if anything.
    pub status: Option<Outcome>,
    /// The run-time guard's state and events.
    pub guard: GuardState,
    /// Which rule ended each phase.
    pub log: PhaseLog,
    /// The settled state this run was opened from (`--from`), if any.
    pub from: Option<PathBuf>,
    /// Whether `crossings` holds the upward crossings too (false in a checkpoint of a siloflow
    /// that recorded downward crossings only; such a discharge is not resumed).
    pub net_crossings: bool,
}

impl Study {
    /// The study at the start of the fill.
    pub fn new(scene: &Silo, fill_only: bool) -> Self {
        Study {
            fill_only,
            rng: Rng::new(scene.run.seed).state(),
            crossings: Vec::new(),
            snapshots: Vec::new(),
            fine: Vec::new(),
            reinsertions: 0,
            max_overlap_ratio: 0.0,
            next_checkpoint: scene.output.checkpoint_interval,
            next_particle_snapshot: (scene.output.particle_snapshot_interval > 0.0).then_some(0.0),
            particle_snapshots: 0,
            last_checkpoint: None,
            wall_time: 0.0,
            particle_steps: 0.0,
            timing: Timing::default(),
            fill: FillRecord {
                report: serde_json::Value::Null,
                wall_time: 0.0,
                particle_steps: 0.0,
            },
            status: None,
            guard: GuardState::default(),
            log: PhaseLog::default(),
            from: None,
            net_crossings: true,
        }
    }

    /// A discharge's study, begun afresh when the fill of the same run has settled: it keeps the
    /// run's costs and output schedule, nothing of the fill's measurements.
    pub fn after_fill(&self, scene: &Silo) -> Self {
        Study {
            wall_time: self.wall_time,
            particle_steps: self.particle_steps,
            last_checkpoint: self.last_checkpoint,
            next_checkpoint: self.next_checkpoint,
            next_particle_snapshot: self.next_particle_snapshot,
            particle_snapshots: self.particle_snapshots,
            timing: self.timing,
            ..Study::new(scene, false)
        }
    }

    /// Packing snapshots taken since `t_sample` s.
    pub fn snapshots_since(&self, t_sample: f64) -> usize {
        self.snapshots
            .iter()
            .filter(|s| s.time >= t_sample - 1e-9)
            .count()
    }
}

/// The times (s) and directions (+1 down, −1 up) of `crossings`, for the net flow rates.
pub(super) fn times_and_directions(crossings: &[ds::Crossing]) -> (Vec<f64>, Vec<i8>) {
    crossings.iter().map(|c| (c.time, c.direction)).unzip()
}
