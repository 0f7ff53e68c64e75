//! Shared helpers of the physics tests.
#![allow(dead_code)]

pub mod contact_model;

use dem_core::{Material, ParticleInit, Precision, SceneConfig, Simulation, Vec3, Wall};

/// The paper's sphere radius, m.
pub const R: f64 = 1.0 / 64.0;

/// The paper material with restitution `e`, friction `mu` and clipping `clip`.
pub fn material(e: f64, mu: f64, clip: bool) -> Material {
    Material {
        restitution: e,
        friction: mu,
        clip_attraction: clip,
        ..Material::paper()
    }
}

/// The pair kernel's arithmetic of the suites that run in either (`stability`): f64, or the
/// mixed precision when the environment sets `DEM_CORE_TEST_PRECISION=mixed` (`scripts/test.sh`
/// runs them both ways).
pub fn test_precision() -> Precision {
    match std::env::var("DEM_CORE_TEST_PRECISION") {
        Ok(p) => Precision::parse("DEM_CORE_TEST_PRECISION", &p).unwrap(),
        Err(_) => Precision::F64,
    }
}

/// `SceneConfig::new(mat, dt)` in [`test_precision`].
pub fn scene(mat: Material, dt: f64) -> SceneConfig {
    SceneConfig {
        precision: test_precision(),
        ..SceneConfig::new(mat, dt)
    }
}

/// A scene without gravity or walls, in [`test_precision`].
pub fn free_scene(mat: Material, dt: f64) -> SceneConfig {
    SceneConfig {
        gravity: Vec3::zeros(),
        ..scene(mat, dt)
    }
}

/// Position of particle `id`.
pub fn pos(sim: &Simulation, id: u32) -> Vec3 {
    let p = sim.particles();
    p.pos[p.index_of(id).unwrap()]
}

/// Velocity of particle `id`.
pub fn vel(sim: &Simulation, id: u32) -> Vec3 {
    let p = sim.particles();
    p.vel[p.index_of(id).unwrap()]
}

/// Angular velocity of particle `id`.
pub fn omega(sim: &Simulation, id: u32) -> Vec3 {
    let p = sim.particles();
    p.omega[p.index_of(id).unwrap()]
}

/// Result of a head-on impact.
pub struct Impact {
    /// Measured restitution: −(normal relative velocity after)/(before).
    pub e: f64,
    /// Number of step ends at which the bodies overlapped.
    pub steps_in_contact: u64,
    /// Largest overlap, m.
    pub max_overlap: f64,
}

/// Head-on impact at relative speed `v0` of two spheres (or one sphere and a plane at z = 0).
pub fn head_on(mat: Material, dt: f64, v0: f64, wall: bool) -> Impact {
    head_on_in(Precision::F64, mat, dt, v0, wall)
}

/// [`head_on`] with the pair kernel in `precision`.
pub fn head_on_in(precision: Precision, mat: Material, dt: f64, v0: f64, wall: bool) -> Impact {
    // Start just before touching (each sphere 0.5 v₀Δt + 1 nm from the contact point).
    let gap = 0.5 * v0 * dt + 1e-9;
    head_on_gap(
        precision,
        mat,
        dt,
        v0,
        wall,
        if wall { gap } else { 2.0 * gap },
    )
}

/// [`head_on`] touching a fraction `phase` ∈ (0, 1) of a step before the end of the second step
/// (the surfaces start (1 + phase) v₀Δt apart).
pub fn head_on_at(mat: Material, dt: f64, v0: f64, wall: bool, phase: f64) -> Impact {
    head_on_gap(Precision::F64, mat, dt, v0, wall, (1.0 + phase) * v0 * dt)
}

/// Head-on impact from a surface separation `gap` (m).
fn head_on_gap(
    precision: Precision,
    mat: Material,
    dt: f64,
    v0: f64,
    wall: bool,
    gap: f64,
) -> Impact {
    let mut cfg = free_scene(mat, dt);
    cfg.precision = precision;
    let mut sim;
    let (a, b);
    if wall {
        cfg.walls
            .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
        sim = Simulation::new(cfg, 1).unwrap();
        let ids = sim
            .add_particles(&[ParticleInit {
                velocity: Vec3::new(0.0, 0.0, -v0),
                ..ParticleInit::at_rest(Vec3::new(0.0, 0.0, R + gap), R)
            }])
            .unwrap();
        a = ids[0];
        b = None;
    } else {
        sim = Simulation::new(cfg, 1).unwrap();
        let ids = sim
            .add_particles(&[
                ParticleInit {
                    velocity: Vec3::new(0.5 * v0, 0.0, 0.0),
                    ..ParticleInit::at_rest(Vec3::new(-R - 0.5 * gap, 0.0, 0.0), R)
                },
                ParticleInit {
                    velocity: Vec3::new(-0.5 * v0, 0.0, 0.0),
                    ..ParticleInit::at_rest(Vec3::new(R + 0.5 * gap, 0.0, 0.0), R)
                },
            ])
            .unwrap();
        a = ids[0];
        b = Some(ids[1]);
    }
    let overlap = |sim: &Simulation| match b {
        None => R - pos(sim, a).z,
        Some(b) => 2.0 * R - (pos(sim, a) - pos(sim, b)).norm(),
    };
    let rel_v = |sim: &Simulation| match b {
        None => -vel(sim, a).z,
        Some(b) => vel(sim, a).x - vel(sim, b).x,
    };
    let mut steps_in_contact = 0;
    let mut max_overlap: f64 = 0.0;
    let mut touched = false;
    let mut apart = 0;
    for _ in 0..1_000_000 {
        sim.step(1).unwrap();
        let d = overlap(&sim);
        if d > 0.0 {
            touched = true;
            steps_in_contact += 1;
            max_overlap = max_overlap.max(d);
        } else if touched {
            // The step after the release applies the closing step's force in its second half
            // kick and in the next step's first: the free velocity is that of the step after it.
            apart += 1;
            if apart == 2 {
                break;
            }
        }
    }
    assert!(touched, "bodies never touched");
    Impact {
        e: -rel_v(&sim) / v0,
        steps_in_contact,
        max_overlap,
    }
}
