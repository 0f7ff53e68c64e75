//! Scene files: the whole silo study in one TOML document (SI units throughout).
//!
//! Every table rejects unknown keys, every value is validated with a message that names the
//! field, the value and the allowed range (the same wording as the engine's errors), and the
//! derived quantities that decide whether a run is sane (masses, damping, contact times, steps per
//! contact, cost) are computed here for `siloflow check`.

use dem_core::material::{check_time_step, reduced_mass};
use dem_core::{Material, Vec3, Wall};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::path::Path;

/// A scene-file error: one line naming the field, the value and the allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct SceneError(pub String);

impl From<dem_core::DemError> for SceneError {
    fn from(e: dem_core::DemError) -> Self {
        SceneError(e.to_string())
    }
}

fn invalid(field: &str, value: impl std::fmt::Display, allowed: &str) -> SceneError {
    SceneError(format!("invalid {field} = {value}: allowed {allowed}"))
}

fn positive(field: &str, v: f64) -> Result<(), SceneError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, v, "a finite number > 0"))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), SceneError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(field, v, "a finite number >= 0"))
    }
}

/// The spheres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesSection {
    /// Number of spheres N (kept constant by re-insertion).
    pub count: usize,
    /// Sphere radius r_p, m.
    pub radius: f64,
}

/// Contact material (particles and walls alike).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSection {
    /// Density, kg/m³.
    pub density: f64,
    /// Normal stiffness k_n, N/m.
    pub kn: f64,
    /// k_t/k_n (paper: 2/7).
    #[serde(default = "default_kt_ratio")]
    pub kt_over_kn: f64,
    /// Normal restitution e ∈ [0, 1].
    pub restitution: f64,
    /// Friction coefficient μ.
    pub friction: f64,
    /// γ_t/γ_n (paper: 1/3).
    #[serde(default = "default_gamma_ratio")]
    pub gamma_t_over_gamma_n: f64,
    /// Clip the attractive normal force.
    #[serde(default)]
    pub clip_attraction: bool,
}

fn default_kt_ratio() -> f64 {
    2.0 / 7.0
}
fn default_gamma_ratio() -> f64 {
    1.0 / 3.0
}

impl MaterialSection {
    /// The engine material.
    pub fn material(&self) -> Material {
        Material {
            density: self.density,
            kn: self.kn,
            kt_over_kn: self.kt_over_kn,
            restitution: self.restitution,
            friction: self.friction,
            gamma_t_over_gamma_n: self.gamma_t_over_gamma_n,
            clip_attraction: self.clip_attraction,
        }
    }
}

/// The container: a vertical cylinder about the z axis with a flat bottom plate at z = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContainerSection {
    /// Cylinder radius R_c, m.
    pub radius: f64,
}

/// The outlet: a circular hole in the bottom plate, centred on the axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutletSection {
    /// Hole radius R, m.
    pub radius: f64,
}

/// Filling: a random granular gas poured with the outlet closed and left to settle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FillSection {
    /// Solid fraction of the initial gas: at most 0.4 for `random` placement, 0.5 for `lattice`.
    #[serde(default = "default_gas_fraction")]
    pub gas_fraction: f64,
    /// How the gas is placed: `random` (the default; rejection sampling, no overlaps) or
    /// `lattice` (a jittered simple-cubic lattice, which reaches denser gases and so a shorter
    /// fall; give it a `gas_speed` so that the lattice's order is lost before the gas lands).
    #[serde(default)]
    pub placement: Placement,
    /// Speed of every gas sphere at the start, in a random direction, m/s (default 0: at rest).
    #[serde(default)]
    pub gas_speed: f64,
    /// Settling ends when the kinetic energy per particle falls below this, J.
    pub ke_threshold: f64,
    /// Settling threshold of the softened stages (all but the last), J per particle; default
    /// `ke_threshold`. A lower value lets the column come to rest where a step is cheaper
    /// (Δt·√soften). It does not spare the last stage its work: each stiffening sets the column
    /// compacting again (docs/physics.md, the fill), and in the 8192-sphere analogue of the
    /// paper's column (`results/paper_R09_fill_attempt/`) 1e-6 J made the fill longer (2.19 s
    /// simulated against 1.32 s).
    #[serde(default)]
    pub soft_ke_threshold: Option<f64>,
    /// Longest settling time, s (the run stops with an error if the column has not settled).
    pub max_time: f64,
    /// Restitution used while filling (more damping settles faster); default: the material's.
    #[serde(default)]
    pub restitution: Option<f64>,
    /// Softening of the first fill stage: the gas is poured with k_n / soften and Δt·√soften
    /// (the same steps per contact), then stiffened in `stages` geometric stages to the scene's
    /// k_n and Δt. 1 (the default) fills at the scene's stiffness.
    #[serde(default = "default_soften")]
    pub soften: f64,
    /// Stiffening stages from k_n / soften to k_n (used when soften > 1).
    #[serde(default = "default_stages")]
    pub stages: u32,
    /// Duration of each stiffening stage's ramp, s: the stiffness grows geometrically from the
    /// previous stage's to this stage's in 16 steps over this time (Δt with it, as k^(−1/2)), so
    /// the packing follows quasi-statically instead of being struck by a sudden stiffening. The
    /// stage ends after it once the kinetic energy per particle is below `ke_threshold` again.
    #[serde(default = "default_stage_time")]
    pub stage_time: f64,
    /// Janssen's stress ratio K used by the fill report's wall-pressure check; default Jaky's
    /// K = 1 − sin(atan μ).
    #[serde(default)]
    pub janssen_k: Option<f64>,
    /// Depth below the highest sphere above which spheres do not count in the settling test, m
    /// (default 0: every sphere counts). The top layers of a poured column carry little
    /// pressure and keep rolling and rearranging long after the bulk has come to rest (in a
    /// 4.4 m column of the paper's spheres 8 r_p wide, the kinetic energy per particle was
    /// 0.3–3e-6 J in the bottom 2 m and 4.6e-4 J in the top 0.4 m when the whole column's mean
    /// reached 1e-4 J); the outlet does not see them,
    /// and the discharge's re-insertion pours onto them anyway.
    #[serde(default)]
    pub settle_below_top: f64,
    /// Largest speed of the settled column as a whole, m/s (default 0: not tested). The column
    /// is cut into layers 10 d thick from the plate up to `settle_below_top` under the highest
    /// sphere, and the last stage ends only once no layer's mean vertical velocity exceeds
    /// `max_layer_speed` in magnitude, up or down. The kinetic energy alone can pass while the
    /// column still moves as a whole: in the 8192-sphere analogue of the paper's column
    /// (`results/paper_R09_fill_attempt/`) the layers at 3–4.5 m were sinking at 4–7 cm/s when
    /// the mean kinetic energy reached 1e-4 J per particle, and in the paper's column itself the
    /// layers at 2–4 m were rising at 1.3–2.7 cm/s, springing back after the last stiffening.
    /// (Read under its former name `max_sink_speed` too, which tested sinking only.)
    #[serde(default, alias = "max_sink_speed")]
    pub max_layer_speed: f64,
    /// Steps per particle–particle contact of every fill stage, at the fill's restitution
    /// (default: none, and stage i takes the scene's Δt scaled by √f_i, so it keeps the scene's
    /// steps per contact). The fill only has to bring a packing to rest; it does not need the
    /// discharge's resolution of each collision, and the second-order dashpot gives the
    /// restitution within 0.2 % at 20 steps per contact (docs/physics.md, the time step). With
    /// this set the last stage keeps the scene's k_n but runs at t_c / steps_per_contact, and
    /// the discharge then continues at `run.dt`. The least accepted value is set by the
    /// stability limit of the fill's damping (16.4 at e = 0.3).
    #[serde(default)]
    pub steps_per_contact: Option<f64>,
}

fn default_gas_fraction() -> f64 {
    0.3
}
fn default_soften() -> f64 {
    1.0
}
fn default_stages() -> u32 {
    2
}
fn default_stage_time() -> f64 {
    0.02
}

/// One stage of the fill: the contact stiffness and time step it runs with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FillStage {
    /// Normal stiffness, N/m.
    pub kn: f64,
    /// Time step, s.
    pub dt: f64,
}

/// How the fill's gas is placed (see [`FillSection::placement`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Placement {
    /// Uniformly random positions without overlap (random sequential addition).
    #[default]
    Random,
    /// A simple-cubic lattice with spacing a = d (π / 6φ)^(1/3), each sphere displaced at random
    /// by up to (a − d)/2 along each axis (so no two overlap).
    Lattice,
}

/// Discharge: the outlet is opened and fallen spheres are re-inserted at the top.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DischargeSection {
    /// A sphere whose centre falls this far below the plate is re-inserted, m.
    pub reinsert_below: f64,
    /// Flow time discarded before sampling starts, s.
    pub transient: f64,
    /// Sampled flow time after the transient, s.
    pub duration: f64,
    /// Tries to find a free position near the surface for one re-inserted sphere before it is
    /// put just above the highest sphere.
    #[serde(default = "default_retries")]
    pub max_insert_attempts: u32,
    /// When false (the default), `transient` and `duration` are upper bounds: the transient ends
    /// at the first check at which the flow so far passes the online steadiness test, and the
    /// sampling ends once W's relative standard error reaches `sampling.target_relative_se` with
    /// at least `sampling.min_configurations` packing snapshots. When true, both windows last
    /// exactly as long as given (the convergence study's window ladder needs this).
    #[serde(default)]
    pub fixed_windows: bool,
}

fn default_retries() -> u32 {
    10_000
}

/// Outlet sampling (docs/physics.md, sampling).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SamplingSection {
    /// Height of the volume-fraction prism above the outlet plane, m (paper: 2 r_p).
    pub prism_height: f64,
    /// Lower face of the prism, m (0: the prism spans z ∈ [0, h]). The shipped scenes use −r_p, a
    /// prism centred on the plane where the velocities are measured: with the prism above the
    /// plate, ρ ∫ φ v 2πr dr overestimates the measured W by ~20 % on the reduced scene (φ is then
    /// taken where the grains are slower and denser), centred it agrees within the errors.
    #[serde(default)]
    pub prism_bottom: f64,
    /// Column width Δx = Δy of the prism grid, m (paper: r_p/26).
    pub column_width: f64,
    /// Interval between packing snapshots, s (paper: 0.1).
    pub snapshot_interval: f64,
    /// Number of radial bins over [0, R].
    pub radial_bins: usize,
    /// Interval of the flow-rate time series, s.
    pub flow_interval: f64,
    /// Sampling stops once W's relative standard error (blocking analysis) is at or below this
    /// (0 = run the whole `discharge.duration`).
    #[serde(default = "default_target_se")]
    pub target_relative_se: f64,
    /// Fewest packing snapshots in the sampling window before the SE target may end it (paper:
    /// 20 configurations, one every 0.1 s).
    #[serde(default = "default_min_configurations")]
    pub min_configurations: u32,
    /// Interval between the φ snapshots of the flux decomposition, s (default 0.01; 0: none).
    /// During sampling, φ is taken in both prisms (the paper's, z ∈ [0, h], and the one centred
    /// on the plane) every this often, and the crossings nearest in time to each snapshot make
    /// its interval; `run.json`'s `flux_decomposition` then separates the position, weighting and
    /// correlation terms of ρ ∫ ⟨φ⟩⟨v⟩ dA (docs/physics.md, sampling). The paper's 0.1 s gives too
    /// few intervals for a covariance.
    #[serde(default = "default_correlation_interval")]
    pub correlation_interval: f64,
}

fn default_correlation_interval() -> f64 {
    0.01
}

fn default_target_se() -> f64 {
    0.02
}
fn default_min_configurations() -> u32 {
    20
}

/// What is written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Interval between particle snapshots written to `particles.parquet`, s (0 = none).
    #[serde(default)]
    pub particle_snapshot_interval: f64,
    /// Interval between checkpoints, s of simulated time (0 = none).
    #[serde(default = "default_checkpoint")]
    pub checkpoint_interval: f64,
    /// Interval between checkpoints, s of wall-clock time (0 = none): at the paper's scale half
    /// a second of simulated time can take an hour.
    #[serde(default = "default_checkpoint_wall")]
    pub checkpoint_wall_interval: f64,
}

fn default_checkpoint() -> f64 {
    1.0
}
fn default_checkpoint_wall() -> f64 {
    600.0
}

/// Time stepping and parallelism.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// Time step Δt, s.
    pub dt: f64,
    /// Seed of the random placement and re-insertion.
    pub seed: u64,
    /// Worker threads.
    #[serde(default = "default_threads")]
    pub threads: usize,
    /// Verlet skin as a fraction of the particle diameter.
    #[serde(default = "default_skin")]
    pub skin_fraction: f64,
    /// Arithmetic of the discharge's pair kernel: `"f64"` (the default) or `"mixed"` (the contact
    /// law in f32 on pair-relative quantities formed in f64, sums in f64; docs/physics.md). The
    /// fill always runs in f64, so scenes that differ only here share one fill. Written to a
    /// scene file only when it is not the default.
    #[serde(default, skip_serializing_if = "is_f64")]
    pub precision: dem_core::Precision,
}

fn is_f64(p: &dem_core::Precision) -> bool {
    *p == dem_core::Precision::F64
}

fn default_threads() -> usize {
    1
}
fn default_skin() -> f64 {
    0.2
}

/// The former name of [`Silo`].
#[deprecated(note = "renamed `Silo`, the name Python gives it")]
pub type Scene = Silo;

/// A silo study's scene: a whole scene file (in Python, `siloflow.Silo`). The engine's own
/// configuration, which it derives, is [`dem_core::SceneConfig`] (`siloflow.SceneConfig`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Silo {
    /// Free-text description (e.g. how the scene departs from the paper).
    #[serde(default)]
    pub description: String,
    /// Gravitational acceleration, m/s² (default (0, 0, −10)).
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// Spheres.
    pub particles: ParticlesSection,
    /// Material.
    pub material: MaterialSection,
    /// Container.
    pub container: ContainerSection,
    /// Outlet.
    pub outlet: OutletSection,
    /// Filling.
    pub fill: FillSection,
    /// Discharge.
    pub discharge: DischargeSection,
    /// Sampling.
    pub sampling: SamplingSection,
    /// Output.
    #[serde(default = "default_output")]
    pub output: OutputSection,
    /// Time stepping.
    pub run: RunSection,
    /// Run-time guard (overlap, energy growth, non-finite values); every key optional.
    #[serde(default)]
    pub guard: crate::guard::GuardSection,
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -10.0]
}
fn default_output() -> OutputSection {
    OutputSection {
        particle_snapshot_interval: 0.0,
        checkpoint_interval: default_checkpoint(),
        checkpoint_wall_interval: default_checkpoint_wall(),
    }
}

/// Quantities derived from a scene, printed by `siloflow check`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Derived {
    /// Particle mass, kg.
    pub mass: f64,
    /// Particle–particle damping γ_n, kg/s.
    pub gamma_n_pp: f64,
    /// Particle–wall damping γ_n, kg/s.
    pub gamma_n_pw: f64,
    /// Particle–particle contact time, s (None when overdamped).
    pub t_c_pp: Option<f64>,
    /// Particle–wall contact time, s.
    pub t_c_pw: Option<f64>,
    /// Fewest steps per contact.
    pub steps_per_contact: f64,
    /// Largest accepted Δt, s.
    pub dt_max: f64,
    /// Warning from the time-step check, if any.
    pub warning: Option<String>,
    /// Height of a settled column at φ = 0.6, m.
    pub column_height: f64,
    /// Simulated time of fill (upper bound) + discharge (upper bounds), s.
    pub simulated_time: f64,
    /// Particle-steps of the run with every phase at its upper bound (the whole fill at the
    /// last fill stage's Δt, the smallest of the fill), millions.
    pub particle_steps: f64,
    /// The fill's stages, softest first.
    pub fill_stages: Vec<FillStage>,
    /// Fewest steps per contact in each fill stage (with the fill's restitution).
    pub fill_steps_per_contact: Vec<f64>,
    /// Expected simulated time of the fill, s: the first stage settles in about 1.75 free-fall
    /// times of the gas's top onto the column (measured: 1.64 s on the paper scene, 0.65 s on the
    /// tiny one), each stiffening stage takes its `stage_time`, and the last one as long again as
    /// the column's compaction after it (0.63 √(H/g), or 1.15 √(H/g) with `fill.max_layer_speed`;
    /// measured on one 4.4 m column).
    pub fill_expected_time: f64,
    /// Expected particle-steps of the fill, millions.
    pub fill_expected_particle_steps: f64,
    /// Expected simulated time of the discharge (transient + sampling) under the stop rules, s.
    pub discharge_expected_time: f64,
    /// Expected particle-steps of the whole run, millions.
    pub expected_particle_steps: f64,
    /// Beverloo estimate of the flow rate (C = 0.58, k = 1.5), kg/s.
    pub beverloo_w: f64,
}

/// Upper bound on the neighbour-list slots per particle at skin fraction `f`: the half Verlet
/// list stores each pair closer than r_i + r_j + skin once, skin = 2 f r for equal spheres
/// (`dem_core`'s skin is `skin_fraction` × the largest diameter). The neighbours of a sphere have
/// their centres within 2r(1 + f), so they and the sphere itself lie inside the ball of radius
/// 2r(1 + f) + r; as they do not overlap, their volume fills at most that ball:
/// (n + 1)·(4/3)πr³ ≤ (4/3)π r³ (3 + 2f)³, so n ≤ (3 + 2f)³ − 1 neighbours, and a pair is one
/// slot for two spheres: ((3 + 2f)³ − 1)/2 (19.2 at f = 0.2; a dense packing has 3.6–3.8).
pub fn slots_per_particle(f: f64) -> f64 {
    ((3.0 + 2.0 * f).powi(3) - 1.0) / 2.0
}

/// The largest particle count the engine can index at skin fraction `f`: ids are u32 with the
/// contacts' partner stored as i32 (negative for walls), so at most 2^31 − 1 particles; and the
/// neighbour list's slots are u32 offsets, so slots_per_particle(f) · count ≤ 2^32 − 1.
pub fn max_particle_count(f: f64) -> usize {
    let by_slots = (u32::MAX as f64 / slots_per_particle(f)).floor() as usize;
    by_slots.min(i32::MAX as usize)
}

impl Silo {
    /// Reads and validates a scene file.
    pub fn from_file(path: &Path) -> Result<Silo, SceneError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SceneError(format!("cannot read scene {}: {e}", path.display())))?;
        Silo::from_toml(&text).map_err(|e| SceneError(format!("{}: {}", path.display(), e.0)))
    }

    /// Parses and validates TOML text.
    pub fn from_toml(text: &str) -> Result<Silo, SceneError> {
        let scene: Silo = toml::from_str(text)
            .map_err(|e| SceneError(e.to_string().trim().replace('\n', " ")))?;
        scene.validate()?;
        Ok(scene)
    }

    /// The scene as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serialises")
    }

    /// Checks every value; the error names the field, the value and the allowed range.
    pub fn validate(&self) -> Result<(), SceneError> {
        if let Some((field, value, allowed)) = self.guard.invalid_entry() {
            return Err(invalid(field, value, allowed));
        }
        for (k, g) in self.gravity.iter().enumerate() {
            if !g.is_finite() {
                return Err(invalid(&format!("gravity[{k}]"), g, "a finite number"));
            }
        }
        let p = &self.particles;
        positive("particles.radius", p.radius)?;
        self.material.material().validate()?;
        positive("container.radius", self.container.radius)?;
        if self.container.radius <= p.radius {
            return Err(invalid(
                "container.radius",
                self.container.radius,
                &format!("> particles.radius = {}", p.radius),
            ));
        }
        non_negative("outlet.radius", self.outlet.radius)?;
        if self.outlet.radius > self.container.radius {
            return Err(invalid(
                "outlet.radius",
                self.outlet.radius,
                &format!("<= container.radius = {}", self.container.radius),
            ));
        }
        let f = &self.fill;
        let (max_fraction, placement) = match f.placement {
            Placement::Random => (0.4, "random"),
            Placement::Lattice => (0.5, "lattice"),
        };
        if !(f.gas_fraction.is_finite() && f.gas_fraction > 0.0 && f.gas_fraction <= max_fraction) {
            return Err(invalid(
                "fill.gas_fraction",
                f.gas_fraction,
                &format!("0 < gas_fraction <= {max_fraction} ({placement} placement)"),
            ));
        }
        non_negative("fill.gas_speed", f.gas_speed)?;
        non_negative("fill.settle_below_top", f.settle_below_top)?;
        non_negative("fill.max_layer_speed", f.max_layer_speed)?;
        positive("fill.ke_threshold", f.ke_threshold)?;
        if let Some(t) = f.soft_ke_threshold {
            positive("fill.soft_ke_threshold", t)?;
        }
        positive("fill.max_time", f.max_time)?;
        if !(f.soften.is_finite() && (1.0..=1e6).contains(&f.soften)) {
            return Err(invalid("fill.soften", f.soften, "1 <= soften <= 1e6"));
        }
        if f.stages == 0 || f.stages > 20 {
            return Err(invalid("fill.stages", f.stages, "1 <= stages <= 20"));
        }
        non_negative("fill.stage_time", f.stage_time)?;
        if let Some(k) = f.janssen_k {
            if !(k.is_finite() && k > 0.0 && k <= 1.0) {
                return Err(invalid("fill.janssen_k", k, "0 < janssen_k <= 1"));
            }
        }
        if let Some(e) = f.restitution {
            if !(0.0..=1.0).contains(&e) {
                return Err(invalid("fill.restitution", e, "0 <= e <= 1"));
            }
        }
        if let Some(n) = f.steps_per_contact {
            if !(n.is_finite() && (1.0..=1e4).contains(&n)) {
                return Err(invalid(
                    "fill.steps_per_contact",
                    n,
                    "1 <= steps_per_contact <= 1e4 (and at least the stability limit of the fill's damping)",
                ));
            }
            if self.fill_contact_time().is_none() {
                return Err(invalid(
                    "fill.steps_per_contact",
                    n,
                    &format!(
                        "only with a contact time, and the fill's restitution e = {} is overdamped (use run.dt)",
                        self.fill_material().restitution
                    ),
                ));
            }
        }
        let d = &self.discharge;
        positive("discharge.reinsert_below", d.reinsert_below)?;
        non_negative("discharge.transient", d.transient)?;
        positive("discharge.duration", d.duration)?;
        if d.max_insert_attempts == 0 {
            return Err(invalid("discharge.max_insert_attempts", 0, ">= 1"));
        }
        let s = &self.sampling;
        positive("sampling.prism_height", s.prism_height)?;
        if !s.prism_bottom.is_finite() {
            return Err(invalid(
                "sampling.prism_bottom",
                s.prism_bottom,
                "a finite number",
            ));
        }
        positive("sampling.column_width", s.column_width)?;
        if self.outlet.radius > 0.0 && self.outlet.radius / s.column_width > 4096.0 {
            return Err(invalid(
                "sampling.column_width",
                s.column_width,
                "at least outlet.radius / 4096",
            ));
        }
        positive("sampling.snapshot_interval", s.snapshot_interval)?;
        non_negative("sampling.correlation_interval", s.correlation_interval)?;
        if s.radial_bins == 0 || s.radial_bins > 10_000 {
            return Err(invalid(
                "sampling.radial_bins",
                s.radial_bins,
                "1 <= radial_bins <= 10000",
            ));
        }
        positive("sampling.flow_interval", s.flow_interval)?;
        // The transient's bound must leave the steadiness test room to pass (docs/physics.md §9).
        let shortest =
            dem_sampling::SteadyCriteria::default().min_intervals as f64 * s.flow_interval;
        if self.outlet.radius > 0.0 && !d.fixed_windows && d.transient < shortest * (1.0 - 1e-9) {
            return Err(invalid(
                "discharge.transient",
                d.transient,
                &format!(
                    ">= {shortest} s, the steadiness test's shortest series ({} intervals x sampling.flow_interval = {} s), or discharge.fixed_windows = true",
                    dem_sampling::SteadyCriteria::default().min_intervals,
                    s.flow_interval
                ),
            ));
        }
        if !(s.target_relative_se.is_finite() && (0.0..1.0).contains(&s.target_relative_se)) {
            return Err(invalid(
                "sampling.target_relative_se",
                s.target_relative_se,
                "0 <= target_relative_se < 1 (0: sample the whole duration)",
            ));
        }
        non_negative(
            "output.particle_snapshot_interval",
            self.output.particle_snapshot_interval,
        )?;
        non_negative(
            "output.checkpoint_interval",
            self.output.checkpoint_interval,
        )?;
        non_negative(
            "output.checkpoint_wall_interval",
            self.output.checkpoint_wall_interval,
        )?;
        positive("run.dt", self.run.dt)?;
        if self.run.threads == 0 || self.run.threads > 1024 {
            return Err(invalid(
                "run.threads",
                self.run.threads,
                "1 <= threads <= 1024",
            ));
        }
        if !(self.run.skin_fraction.is_finite()
            && self.run.skin_fraction > 0.0
            && self.run.skin_fraction <= 2.0)
        {
            return Err(invalid(
                "run.skin_fraction",
                self.run.skin_fraction,
                "0 < skin_fraction <= 2",
            ));
        }
        let f = self.run.skin_fraction;
        let most = max_particle_count(f);
        if p.count == 0 || p.count > most {
            return Err(invalid(
                "particles.count",
                p.count,
                &format!(
                    "1 <= count <= {most} (the engine indexes particles and neighbour-list slots with u32: ids up to 2^31 - 1, and at most ((3 + 2 run.skin_fraction)^3 - 1)/2 = {:.1} slots per particle at run.skin_fraction = {f})",
                    slots_per_particle(f)
                ),
            ));
        }
        // Refuse an unresolved contact before anything runs, in the fill's stages too.
        self.derived()?;
        for (k, st) in self.fill_stages().iter().enumerate() {
            let mut mat = self.fill_material();
            mat.kn = st.kn;
            let m = mat.sphere_mass(p.radius);
            let pp = mat.contact_times(reduced_mass(m, m));
            let pw = mat.contact_times(reduced_mass(m, f64::INFINITY));
            check_time_step(st.dt, &[("particle-particle", pp), ("particle-wall", pw)]).map_err(
                |e| {
                    let from = match self.fill.steps_per_contact {
                        Some(n) => format!("fill.steps_per_contact = {n}: "),
                        None => String::new(),
                    };
                    SceneError(format!(
                        "{from}fill stage {k} (k_n = {:e} N/m, dt = {:e} s): {e}",
                        st.kn, st.dt
                    ))
                },
            )?;
        }
        Ok(())
    }

    /// The fill's stages, softest first; the last one has the scene's k_n. Stage i of
    /// s = `fill.stages` has k_n / soften^(1 − i/s) and Δt · soften^((1 − i/s)/2), so every stage
    /// resolves a contact with the same number of steps: the scene's `run.dt` (the last stage's
    /// Δt), or, with `fill.steps_per_contact = n`, Δt = t_c / n with t_c the particle–particle
    /// contact time of the last stage at the fill's restitution.
    pub fn fill_stages(&self) -> Vec<FillStage> {
        let (kn, soft) = (self.material.kn, self.fill.soften);
        let dt = match (self.fill.steps_per_contact, self.fill_contact_time()) {
            (Some(n), Some(t_c)) => t_c / n,
            // Without a contact time (overdamped) `validate` refuses steps_per_contact.
            _ => self.run.dt,
        };
        if soft <= 1.0 {
            return vec![FillStage { kn, dt }];
        }
        let s = self.fill.stages as f64;
        (0..=self.fill.stages)
            .map(|i| {
                let f = soft.powf(1.0 - i as f64 / s);
                if i == self.fill.stages {
                    FillStage { kn, dt }
                } else {
                    FillStage {
                        kn: kn / f,
                        dt: dt * f.sqrt(),
                    }
                }
            })
            .collect()
    }

    /// The particle–particle contact time at the scene's k_n and the fill's restitution, s (None
    /// when that is overdamped): what `fill.steps_per_contact` divides.
    fn fill_contact_time(&self) -> Option<f64> {
        let mat = self.fill_material();
        let m = mat.sphere_mass(self.particles.radius);
        mat.contact_times(reduced_mass(m, m)).t_c
    }

    /// The contact material while filling: the scene's, with the fill's restitution if given.
    pub fn fill_material(&self) -> Material {
        let mut m = self.material.material();
        if let Some(e) = self.fill.restitution {
            m.restitution = e;
        }
        m
    }

    /// The mass of one sphere of the scene's material and radius, kg.
    pub fn sphere_mass(&self) -> f64 {
        self.material.material().sphere_mass(self.particles.radius)
    }

    /// Gravity vector, m/s².
    pub fn gravity(&self) -> Vec3 {
        Vec3::new(self.gravity[0], self.gravity[1], self.gravity[2])
    }

    /// The container walls with the outlet closed (fill) or open (discharge).
    pub fn walls(&self, open: bool) -> Vec<Wall> {
        Wall::silo(
            self.container.radius,
            if open { self.outlet.radius } else { 0.0 },
        )
    }

    /// Derived quantities and the time-step verdict (an error when Δt does not resolve a contact).
    pub fn derived(&self) -> Result<Derived, SceneError> {
        let mat = self.material.material();
        let r = self.particles.radius;
        let m = mat.sphere_mass(r);
        let pp = mat.contact_times(reduced_mass(m, m));
        let pw = mat.contact_times(reduced_mass(m, f64::INFINITY));
        let verdict = check_time_step(
            self.run.dt,
            &[("particle-particle", pp), ("particle-wall", pw)],
        )
        .map_err(|e| SceneError(format!("run.dt: {e}")))?;
        let n = self.particles.count as f64;
        let vp = 4.0 / 3.0 * PI * r.powi(3);
        let column_height = n * vp / (0.6 * PI * self.container.radius.powi(2));
        let g = self.gravity().norm();
        let d = 2.0 * r;
        let big_d = 2.0 * self.outlet.radius;
        let beverloo_w = if big_d > 1.5 * d {
            0.58 * mat.density * 0.6 * g.sqrt() * (big_d - 1.5 * d).powf(2.5)
        } else {
            0.0
        };
        let has_outlet = self.outlet.radius > 0.0;
        let dis = &self.discharge;
        let discharge_max = if has_outlet {
            dis.transient + dis.duration
        } else {
            0.0
        };
        let simulated_time = self.fill.max_time + discharge_max;
        let stages = self.fill_stages();
        // Fill: 1.75 free-fall times of the gas's top (at gas_fraction) onto the settled column
        // (0.6) for the first stage, then each stiffening stage's shortest time.
        let drop = column_height * (0.6 / self.fill.gas_fraction - 1.0);
        let first = (1.75 * (2.0 * drop / g.max(1e-300)).sqrt()).min(self.fill.max_time);
        // The last stiffening sets the column compacting again (docs/physics.md, the fill): on
        // the one column measured (4.4 m, results/paper_R09_fill_attempt/) the last stage took
        // 0.42 s to pass the kinetic-energy test alone and 0.76 s to stop sinking at 5 mm/s,
        // 0.63 and 1.15 free-fall times √(H/g) of the column; scaled so for others.
        let compaction = if stages.len() > 1 {
            let t_h = (column_height / g.max(1e-300)).sqrt();
            if self.fill.max_layer_speed > 0.0 {
                1.15 * t_h
            } else {
                0.63 * t_h
            }
        } else {
            0.0
        };
        let stiffen: Vec<f64> = stages[1..]
            .iter()
            .enumerate()
            .map(|(i, _)| {
                self.fill.stage_time
                    + if i + 2 == stages.len() {
                        compaction
                    } else {
                        0.0
                    }
            })
            .collect();
        let fill_expected_time = first + stiffen.iter().sum::<f64>();
        let fill_steps = first / stages[0].dt
            + stages[1..]
                .iter()
                .zip(&stiffen)
                .map(|(st, t)| t / st.dt)
                .sum::<f64>();
        // Discharge: the online steadiness test needs at least ten flow intervals; sampling
        // needs its snapshots and the crossings for the SE target (W's relative SE of a count
        // process of rate W/m is about 1/√(crossings)).
        let discharge_expected_time = if !has_outlet {
            0.0
        } else if dis.fixed_windows {
            discharge_max
        } else {
            let transient = dis.transient.min(10.0 * self.sampling.flow_interval);
            let s = &self.sampling;
            let for_se = if s.target_relative_se > 0.0 && beverloo_w > 0.0 {
                m / (beverloo_w * s.target_relative_se.powi(2))
            } else {
                dis.duration
            };
            let for_snapshots = s.min_configurations as f64 * s.snapshot_interval;
            transient + dis.duration.min(for_se.max(for_snapshots))
        };
        Ok(Derived {
            mass: m,
            gamma_n_pp: pp.gamma_n,
            gamma_n_pw: pw.gamma_n,
            t_c_pp: pp.t_c,
            t_c_pw: pw.t_c,
            steps_per_contact: verdict.min_steps_per_contact,
            dt_max: verdict.dt_max,
            warning: verdict.warning,
            column_height,
            simulated_time,
            particle_steps: n
                * (self.fill.max_time / stages[stages.len() - 1].dt + discharge_max / self.run.dt)
                / 1e6,
            fill_steps_per_contact: stages
                .iter()
                .map(|st| {
                    let mut mat = self.fill_material();
                    mat.kn = st.kn;
                    let pp = mat.contact_times(reduced_mass(m, m));
                    let pw = mat.contact_times(reduced_mass(m, f64::INFINITY));
                    check_time_step(st.dt, &[("particle-particle", pp), ("particle-wall", pw)])
                        .map_or(f64::NAN, |v| v.min_steps_per_contact)
                })
                .collect(),
            fill_stages: stages,
            fill_expected_time,
            fill_expected_particle_steps: n * fill_steps / 1e6,
            discharge_expected_time,
            expected_particle_steps: n * (fill_steps + discharge_expected_time / self.run.dt) / 1e6,
            beverloo_w,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reduced() -> String {
        std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenes/reduced_R06.toml"
        ))
        .unwrap()
    }

    #[test]
    fn shipped_scenes_parse_and_validate() {
        for name in [
            "reduced_R05",
            "reduced_R06",
            "reduced_R07",
            "reduced_R08",
            "tiny_R04",
            "paper_R07",
            "paper_R09",
            "paper_R11",
            "paper_R13",
        ] {
            let path = format!("{}/../../scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"));
            let s = Silo::from_file(Path::new(&path)).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(s.derived().unwrap().steps_per_contact > 30.0, "{name}");
        }
    }

    /// A transient bound shorter than the steadiness test's shortest series (10 flow intervals)
    /// could only end at the bound: refused, naming both numbers, unless the windows are fixed
    /// or the scene has no outlet (a fill only).
    #[test]
    fn a_transient_bound_too_short_for_the_steadiness_test_is_refused() {
        let mut s = Silo::from_toml(&reduced()).unwrap();
        s.discharge.transient = 0.5;
        let e = s.validate().unwrap_err().to_string();
        assert_eq!(
            e,
            "invalid discharge.transient = 0.5: allowed >= 1 s, the steadiness test's shortest series (10 intervals x sampling.flow_interval = 0.1 s), or discharge.fixed_windows = true"
        );
        s.sampling.flow_interval = 0.05;
        s.validate().unwrap();
        s.sampling.flow_interval = 0.1;
        s.discharge.transient = 1.0;
        s.validate().unwrap();
        s.discharge.transient = 0.5;
        s.discharge.fixed_windows = true;
        s.validate().unwrap();
        s.discharge.fixed_windows = false;
        s.outlet.radius = 0.0;
        s.validate().unwrap();
    }

    #[test]
    fn paper_scenes_carry_the_paper_parameters() {
        let path = format!("{}/../../scenes/paper_R09.toml", env!("CARGO_MANIFEST_DIR"));
        let s = Silo::from_file(Path::new(&path)).unwrap();
        let rp = 1.0 / 64.0;
        assert_eq!(s.particles.count, 131_072);
        assert_eq!(s.particles.radius, rp);
        assert_eq!(s.container.radius, 32.0 * rp);
        assert_eq!(s.outlet.radius, 9.0 * rp);
        assert_eq!(s.material.kn, 1e8);
        assert_eq!(s.run.dt, 1e-6);
        assert_eq!(s.material.density, 7520.0);
        let d = s.derived().unwrap();
        assert!((d.gamma_n_pp - 164.3).abs() < 0.05 && (d.t_c_pp.unwrap() - 7.70e-5).abs() < 5e-8);
    }

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let text = reduced().replace("[outlet]", "[outlet]\ncolour = \"red\"");
        let e = Silo::from_toml(&text).unwrap_err().0;
        assert!(e.contains("colour"), "{e}");
        let text = reduced().replace("restitution = 0.9", "restitution = 1.7");
        assert_eq!(
            Silo::from_toml(&text).unwrap_err().0,
            "invalid material.restitution = 1.7: allowed 0 <= e <= 1"
        );
        let text = reduced().replace("dt = 1e-5", "dt = 2e-4");
        let e = Silo::from_toml(&text).unwrap_err().0;
        assert!(
            e.starts_with("run.dt: time step dt = 2e-4 s is too large"),
            "{e}"
        );
        let text = reduced().replace("[fill]", "[fill]\nsoft_ke_threshold = -1e-6");
        assert_eq!(
            Silo::from_toml(&text).unwrap_err().0,
            "invalid fill.soft_ke_threshold = -0.000001: allowed a finite number > 0"
        );
        let text = reduced().replace("[sampling]", "[sampling]\ncorrelation_interval = -0.01");
        assert_eq!(
            Silo::from_toml(&text).unwrap_err().0,
            "invalid sampling.correlation_interval = -0.01: allowed a finite number >= 0"
        );
        let text = reduced().replace("radius = 0.09375", "radius = 0.9");
        assert!(Silo::from_toml(&text)
            .unwrap_err()
            .0
            .starts_with("invalid outlet.radius = 0.9"));
    }

    /// The count the engine cannot index is refused, naming the field, the value and the range:
    /// at the shipped skin fraction 0.2, ((3.4)³ − 1)/2 = 19.152 slots per particle, so at most
    /// ⌊(2^32 − 1)/19.152⌋ = 224 256 855 particles; one more is refused, that one passes (the
    /// scene then fails no other check for a count). A wider skin allows fewer: (7³ − 1)/2 = 171
    /// slots at 2.0, ⌊(2^32 − 1)/171⌋ = 25 116 767; the slots always bind before the ids' 2^31 − 1.
    #[test]
    fn a_count_the_engine_cannot_index_is_refused() {
        assert!((slots_per_particle(0.2) - 19.152).abs() < 1e-12);
        let most = max_particle_count(0.2);
        assert_eq!(most, 224_256_855);
        assert_eq!(max_particle_count(2.0), 25_116_767);
        assert!(max_particle_count(1e-12) < i32::MAX as usize);
        let mut s = Silo::from_toml(&reduced()).unwrap();
        s.run.skin_fraction = 0.2;
        s.particles.count = most;
        s.validate().unwrap();
        for bad in [0, most + 1, 1_000_000_000, usize::MAX] {
            s.particles.count = bad;
            let e = s.validate().unwrap_err().0;
            assert!(
                e.starts_with(&format!(
                    "invalid particles.count = {bad}: allowed 1 <= count <= 224256855 (the engine indexes"
                )) && e.contains("19.2 slots per particle at run.skin_fraction = 0.2"),
                "{e}"
            );
        }
    }

    /// `fill.steps_per_contact = n` puts every fill stage at n steps per particle–particle
    /// contact (at the fill's restitution and the stage's stiffness), whatever `run.dt`; the
    /// stages keep their stiffnesses, so the expected fill cost falls by the ratio of the steps
    /// per contact exactly (82.5 at the paper's Δt = 1e-6 s with e = 0.3, t_c = 8.25e-5 s).
    /// Below the stability limit of the fill's damping it is refused, naming the field: at
    /// e = 0.3 (ζ = 0.358) the least is 16.4 (`a_step_refused_by_the_damped_limit_says_so`).
    #[test]
    fn the_fill_can_take_its_own_steps_per_contact() {
        let path = format!("{}/../../scenes/paper_R09.toml", env!("CARGO_MANIFEST_DIR"));
        let mut s = Silo::from_file(Path::new(&path)).unwrap();
        assert_eq!(
            s.fill.steps_per_contact,
            Some(20.0),
            "the paper scenes' setting"
        );
        s.fill.steps_per_contact = None;
        let before = s.derived().unwrap();
        s.fill.steps_per_contact = Some(20.0);
        s.validate().unwrap();
        let after = s.derived().unwrap();
        assert_eq!(after.fill_stages.len(), 3);
        for (k, (a, b)) in before
            .fill_stages
            .iter()
            .zip(&after.fill_stages)
            .enumerate()
        {
            assert_eq!(a.kn, b.kn, "stage {k}");
            assert!(
                (after.fill_steps_per_contact[k] - 20.0).abs() < 1e-9,
                "{after:?}"
            );
        }
        assert_eq!(after.fill_stages[2].kn, s.material.kn);
        let spc = before.fill_steps_per_contact[2];
        assert!((spc - 82.5).abs() < 0.05, "{spc}");
        let ratio = before.fill_expected_particle_steps / after.fill_expected_particle_steps;
        assert!((ratio - spc / 20.0).abs() < 1e-9 * ratio, "{ratio}");
        // run.dt no longer sets the fill's steps.
        s.run.dt = 5e-7;
        assert_eq!(s.derived().unwrap().fill_stages, after.fill_stages);
        s.fill.steps_per_contact = Some(12.0);
        let e = s.validate().unwrap_err().0;
        assert!(
            e.starts_with("fill.steps_per_contact = 12: fill stage 0") && e.contains("16.4"),
            "{e}"
        );
        s.fill.steps_per_contact = Some(0.5);
        assert!(s
            .validate()
            .unwrap_err()
            .0
            .starts_with("invalid fill.steps_per_contact = 0.5: allowed 1 <= steps_per_contact"));
    }

    #[test]
    fn round_trips_through_toml() {
        let s = Silo::from_toml(&reduced()).unwrap();
        assert_eq!(Silo::from_toml(&s.to_toml()).unwrap(), s);
    }
}
