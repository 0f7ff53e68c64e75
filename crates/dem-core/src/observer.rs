//! What an observer of the step loop sees and may ask for ([`Simulation::step_observed`]):
//! the [`StepObserver`] hooks, the watched plane's candidates ([`PlaneWatch`]) and the
//! relocations it requests ([`Relocation`]). A leaf module: the integrator and the simulation
//! both use it, and it uses neither.
//!
//! [`Simulation::step_observed`]: crate::simulation::Simulation::step_observed
//! [`Simulation::relocate`]: crate::simulation::Simulation::relocate

use crate::particles::{Particles, Vec3};

/// A particle move requested by a [`StepObserver`] after a step: the particle is put at
/// `position` with `velocity`, zero spin and no contact history (see [`Simulation::relocate`](crate::simulation::Simulation::relocate)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relocation {
    /// Stable id of the particle.
    pub id: u32,
    /// New position, m.
    pub position: Vec3,
    /// New velocity, m/s.
    pub velocity: Vec3,
}

/// A particle whose path within a step may reach the plane an observer watches
/// ([`StepObserver::watched_plane`]), with its state at the start of that step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneCandidate {
    /// Storage index.
    pub index: usize,
    /// Position at the start of the step, m.
    pub position: Vec3,
    /// Velocity at the start of the step, m/s.
    pub velocity: Vec3,
    /// Force at the start of the step, the one the step applies, N.
    pub force: Vec3,
}

/// What the drift of one step found about a watched plane.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlaneWatch {
    /// The particles whose path within the step may reach the plane, in storage order: a
    /// superset of those that cross it (the bounds of `integrator::kick_drift`, widened by 1e-9 m).
    pub candidates: Vec<PlaneCandidate>,
    /// The lowest height any particle can reach within the step, min over the particles of
    /// z + Δt·min(v_z, 0) + ½Δt²·min(a_z, 0), m (+∞ with none).
    pub lowest: f64,
}

/// Per-step work that runs inside the engine loop ([`Simulation::step_observed`](crate::simulation::Simulation::step_observed)): measuring
/// (e.g. outlet crossings from the start-of-step state) and re-inserting particles, without
/// returning to the caller between steps.
pub trait StepObserver: Send {
    /// Before a step: the start-of-step state (positions, velocities and the forces now
    /// acting, which velocity Verlet applies over the step), its time (s) and Δt (s).
    #[inline(always)]
    fn before_step(&mut self, _particles: &Particles, _time: f64, _dt: f64) {}

    /// A horizontal plane z = z0 to watch, m (default: none). The engine's drift then finds, in
    /// the same parallel pass over the particles, those whose path within the step may reach it,
    /// and hands them to [`StepObserver::drifted`]: a measurement at the plane costs no pass of
    /// its own over every particle. Asked once per
    /// [`Simulation::step_observed`](crate::simulation::Simulation::step_observed) call.
    #[inline(always)]
    fn watched_plane(&self) -> Option<f64> {
        None
    }

    /// After the drift of a step that started at `time` (s) with step `dt` (s), when a plane is
    /// watched: `watch` holds the particles that may reach it, with their start-of-step state,
    /// and the lowest height any particle can reach in the step. `particles` is the state after
    /// the drift (ids and storage order as at the start of the step).
    #[inline(always)]
    fn drifted(&mut self, _particles: &Particles, _watch: &PlaneWatch, _time: f64, _dt: f64) {}

    /// After a step, at time `time` (s): push relocations into `moves` (applied at once, in
    /// order), and return false to stop the loop after this step.
    #[inline(always)]
    fn after_step(
        &mut self,
        _particles: &Particles,
        _time: f64,
        _moves: &mut Vec<Relocation>,
    ) -> bool {
        true
    }
}

/// The observer of [`Simulation::step`](crate::simulation::Simulation::step): does nothing.
pub(crate) struct NoObserver;

impl StepObserver for NoObserver {}
