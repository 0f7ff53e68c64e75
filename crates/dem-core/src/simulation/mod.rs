//! The simulation: a scene (material, walls, gravity, Δt) plus particles, advanced by a visible
//! pipeline each step:
//!
//! 1. integrator: half kick, drift, rotation (`integrator`);
//! 2. broad phase: rebuild the Verlet list when the largest displacement exceeds half the skin,
//!    carrying contact history by particle id, and every `sort_interval` steps re-sort storage by
//!    cell (`contact_lists`, `neighbor`, `history`);
//! 3. narrow phase: pair and wall contact forces (`forces`, `contact`, `walls`);
//! 4. integrator: second half kick.
//!
//! What a scene does not use is compiled out: the kernels are instantiated per combination of
//! `FRICTION` (μ > 0: history, torques and ω updates) and `ORIENT` (orientation output), chosen
//! once per call to [`Simulation::step`]; absent walls have no lists and cost nothing.
//!
//! Guards at the edges ([`Safeguards`]): every input is checked to be finite and in range; spheres
//! added with a large overlap are refused ([`OverlapPolicy`], [`Simulation::relax_overlaps`]);
//! during a run, positions, velocities and angular velocities are scanned for NaN/inf every
//! `health_interval` steps and before every neighbour-list rebuild, and [`Simulation::step`]
//! stops with [`DemError::NonFinite`]; [`Simulation::health`] gives a driver the numbers to watch.
//!
//! This file holds [`Simulation`]'s state and accessors; the rest is in one file per concern:
//! `config` (the scene without its particles, the guards), `step` (the step loop and the
//! rebuild), `edit` (adding and relocating particles, replacing the material or the walls),
//! `checkpoint` (the engine state out and back in), `relaxation` (overlap checks of added
//! spheres, relaxing a packing) and `diagnostics` (health, energy, contacts, momenta, memory).
//! The contact lists the broad phase builds are `crate::contact_lists`.

use crate::contact_lists::ContactLists;
use crate::error::{check_range, DemError, Result};
use crate::forces::{self, PairInputs, PairOutputs, Scratch, WallInputs};
use crate::history;
use crate::material::{
    check_tangential_time_step, check_time_step, reduced_mass, ContactLaw, ContactTimes, Material,
    TimeStepVerdict,
};
use crate::neighbor::{CellGrid, NeighborList};
use crate::overlap::{self, OverlapPolicy, RelaxReport};
use crate::particles::{Particles, Vec3};
use crate::timing::{self, StepTimings};
use crate::walls::Wall;
use crate::{contact, integrator};
use nalgebra::UnitQuaternion;
use rayon::prelude::*;
use std::time::Instant;

use crate::forces::CHUNK;

mod checkpoint;
mod config;
mod diagnostics;
mod edit;
mod relaxation;
mod step;

pub use crate::neighbor::BroadPhaseStats;
use crate::observer::NoObserver;
pub use crate::observer::{PlaneCandidate, PlaneWatch, Relocation, StepObserver};
pub use config::{ParticleInit, Safeguards, SceneConfig};
pub use diagnostics::{ContactRecord, Energy, Health, NonFiniteValue};

/// A DEM simulation of spheres.
pub struct Simulation {
    cfg: SceneConfig,
    law: ContactLaw,
    friction: bool,
    particles: Particles,
    /// The pair and wall lists and what they carry.
    lists: ContactLists,
    forces_valid: bool,
    steps: u64,
    /// Simulated time at step `steps_base` (the time step may change during a run), s.
    time_base: f64,
    steps_base: u64,
    last_sort_step: u64,
    min_mass: f64,
    threads: usize,
    pool: Option<rayon::ThreadPool>,
    scratch: Scratch,
    /// What the last drift found about the observer's watched plane.
    watch: PlaneWatch,
    stats: BroadPhaseStats,
    guards: Safeguards,
    timings: StepTimings,
}
impl Simulation {
    /// Creates an empty simulation of `cfg` run on `threads` threads (1 = no thread pool).
    pub fn new(cfg: SceneConfig, threads: usize) -> Result<Self> {
        cfg.validate()?;
        if threads == 0 || threads > 1024 {
            return Err(DemError::invalid(
                "threads",
                threads,
                "1 <= threads <= 1024",
            ));
        }
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| {
                        DemError::invalid(
                            "threads",
                            threads,
                            format!("a count the OS can start ({e})"),
                        )
                    })?,
            )
        } else {
            None
        };
        let law = ContactLaw::from_material(&cfg.material);
        let mut scratch = Scratch::default();
        scratch.set_precision(cfg.precision);
        Ok(Simulation {
            friction: cfg.material.has_friction(),
            lists: ContactLists::new(cfg.walls.len()),
            cfg,
            law,
            particles: Particles::default(),
            forces_valid: false,
            steps: 0,
            time_base: 0.0,
            steps_base: 0,
            last_sort_step: 0,
            min_mass: f64::INFINITY,
            threads,
            pool,
            scratch,
            watch: PlaneWatch::default(),
            stats: BroadPhaseStats::default(),
            guards: Safeguards::default(),
            timings: StepTimings::default(),
        })
    }

    /// The run-time guards.
    pub fn safeguards(&self) -> Safeguards {
        self.guards
    }

    /// Replaces the run-time guards (validated first).
    pub fn set_safeguards(&mut self, guards: Safeguards) -> Result<()> {
        guards.validate()?;
        self.guards = guards;
        Ok(())
    }

    /// The pair kernel's arithmetic ([`SceneConfig::precision`]).
    pub fn precision(&self) -> crate::Precision {
        self.cfg.precision
    }

    /// The scene.
    pub fn config(&self) -> &SceneConfig {
        &self.cfg
    }

    /// The particles (read-only; storage order may change at rebuilds).
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// Number of threads.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time_base + (self.steps - self.steps_base) as f64 * self.cfg.dt
    }

    /// Changes the time step from now on (e.g. between the stages of a staged fill); the
    /// simulated time continues from its current value. The new Δt is checked against the
    /// contact times like the scene's.
    pub fn set_time_step(&mut self, dt: f64) -> Result<()> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(DemError::invalid("dt", dt, "a finite time > 0 s"));
        }
        let (old, now) = (self.cfg.dt, self.time());
        self.cfg.dt = dt;
        if let Err(e) = self.time_step_verdict() {
            self.cfg.dt = old;
            return Err(e);
        }
        self.time_base = now;
        self.steps_base = self.steps;
        Ok(())
    }

    /// Multiplies every stored tangential elongation ξ (pairs and walls) by `factor`. Changing
    /// k_t to k_t' with `factor` = k_t/k_t' keeps every stored tangential spring force −k_t ξ.
    pub fn scale_tangential_history(&mut self, factor: f64) -> Result<()> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(DemError::invalid("factor", factor, "a finite number > 0"));
        }
        self.lists.history.iter_mut().for_each(|h| *h *= factor);
        for wl in &mut self.lists.walls {
            wl.hist.iter_mut().for_each(|h| *h *= factor);
        }
        if let Some((pairs, walls)) = &mut self.lists.pending_history {
            pairs.scale(factor);
            walls.iter_mut().for_each(|w| w.scale(factor));
        }
        Ok(())
    }

    /// Wall time spent in each stage of the step pipeline in this process (see [`timing`]).
    pub fn timings(&self) -> StepTimings {
        self.timings
    }

    /// Broad-phase counters.
    pub fn stats(&self) -> BroadPhaseStats {
        BroadPhaseStats {
            pairs: self.lists.pairs.len(),
            ..self.stats
        }
    }

    /// Contact time scales of particle–particle and particle–wall contacts for the lightest
    /// particle present (or for a sphere of radius `r` when given).
    pub fn contact_times(&self, r: Option<f64>) -> Option<(ContactTimes, ContactTimes)> {
        let m = match r {
            Some(r) => self.cfg.material.sphere_mass(r),
            None if self.min_mass.is_finite() => self.min_mass,
            None => return None,
        };
        let mat = &self.cfg.material;
        Some((
            mat.contact_times(reduced_mass(m, m)),
            mat.contact_times(reduced_mass(m, f64::INFINITY)),
        ))
    }

    /// Checks Δt against the contacts of the lightest particle (Ok with no particles): the
    /// normal contacts and, with friction, the stability of the tangential springs
    /// ([`crate::material::check_tangential_time_step`]); `dt_max` of the verdict covers both.
    pub fn time_step_verdict(&self) -> Result<Option<TimeStepVerdict>> {
        match self.contact_times(None) {
            None => Ok(None),
            Some((pp, pw)) => {
                let walls = !self.cfg.walls.is_empty();
                let mut types = vec![("particle-particle", pp)];
                if walls {
                    types.push(("particle-wall", pw));
                }
                let mut verdict = check_time_step(self.cfg.dt, &types)?;
                if self.friction {
                    let mat = &self.cfg.material;
                    let mut tangential =
                        vec![("particle-particle", mat.tangential_times(pp.m_eff))];
                    if walls {
                        tangential.push(("particle-wall", mat.tangential_times(pw.m_eff)));
                    }
                    let dt_max = check_tangential_time_step(self.cfg.dt, &tangential)?;
                    verdict.dt_max = verdict.dt_max.min(dt_max);
                }
                Ok(Some(verdict))
            }
        }
    }

    /// Orientation of the particle at storage index `k` (identity when not tracked).
    pub fn orientation(&self, k: usize) -> UnitQuaternion<f64> {
        self.particles
            .orientation
            .get(k)
            .copied()
            .unwrap_or_else(UnitQuaternion::identity)
    }
}
