//! The simulation: a scene (material, walls, gravity, Δt) plus particles, advanced by a visible
//! pipeline each step:
//!
//! 1. integrator: half kick, drift, rotation (`integrator`);
//! 2. broad phase: rebuild the Verlet list when the largest displacement exceeds half the skin,
//!    carrying contact history by particle id, and every `sort_interval` steps re-sort storage by
//!    cell (`neighbor`, `history`);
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
//! This file holds the scene, the API and the step loop; the rest of [`Simulation`]'s methods are
//! in one file per concern: `checkpoint` (the engine state out and back in), `relaxation`
//! (overlap checks of added spheres, relaxing a packing) and `diagnostics` (health, energy,
//! contacts, momenta, memory).

use crate::error::{check_range, DemError, Result};
use crate::forces::{self, PairGamma, PairInputs, PairOutputs, Scratch, WallInputs, WallList};
use crate::history;
use crate::material::{
    check_tangential_time_step, check_time_step, reduced_mass, ContactLaw, ContactTimes, Material,
    TimeStepVerdict,
};
use crate::neighbor::{self, CellGrid, NeighborList};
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
mod diagnostics;
mod relaxation;

pub use crate::neighbor::BroadPhaseStats;
use crate::observer::NoObserver;
pub use crate::observer::{PlaneCandidate, PlaneWatch, Relocation, StepObserver};
pub use diagnostics::{Energy, Health, NonFiniteValue};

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

/// One contact of the current state, for output and diagnostics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactRecord {
    /// Id of the particle.
    pub i: u32,
    /// Id of the partner particle, or the wall's kind code (−1 plane, −2 cylinder, −3 plate).
    pub j: i64,
    /// Index of the wall in the scene (for wall contacts).
    pub wall: Option<usize>,
    /// Overlap δ, m.
    pub overlap: f64,
    /// Normal force on i (positive = repulsive), N.
    pub fn_mag: f64,
    /// Magnitude of the tangential force, N.
    pub ft_mag: f64,
}

/// A DEM simulation of spheres.
pub struct Simulation {
    cfg: SceneConfig,
    law: ContactLaw,
    friction: bool,
    particles: Particles,
    list: NeighborList,
    pair_gamma: PairGamma,
    pair_hist: Vec<Vec3>,
    wall_lists: Vec<WallList>,
    ref_pos: Vec<Vec3>,
    bounds: Vec<usize>,
    list_valid: bool,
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
    /// History to restore at the next rebuild instead of the current lists' (set by
    /// [`Simulation::from_state`]).
    pending_history: Option<(history::SavedHistory, Vec<history::SavedHistory>)>,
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
        Ok(Simulation {
            friction: cfg.material.has_friction(),
            wall_lists: vec![WallList::default(); cfg.walls.len()],
            cfg,
            law,
            particles: Particles::default(),
            list: NeighborList::default(),
            pair_gamma: PairGamma::default(),
            pair_hist: Vec::new(),
            ref_pos: Vec::new(),
            bounds: vec![0],
            list_valid: false,
            forces_valid: false,
            steps: 0,
            time_base: 0.0,
            steps_base: 0,
            last_sort_step: 0,
            min_mass: f64::INFINITY,
            threads,
            pool,
            scratch: Scratch::default(),
            watch: PlaneWatch::default(),
            stats: BroadPhaseStats::default(),
            pending_history: None,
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
        self.pair_hist.iter_mut().for_each(|h| *h *= factor);
        for wl in &mut self.wall_lists {
            wl.hist.iter_mut().for_each(|h| *h *= factor);
        }
        if let Some((pairs, walls)) = &mut self.pending_history {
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
            pairs: self.list.len(),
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

    /// Adds spheres (all validated first: on error nothing is added). Returns their ids.
    ///
    /// A sphere that overlaps another sphere (of the batch or already present) or a wall by more
    /// than [`Safeguards::max_initial_overlap`] of the smaller radius is refused with
    /// [`DemError::InitialOverlap`], naming both and the overlap; see
    /// [`Simulation::add_particles_with`] to add overlapping spheres and relax them.
    pub fn add_particles(&mut self, init: &[ParticleInit]) -> Result<Vec<u32>> {
        self.add_particles_with(init, OverlapPolicy::Refuse)
    }

    /// Adds spheres with the given overlap policy (all validated first: on error nothing is
    /// added). Returns their ids. With [`OverlapPolicy::Allow`] the positions are taken as they
    /// are; call [`Simulation::relax_overlaps`] before stepping when they overlap much, since an
    /// overlap δ releases ½ k_n δ² of elastic energy within one contact time.
    pub fn add_particles_with(
        &mut self,
        init: &[ParticleInit],
        overlaps: OverlapPolicy,
    ) -> Result<Vec<u32>> {
        let mut min_mass = self.min_mass;
        for (k, p) in init.iter().enumerate() {
            let field = |q: &str| format!("particles[{k}].{q}");
            for (q, v) in [
                ("position", &p.position),
                ("velocity", &p.velocity),
                ("angular_velocity", &p.angular_velocity),
            ] {
                if !v.iter().all(|c| c.is_finite()) {
                    return Err(DemError::invalid(
                        field(q),
                        format!("{:?}", v.as_slice()),
                        "finite components",
                    ));
                }
            }
            let mass = self
                .cfg
                .material
                .checked_sphere_mass(&field("radius"), p.radius)?;
            min_mass = min_mass.min(mass);
        }
        let old = self.min_mass;
        self.min_mass = min_mass;
        if let Err(e) = self.time_step_verdict() {
            self.min_mass = old;
            return Err(e);
        }
        if overlaps == OverlapPolicy::Refuse {
            if let Err(e) = self.check_initial_overlaps(init) {
                self.min_mass = old;
                return Err(e);
            }
        }
        let orient = self.cfg.track_orientation;
        let mut ids = Vec::with_capacity(init.len());
        for p in init {
            let mass = self.cfg.material.sphere_mass(p.radius);
            let id = self.particles.push(
                p.position,
                p.velocity,
                p.angular_velocity,
                p.radius,
                mass,
                orient,
            );
            // A particle added mid-run feels gravity until its first force evaluation.
            let k = self.particles.len() - 1;
            self.particles.force[k] = self.cfg.gravity * mass;
            ids.push(id);
        }
        self.list_valid = false;
        Ok(ids)
    }

    /// Moves particle `id` to `position` with velocity `velocity` and zero spin, clearing its
    /// contact history (re-insertion). Its force until the next evaluation is gravity alone.
    ///
    /// The lists are edited, not rebuilt: the sphere's reference position becomes its new one,
    /// its pairs become those of that position against the others' reference positions, and its
    /// wall entries those of its new distance to each wall. That is the list a build at the
    /// reference positions gives, slot for slot, so the Verlet argument holds for the new
    /// position as for a build (until some particle has moved s/2 from its reference, which
    /// triggers the next rebuild, no gap closes by more than s), and a checkpoint, whose restore
    /// rebuilds from the reference positions, resumes bit for bit. A sphere put within a skin of
    /// a two-sided wall (the orifice plate, whose entries remember a face) falls back to a
    /// rebuild at the next step, as does any relocation while the lists are stale.
    pub fn relocate(&mut self, id: u32, position: Vec3, velocity: Vec3) -> Result<()> {
        let k = self
            .particles
            .index_of(id)
            .ok_or_else(|| DemError::invalid("id", id, "the id of a particle in the scene"))?;
        for (q, v) in [("position", &position), ("velocity", &velocity)] {
            if !v.iter().all(|c| c.is_finite()) {
                return Err(DemError::invalid(
                    q,
                    format!("{:?}", v.as_slice()),
                    "finite components",
                ));
            }
        }
        let in_place = self.list_valid && self.can_edit_lists(k, &position);
        let p = &mut self.particles;
        p.pos[k] = position;
        p.vel[k] = velocity;
        p.omega[k] = Vec3::zeros();
        p.force[k] = self.cfg.gravity * p.mass[k];
        p.torque[k] = Vec3::zeros();
        if in_place {
            self.reinsert_in_lists(k, position);
            self.timings.relocations_in_place += 1;
        } else {
            if self.friction && self.list_valid {
                // The rebuild carries history by id: the sphere's must not come along.
                let l = &self.list;
                let own = l.start[k] as usize..l.start[k + 1] as usize;
                let incoming = &l.t_slot[l.t_start[k] as usize..l.t_start[k + 1] as usize];
                for s in own.chain(incoming.iter().map(|&s| s as usize)) {
                    self.pair_hist[s] = Vec3::zeros();
                }
                for wl in &mut self.wall_lists {
                    if let Ok(e) = wl.particle.binary_search(&(k as u32)) {
                        wl.hist[e] = Vec3::zeros();
                    }
                }
            }
            self.list_valid = false;
            self.timings.relocations_rebuilt += 1;
        }
        Ok(())
    }

    /// Whether the lists can take particle `k` at `x` by an edit: they were built with a skin,
    /// for these particles, and no two-sided wall is within a skin of `x`.
    fn can_edit_lists(&self, k: usize, x: &Vec3) -> bool {
        let skin = self.list.skin;
        let rk = self.particles.radius[k];
        self.ref_pos.len() == self.particles.len()
            && skin.is_finite()
            && skin > 0.0
            && self
                .cfg
                .walls
                .iter()
                .all(|w| !w.is_two_sided() || w.contact(x, 0).0 - rk >= skin)
    }

    /// Puts particle `k`, now at `x`, into the lists in place of its old entries
    /// ([`Simulation::relocate`]): its pairs by [`neighbor::partners_of`] at the reference
    /// positions, the per-slot arrays carried over (the new pairs start without history), and
    /// its wall entries by the build's own test, in storage order.
    fn reinsert_in_lists(&mut self, k: usize, x: Vec3) {
        self.ref_pos[k] = x;
        let skin = self.list.skin;
        let p = &self.particles;
        let (lower, upper) = neighbor::partners_of(&self.ref_pos, &p.radius, skin, k);
        let edit = self.list.replace_particle(k, &lower, &upper);
        if let PairGamma::PerSlot(g) = &mut self.pair_gamma {
            let mut carried = edit.apply(g, 0.0);
            for s in edit.fresh_slots() {
                let (i, j) = (self.list.row[s] as usize, self.list.j[s] as usize);
                carried[s] = self
                    .law
                    .gamma_n(crate::material::reduced_mass(p.mass[i], p.mass[j]));
            }
            *g = carried;
        }
        if self.friction {
            self.pair_hist = edit.apply(&self.pair_hist, Vec3::zeros());
        }
        self.scratch.edit(&edit, self.friction);
        let (rk, mass) = (p.radius[k], p.mass[k]);
        for (wall, wl) in self.cfg.walls.iter().zip(self.wall_lists.iter_mut()) {
            let near = wall.contact(&x, 0).0 - rk < skin;
            wl.reinsert(k as u32, near, self.law.gamma_n(mass));
        }
    }

    /// Replaces the contact material (e.g. the discharge material after a damped fill). Friction
    /// must stay on (or off), since that decides what the scene stores, and the density must stay
    /// the same; the time step is checked against the new contact times. Pair history is kept.
    pub fn set_material(&mut self, material: Material) -> Result<()> {
        material.validate()?;
        if material.has_friction() != self.friction {
            return Err(DemError::invalid(
                "material.friction",
                material.friction,
                if self.friction {
                    "> 0 (the scene was built with friction)"
                } else {
                    "0 (the scene was built frictionless)"
                },
            ));
        }
        if material.density != self.cfg.material.density {
            return Err(DemError::invalid(
                "material.density",
                material.density,
                format!(
                    "{} (particle masses are fixed when particles are added)",
                    self.cfg.material.density
                ),
            ));
        }
        let old = self.cfg.material;
        self.cfg.material = material;
        if let Err(e) = self.time_step_verdict() {
            self.cfg.material = old;
            return Err(e);
        }
        self.law = ContactLaw::from_material(&material);
        self.list_valid = false;
        Ok(())
    }

    /// Replaces the walls (e.g. opening the outlet); wall contact history starts afresh.
    pub fn set_walls(&mut self, walls: Vec<Wall>) -> Result<()> {
        for w in &walls {
            w.validate()?;
        }
        self.wall_lists = vec![WallList::default(); walls.len()];
        self.cfg.walls = walls;
        self.list_valid = false;
        Ok(())
    }

    /// Advances `n` steps.
    ///
    /// Fails with [`DemError::NonFinite`] when a position, velocity or angular velocity is found
    /// to be NaN or infinite: scans run every [`Safeguards::health_interval`] steps (counted from
    /// step 0) and before every neighbour-list rebuild, so the error comes at most
    /// `health_interval` steps after the value appeared, and in the same step for an infinite
    /// position. The state is left as it is at detection (for [`Simulation::health`] or
    /// [`Simulation::state`]); the error reports the step counter then, and stepping again fails
    /// again.
    pub fn step(&mut self, n: u64) -> Result<()> {
        self.step_observed(n, &mut NoObserver).map(|_| ())
    }

    /// Advances up to `n` steps like [`Simulation::step`], calling `observer` before and after
    /// every step from inside the engine loop (on the thread that runs the loop, with no thread
    /// pool wake-up per step). The observer may relocate particles after a step (re-insertion)
    /// and may stop the loop early; returns the number of steps taken.
    pub fn step_observed<Obs: StepObserver>(&mut self, n: u64, observer: &mut Obs) -> Result<u64> {
        match (self.friction, self.cfg.track_orientation) {
            (true, true) => self.run::<true, true, Obs>(n, observer),
            (true, false) => self.run::<true, false, Obs>(n, observer),
            (false, true) => self.run::<false, true, Obs>(n, observer),
            (false, false) => self.run::<false, false, Obs>(n, observer),
        }
    }

    fn run<const F: bool, const O: bool, Obs: StepObserver>(
        &mut self,
        n: u64,
        observer: &mut Obs,
    ) -> Result<u64> {
        let pool = self.pool.take();
        let r = match &pool {
            Some(p) => p.install(|| self.run_steps::<F, O, Obs>(n, observer)),
            None => self.run_steps::<F, O, Obs>(n, observer),
        };
        self.pool = pool;
        r
    }

    /// Rebuilds the lists after checking that every position is finite (a rebuild with an
    /// infinite position would give a meaningless grid); on failure the step in progress is
    /// counted and the forces are marked stale.
    fn guarded_rebuild(&mut self, in_step: bool) -> Result<()> {
        if let Some(bad) = self.first_non_finite() {
            if in_step {
                self.steps += 1;
            }
            self.forces_valid = false;
            self.list_valid = false;
            return Err(self.non_finite_error(bad));
        }
        self.rebuild(self.sort_due());
        Ok(())
    }

    fn run_steps<const F: bool, const O: bool, Obs: StepObserver>(
        &mut self,
        n: u64,
        observer: &mut Obs,
    ) -> Result<u64> {
        if !self.forces_valid {
            let mut clock = Instant::now();
            self.guarded_rebuild(false)?;
            timing::lap(&mut clock, &mut self.timings.neighbor_s);
            self.compute_forces::<F>(false, &mut clock);
            self.forces_valid = true;
        }
        let interval = self.guards.health_interval;
        let mut moves: Vec<Relocation> = Vec::new();
        let watched = observer.watched_plane();
        let mut clock = Instant::now();
        for taken in 0..n {
            let start = self.time();
            observer.before_step(&self.particles, start, self.cfg.dt);
            timing::lap(&mut clock, &mut self.timings.observe_before_s);
            let half_skin = 0.5 * self.list.skin;
            let half_skin2 = half_skin * half_skin;
            let max_d2 = match watched {
                Some(z0) => self.kick_drift::<F, O, true>(z0),
                None => self.kick_drift::<F, O, false>(0.0),
            };
            timing::lap(&mut clock, &mut self.timings.integrate_s);
            if watched.is_some() {
                observer.drifted(&self.particles, &self.watch, start, self.cfg.dt);
                timing::lap(&mut clock, &mut self.timings.observe_before_s);
            }
            if !self.list_valid || max_d2 > half_skin2 {
                self.guarded_rebuild(true)?;
                timing::lap(&mut clock, &mut self.timings.neighbor_s);
            }
            self.compute_forces::<F>(true, &mut clock);
            self.kick();
            timing::lap(&mut clock, &mut self.timings.integrate_s);
            self.steps += 1;
            if self.steps % interval == 0 {
                if let Some(bad) = self.first_non_finite() {
                    // Stale forces make the next call scan (and fail) before anything else.
                    self.forces_valid = false;
                    self.list_valid = false;
                    return Err(self.non_finite_error(bad));
                }
            }
            let go = observer.after_step(&self.particles, self.time(), &mut moves);
            for m in moves.drain(..) {
                self.relocate(m.id, m.position, m.velocity)?;
            }
            timing::lap(&mut clock, &mut self.timings.observe_after_s);
            if !go {
                return Ok(taken + 1);
            }
        }
        Ok(n)
    }

    /// The first half kick and the drift; with `W`, also the particles whose path may reach the
    /// plane z = `z0` within the step, into `self.watch` ([`StepObserver::watched_plane`]).
    /// Returns the largest squared displacement since the last build, m².
    fn kick_drift<const F: bool, const O: bool, const W: bool>(&mut self, z0: f64) -> f64 {
        let dt = self.cfg.dt;
        let ref_pos: &[Vec3] = if self.list_valid { &self.ref_pos } else { &[] };
        let p = &mut self.particles;
        let (dv, dw) = self.scratch.half_kicks_for_drift(p.len(), F);
        let watch = &mut self.watch;
        watch.candidates.clear();
        if self.threads == 1 {
            let (d2, lowest) = integrator::kick_drift::<F, O, W>(
                integrator::KickDrift {
                    pos: &mut p.pos,
                    vel: &mut p.vel,
                    omega: &mut p.omega,
                    orientation: &mut p.orientation,
                    force: &p.force,
                    torque: &p.torque,
                    inv_mass: &p.inv_mass,
                    inv_inertia: &p.inv_inertia,
                    ref_pos,
                    dv,
                    dw,
                },
                dt,
                z0,
                0,
                &mut watch.candidates,
            );
            watch.lowest = lowest;
            return d2;
        }
        let n = p.len();
        let b: Vec<usize> = (0..n).step_by(CHUNK).chain(std::iter::once(n)).collect();
        let bo: &[usize] = if O { &b } else { &[0, 0] };
        let mut pos = forces::split_at_bounds(&mut p.pos[..], &b).into_iter();
        let mut vel = forces::split_at_bounds(&mut p.vel[..], &b).into_iter();
        let mut omega = forces::split_at_bounds(&mut p.omega[..], &b).into_iter();
        let mut orient = forces::split_at_bounds(&mut p.orientation[..], bo).into_iter();
        let mut dvs = forces::split_at_bounds(dv, &b).into_iter();
        let bw: &[usize] = if F { &b } else { &[0, 0] };
        let mut dws = forces::split_at_bounds(dw, bw).into_iter();
        let tasks: Vec<integrator::KickDrift<'_>> = (0..b.len() - 1)
            .map(|c| {
                let r = b[c]..b[c + 1];
                integrator::KickDrift {
                    pos: pos.next().unwrap(),
                    vel: vel.next().unwrap(),
                    omega: omega.next().unwrap(),
                    orientation: if O { orient.next().unwrap() } else { &mut [] },
                    force: &p.force[r.clone()],
                    torque: &p.torque[r.clone()],
                    inv_mass: &p.inv_mass[r.clone()],
                    inv_inertia: &p.inv_inertia[r.clone()],
                    ref_pos: if ref_pos.is_empty() { &[] } else { &ref_pos[r] },
                    dv: dvs.next().unwrap(),
                    dw: if F { dws.next().unwrap() } else { &mut [] },
                }
            })
            .collect();
        if !W {
            return tasks
                .into_par_iter()
                .map(|t| integrator::kick_drift::<F, O, false>(t, dt, z0, 0, &mut Vec::new()).0)
                .reduce(|| 0.0, f64::max);
        }
        let pieces: Vec<(f64, f64, Vec<PlaneCandidate>)> = tasks
            .into_par_iter()
            .enumerate()
            .map(|(c, t)| {
                let mut found = Vec::new();
                let (d2, lowest) =
                    integrator::kick_drift::<F, O, true>(t, dt, z0, b[c], &mut found);
                (d2, lowest, found)
            })
            .collect();
        let mut max_d2 = 0.0f64;
        watch.lowest = f64::INFINITY;
        for (d2, lowest, found) in pieces {
            max_d2 = max_d2.max(d2);
            watch.lowest = watch.lowest.min(lowest);
            watch.candidates.extend(found);
        }
        max_d2
    }

    fn kick(&mut self) {
        let dt = self.cfg.dt;
        let p = &mut self.particles;
        if self.threads == 1 {
            integrator::kick(&mut p.vel, &p.force, &p.inv_mass, dt);
        } else {
            p.vel
                .par_chunks_mut(CHUNK)
                .zip(p.force.par_chunks(CHUNK))
                .zip(p.inv_mass.par_chunks(CHUNK))
                .for_each(|((v, f), im)| integrator::kick(v, f, im, dt));
        }
    }

    /// Evaluates the forces of the current positions; `after_drift`: the velocities are those of
    /// the drift just made (half-step), not of the current time (see [`PairInputs::resolve`]).
    /// `clock` is lapped into the pair and the wall timings.
    fn compute_forces<const F: bool>(&mut self, after_drift: bool, clock: &mut Instant) {
        let p = &mut self.particles;
        let inp = PairInputs {
            pos: &p.pos,
            vel: &p.vel,
            omega: &p.omega,
            radius: &p.radius,
            list: &self.list,
            gamma: &self.pair_gamma,
            law: &self.law,
            dt: self.cfg.dt,
            inv_mass: &p.inv_mass,
            inv_inertia: &p.inv_inertia,
            resolve: after_drift,
        };
        let out = PairOutputs {
            force: &mut p.force,
            torque: &mut p.torque,
            hist: &mut self.pair_hist,
            mass: &p.mass,
            gravity: self.cfg.gravity,
        };
        forces::pairs::<F>(&inp, out, &mut self.scratch, &self.bounds, self.threads > 1);
        timing::lap(clock, &mut self.timings.pairs_s);
        let winp = WallInputs {
            pos: &p.pos,
            vel: &p.vel,
            omega: &p.omega,
            radius: &p.radius,
            law: &self.law,
            dt: self.cfg.dt,
            kicks: self.scratch.half_kicks(),
            resolve: after_drift,
        };
        for (wall, wl) in self.cfg.walls.iter().zip(self.wall_lists.iter_mut()) {
            forces::wall_pass::<F>(
                wall,
                wl,
                &winp,
                &mut p.force,
                &mut p.torque,
                self.threads > 1,
            );
        }
        timing::lap(clock, &mut self.timings.walls_s);
    }

    /// The current Verlet list (valid after the first step).
    pub fn neighbor_list(&self) -> &NeighborList {
        &self.list
    }

    /// Rebuilds the neighbour lists now, re-sorting storage by cell when `sort` is set (checkpoints
    /// use this so that a resumed run continues from exactly the same lists).
    pub fn rebuild_neighbors(&mut self, sort: bool) {
        self.rebuild(sort);
    }

    /// Whether the periodic spatial sort is due at this rebuild.
    fn sort_due(&self) -> bool {
        self.cfg.sort_interval > 0
            && (self.stats.sorts == 0 || self.steps >= self.last_sort_step + self.cfg.sort_interval)
    }

    /// Rebuilds the Verlet list and the wall lists (and re-sorts storage when due), carrying the
    /// tangential history by particle id.
    fn rebuild(&mut self, sort: bool) {
        let friction = self.friction;
        let r_max = self.particles.max_radius();
        let skin = self.cfg.skin_fraction * 2.0 * r_max;
        let (saved_pairs, saved_walls) = match self.pending_history.take() {
            Some(saved) => saved,
            None => {
                let pairs = if friction && !self.pair_hist.is_empty() {
                    history::save_pairs(&self.list, &self.pair_hist, &self.particles.id)
                } else {
                    Default::default()
                };
                let walls: Vec<_> = self
                    .wall_lists
                    .iter()
                    .map(|wl| {
                        if friction {
                            history::save_wall(&wl.particle, &wl.hist, &self.particles.id)
                        } else {
                            Default::default()
                        }
                    })
                    .collect();
                (pairs, walls)
            }
        };
        // Faces remembered by two-sided walls, by particle id (before storage is permuted).
        let saved_sides: Vec<Vec<(u32, i8)>> = self
            .wall_lists
            .iter()
            .map(|wl| {
                let mut v: Vec<(u32, i8)> = wl
                    .particle
                    .iter()
                    .zip(&wl.side)
                    .filter(|(_, &s)| s != 0)
                    .map(|(&pi, &s)| (self.particles.id[pi as usize], s))
                    .collect();
                v.sort_unstable();
                v
            })
            .collect();
        let cell = (2.0 * r_max + skin).max(f64::MIN_POSITIVE);
        let mut grid = CellGrid::build(&self.particles.pos, cell);
        if sort {
            let perm = grid.items.clone();
            self.particles.permute(&perm);
            self.scratch.stale_half_kicks();
            grid = CellGrid::build(&self.particles.pos, cell);
            self.last_sort_step = self.steps;
            self.stats.sorts += 1;
        }
        let p = &self.particles;
        self.list = NeighborList::build(&p.pos, &p.radius, skin, &grid);
        self.pair_gamma = PairGamma::build(&self.list, &p.mass, &self.law);
        self.pair_hist = if friction {
            history::restore_pairs(&saved_pairs, &self.list, &p.id)
        } else {
            Vec::new()
        };
        for (((wall, wl), saved), sides) in self
            .cfg
            .walls
            .iter()
            .zip(self.wall_lists.iter_mut())
            .zip(&saved_walls)
            .zip(&saved_sides)
        {
            wl.particle.clear();
            wl.gamma.clear();
            wl.side.clear();
            wl.applied.clear();
            wl.applied_torque.clear();
            let two_sided = wall.is_two_sided();
            for i in 0..p.len() {
                let side = if sides.is_empty() {
                    0
                } else {
                    let id = p.id[i];
                    sides
                        .binary_search_by_key(&id, |e| e.0)
                        .map_or(0, |k| sides[k].1)
                };
                let (dist, _, _) = wall.contact(&p.pos[i], side);
                if dist - p.radius[i] < skin {
                    wl.particle.push(i as u32);
                    wl.gamma.push(self.law.gamma_n(p.mass[i]));
                    if two_sided {
                        wl.side.push(side);
                    }
                }
            }
            wl.hist = if friction {
                history::restore_wall(saved, &wl.particle, &p.id)
            } else {
                Vec::new()
            };
        }
        self.ref_pos.clone_from(&p.pos);
        self.scratch.reset(self.list.len(), friction);
        let n = p.len();
        self.bounds = (0..n).step_by(CHUNK).chain(std::iter::once(n)).collect();
        if self.bounds.len() == 1 {
            self.bounds.push(0);
        }
        self.list_valid = true;
        self.stats.rebuilds += 1;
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
