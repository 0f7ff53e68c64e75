//! The per-step work of the discharge, done inside the engine loop
//! ([`dem_core::Simulation::step_observed`]) rather than by returning to the driver every step:
//!
//! * before each step, the crossings of the outlet plane the step will make, downward and upward,
//!   from the start-of-step state (velocity Verlet moves each centre along exactly that parabola);
//! * after each step, the spheres that have fallen `discharge.reinsert_below` under the plate,
//!   re-inserted onto the free surface ([`super::reinsert`]), with the energy that puts in booked
//!   for the guard.
//!
//! Both would be serial passes over every sphere, each step, beside the engine's parallel ones.
//! The crossing scan runs in parallel pieces on the engine's own thread pool (the loop runs
//! inside it, so this costs a fork–join of running workers, not a wake-up), its pieces' crossings
//! handed on in storage order, so the table is the same whatever the thread count. The same scan
//! bounds the lowest height any sphere can reach within the step, and the fallen-sphere scan is
//! skipped whenever that bound lies above the re-insertion depth.

use super::reinsert::Surface;
use super::{CrossingRec, RunError};
use crate::rng::Rng;
use dem_core::{Particles, Relocation, StepObserver, Vec3};
use dem_sampling as ds;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// Spheres per piece of the parallel crossing scan.
const SCAN_PIECE: usize = 4096;

/// How far above the re-insertion depth the crossing scan's bound on the lowest end-of-step
/// height must lie for the fallen-sphere scan to be skipped, m. The bound,
/// z + Δt·min(v_z, 0) + ½Δt²·min(a_z, 0), and the engine's drift, z + Δt(v_z + ½Δt a_z), are the
/// same parabola evaluated in another order; they differ by a few units in the last place of z
/// (1e-15 m at z ~ 5 m), far below this.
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
    pub crossings: &'a mut Vec<CrossingRec>,
    /// Re-insertions so far.
    pub reinsertions: &'a mut u64,
    /// Energy put in by re-insertion during this call, J.
    pub injected: f64,
    /// The first error met (the loop stops at the end of that step).
    pub error: Option<RunError>,
    /// Raised by another thread to stop at the next step.
    pub interrupt: Option<&'a AtomicBool>,
    /// The lowest height any sphere can reach within the current step, from the crossing scan
    /// before it, m (−∞ when not known: the fallen-sphere scan then runs). Start it at −∞.
    pub lowest: f64,
}

impl StepObserver for Discharge<'_> {
    fn before_step(&mut self, p: &Particles, time: f64, dt: f64) {
        let Some(plane) = &self.plane else { return };
        if self.error.is_some() {
            return;
        }
        let crossings = &mut *self.crossings;
        match step_crossings(p, time, dt, plane, self.inv_mass, |c| {
            crossings.push((&c).into())
        }) {
            Ok(lowest) => self.lowest = lowest,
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
/// z + Δt·min(v_z, 0) + ½Δt²·min(a_z, 0), m (+∞ with no spheres). The scan runs in pieces of
/// [`SCAN_PIECE`] spheres on the current rayon pool, and `found` sees the crossings in storage
/// order, as a serial scan gives them; on an error, those of the spheres before it.
pub fn step_crossings(
    p: &Particles,
    time: f64,
    dt: f64,
    plane: &ds::OutletPlane,
    inv_mass: f64,
    mut found: impl FnMut(ds::Crossing),
) -> Result<f64, RunError> {
    let step = ds::Step::new(time, dt)?;
    let z0 = plane.z0();
    let scan = |lo: usize| {
        let mut out = Vec::new();
        let mut lowest = f64::INFINITY;
        for k in lo..(lo + SCAN_PIECE).min(p.len()) {
            let (x, v) = (p.pos[k], p.vel[k]);
            let h = x.z - z0;
            let a = p.force[k] * inv_mass;
            let down = dt * v.z.min(0.0) + 0.5 * dt * dt * a.z.min(0.0);
            lowest = lowest.min(x.z + down);
            let stays = if h > 0.0 {
                h + down > 0.0
            } else {
                h + dt * v.z.max(0.0) + 0.5 * dt * dt * a.z.max(0.0) <= 0.0
            };
            if stays {
                continue;
            }
            match ds::crossings_in_step(
                plane,
                &step,
                p.id[k] as u64,
                &[x.x, x.y, x.z],
                &[v.x, v.y, v.z],
                &[a.x, a.y, a.z],
            ) {
                Ok(cs) => out.extend(cs),
                Err(e) => return (out, lowest, Some(RunError::from(e))),
            }
        }
        (out, lowest, None)
    };
    let pieces: Vec<_> = if p.len() <= SCAN_PIECE {
        vec![scan(0)]
    } else {
        (0..p.len())
            .step_by(SCAN_PIECE)
            .collect::<Vec<_>>()
            .into_par_iter()
            .map(scan)
            .collect()
    };
    let mut lowest = f64::INFINITY;
    for (cs, low, err) in pieces {
        cs.into_iter().for_each(&mut found);
        if let Some(e) = err {
            return Err(e);
        }
        lowest = lowest.min(low);
    }
    Ok(lowest)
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

    /// The parallel crossing scan hands on exactly the crossings of a plain serial loop over
    /// every sphere (no skip test), in the same order, on one thread and on two; and its bound
    /// on the lowest end-of-step height is the minimum over the spheres of
    /// z + Δt·min(v_z, 0) + ½Δt²·min(a_z, 0), below every sphere's height after the step.
    /// 10 000 spheres (three pieces of the scan) in a slab 0.75 m thick around the plane, with
    /// vertical speeds up to 20 m/s and a step of 1 ms, so that more than a hundred cross.
    #[test]
    fn the_parallel_scan_equals_a_serial_one() {
        let scene = crate::scene::Scene::from_file(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenes/tiny_R04.toml"
        )))
        .unwrap();
        let r = scene.particles.radius;
        let mut rng = Rng::new(11);
        let mut at = Vec::new();
        for i in 0..25 {
            for j in 0..25 {
                for k in 0..16 {
                    let c = Vec3::new(3.0 * r * i as f64, 3.0 * r * j as f64, 3.0 * r * k as f64);
                    let jitter = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * (0.9 * r);
                    let v = Vec3::new(
                        rng.uniform() - 0.5,
                        rng.uniform() - 0.5,
                        rng.uniform() - 0.5,
                    );
                    at.push(ParticleInit {
                        velocity: Vec3::new(v.x, v.y, 40.0 * v.z),
                        ..ParticleInit::at_rest(c + jitter - Vec3::new(0.0, 0.0, 0.37), r)
                    });
                }
            }
        }
        let cfg = SceneConfig::new(scene.material.material(), 1e-5);
        let mut sim = Simulation::new(cfg, 1).unwrap();
        sim.add_particles(&at).unwrap();
        // One step, so that the forces hold gravity (the spheres are 3 r apart: no contacts).
        sim.step(1).unwrap();
        let p = sim.particles();
        let inv_mass = 1.0 / p.mass[0];
        let plane = ds::OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        let (time, dt) = (0.25, 1e-3);
        let step = ds::Step::new(time, dt).unwrap();
        let mut serial = Vec::new();
        let mut bound = f64::INFINITY;
        for k in 0..p.len() {
            let (x, v, a) = (p.pos[k], p.vel[k], p.force[k] * inv_mass);
            let id = p.id[k] as u64;
            let cs = ds::crossings_in_step(
                &plane,
                &step,
                id,
                &[x.x, x.y, x.z],
                &[v.x, v.y, v.z],
                &[a.x, a.y, a.z],
            );
            serial.extend(cs.unwrap());
            bound = bound.min(x.z + (dt * v.z.min(0.0) + 0.5 * dt * dt * a.z.min(0.0)));
        }
        assert!(serial.len() > 100, "{} crossings", serial.len());
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut found = Vec::new();
            let lowest = pool
                .install(|| step_crossings(p, time, dt, &plane, inv_mass, |c| found.push(c)))
                .unwrap();
            assert_eq!(found, serial, "{threads} threads");
            assert_eq!(lowest, bound, "{threads} threads");
        }
        for k in 0..p.len() {
            let (x, v, a) = (p.pos[k], p.vel[k], p.force[k] * inv_mass);
            for s in [0.25, 0.5, 1.0] {
                let t = s * dt;
                assert!(x.z + v.z * t + 0.5 * a.z * t * t >= bound - DEPTH_MARGIN);
            }
        }
    }
}
