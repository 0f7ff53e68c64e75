//! The per-step work of the discharge, done inside the engine loop
//! ([`dem_core::Simulation::step_observed`]) rather than by returning to the driver every step:
//!
//! * before each step, the crossings of the outlet plane the step will make, downward and upward,
//!   from the start-of-step state (velocity Verlet moves each centre along exactly that parabola);
//! * after each step, the spheres that have fallen `discharge.reinsert_below` under the plate,
//!   re-inserted onto the free surface ([`super::reinsert`]), with the energy that puts in booked
//!   for the guard.
//!
//! Neither makes a pass of its own over every sphere. The observer watches the outlet plane
//! ([`StepObserver::watched_plane`]): the engine's parallel drift, which reads each sphere's
//! start-of-step state anyway, lists the few whose path within the step may reach the plane, in
//! storage order, and bounds the lowest height any sphere can reach. The observer then runs the
//! exact crossing test on that list ([`candidate_crossings`]), which gives the crossings a scan of
//! every sphere ([`step_crossings`]) gives, in the same order; and the fallen-sphere scan is
//! skipped whenever the bound lies above the re-insertion depth.

use super::reinsert::Surface;
use super::RunError;
use crate::rng::Rng;
use dem_core::{Particles, PlaneCandidate, PlaneWatch, Relocation, StepObserver, Vec3};
use dem_sampling as ds;
use std::sync::atomic::{AtomicBool, Ordering};

/// How far above the re-insertion depth the drift's bound on the lowest height of the step must
/// lie for the fallen-sphere scan to be skipped, m. The bound, z + Δt·min(v_z, 0) +
/// ½Δt²·min(a_z, 0), and the drift, z + Δt(v_z + ½Δt a_z), are the same parabola evaluated in
/// another order; they differ by a few units in the last place of z (1e-15 m at z ~ 5 m), far
/// below this.
const DEPTH_MARGIN: f64 = 1e-9;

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
    pub crossings: &'a mut Vec<ds::Crossing>,
    /// Re-insertions so far.
    pub reinsertions: &'a mut u64,
    /// Energy put in by re-insertion during this call, J.
    pub injected: f64,
    /// The first error met (the loop stops at the end of that step).
    pub error: Option<RunError>,
    /// Raised by another thread to stop at the next step.
    pub interrupt: Option<&'a AtomicBool>,
    /// The lowest height any sphere can reach within the current step, from the engine's drift
    /// ([`PlaneWatch::lowest`]), m (−∞ when not known: the fallen-sphere scan then runs). Start
    /// it at −∞.
    pub lowest: f64,
}

impl StepObserver for Discharge<'_> {
    fn watched_plane(&self) -> Option<f64> {
        self.plane.as_ref().map(|p| p.z0())
    }

    fn drifted(&mut self, p: &Particles, watch: &PlaneWatch, time: f64, dt: f64) {
        let Some(plane) = &self.plane else { return };
        if self.error.is_some() {
            return;
        }
        let crossings = &mut *self.crossings;
        match candidate_crossings(p, &watch.candidates, time, dt, plane, self.inv_mass, |c| {
            crossings.push(c)
        }) {
            Ok(()) => self.lowest = watch.lowest,
            Err(e) => self.error = Some(e),
        }
    }

    fn after_step(&mut self, p: &Particles, _time: f64, moves: &mut Vec<Relocation>) -> bool {
        let depth = -self.reinsert_below;
        let clear = self.lowest > depth + DEPTH_MARGIN;
        self.lowest = f64::NEG_INFINITY;
        if !clear && p.pos.iter().any(|x| x.z < depth) {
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
///
/// Returns the lowest height any sphere can reach within the step, min over the spheres of
/// z + Δt·min(v_z, 0) + ½Δt²·min(a_z, 0), m (+∞ with no spheres). The run's observer does not
/// call this scan of every sphere: it lets the engine's drift pick the candidates
/// ([`candidate_crossings`]), which gives the same crossings.
pub fn step_crossings(
    p: &Particles,
    time: f64,
    dt: f64,
    plane: &ds::OutletPlane,
    inv_mass: f64,
    mut found: impl FnMut(ds::Crossing),
) -> Result<f64, RunError> {
    let step = ds::Step::new(time, dt)?;
    let mut lowest = f64::INFINITY;
    for k in 0..p.len() {
        let (x, v, a) = (p.pos[k], p.vel[k], p.force[k] * inv_mass);
        lowest = lowest.min(x.z + (dt * v.z.min(0.0) + 0.5 * dt * dt * a.z.min(0.0)));
        sphere_crossings(plane, &step, p.id[k], x, v, a, &mut found)?;
    }
    Ok(lowest)
}

/// The crossings of the outlet plane among the drift's `candidates` (their start-of-step state,
/// [`PlaneWatch`]), by the test of [`step_crossings`] with this observer's 1/m (`inv_mass`), handed
/// to `found` in the candidates' order. The candidates are a superset of the spheres that test
/// passes, so the crossings are those of [`step_crossings`] on the same state, in the same order.
pub fn candidate_crossings(
    p: &Particles,
    candidates: &[PlaneCandidate],
    time: f64,
    dt: f64,
    plane: &ds::OutletPlane,
    inv_mass: f64,
    mut found: impl FnMut(ds::Crossing),
) -> Result<(), RunError> {
    let step = ds::Step::new(time, dt)?;
    for c in candidates {
        let a = c.force * inv_mass;
        sphere_crossings(
            plane,
            &step,
            p.id[c.index],
            c.position,
            c.velocity,
            a,
            &mut found,
        )?;
    }
    Ok(())
}

/// The crossings of one sphere (id `id`, start-of-step position `x`, velocity `v`, acceleration
/// `a`) within `step`, handed to `found`; the cheap test of [`step_crossings`] first skips a sphere
/// that cannot change side.
fn sphere_crossings(
    plane: &ds::OutletPlane,
    step: &ds::Step,
    id: u32,
    x: Vec3,
    v: Vec3,
    a: Vec3,
    found: &mut impl FnMut(ds::Crossing),
) -> Result<(), RunError> {
    let dt = step.dt();
    let h = x.z - plane.z0();
    let stays = if h > 0.0 {
        h + (dt * v.z.min(0.0) + 0.5 * dt * dt * a.z.min(0.0)) > 0.0
    } else {
        h + dt * v.z.max(0.0) + 0.5 * dt * dt * a.z.max(0.0) <= 0.0
    };
    if !stays {
        let cs = ds::crossings_in_step(
            plane,
            step,
            id as u64,
            &[x.x, x.y, x.z],
            &[v.x, v.y, v.z],
            &[a.x, a.y, a.z],
        )?;
        cs.into_iter().for_each(found);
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

#[cfg(test)]
mod tests {
    use super::*;
    use dem_core::{ParticleInit, SceneConfig, Simulation};

    /// The crossings the engine's drift hands on ([`candidate_crossings`] of the drift's
    /// candidates) are those of a scan of every sphere ([`step_crossings`] on the start-of-step
    /// state), step for step, in the same order, on two threads; the drift's lowest height
    /// agrees with the scan's to rounding and lies below every drifted height. 625 columns of 16 spheres, each column moving as one
    /// at its own vertical speed (up to 5 m/s either way, so no two spheres meet), through the
    /// plane z = 0 for 300 steps of 50 µs: several hundred crossings, up and down.
    #[test]
    fn the_drift_hands_on_the_crossings_of_a_full_scan() {
        struct Both {
            plane: ds::OutletPlane,
            inv_mass: f64,
            full: Vec<ds::Crossing>,
            fused: Vec<ds::Crossing>,
            lowest: f64,
            worst: f64,
            steps: usize,
        }
        impl StepObserver for Both {
            fn before_step(&mut self, p: &Particles, time: f64, dt: f64) {
                let full = &mut self.full;
                self.lowest =
                    step_crossings(p, time, dt, &self.plane, self.inv_mass, |c| full.push(c))
                        .unwrap();
            }
            fn watched_plane(&self) -> Option<f64> {
                Some(self.plane.z0())
            }
            fn drifted(&mut self, p: &Particles, w: &PlaneWatch, time: f64, dt: f64) {
                let fused = &mut self.fused;
                candidate_crossings(
                    p,
                    &w.candidates,
                    time,
                    dt,
                    &self.plane,
                    self.inv_mass,
                    |c| fused.push(c),
                )
                .unwrap();
                assert_eq!(self.fused, self.full, "step {}", self.steps);
                self.worst = self.worst.max((w.lowest - self.lowest).abs());
                // The bound holds the drifted heights (the end of the step's parabola).
                assert!(p.pos.iter().all(|x| x.z >= w.lowest - DEPTH_MARGIN));
                self.steps += 1;
            }
        }
        let scene = crate::scene::Silo::from_file(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenes/tiny_R04.toml"
        )))
        .unwrap();
        let r = scene.particles.radius;
        let mut rng = Rng::new(5);
        let mut at = Vec::new();
        for i in 0..25 {
            for j in 0..25 {
                let vz = 10.0 * (rng.uniform() - 0.5);
                let offset = 3.0 * r * rng.uniform();
                for k in 0..16 {
                    let c = Vec3::new(3.0 * r * i as f64, 3.0 * r * j as f64, 3.0 * r * k as f64);
                    at.push(ParticleInit {
                        velocity: Vec3::new(0.0, 0.0, vz),
                        ..ParticleInit::at_rest(c - Vec3::new(0.0, 0.0, 0.37 + offset), r)
                    });
                }
            }
        }
        let cfg = SceneConfig::new(scene.material.material(), 5e-5);
        let mut sim = Simulation::new(cfg, 2).unwrap();
        sim.add_particles(&at).unwrap();
        let mut obs = Both {
            plane: ds::OutletPlane::new(0.0, 0.0, 0.0).unwrap(),
            inv_mass: 1.0 / sim.particles().mass[0],
            full: Vec::new(),
            fused: Vec::new(),
            lowest: 0.0,
            worst: 0.0,
            steps: 0,
        };
        sim.step_observed(300, &mut obs).unwrap();
        assert_eq!(obs.steps, 300);
        let up = obs.full.iter().filter(|c| c.direction == ds::UP).count();
        assert!(
            obs.full.len() > 300 && up > 50,
            "{} crossings, {up} up",
            obs.full.len()
        );
        assert!(
            obs.worst <= 1e-12,
            "lowest heights differ by {} m",
            obs.worst
        );
    }
}
