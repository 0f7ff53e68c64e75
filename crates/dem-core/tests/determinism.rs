//! Results are bit-identical for any thread count (the force sums have a fixed order; see
//! `forces.rs`).

mod common;
use common::*;
use dem_core::{ParticleInit, Precision, SceneConfig, Simulation, Vec3, Wall};

fn column(threads: usize, orientations: bool, friction: f64) -> Simulation {
    column_in(Precision::F64, threads, orientations, friction)
}

fn column_in(
    precision: Precision,
    threads: usize,
    orientations: bool,
    friction: f64,
) -> Simulation {
    let mut cfg = SceneConfig::new(material(0.9, friction, false), 1e-6);
    cfg.precision = precision;
    cfg.track_orientation = orientations;
    cfg.sort_interval = 500;
    cfg.walls.push(Wall::OrificePlate {
        z: 0.0,
        center_x: 0.0,
        center_y: 0.0,
        hole_radius: 3.0 * R,
    });
    cfg.walls.push(Wall::Cylinder {
        center_x: 0.0,
        center_y: 0.0,
        radius: 12.0 * R,
    });
    let mut sim = Simulation::new(cfg, threads).unwrap();
    let mut init = Vec::new();
    let mut k = 0u64;
    let a = 2.1 * R;
    for iz in 0..36 {
        for ix in -5i32..=5 {
            for iy in -5i32..=5 {
                let (x, y) = (
                    ix as f64 * a + if iz % 2 == 1 { 0.5 * R } else { 0.0 },
                    iy as f64 * a,
                );
                if x.hypot(y) > 10.5 * R {
                    continue;
                }
                k += 1;
                let jiggle = ((k * 2654435761) % 1000) as f64 / 1000.0 - 0.5;
                init.push(ParticleInit {
                    velocity: Vec3::new(2.0 * jiggle, -1.5 * jiggle, -1.0),
                    angular_velocity: Vec3::new(0.0, 0.0, 30.0 * jiggle),
                    ..ParticleInit::at_rest(Vec3::new(x, y, R * 1.05 + iz as f64 * a), R)
                });
            }
        }
    }
    // Reverse so that the first spatial sort really permutes storage.
    init.reverse();
    sim.add_particles(&init).unwrap();
    sim
}

fn assert_identical(a: &Simulation, b: &Simulation) {
    let (pa, pb) = (a.particles(), b.particles());
    assert_eq!(pa.id, pb.id, "storage order differs");
    for k in 0..pa.len() {
        for (x, y) in [
            (&pa.pos[k], &pb.pos[k]),
            (&pa.vel[k], &pb.vel[k]),
            (&pa.omega[k], &pb.omega[k]),
            (&pa.force[k], &pb.force[k]),
        ] {
            assert!(
                x.iter()
                    .zip(y.iter())
                    .all(|(u, v)| u.to_bits() == v.to_bits()),
                "particle {} differs: {x:?} vs {y:?}",
                pa.id[k]
            );
        }
        if !pa.orientation.is_empty() {
            assert_eq!(pa.orientation[k].coords, pb.orientation[k].coords);
        }
    }
}

#[test]
fn one_two_and_three_threads_give_identical_bits() {
    let steps = 3000;
    let mut one = column(1, true, 0.5);
    let mut two = column(2, true, 0.5);
    let mut three = column(3, true, 0.5);
    assert!(one.particles().len() > 2048, "need several parallel chunks");
    one.step(steps).unwrap();
    two.step(steps).unwrap();
    three.step(steps).unwrap();
    assert!(one.stats().rebuilds > 2 && one.stats().sorts > 1);
    assert!(!one.contacts().is_empty());
    assert_identical(&one, &two);
    assert_identical(&one, &three);
}

/// The mixed-precision kernel is deterministic too: each contact is evaluated alone in f32 and
/// the sums keep their f64 order. It is a different arithmetic, so its bits differ from f64's.
#[test]
fn mixed_precision_gives_identical_bits_for_any_thread_count() {
    for friction in [0.5, 0.0] {
        let mut one = column_in(Precision::Mixed, 1, false, friction);
        let mut two = column_in(Precision::Mixed, 2, false, friction);
        let mut three = column_in(Precision::Mixed, 3, false, friction);
        let mut f64_path = column_in(Precision::F64, 1, false, friction);
        for s in [&mut one, &mut two, &mut three, &mut f64_path] {
            s.step(2000).unwrap();
        }
        assert!(one.stats().rebuilds > 2 && !one.contacts().is_empty());
        assert_identical(&one, &two);
        assert_identical(&one, &three);
        let differ = (0..one.particles().len())
            .any(|k| one.particles().vel[k] != f64_path.particles().vel[k]);
        assert!(
            differ,
            "mixed precision gave f64's bits: is the mixed kernel running?"
        );
    }
}

#[test]
fn frictionless_parallel_is_identical_too() {
    let mut one = column(1, false, 0.0);
    let mut two = column(2, false, 0.0);
    one.step(2000).unwrap();
    two.step(2000).unwrap();
    assert_identical(&one, &two);
}

/// A bed of 900 spheres landing on a plane: the plane lists all of them (they stay within the
/// skin of it), more than the 256 entries of one parallel piece, and the result must still be
/// that of one thread.
#[test]
fn a_long_wall_list_in_parallel_is_identical_too() {
    let bed = |threads: usize| {
        let mut cfg = SceneConfig::new(material(0.5, 0.5, false), 1e-6);
        cfg.walls
            .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
        let mut sim = Simulation::new(cfg, threads).unwrap();
        let a = 2.05 * R;
        let mut init = Vec::new();
        for ix in 0..30 {
            for iy in 0..30 {
                let k = (ix * 30 + iy) as f64;
                init.push(ParticleInit {
                    velocity: Vec3::new(0.1 * (k * 0.37).sin(), 0.1 * (k * 0.71).cos(), -0.05),
                    angular_velocity: Vec3::new(0.0, 20.0 * (k * 0.13).sin(), 0.0),
                    ..ParticleInit::at_rest(Vec3::new(ix as f64 * a, iy as f64 * a, R), R)
                });
            }
        }
        sim.add_particles(&init).unwrap();
        sim
    };
    let (mut one, mut two) = (bed(1), bed(2));
    // The first impacts, step by step (the contacts last ~77 steps), then the bounces.
    let mut most = 0;
    for _ in 0..200 {
        one.step(1).unwrap();
        two.step(1).unwrap();
        most = most.max(one.contacts().iter().filter(|c| c.j == -1).count());
    }
    assert!(
        most > 600,
        "at most {most} spheres touched the plane at once"
    );
    one.step(1300).unwrap();
    two.step(1300).unwrap();
    let top = one.particles().pos.iter().map(|x| x.z).fold(0.0, f64::max);
    assert!(top < 1.1 * R, "a sphere left the plane's list (z = {top})");
    assert_identical(&one, &two);
}
