//! The phases of a run, each a type with its own clock, and the transitions between them.
//!
//! ```text
//!   Fill(stage 0) ─NextStage→ Fill(stage 1) … ─Settled→ settle ─┬─ fill only ──────→ Done
//!                                                               └─ open ─→ Transient
//!   Transient ─StartSampling→ Sampling ─EndSampling→ Done
//!   Transient, Sampling ─Clogged→ Done
//! ```
//!
//! Each running phase advances by one chunk of steps ([`Filling::advance`],
//! [`Transient::advance`], [`Sampling::advance`]) and returns a [`Transition`]; the driver's loop
//! ([`super::driver`]) makes every transition in one `match`. The instantaneous phases, the
//! settling and the opening, are [`super::settled`].

mod discharge;
mod filling;

use super::finish::Sampler;
use super::study::Study;
use super::RunError;
use crate::scene::{FillStage, Silo};
use dem_core::Simulation;
use std::sync::atomic::AtomicBool;

pub(super) use super::progress::Progress;

/// A fill stage: pouring and settling with the outlet closed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Filling {
    /// Index into [`Silo::fill_stages`].
    pub stage: u32,
    /// Simulated time at which this stage began, s.
    pub start: f64,
    /// The stiffness and time step now, while this stage ramps them from the previous stage's
    /// (None: this stage's own).
    pub ramp_now: Option<FillStage>,
}

impl Filling {
    /// The first stage, at t = 0.
    pub fn first() -> Self {
        Filling {
            stage: 0,
            start: 0.0,
            ramp_now: None,
        }
    }

    /// The engine's stiffness and Δt now.
    pub fn engine_stage(&self, scene: &Silo) -> FillStage {
        self.ramp_now
            .unwrap_or(scene.fill_stages()[self.stage as usize])
    }
}

/// The outlet open, the flow not yet sampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Transient {
    /// Time the outlet opened, s.
    pub opened: f64,
    /// Next check of the stop rules and the clog rule (every `sampling.flow_interval`), s.
    pub next_check: f64,
}

/// The outlet open, the flow sampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Sampling {
    /// Time the outlet opened, s.
    pub opened: f64,
    /// Start of the sampling window, s.
    pub start: f64,
    /// Next check of the stop rules and the clog rule, s.
    pub next_check: f64,
    /// Next packing snapshot, s.
    pub next_snapshot: f64,
    /// Next φ snapshot of the flux decomposition, s (None: the scene takes none).
    pub next_fine: Option<f64>,
}

/// The phase a run is in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Phase {
    Fill(Filling),
    Transient(Transient),
    Sampling(Sampling),
    /// The run has ended; its window as it ended.
    Done(Window),
}

/// The times that bound a run's sampling window, as far as reached (None: not reached; a fill
/// alone reaches none of them).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct Window {
    /// When the outlet opened, s.
    pub opened: Option<f64>,
    /// When the sampling started, s.
    pub sampled_from: Option<f64>,
    /// When the sampling stopped, s (None: it has not, or the run stopped early).
    pub stopped: Option<f64>,
}

impl Phase {
    /// The opening, start and end of the sampling window as far as reached.
    pub fn window(&self) -> Window {
        match *self {
            Phase::Fill(_) => Window::default(),
            Phase::Transient(t) => Window {
                opened: Some(t.opened),
                ..Window::default()
            },
            Phase::Sampling(s) => Window {
                opened: Some(s.opened),
                sampled_from: Some(s.start),
                stopped: None,
            },
            Phase::Done(w) => w,
        }
    }

    pub fn is_done(&self) -> bool {
        matches!(self, Phase::Done(_))
    }

    /// The fill stage's stiffness and Δt, for the engine (None: the discharge's).
    pub fn fill_stage(&self, scene: &Silo) -> Option<FillStage> {
        match self {
            Phase::Fill(f) => Some(f.engine_stage(scene)),
            _ => None,
        }
    }

    /// A short name for the progress line.
    pub fn name(&self) -> String {
        match self {
            Phase::Fill(f) => format!("fill stage {}", f.stage),
            Phase::Transient(_) => "transient".into(),
            Phase::Sampling(_) => "sampling".into(),
            Phase::Done(_) => "done".into(),
        }
    }
}

/// What a phase's chunk ended with.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Transition {
    /// The phase goes on.
    Stay,
    /// A fill stage's rule was met and another stage follows: ramp to it.
    NextStage(Filling),
    /// The last fill stage's rule was met: the column has settled (kinetic energy `ke` J per
    /// particle).
    Settled { ke: f64 },
    /// The transient ended (`why`): the sampling window opens.
    StartSampling { why: String, sampling: Sampling },
    /// The sampling window closed (`why`); `clogged` when no sphere left through the outlet
    /// during it.
    EndSampling {
        why: String,
        ended: Window,
        clogged: Option<String>,
    },
    /// No sphere left through the outlet for [`super::stop::CLOG_TIME`]: the run ends.
    Clogged { message: String, ended: Window },
}

/// Why a chunk could not finish.
#[derive(Debug)]
pub(super) enum Halt {
    /// The engine failed (a guard stop: `run.json` records it).
    Engine(String),
    /// Any other error.
    Error(RunError),
}

impl From<RunError> for Halt {
    fn from(e: RunError) -> Self {
        Halt::Error(e)
    }
}

/// What a phase advances with.
pub(super) struct Advance<'a> {
    pub scene: &'a Silo,
    pub sim: &'a mut Simulation,
    pub study: &'a mut Study,
    pub sampler: &'a Sampler,
    pub progress: &'a Progress,
    /// Raised by another thread to stop at the next step.
    pub interrupt: Option<&'a AtomicBool>,
    /// `--until`, s.
    pub until: f64,
    /// The next particle snapshot or checkpoint, s.
    pub next_output: Option<f64>,
}

impl Advance<'_> {
    /// Steps from now to `t` (at least one), so that the chunk ends within half a step of it.
    pub fn steps_to(&self, t: f64) -> u64 {
        ((t - self.sim.time()) / self.sim.config().dt)
            .round()
            .max(1.0) as u64
    }

    /// The sphere mass, kg.
    pub fn mass(&self) -> f64 {
        self.scene.sphere_mass()
    }
}
