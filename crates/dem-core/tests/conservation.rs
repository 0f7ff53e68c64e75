//! Conservation laws.
//!
//! * Energy (e = 1, μ = 0, closed box of planes, no gravity): velocity Verlet is second order, so
//!   the energy error stays bounded and shrinks at least as Δt² (observed: close to Δt³, because the
//!   O(Δt²) errors of entering and leaving a contact largely cancel): over an ensemble of initial
//!   conditions halving Δt must divide the largest error by at least 2^1.7.
//! * Linear momentum (no walls, no gravity, friction on): pair forces are applied as f and −f, so
//!   Σ m v changes only by round-off, bounded by 4 ε Σ m|v| per step.
//! * Angular momentum about the origin: frictionless pair forces are central and velocity Verlet
//!   conserves Σ m x × v to round-off. With friction the spec places the contact point on each
//!   sphere's surface (arm r_i, not r_i − δ/2), so the pair's torques miss by δ n × F_t: L changes at
//!   a rate bounded by Σ δ |F_t|, and ω lives at half steps, which offsets L_spin by ≤ Σ |T| Δt / 2.

mod common;
use common::*;
use dem_core::{ParticleInit, SceneConfig, Simulation, Vec3, Wall};

/// Deterministic pseudo-random numbers in [0, 1) (splitmix64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn vec(&mut self, scale: f64) -> Vec3 {
        Vec3::new(self.next() - 0.5, self.next() - 0.5, self.next() - 0.5) * (2.0 * scale)
    }
}

/// A lattice of `n³` spheres with random velocities in a box of planes (or no walls).
fn gas(
    cfg: &mut SceneConfig,
    n: usize,
    spacing: f64,
    box_walls: bool,
    seed: u64,
    spin: f64,
) -> Vec<ParticleInit> {
    let l = n as f64 * spacing;
    if box_walls {
        for k in 0..3 {
            let mut e = Vec3::zeros();
            e[k] = 1.0;
            cfg.walls.push(Wall::plane(Vec3::zeros(), e).unwrap());
            cfg.walls.push(Wall::plane(e * l, -e).unwrap());
        }
    }
    let mut rng = Rng(seed);
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let x = Vec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * spacing;
                out.push(ParticleInit {
                    velocity: rng.vec(1.0),
                    angular_velocity: rng.vec(spin),
                    ..ParticleInit::at_rest(x, R)
                });
            }
        }
    }
    out
}

/// Largest relative energy error over a 0.02 s run, and its mean over the run.
fn energy_error(dt: f64, seed: u64) -> (f64, f64) {
    let mut cfg = free_scene(material(1.0, 0.0, false), dt);
    let init = gas(&mut cfg, 4, 2.6 * R, true, seed, 0.0);
    let mut sim = Simulation::new(cfg, 1).unwrap();
    sim.add_particles(&init).unwrap();
    let e0 = sim.energy().total();
    let mut worst: f64 = 0.0;
    let mut mean = 0.0;
    let total = (0.02 / dt).round() as u64;
    let every = (1e-5 / dt).round() as u64;
    let samples = total / every;
    for _ in 0..samples {
        sim.step(every).unwrap();
        let err = (sim.energy().total() - e0).abs() / e0;
        worst = worst.max(err);
        mean += err / samples as f64;
    }
    (worst, mean)
}

#[test]
fn energy_error_is_bounded_and_second_order() {
    // Each collision's error depends on where in a step it starts (a random phase), so a single
    // run's ratio is noisy: average the mean error over an ensemble of initial conditions.
    let seeds = 0..8u64;
    let coarse_runs: Vec<_> = seeds.clone().map(|s| energy_error(2e-6, s)).collect();
    let fine_runs: Vec<_> = seeds.map(|s| energy_error(1e-6, s)).collect();
    // Bound: a collision entering or leaving contact inside a step mis-samples the spring impulse
    // by at most k v Δt²/8, an energy error ≤ (ω₀Δt)²/4 of the pair's kinetic energy; with about
    // one collision per particle in this run the total stays below (ω₀Δt)².
    let m = material(1.0, 0.0, false).sphere_mass(R);
    let omega0 = (1e8 / (0.5 * m)).sqrt();
    for (w, _) in &coarse_runs {
        assert!(*w < (omega0 * 2e-6).powi(2), "energy error {w}");
    }
    let coarse: f64 = coarse_runs.iter().map(|r| r.0).sum();
    let fine: f64 = fine_runs.iter().map(|r| r.0).sum();
    let order = (coarse / fine).log2();
    assert!(
        order >= 1.7,
        "coarse {coarse:e} fine {fine:e}: observed order {order}"
    );
}

#[test]
fn linear_momentum_is_conserved_to_round_off() {
    let mut cfg = free_scene(material(0.5, 0.5, false), 1e-6);
    let init = gas(&mut cfg, 5, 2.05 * R, false, 3, 50.0);
    let mut sim = Simulation::new(cfg, 1).unwrap();
    sim.add_particles(&init).unwrap();
    let p0 = sim.linear_momentum();
    let scale: f64 = init.iter().map(|p| p.velocity.norm()).sum::<f64>()
        * material(0.5, 0.5, false).sphere_mass(R);
    let steps = 20_000u64;
    sim.step(steps).unwrap();
    let dp = (sim.linear_momentum() - p0).norm();
    assert!(
        dp <= 4.0 * f64::EPSILON * scale * steps as f64,
        "|dP| = {dp:e}"
    );
    // The gas has collided: the test would catch a one-sided force.
    assert!(sim.stats().rebuilds > 1);
}

#[test]
fn angular_momentum_frictionless_is_conserved_to_round_off() {
    let mut cfg = free_scene(material(0.7, 0.0, false), 1e-6);
    let init = gas(&mut cfg, 5, 2.05 * R, false, 11, 50.0);
    let mut sim = Simulation::new(cfg, 1).unwrap();
    sim.add_particles(&init).unwrap();
    let l0 = sim.angular_momentum();
    let steps = 20_000u64;
    sim.step(steps).unwrap();
    let scale: f64 = init
        .iter()
        .map(|p| p.position.norm() * p.velocity.norm())
        .sum::<f64>()
        * material(0.7, 0.0, false).sphere_mass(R);
    let dl = (sim.angular_momentum() - l0).norm();
    assert!(
        dl <= 8.0 * f64::EPSILON * scale * steps as f64,
        "|dL| = {dl:e}"
    );
}

#[test]
fn angular_momentum_with_friction_changes_only_by_the_contact_arm_bound() {
    let dt = 1e-6;
    let mut cfg = free_scene(material(0.7, 0.5, false), dt);
    let init = gas(&mut cfg, 4, 2.05 * R, false, 5, 50.0);
    let mut sim = Simulation::new(cfg, 1).unwrap();
    sim.add_particles(&init).unwrap();
    let l0 = sim.angular_momentum();
    let mut bound = 0.0;
    let mut moved = 0.0f64;
    for _ in 0..5000 {
        sim.step(1).unwrap();
        bound += sim
            .contacts()
            .iter()
            .map(|c| c.overlap * c.ft_mag)
            .sum::<f64>()
            * dt;
        moved = moved.max((sim.angular_momentum() - l0).norm());
    }
    let torque_sum: f64 = sim.particles().torque.iter().map(|t| t.norm()).sum();
    let allowed = 1.5 * bound + torque_sum * dt;
    let dl = (sim.angular_momentum() - l0).norm();
    assert!(bound > 0.0, "no frictional contact happened");
    assert!(dl <= allowed, "|dL| = {dl:e} > {allowed:e}");
    assert!(moved <= allowed * 2.0, "max |dL| = {moved:e}");
}
