//! A scene's configuration without its particles ([`SceneConfig`]), the run-time guards
//! ([`Safeguards`]) and the initial state of an added particle ([`ParticleInit`]).

use super::*;

/// Everything about a scene except its particles.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneConfig {
    /// Contact material of particles and walls.
    pub material: Material,
    /// Time step, s.
    pub dt: f64,
    /// Gravitational acceleration, m/s².
    pub gravity: Vec3,
    /// Integrate orientation quaternions (only needed when orientations are output).
    pub track_orientation: bool,
    /// Verlet skin as a fraction of the largest particle diameter (0.1–0.3 is typical).
    pub skin_fraction: f64,
    /// Steps between spatial re-sorts of particle storage (0 = never).
    pub sort_interval: u64,
    /// Walls, in the order their forces are added.
    pub walls: Vec<Wall>,
    /// Arithmetic of the pair kernel: f64, or mixed precision (the law in f32 on pair-relative
    /// quantities; see [`crate::precision`]).
    pub precision: crate::Precision,
}

impl SceneConfig {
    /// A scene with `material` and time step `dt`, gravity −10 m/s² along z, no walls.
    pub fn new(material: Material, dt: f64) -> Self {
        SceneConfig {
            material,
            dt,
            gravity: Vec3::new(0.0, 0.0, -10.0),
            track_orientation: false,
            skin_fraction: 0.1,
            sort_interval: 1000,
            walls: Vec::new(),
            precision: crate::Precision::F64,
        }
    }

    /// Validates the scene parameters.
    pub fn validate(&self) -> Result<()> {
        self.material.validate()?;
        crate::error::check_positive("dt", self.dt)?;
        for (k, g) in self.gravity.iter().enumerate() {
            check_range(
                &format!("gravity[{k}]"),
                *g,
                f64::MIN,
                f64::MAX,
                "a finite number",
            )?;
        }
        check_range(
            "skin_fraction",
            self.skin_fraction,
            0.0,
            10.0,
            "0 <= skin_fraction <= 10",
        )?;
        for w in &self.walls {
            w.validate()?;
        }
        Ok(())
    }
}

/// Run-time guards of a simulation, set with [`Simulation::set_safeguards`] (the defaults suit
/// most scenes). Kept apart from [`SceneConfig`] so that scenes written as struct literals keep
/// compiling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Safeguards {
    /// Steps between scans of positions, velocities and angular velocities for NaN/inf during
    /// [`Simulation::step`] (a scan also precedes every neighbour-list rebuild, so an infinite
    /// position, which forces a rebuild, is caught in the step it appears). A scan costs ~2 ns
    /// per particle, about 5 % of a step of a dense packing, so the default of 100 costs ~5e-4
    /// of the run. At least 1. Not part of [`crate::EngineState`]: a restored simulation has the
    /// defaults until it is given others.
    pub health_interval: u64,
    /// Largest overlap accepted by [`Simulation::add_particles`] between a new sphere and another
    /// sphere (new or present) or a wall, as a fraction of the smaller radius. Default 0.05:
    /// far above the static overlap of a settled packing (m g / k_n per layer, ~1e-5 of r for the
    /// paper's beads) and far below what an overlapping random placement produces. Finite, >= 0.
    pub max_initial_overlap: f64,
}

impl Default for Safeguards {
    fn default() -> Self {
        Safeguards {
            health_interval: 100,
            max_initial_overlap: 0.05,
        }
    }
}

impl Safeguards {
    /// Validates the guards.
    pub fn validate(&self) -> Result<()> {
        if self.health_interval == 0 {
            return Err(DemError::invalid(
                "safeguards.health_interval",
                self.health_interval,
                "an integer >= 1",
            ));
        }
        check_range(
            "safeguards.max_initial_overlap",
            self.max_initial_overlap,
            0.0,
            f64::INFINITY,
            "a finite number >= 0 (fraction of the smaller radius)",
        )
    }
}

/// Initial state of one particle (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleInit {
    /// Centre, m.
    pub position: Vec3,
    /// Velocity, m/s.
    pub velocity: Vec3,
    /// Angular velocity, rad/s.
    pub angular_velocity: Vec3,
    /// Radius, m.
    pub radius: f64,
}

impl ParticleInit {
    /// A sphere of radius `radius` at rest at `position`.
    pub fn at_rest(position: Vec3, radius: f64) -> Self {
        ParticleInit {
            position,
            velocity: Vec3::zeros(),
            angular_velocity: Vec3::zeros(),
            radius,
        }
    }
}
