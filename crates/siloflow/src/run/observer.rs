//! The per-step work of the discharge, done inside the engine loop
//! ([`dem_core::Simulation::step_observed`]) rather than by returning to the driver every step:
//!
//! * before each step, the crossings of the outlet plane the step will make, downward and upward,
//!   from the start-of-step state (velocity Verlet moves each centre along exactly that parabola);
//! * after each step, the spheres that have fallen `discharge.reinsert_below` under the plate,
//!   re-inserted onto the free surface ([`super::reinsert`]), with the energy that puts in booked
//!   for the guard.

use super::reinsert::Surface;
use super::{CrossingRec, RunError};
use crate::rng::Rng;
use dem_core::{Particles, Relocation, StepObserver, Vec3};
use dem_sampling as ds;
use std::sync::atomic::{AtomicBool, Ordering};

/// Stops the loop when the interrupt flag is raised (used where nothing else is observed).
pub struct Interruptible<'a>(pub Option<&'a AtomicBool>);

impl StepObserver for Interruptible<'_> {
    fn after_step(&mut self, _: &Particles, _: f64, _: &mut Vec<Relocation>) -> bool {
        !self.0.is_some_and(|f| f.load(Ordering::Relaxed))
    }
}

/// What the discharge observes and does each step.
pub struct Discharge<'a> {
    /// The outlet plane (None: a scene without an outlet looks for no crossings).
    pub plane: Option<ds::OutletPlane>,
    /// 1 / sphere mass, 1/kg.
    pub inv_mass: f64,
    /// Sphere mass, kg.
    pub mass: f64,
    /// Gravity, m/s².
    pub gravity: Vec3,
    /// Re-insertion depth under the plate, m.
    pub reinsert_below: f64,
    /// Container radius, m.
    pub container: f64,
    /// Sphere radius, m.
    pub radius: f64,
    /// Attempts per re-insertion.
    pub attempts: u32,
    /// Re-insertion random numbers.
    pub rng: &'a mut Rng,
    /// Crossings found so far.
    pub crossings: &'a mut Vec<CrossingRec>,
    /// Re-insertions so far.
    pub reinsertions: &'a mut u64,
    /// Energy put in by re-insertion during this call, J.
    pub injected: f64,
    /// The first error met (the loop stops at the end of that step).
    pub error: Option<RunError>,
    /// Raised by another thread to stop at the next step.
    pub interrupt: Option<&'a AtomicBool>,
}

impl StepObserver for Discharge<'_> {
    fn before_step(&mut self, p: &Particles, time: f64, dt: f64) {
        let Some(plane) = &self.plane else { return };
        if self.error.is_some() {
            return;
        }
        let crossings = &mut *self.crossings;
        if let Err(e) = step_crossings(p, time, dt, plane, self.inv_mass, |c| {
            crossings.push((&c).into())
        }) {
            self.error = Some(e);
        }
    }

    fn after_step(&mut self, p: &Particles, _time: f64, moves: &mut Vec<Relocation>) -> bool {
        let depth = -self.reinsert_below;
        if p.pos.iter().any(|x| x.z < depth) {
            let weight = self.gravity * self.mass;
            let mut surface = Surface::build(p, weight, self.container, self.radius);
            for k in 0..p.len() {
                if p.pos[k].z >= depth {
                    continue;
                }
                let c = surface.free_position(self.rng, self.radius, self.container, self.attempts);
                self.injected += reinsertion_energy(p, k, c, self.gravity);
                moves.push(Relocation {
                    id: p.id[k],
                    position: c,
                    velocity: Vec3::zeros(),
                });
                *self.reinsertions += 1;
            }
        }
        self.error.is_none() && !self.interrupt.is_some_and(|f| f.load(Ordering::Relaxed))
    }
}

/// Finds the crossings of the outlet plane that the coming step (from `time`, of length `dt`)
/// will make, downward and upward ([`ds::crossings_in_step`]), from the start-of-step state
/// (position, velocity, and the acceleration of the forces now acting: velocity Verlet moves each
/// centre along exactly that parabola), and hands each to `found`, in time order per sphere.
///
/// A cheap test skips every sphere that cannot change side within the step: with h = z − z0,
/// z(s) − z0 = h + v s + ½ a s² lies in [h + dt·min(v, 0) + ½dt²·min(a, 0),
/// h + dt·max(v, 0) + ½dt²·max(a, 0)] for s ∈ [0, dt], so a sphere above (h > 0) whose lower bound
/// is > 0 stays above, and one at or below (h ≤ 0) whose upper bound is ≤ 0 stays at or below.
/// Spheres of one mass (`inv_mass`, 1/kg).
pub fn step_crossings(
    p: &Particles,
    time: f64,
    dt: f64,
    plane: &ds::OutletPlane,
    inv_mass: f64,
    mut found: impl FnMut(ds::Crossing),
) -> Result<(), RunError> {
    let step = ds::Step::new(time, dt)?;
    let z0 = plane.z0();
    for k in 0..p.len() {
        let (x, v) = (p.pos[k], p.vel[k]);
        let h = x.z - z0;
        let a = p.force[k] * inv_mass;
        let stays = if h > 0.0 {
            h + dt * v.z.min(0.0) + 0.5 * dt * dt * a.z.min(0.0) > 0.0
        } else {
            h + dt * v.z.max(0.0) + 0.5 * dt * dt * a.z.max(0.0) <= 0.0
        };
        if stays {
            continue;
        }
        for c in ds::crossings_in_step(
            plane,
            &step,
            p.id[k] as u64,
            &[x.x, x.y, x.z],
            &[v.x, v.y, v.z],
            &[a.x, a.y, a.z],
        )? {
            found(c);
        }
    }
    Ok(())
}

/// Energy that re-inserting the sphere at storage index `k` at rest at `to` puts in, J: the
/// gravitational potential gained, less the kinetic energy it had.
fn reinsertion_energy(p: &Particles, k: usize, to: Vec3, g: Vec3) -> f64 {
    let m = p.mass[k];
    let inertia = 0.4 * m * p.radius[k] * p.radius[k];
    m * g.dot(&(p.pos[k] - to))
        - 0.5 * m * p.vel[k].norm_squared()
        - 0.5 * inertia * p.omega[k].norm_squared()
}
