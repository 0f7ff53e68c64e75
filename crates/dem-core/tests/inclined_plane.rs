//! A sphere on an inclined plane (gravity tilted by θ, plane z = 0).
//!
//! Below the threshold tan θ = (7/2) μ the sphere rolls without slipping with a = (5/7) g sin θ;
//! above it, it slides with a = g (sin θ − μ cos θ). The sphere starts at rest at its equilibrium
//! overlap; the tangential spring then loads within a few tangential periods (~1e-4 s) and its
//! oscillation decays with ζ_t ≈ 0.04, i.e. within ~1e-3 s. The acceleration is measured between
//! t = 0.02 s and 0.05 s, where the transient is e^{−20} smaller; the remaining error is the spring
//! oscillation's round-off and the O(Δt²) integration error, so a relative tolerance of 1e-6 holds.

mod common;
use common::*;
use dem_core::{ParticleInit, SceneConfig, Simulation, Vec3, Wall};

const DT: f64 = 1e-6;
const G: f64 = 10.0;

fn acceleration(theta_deg: f64, mu: f64) -> f64 {
    let th = theta_deg.to_radians();
    let mat = material(0.9, mu, false);
    let mut cfg = SceneConfig::new(mat, DT);
    cfg.gravity = Vec3::new(G * th.sin(), 0.0, -G * th.cos());
    cfg.walls
        .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
    let mut sim = Simulation::new(cfg, 1).unwrap();
    let m = mat.sphere_mass(R);
    let z0 = R - m * G * th.cos() / mat.kn;
    let id = sim
        .add_particles(&[ParticleInit::at_rest(Vec3::new(0.0, 0.0, z0), R)])
        .unwrap()[0];
    sim.step(20_000).unwrap();
    let v1 = vel(&sim, id).x;
    sim.step(30_000).unwrap();
    let v2 = vel(&sim, id).x;
    (v2 - v1) / 0.03
}

#[test]
fn rolls_without_slipping_below_threshold() {
    for (theta, mu) in [(10.0, 0.1), (30.0, 0.5), (55.0, 0.5)] {
        let th: f64 = f64::to_radians(theta);
        assert!(th.tan() < 3.5 * mu);
        let a = acceleration(theta, mu);
        let expected = 5.0 / 7.0 * G * th.sin();
        assert!(
            (a / expected - 1.0).abs() < 1e-6,
            "theta={theta} mu={mu}: a={a} expected {expected}"
        );
    }
}

#[test]
fn slides_above_threshold() {
    for (theta, mu) in [(30.0, 0.1), (70.0, 0.5), (40.0, 0.0)] {
        let th: f64 = f64::to_radians(theta);
        assert!(th.tan() > 3.5 * mu);
        let a = acceleration(theta, mu);
        let expected = G * (th.sin() - mu * th.cos());
        assert!(
            (a / expected - 1.0).abs() < 1e-6,
            "theta={theta} mu={mu}: a={a} expected {expected}"
        );
    }
}
