//! The plate with a circular hole: spheres resting on and around the rim, and one falling through.

mod common;
use common::*;
use dem_core::{ParticleInit, SceneConfig, Simulation, Vec3, Wall};

const DT: f64 = 1e-6;
const G: f64 = 10.0;

fn plate_scene(hole: f64) -> Simulation {
    let mut cfg = SceneConfig::new(material(0.9, 0.5, false), DT);
    cfg.walls.push(Wall::OrificePlate {
        z: 0.0,
        center_x: 0.0,
        center_y: 0.0,
        hole_radius: hole,
    });
    Simulation::new(cfg, 1).unwrap()
}

/// Equilibrium overlap under gravity, m.
fn sag() -> f64 {
    material(0.9, 0.5, false).sphere_mass(R) * G / 1e8
}

#[test]
fn sphere_overhanging_the_rim_rests_on_the_face() {
    // Centre over the plate, 0.4 r outside the hole edge: more than half the sphere overhangs the
    // hole but the closest plate point is on the face, so it rests at z = r − m g / k_n.
    let hole = 4.0 * R;
    let mut sim = plate_scene(hole);
    let x0 = Vec3::new(hole + 0.4 * R, 0.0, R - sag());
    let id = sim.add_particles(&[ParticleInit::at_rest(x0, R)]).unwrap()[0];
    sim.step(100_000).unwrap();
    let x = pos(&sim, id);
    assert!((x - x0).norm() < 1e-12, "moved by {:e} m", (x - x0).norm());
    assert!(vel(&sim, id).norm() < 1e-9);
    let c = sim.contacts();
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].j, -3);
    assert!((c[0].fn_mag - material(0.9, 0.5, false).sphere_mass(R) * G).abs() < 1e-9);
}

#[test]
fn sphere_with_centre_inside_the_rim_tips_into_the_hole() {
    let hole = 4.0 * R;
    let mut sim = plate_scene(hole);
    let id = sim
        .add_particles(&[ParticleInit::at_rest(
            Vec3::new(hole - 0.05 * R, 0.0, (1.0f64 - 0.05 * 0.05).sqrt() * R),
            R,
        )])
        .unwrap()[0];
    sim.step(300_000).unwrap();
    let x = pos(&sim, id);
    assert!(x.z < -R, "still on the plate at z = {}", x.z);
    assert!(x.x < hole, "rolled outwards");
}

#[test]
fn sphere_seated_in_a_smaller_hole_rests_on_the_rim() {
    // Centred on the axis over a hole of radius 0.6 r: every rim point is at distance
    // √(R_h² + z²); the ring contact's resultant is vertical, so it rests where that distance is
    // r − m g / k_n.
    let hole = 0.6 * R;
    let mut sim = plate_scene(hole);
    let z_eq = ((R - sag()).powi(2) - hole * hole).sqrt();
    let id = sim
        .add_particles(&[ParticleInit::at_rest(Vec3::new(0.0, 0.0, z_eq), R)])
        .unwrap()[0];
    sim.step(100_000).unwrap();
    let x = pos(&sim, id);
    assert!(
        (x.z - z_eq).abs() < 1e-12 && x.x == 0.0 && x.y == 0.0,
        "{x:?}"
    );
}

#[test]
fn sphere_falls_through_a_larger_hole_untouched() {
    let hole = 3.0 * R;
    let mut sim = plate_scene(hole);
    let z0 = 5.0 * R;
    let id = sim
        .add_particles(&[ParticleInit::at_rest(Vec3::new(0.5 * R, 0.0, z0), R)])
        .unwrap()[0];
    let steps = 200_000u64;
    for _ in 0..20 {
        sim.step(steps / 20).unwrap();
        assert!(sim.contacts().is_empty());
    }
    let t = sim.time();
    // Velocity Verlet is exact for constant acceleration (up to round-off of the accumulation).
    let z = pos(&sim, id).z;
    assert!((z - (z0 - 0.5 * G * t * t)).abs() < 1e-9, "z = {z}");
    assert!((vel(&sim, id).z + G * t).abs() < 1e-9);
    assert_eq!(pos(&sim, id).x, 0.5 * R);
    assert!(z < -R);
}
