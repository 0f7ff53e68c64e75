//! `Simulation::contacts` reports the forces the engine applied, not a recomputation.
//!
//! With one contact per particle and no gravity, the force the engine summed on a particle is
//! that contact's force alone, so its normal part F·n and the magnitude of the rest must equal
//! the reported `fn_mag` and `ft_mag` to rounding (a few ulps of the force). A recomputation from
//! the full-step velocities the state holds after a step differs from the applied force, which
//! used the velocities extrapolated to the evaluation time, by O(γ ΔF Δt/m): far above rounding
//! in the dashpot-dominated contacts below, so the test tells the two apart.

mod common;
use common::*;
use dem_core::{ParticleInit, Simulation, Vec3, Wall};

/// Rounding allowance for a force of magnitude `f`, N.
fn tol(f: f64) -> f64 {
    64.0 * f64::EPSILON * f.max(1e-30)
}

/// The record's normal and tangential magnitudes equal the applied ones, to rounding of `scale`.
fn assert_applied(c: &dem_core::ContactRecord, fn_mag: f64, ft_mag: f64, scale: f64) {
    assert!(
        (c.fn_mag - fn_mag).abs() <= tol(scale),
        "fn {} vs {fn_mag}",
        c.fn_mag
    );
    assert!(
        (c.ft_mag - ft_mag).abs() <= tol(scale),
        "ft {} vs {ft_mag}",
        c.ft_mag
    );
}

#[test]
fn oblique_spinning_pair_reports_the_applied_force() {
    let mat = material(0.3, 0.5, false);
    let dt = 1e-6;
    let mut sim = Simulation::new(free_scene(mat, dt), 1).unwrap();
    let gap = 1e-6;
    let ids = sim
        .add_particles(&[
            ParticleInit {
                velocity: Vec3::new(0.5, 0.2, 0.0),
                angular_velocity: Vec3::new(0.0, 0.0, 40.0),
                ..ParticleInit::at_rest(Vec3::new(-R - gap, 0.0, 0.0), R)
            },
            ParticleInit {
                velocity: Vec3::new(-0.5, -0.2, 0.0),
                ..ParticleInit::at_rest(Vec3::new(R + gap, 0.3 * R, 0.0), R)
            },
        ])
        .unwrap();
    let mut checked = 0;
    for _ in 0..400 {
        sim.step(1).unwrap();
        let c = sim.contacts();
        if c.is_empty() {
            continue;
        }
        assert_eq!(c.len(), 1);
        let (a, b) = (pos(&sim, ids[0]), pos(&sim, ids[1]));
        // The record's i is the particle stored first; n points from j to i.
        let (fi, n) = if c[0].i == ids[0] {
            (force(&sim, ids[0]), (a - b).normalize())
        } else {
            (force(&sim, ids[1]), (b - a).normalize())
        };
        let fn_mag = fi.dot(&n);
        let ft_mag = (fi - n * fn_mag).norm();
        assert_applied(&c[0], fn_mag, ft_mag, fi.norm());
        checked += 1;
    }
    assert!(checked > 20, "the pair touched for only {checked} steps");
}

#[test]
fn sphere_sliding_onto_a_plane_reports_the_applied_force() {
    let mat = material(0.3, 0.5, false);
    let dt = 1e-6;
    let mut cfg = free_scene(mat, dt);
    cfg.walls
        .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
    let mut sim = Simulation::new(cfg, 1).unwrap();
    let id = sim
        .add_particles(&[ParticleInit {
            velocity: Vec3::new(0.8, 0.0, -0.6),
            angular_velocity: Vec3::new(10.0, 0.0, 0.0),
            ..ParticleInit::at_rest(Vec3::new(0.0, 0.0, R + 1e-6), R)
        }])
        .unwrap()[0];
    let mut checked = 0;
    for _ in 0..400 {
        sim.step(1).unwrap();
        let c = sim.contacts();
        if c.is_empty() {
            continue;
        }
        assert_eq!((c.len(), c[0].j), (1, -1));
        let f = force(&sim, id);
        let (fn_mag, ft_mag) = (f.z, f.xy().norm());
        assert_applied(&c[0], fn_mag, ft_mag, f.norm());
        checked += 1;
    }
    assert!(checked > 20, "the sphere touched for only {checked} steps");
}

#[test]
fn no_contacts_are_reported_while_the_forces_are_stale() {
    let mut sim = Simulation::new(free_scene(material(0.9, 0.5, false), 1e-6), 1).unwrap();
    sim.add_particles(&[
        ParticleInit::at_rest(Vec3::new(-0.99 * R, 0.0, 0.0), R),
        ParticleInit::at_rest(Vec3::new(0.99 * R, 0.0, 0.0), R),
    ])
    .unwrap();
    assert!(sim.contacts().is_empty());
    sim.step(0).unwrap();
    assert_eq!(sim.contacts().len(), 1);
    assert!(sim.contacts()[0].fn_mag > 0.0);
}

fn force(sim: &Simulation, id: u32) -> Vec3 {
    let p = sim.particles();
    p.force[p.index_of(id).unwrap()]
}
