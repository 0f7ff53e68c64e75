//! Where the wall time of [`crate::Simulation::step`] goes, by stage of the pipeline.
//!
//! Each stage is timed with [`std::time::Instant`] around the whole stage (a few clock reads per
//! step, ~20 ns each: under 0.1 % of a step of a few thousand particles). The totals are wall
//! time of the thread that runs the loop, so a parallel stage counts once, not once per thread.
//! They describe this process only: a simulation restored from a checkpoint starts at zero.

use std::time::Instant;

/// Accumulated wall time per pipeline stage, s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepTimings {
    /// Velocity-Verlet kick–drift and the final kick (with the rotation update), s.
    pub integrate_s: f64,
    /// Neighbour-list and wall-list builds (with the periodic spatial sort), s.
    pub neighbor_s: f64,
    /// Particle–particle contact forces (detection, kernel, fixed-order gather), s.
    pub pairs_s: f64,
    /// Wall contact forces, s.
    pub walls_s: f64,
    /// The step observer's call before each step (the driver's outlet crossings), s.
    pub observe_before_s: f64,
    /// The step observer's call after each step and the relocations it asks for
    /// (the driver's re-insertion), s.
    pub observe_after_s: f64,
    /// Relocations that kept the neighbour list (the sphere was put where no list entry was
    /// needed) and relocations that forced a full rebuild at the next step.
    pub relocations_in_place: u64,
    /// See [`StepTimings::relocations_in_place`].
    pub relocations_rebuilt: u64,
}

impl StepTimings {
    /// The total of the timed stages, s.
    pub fn total_s(&self) -> f64 {
        self.integrate_s
            + self.neighbor_s
            + self.pairs_s
            + self.walls_s
            + self.observe_before_s
            + self.observe_after_s
    }
}

/// Adds the time since `*t` to `acc` and restarts `*t` (one clock read per stage boundary).
#[inline]
pub(crate) fn lap(t: &mut Instant, acc: &mut f64) {
    let now = Instant::now();
    *acc += (now - *t).as_secs_f64();
    *t = now;
}
