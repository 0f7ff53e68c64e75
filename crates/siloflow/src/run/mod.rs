//! The silo discharge study as a sequence of phases, each with its own checkpointable state:
//!
//! 1. **Fill** ([`fill`]): a random granular gas settles on the closed plate, in stages from a
//!    softened contact to the scene's stiffness; ends with the settled state (the particles,
//!    their contact history and the fill report), which `siloflow fill` writes to disk.
//! 2. **Opening** ([`open`]): the hole opens on a settled state, freshly taken or read back
//!    (`siloflow run --from`); both go through the same restore, so they give the same bits.
//! 3. **Transient**: every sphere that falls `discharge.reinsert_below` under the plate is
//!    re-inserted onto the free surface ([`reinsert`]); the phase ends at the first check at which
//!    the flow so far is steady ([`stop`]), or at `discharge.transient`.
//! 4. **Sampling**: crossings of z = 0 at their exact instant, downward and upward (W and v(r)
//!    are net: down minus up), and packing snapshots in the prism;
//!    ends when W's relative SE reaches `sampling.target_relative_se` with enough snapshots, or at
//!    `discharge.duration`. `discharge.fixed_windows` makes both windows fixed.
//! 5. **Summary** ([`summary`]): v(r), φ(r), W ± SE, W from the profiles, the tables and `run.json`,
//!    which says which rule ended each phase.
//!
//! The per-step work of the discharge (crossings, re-insertion) runs inside the engine loop
//! ([`observer`]). Checkpoints are written every `output.checkpoint_interval` of simulated time
//! and every `output.checkpoint_wall_interval` of wall time; `--resume` continues any phase.

mod checkpoint;
pub use checkpoint::WallClock;
pub mod fill;
mod observer;
pub mod reinsert;
mod stop;
mod summary;
pub mod timing;
pub mod window;

/// Pieces of a fill stage's stiffness ramp (see `Driver::ramp`).
const RAMP_PIECES: u32 = 16;

pub use observer::step_crossings;

use crate::files;
use crate::guard::{GuardState, Verdict};
use crate::lammps::DataSphere;
use crate::rng::Rng;
use crate::scene::{FillStage, Scene, SceneError};
use crate::tables::{self, ParticleColumns};
use dem_core::{EngineState, ParticleInit, SceneConfig, Simulation, StepTimings, Vec3};
use dem_sampling as ds;
use fill::StageLog;
use serde::{Deserialize, Serialize};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;
use timing::Timing;

/// How a run is driven.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output directory.
    pub out: PathBuf,
    /// Threads (overrides `run.threads`).
    pub threads: Option<usize>,
    /// Stop at this simulated time (s) even if the run is not finished; `--resume` continues.
    pub until: Option<f64>,
    /// Show a progress bar on a terminal.
    pub progress: bool,
    /// Set by another thread to stop the run at the next step; a checkpoint of that moment is
    /// written and the summary's status is "interrupted" (continue with `--resume`).
    pub interrupt: Option<Arc<AtomicBool>>,
    /// The clock of the checkpoints by wall time (the system's, unless a test steps it).
    pub wall_clock: checkpoint::WallClock,
}

impl RunOptions {
    /// Options writing into `out` with the scene's thread count, to the end, without progress bar.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        RunOptions {
            out: out.into(),
            threads: None,
            until: None,
            progress: false,
            interrupt: None,
            wall_clock: checkpoint::WallClock::System,
        }
    }
}

/// Phase of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// Pouring and settling with the outlet closed, in stage `stage` of the fill.
    Fill {
        /// Index into [`Scene::fill_stages`].
        stage: u32,
    },
    /// Outlet open, flow not yet sampled.
    Transient,
    /// Outlet open, sampling.
    Sampling,
    /// Finished.
    Done,
}

/// One recorded crossing (serialisable twin of [`ds::Crossing`]): time (s), id, x, y, r (m),
/// vx, vy, vz (m/s), direction (+1 down, −1 up).
///
/// Stored in the checkpoint's JSON as a 9-element array. A checkpoint of an older siloflow has
/// 8-element arrays (downward crossings only) and reads as direction +1, which is what those
/// crossings were; a discharge checkpointed that way is still refused on resume
/// ([`DriverState::net_crossings`]), since its upward crossings before the checkpoint were never
/// recorded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "CrossingWire")]
struct CrossingRec(f64, u32, f64, f64, f64, f64, f64, f64, i8);

/// The layouts a [`CrossingRec`] is read from.
#[derive(Deserialize)]
#[serde(untagged)]
enum CrossingWire {
    Directed(f64, u32, f64, f64, f64, f64, f64, f64, i8),
    DownOnly(f64, u32, f64, f64, f64, f64, f64, f64),
}

impl From<CrossingWire> for CrossingRec {
    fn from(w: CrossingWire) -> Self {
        match w {
            CrossingWire::Directed(t, id, x, y, r, vx, vy, vz, d) => {
                CrossingRec(t, id, x, y, r, vx, vy, vz, d)
            }
            CrossingWire::DownOnly(t, id, x, y, r, vx, vy, vz) => {
                CrossingRec(t, id, x, y, r, vx, vy, vz, ds::DOWN)
            }
        }
    }
}

impl CrossingRec {
    /// Whether this is a downward crossing.
    fn is_down(&self) -> bool {
        self.8 == ds::DOWN
    }
}

impl From<&ds::Crossing> for CrossingRec {
    fn from(c: &ds::Crossing) -> Self {
        CrossingRec(
            c.time,
            c.id as u32,
            c.x,
            c.y,
            c.r,
            c.vx,
            c.vy,
            c.vz,
            c.direction,
        )
    }
}

impl From<&CrossingRec> for ds::Crossing {
    fn from(c: &CrossingRec) -> Self {
        ds::Crossing {
            time: c.0,
            id: c.1 as u64,
            x: c.2,
            y: c.3,
            r: c.4,
            vx: c.5,
            vy: c.6,
            vz: c.7,
            direction: c.8,
        }
    }
}

/// The times (s) and directions (+1 down, −1 up) of `crossings`, for the net flow rates.
fn times_and_directions(crossings: &[CrossingRec]) -> (Vec<f64>, Vec<i8>) {
    crossings.iter().map(|c| (c.0, c.8)).unzip()
}

/// One packing snapshot (serialisable).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct SnapshotRec {
    time: f64,
    /// φ per bin in the scene's prism.
    phi: Vec<f64>,
    columns: Vec<u32>,
    /// φ per bin in the paper's prism (z ∈ [0, h]) and in the one centred on the plane (empty in
    /// a checkpoint of a siloflow that measured the scene's prism only).
    #[serde(default)]
    phi_paper: Vec<f64>,
    #[serde(default)]
    phi_centred: Vec<f64>,
}

/// Which rule ended each phase, and the wall time each took.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct PhaseLog {
    /// The fill's stages.
    fill: Vec<StageLog>,
    /// Why the transient ended.
    transient: Option<String>,
    /// Why the sampling ended.
    sampling: Option<String>,
    /// Wall time of the fill, transient and sampling, s.
    wall_fill_s: f64,
    wall_transient_s: f64,
    wall_sampling_s: f64,
}

/// What a settled state carries besides the engine state (`settled.bin`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Settled {
    /// The scene that was filled (its fill-relevant sections must match the run's).
    scene: Scene,
    /// The fill report.
    report: serde_json::Value,
    /// Which rule ended each stage.
    log: PhaseLog,
    /// The guard's state at the end of the fill.
    guard: GuardState,
    /// Largest overlap ratio seen during the fill.
    max_overlap_ratio: f64,
    /// Wall time and particle-steps of the fill.
    wall_time: f64,
    particle_steps: f64,
}

/// Everything the driver carries between steps (checkpointed next to the engine state).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct DriverState {
    phase: Phase,
    /// Stop once the fill has settled (`siloflow fill`).
    fill_only: bool,
    /// Simulated time at which the current fill stage began, s.
    stage_start: f64,
    /// The fill's stiffness and time step now, while a stiffening stage ramps them (None: those
    /// of the current stage).
    #[serde(default)]
    fill_now: Option<FillStage>,
    /// Time the outlet opened, s (NaN before; stored as null).
    #[serde(with = "nan_as_null")]
    t_open: f64,
    /// Start of the sampling window, s (NaN before).
    #[serde(with = "nan_as_null")]
    t_sample: f64,
    /// End of the sampling window, s (NaN before).
    #[serde(with = "nan_as_null")]
    t_stop: f64,
    rng: [u64; 4],
    crossings: Vec<CrossingRec>,
    snapshots: Vec<SnapshotRec>,
    next_snapshot: f64,
    /// The flux decomposition's φ snapshots, one every `sampling.correlation_interval` during
    /// sampling, at the middle of each interval.
    #[serde(default)]
    fine: Vec<SnapshotRec>,
    /// When the next of them is due, s (f64::MAX: none).
    #[serde(default = "never")]
    next_fine: f64,
    /// Next check of the stop rules and the clog test (every `sampling.flow_interval`), s.
    next_check: f64,
    next_checkpoint: f64,
    next_particle_snapshot: f64,
    particle_snapshots: u32,
    reinsertions: u64,
    max_overlap_ratio: f64,
    /// Wall time and particle-steps of earlier segments of a resumed run.
    wall_time: f64,
    particle_steps: f64,
    /// Why the run stopped early (e.g. "clogged"), if it did.
    status: Option<String>,
    /// The run-time guard's state and events.
    guard: GuardState,
    /// Simulated time of the last checkpoint written, s.
    last_checkpoint: Option<f64>,
    /// Which rule ended each phase.
    log: PhaseLog,
    /// The settled column: its fill report (null before the fill ends).
    fill_report: serde_json::Value,
    /// Wall time and particle-steps of the fill, when the discharge opened a settled state.
    fill_wall_time: f64,
    fill_particle_steps: f64,
    /// Where this run's wall time went, summed over its segments.
    #[serde(default)]
    timing: Timing,
    /// The settled state this run was opened from (`--from`), if any.
    from: Option<PathBuf>,
    /// Whether `crossings` holds the upward crossings too (false in a checkpoint of a siloflow
    /// that recorded downward crossings only; such a discharge is not resumed).
    #[serde(default)]
    net_crossings: bool,
}

fn never() -> f64 {
    f64::MAX
}

/// A run error: bad input (exit code 2) or a failure while running.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Invalid scene or options.
    #[error("{0}")]
    Input(String),
    /// Something failed while running or writing.
    #[error("{0}")]
    Failed(String),
    /// Stopped on request (the checkpoint of that moment is written).
    #[error("{0}")]
    Interrupted(String),
}

impl From<SceneError> for RunError {
    fn from(e: SceneError) -> Self {
        RunError::Input(e.0)
    }
}

impl From<dem_core::DemError> for RunError {
    fn from(e: dem_core::DemError) -> Self {
        RunError::Failed(e.to_string())
    }
}

impl From<ds::SamplingError> for RunError {
    fn from(e: ds::SamplingError) -> Self {
        RunError::Failed(format!("sampling: {e}"))
    }
}

impl From<files::FileError> for RunError {
    fn from(e: files::FileError) -> Self {
        RunError::Failed(e.to_string())
    }
}

/// A number for JSON, null when not finite.
fn nan_as_json(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::Value::Null
    }
}

fn arrow_err(e: arrow::error::ArrowError) -> RunError {
    RunError::Failed(format!("building a table: {e}"))
}

/// JSON has no NaN: store it as null.
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() {
            s.serialize_f64(*x)
        } else {
            s.serialize_none()
        }
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

const CHECKPOINT: &str = "checkpoint.bin";
/// The settled state written by `siloflow fill` (driver part and engine state).
pub const SETTLED_STATE: &str = "settled.bin";
/// The settled particles as a table.
pub const SETTLED_TABLE: &str = "settled.parquet";
/// Stream of the random numbers used for re-insertion (the fill's gas uses the seed itself), so
/// that a discharge's re-insertions depend only on the seed, not on how the fill went.
const REINSERT_STREAM: u64 = 0x005E_ED0F_2E1D_5E27;

/// The engine configuration of a phase.
/// The engine's scene for `phase`; `fill_now`: the stiffness and Δt of a fill stage's ramp.
fn engine_config(scene: &Scene, phase: Phase, fill_now: Option<FillStage>) -> SceneConfig {
    let (material, dt, open) = match phase {
        Phase::Fill { stage } => {
            let st = fill_now.unwrap_or(scene.fill_stages()[stage as usize]);
            let mut m = scene.fill_material();
            m.kn = st.kn;
            (m, st.dt, false)
        }
        _ => (scene.material.material(), scene.run.dt, true),
    };
    SceneConfig {
        material,
        dt,
        gravity: scene.gravity(),
        track_orientation: false,
        skin_fraction: scene.run.skin_fraction,
        sort_interval: 1000,
        walls: scene.walls(open),
    }
}

fn check_threads(threads: usize) -> Result<(), RunError> {
    if threads == 0 || threads > 1024 {
        return Err(RunError::Input(format!(
            "invalid threads = {threads}: allowed 1 <= threads <= 1024"
        )));
    }
    Ok(())
}

fn create_out(out: &Path) -> Result<(), RunError> {
    std::fs::create_dir_all(out)
        .map_err(|e| RunError::Failed(format!("cannot create {}: {e}", out.display())))
}

impl DriverState {
    /// The state at the start of the fill.
    fn new(scene: &Scene, fill_only: bool) -> Self {
        DriverState {
            phase: Phase::Fill { stage: 0 },
            fill_only,
            stage_start: 0.0,
            fill_now: None,
            t_open: f64::NAN,
            t_sample: f64::NAN,
            t_stop: f64::NAN,
            rng: Rng::new(scene.run.seed).state(),
            crossings: Vec::new(),
            snapshots: Vec::new(),
            next_snapshot: f64::MAX,
            fine: Vec::new(),
            next_fine: f64::MAX,
            next_check: f64::MAX,
            next_checkpoint: scene.output.checkpoint_interval,
            next_particle_snapshot: if scene.output.particle_snapshot_interval > 0.0 {
                0.0
            } else {
                f64::MAX
            },
            particle_snapshots: 0,
            reinsertions: 0,
            max_overlap_ratio: 0.0,
            wall_time: 0.0,
            particle_steps: 0.0,
            status: None,
            guard: GuardState::default(),
            last_checkpoint: None,
            log: PhaseLog::default(),
            fill_report: serde_json::Value::Null,
            fill_wall_time: 0.0,
            fill_particle_steps: 0.0,
            from: None,
            timing: Timing::default(),
            net_crossings: true,
        }
    }
}

/// Runs (or resumes) a scene — fill, opening, transient, sampling — writing the outputs into
/// `opts.out`. Returns the summary (`run.json`).
pub fn run(scene: &Scene, opts: &RunOptions, resume: bool) -> Result<serde_json::Value, RunError> {
    start(scene, opts, resume, false, None)
}

/// Runs a scene like [`run`] (or fills it like [`fill`], with `fill_only`), its fill starting
/// from `initial` instead of the granular gas: for example the spheres of a LAMMPS data file
/// ([`crate::lammps::read_data`]). The spheres must be the scene's: `particles.count` of them,
/// each of diameter 2 `particles.radius` and density `material.density`. The fill then settles
/// them as it settles the gas.
pub fn start_from_spheres(
    scene: &Scene,
    opts: &RunOptions,
    fill_only: bool,
    initial: &[DataSphere],
) -> Result<serde_json::Value, RunError> {
    let init = initial_spheres(scene, initial)?;
    start(scene, opts, false, fill_only, Some(init))
}

/// The engine's particles for the spheres of a data file, in ascending atom id, after checking
/// that they are the scene's.
fn initial_spheres(scene: &Scene, spheres: &[DataSphere]) -> Result<Vec<ParticleInit>, RunError> {
    let (n, r, rho) = (
        scene.particles.count,
        scene.particles.radius,
        scene.material.density,
    );
    if spheres.len() != n {
        return Err(RunError::Input(format!(
            "invalid initial state: {} spheres, allowed exactly particles.count = {n}",
            spheres.len()
        )));
    }
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs();
    let mut order: Vec<&DataSphere> = spheres.iter().collect();
    order.sort_unstable_by_key(|s| s.id);
    order
        .into_iter()
        .map(|s| {
            if !close(0.5 * s.diameter, r) {
                return Err(RunError::Input(format!(
                    "invalid initial state: atom id {} has diameter = {} m: allowed 2 particles.radius = {} m",
                    s.id,
                    s.diameter,
                    2.0 * r
                )));
            }
            if !close(s.density, rho) {
                return Err(RunError::Input(format!(
                    "invalid initial state: atom id {} has density = {} kg/m^3: allowed material.density = {rho} kg/m^3",
                    s.id, s.density
                )));
            }
            Ok(ParticleInit {
                velocity: s.velocity,
                angular_velocity: s.angular_velocity,
                ..ParticleInit::at_rest(s.position, r)
            })
        })
        .collect()
}

/// The spheres of the latest state in a run or fill directory `dir` (the newer of its checkpoint
/// and its settled state), with the density of its `scene.toml`, and the file they came from: what
/// `siloflow write-data` writes as a LAMMPS data file.
pub fn latest_spheres(dir: &Path) -> Result<(Vec<DataSphere>, PathBuf, Scene), RunError> {
    let scene = Scene::from_file(&dir.join("scene.toml"))?;
    // The newer of the two (a fill writes both at its end; a run resumed or reopened moves on).
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let path = [CHECKPOINT, SETTLED_STATE]
        .iter()
        .map(|f| dir.join(f))
        .filter_map(|p| modified(&p).map(|t| (t, p)))
        .max_by_key(|(t, _)| *t)
        .map(|(_, p)| p)
        .ok_or_else(|| {
            RunError::Input(format!(
                "{} holds no state ({CHECKPOINT} or {SETTLED_STATE}): is it a siloflow run or fill directory?",
                dir.display()
            ))
        })?;
    // Only the engine part is needed: the driver part is skipped, not decoded.
    let (_, engine): (serde::de::IgnoredAny, EngineState) = checkpoint::read(&path, "read")?;
    let v3 = |a: &[f64; 3]| Vec3::new(a[0], a[1], a[2]);
    let mut spheres: Vec<DataSphere> = (0..engine.id.len())
        .map(|k| DataSphere {
            id: engine.id[k] as u64 + 1,
            kind: 1,
            diameter: 2.0 * engine.radius[k],
            density: scene.material.density,
            position: v3(&engine.pos[k]),
            velocity: v3(&engine.vel[k]),
            angular_velocity: v3(&engine.omega[k]),
        })
        .collect();
    spheres.sort_unstable_by_key(|s| s.id);
    Ok((spheres, path, scene))
}

/// Fills and settles a scene (or resumes a fill) and writes the settled state into `opts.out`
/// (`settled.bin`, `settled.parquet`, `fill.json`), for any number of runs to open with
/// [`run_from`]. Returns the fill report.
pub fn fill(scene: &Scene, opts: &RunOptions, resume: bool) -> Result<serde_json::Value, RunError> {
    start(scene, opts, resume, true, None)
}

fn start(
    scene: &Scene,
    opts: &RunOptions,
    resume: bool,
    fill_only: bool,
    initial: Option<Vec<ParticleInit>>,
) -> Result<serde_json::Value, RunError> {
    let threads = opts.threads.unwrap_or(scene.run.threads);
    check_threads(threads)?;
    create_out(&opts.out)?;
    let (st, sim) = if resume {
        let (st, engine): (DriverState, EngineState) =
            checkpoint::read(&opts.out.join(CHECKPOINT), "resume from")?;
        if st.fill_only != fill_only {
            return Err(RunError::Input(format!(
                "cannot resume {}: it holds a {} (continue it with siloflow {} --resume)",
                opts.out.display(),
                if st.fill_only { "fill" } else { "run" },
                if st.fill_only { "fill" } else { "run" }
            )));
        }
        if !st.net_crossings && matches!(st.phase, Phase::Transient | Phase::Sampling) {
            return Err(RunError::Input(format!(
                "cannot resume {}: its discharge was checkpointed by a siloflow that recorded downward crossings only, and the flow rate is now counted net (down minus up); finish it with the version that wrote it, or start it anew (siloflow run --from its settled state)",
                opts.out.display()
            )));
        }
        let sim = Simulation::from_state(
            engine_config(scene, st.phase, st.fill_now),
            threads,
            &engine,
        )?;
        (st, sim)
    } else {
        files::write_bytes_atomic(&opts.out.join("scene.toml"), scene.to_toml().as_bytes())?;
        let mut st = DriverState::new(scene, fill_only);
        let mut rng = Rng::from_state(st.rng);
        let gas = match initial {
            Some(spheres) => spheres,
            None => fill::granular_gas(scene, &mut rng)?,
        };
        st.rng = rng.state();
        let mut sim = Simulation::new(engine_config(scene, st.phase, None), threads)?;
        sim.add_particles(&gas)?;
        (st, sim)
    };
    Driver::new(scene, opts, threads, st, sim).drive()
}

/// Opens the outlet on the settled state written by [`fill`] into `settled` and runs the
/// discharge into `opts.out`. The settled state must have been filled with the same particles,
/// material, container, gravity and fill settings as `scene`; the outlet, Δt, discharge,
/// sampling, output and seed may differ.
pub fn run_from(
    scene: &Scene,
    opts: &RunOptions,
    settled: &Path,
) -> Result<serde_json::Value, RunError> {
    let threads = opts.threads.unwrap_or(scene.run.threads);
    check_threads(threads)?;
    let (s, engine) = read_settled(scene, settled)?;
    create_out(&opts.out)?;
    files::write_bytes_atomic(&opts.out.join("scene.toml"), scene.to_toml().as_bytes())?;
    let (mut st, sim) = open(scene, &s, &engine, threads, DriverState::new(scene, false))?;
    // The simulation holds the state now: free the file's copy (a quarter of the engine's
    // memory) before the discharge.
    drop((s, engine));
    st.from = Some(settled.to_path_buf());
    Driver::new(scene, opts, threads, st, sim).drive()
}

/// The engine alone at the opening of the settled state in `settled`, configured as a run's
/// discharge starts from it (the scene's open outlet, material and Δt), without the driver: no
/// crossings, re-insertion, guard or outputs. For benchmarks that compare a run's throughput
/// with the engine's on the same state (`benches/discharge.rs`).
pub fn open_engine(scene: &Scene, settled: &Path, threads: usize) -> Result<Simulation, RunError> {
    check_threads(threads)?;
    let (_, engine) = read_settled(scene, settled)?;
    Ok(Simulation::from_state(
        engine_config(scene, Phase::Transient, None),
        threads,
        &engine,
    )?)
}

/// The settled state in `settled`, refused with the differing field named unless it was filled
/// for `scene` (the same particles, material, container, gravity and fill).
fn read_settled(scene: &Scene, settled: &Path) -> Result<(Settled, EngineState), RunError> {
    let (s, engine): (Settled, EngineState) =
        checkpoint::read(&settled.join(SETTLED_STATE), "open the settled state")?;
    if let Some(why) = fill_mismatch(&s.scene, scene) {
        return Err(RunError::Input(format!(
            "cannot open the settled state in {}: {why} (a settled state opens only scenes with the same particles, material, container, gravity and fill)",
            settled.display()
        )));
    }
    Ok((s, engine))
}

/// The first field that differs between the fill-relevant parts of two scenes, as
/// "field = a here, b there".
fn fill_mismatch(filled: &Scene, scene: &Scene) -> Option<String> {
    let part = |s: &Scene| {
        serde_json::json!({
            "gravity": s.gravity,
            "particles": s.particles,
            "material": s.material,
            "container": s.container,
            "fill": s.fill,
        })
    };
    fn diff(path: &str, a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
        match (a, b) {
            (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                x.keys().chain(y.keys()).find_map(|k| {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    let null = serde_json::Value::Null;
                    diff(&p, x.get(k).unwrap_or(&null), y.get(k).unwrap_or(&null))
                })
            }
            _ if a != b => Some(format!(
                "{path} = {b} in the scene, {a} in the settled state"
            )),
            _ => None,
        }
    }
    diff("", &part(filled), &part(scene))
}

/// The discharge's start from a settled state: the simulation restored with the scene's open
/// outlet, material and Δt, the driver state `st` set for the transient.
fn open(
    scene: &Scene,
    s: &Settled,
    engine: &EngineState,
    threads: usize,
    mut st: DriverState,
) -> Result<(DriverState, Simulation), RunError> {
    let sim = Simulation::from_state(
        engine_config(scene, Phase::Transient, None),
        threads,
        engine,
    )?;
    let now = sim.time();
    st.phase = Phase::Transient;
    st.t_open = now;
    st.next_check = now + scene.sampling.flow_interval;
    st.rng = Rng::new(scene.run.seed ^ REINSERT_STREAM).state();
    st.fill_report = s.report.clone();
    st.log.fill = s.log.fill.clone();
    st.log.wall_fill_s = s.log.wall_fill_s;
    st.guard = s.guard.clone();
    st.max_overlap_ratio = s.max_overlap_ratio;
    st.fill_wall_time = s.wall_time;
    st.fill_particle_steps = s.particle_steps;
    Ok((st, sim))
}

/// Progress bar and log lines.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    last: Instant,
}

impl Progress {
    fn new(show: bool) -> Self {
        let bar = (show && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {bar:30} {msg} (ETA {eta})",
                )
                .unwrap(),
            );
            b
        });
        Progress {
            bar,
            last: Instant::now(),
        }
    }

    fn log(&self, msg: String) {
        match &self.bar {
            Some(b) => b.println(msg),
            None => eprintln!("{msg}"),
        }
    }
}

/// The phases' driver: one simulation, one driver state, the loop that advances them.
struct Driver<'a> {
    scene: &'a Scene,
    opts: &'a RunOptions,
    threads: usize,
    st: DriverState,
    sim: Simulation,
    sampler: summary::Sampler,
    progress: Progress,
    /// Wall clock of this segment, and the wall time since the last checkpoint.
    t_wall: Instant,
    checkpoint_timer: checkpoint::CheckpointTimer,
    /// Steps of this segment before the current simulation (a restore starts a new count).
    steps_done: u64,
    steps_at_sim: u64,
    /// The engine's stage timings when they were last added to `st.timing`.
    engine_mark: StepTimings,
    was_interrupted: bool,
}

impl<'a> Driver<'a> {
    fn new(
        scene: &'a Scene,
        opts: &'a RunOptions,
        threads: usize,
        st: DriverState,
        sim: Simulation,
    ) -> Self {
        let steps_at_sim = sim.steps();
        let engine_mark = sim.timings();
        Driver {
            scene,
            opts,
            threads,
            st,
            sim,
            sampler: summary::Sampler::new(scene).expect("a validated scene has a valid sampler"),
            progress: Progress::new(opts.progress),
            t_wall: Instant::now(),
            checkpoint_timer: checkpoint::CheckpointTimer::new(opts.wall_clock),
            steps_done: 0,
            steps_at_sim,
            engine_mark,
            was_interrupted: false,
        }
    }

    fn interrupted(&self) -> bool {
        self.opts
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// Steps of this segment so far.
    fn segment_steps(&self) -> u64 {
        self.steps_done + (self.sim.steps() - self.steps_at_sim)
    }

    /// Steps from now to `t` (at least one), so that the chunk ends within half a step of it.
    fn steps_to(&self, t: f64) -> u64 {
        ((t - self.sim.time()) / self.sim.config().dt)
            .round()
            .max(1.0) as u64
    }

    fn drive(mut self) -> Result<serde_json::Value, RunError> {
        let until = self.opts.until.unwrap_or(f64::INFINITY);
        let n = self.scene.particles.count as f64;
        // Energy scale of the guard: lifting every sphere by one diameter, J.
        let mass = self
            .scene
            .material
            .material()
            .sphere_mass(self.scene.particles.radius);
        let energy_scale =
            n * mass * self.scene.gravity().norm().max(1e-300) * 2.0 * self.scene.particles.radius;
        // A particle snapshot due now (t = 0 of a new run) is taken before the first step.
        self.outputs()?;
        while self.st.phase != Phase::Done && self.sim.time() < until - 0.5 * self.sim.config().dt {
            if self.interrupted() {
                self.was_interrupted = true;
                break;
            }
            let wall0 = Instant::now();
            let phase = self.st.phase;
            match phase {
                Phase::Fill { stage } => self.fill_chunk(stage, until)?,
                Phase::Transient | Phase::Sampling => self.discharge_chunk(until)?,
                Phase::Done => {}
            }
            let dw = wall0.elapsed().as_secs_f64();
            match phase {
                Phase::Fill { .. } => self.st.log.wall_fill_s += dw,
                Phase::Transient => self.st.log.wall_transient_s += dw,
                Phase::Sampling => self.st.log.wall_sampling_s += dw,
                Phase::Done => {}
            }
            let t_guard = Instant::now();
            let verdict = self
                .st
                .guard
                .check(&self.scene.guard, &self.sim, energy_scale);
            self.st.timing.guard_s += t_guard.elapsed().as_secs_f64();
            match verdict {
                Verdict::Go(warnings) => {
                    for w in warnings {
                        self.progress.log(format!("warning: {w}"));
                    }
                }
                Verdict::Stop(reason) => return Err(self.guard_stop(reason)),
            }
            self.outputs()?;
            self.show_progress(until);
        }
        if let Some(b) = &self.progress.bar {
            b.finish_and_clear();
        }
        self.close_segment();
        let complete = self.st.phase == Phase::Done;
        if !complete {
            // Stopped by --until or an interrupt: keep a checkpoint of exactly this moment.
            self.st.last_checkpoint = Some(self.sim.time());
            checkpoint::write(&self.opts.out.join(CHECKPOINT), &self.st, &self.sim.state())?;
        }
        // An outlet that let nothing through during the sampling window is clogged, however
        // short the window (the one-second test during the run needs a longer one).
        if complete
            && self.scene.outlet.radius > 0.0
            && self.st.status.is_none()
            && !self.st.fill_only
        {
            let t0 = self.st.t_sample;
            if !self.st.crossings.iter().any(|c| c.0 >= t0 && c.is_down()) {
                let msg = format!(
                    "clogged: no sphere left through the outlet during the sampling window (t = {t0:.3} s to {:.3} s)",
                    self.sim.time()
                );
                self.progress.log(format!("warning: outlet {msg}"));
                self.st.status = Some(msg);
            }
        }
        if self.was_interrupted && self.st.status.is_none() {
            self.st.status = Some("interrupted".into());
        }
        if self.st.fill_only {
            return Ok(self.fill_summary(complete));
        }
        summary::finish(
            self.scene,
            &summary::Finished {
                st: &self.st,
                sim: &self.sim,
                threads: self.threads,
                complete,
            },
            &self.opts.out,
        )
    }

    /// Adds the engine's stage timings since the last call to `st.timing`.
    fn bank_engine_timings(&mut self) {
        let now = self.sim.timings();
        self.st.timing.add_engine(&now, &self.engine_mark);
        self.engine_mark = now;
    }

    /// Adds this segment's wall time, particle-steps and stage timings to the totals.
    fn close_segment(&mut self) {
        self.bank_engine_timings();
        self.st.wall_time += self.t_wall.elapsed().as_secs_f64();
        self.st.particle_steps += self.segment_steps() as f64 * self.scene.particles.count as f64;
        self.t_wall = Instant::now();
        self.steps_done = 0;
        self.steps_at_sim = self.sim.steps();
    }

    /// One chunk of the fill; ends the stage when its rule is met.
    fn fill_chunk(&mut self, stage: u32, until: f64) -> Result<(), RunError> {
        let scene = self.scene;
        let stages = scene.fill_stages();
        let piece_end = self.ramp(stage, &stages)?;
        let dt = self.sim.config().dt;
        let chunk = ((0.01 / dt).round() as u64).max(1);
        let mut steps = chunk
            .min(scene.guard.interval_steps)
            .min(self.steps_to(until))
            .min(self.steps_to(self.next_output_time()));
        if let Some(t) = piece_end {
            steps = steps.min(self.steps_to(t));
        }
        let flag = self.opts.interrupt.as_deref();
        if let Err(e) = self
            .sim
            .step_observed(steps, &mut observer::Interruptible(flag))
        {
            return Err(self.guard_stop(e.to_string()));
        }
        let now = self.sim.time();
        let ke = fill::settling_energy(&self.sim, scene.fill.settle_below_top);
        let first = stage == 0;
        let last = stage as usize + 1 == stages.len();
        let threshold = if last {
            scene.fill.ke_threshold
        } else {
            scene
                .fill
                .soft_ke_threshold
                .unwrap_or(scene.fill.ke_threshold)
        };
        let sink = fill::layer_speed(
            &self.sim,
            scene.fill.settle_below_top,
            20.0 * scene.particles.radius,
        );
        let at_rest =
            !last || scene.fill.max_layer_speed <= 0.0 || sink < scene.fill.max_layer_speed;
        let settled = ke < threshold
            && at_rest
            && if first {
                now > 0.05
            } else {
                now - self.st.stage_start >= scene.fill.stage_time - 0.5 * dt
            };
        if settled {
            let overlap = self.sim.max_overlap_ratio();
            self.st.max_overlap_ratio = self.st.max_overlap_ratio.max(overlap);
            let s = stages[stage as usize];
            self.st.log.fill.push(StageLog {
                stage,
                kn: s.kn,
                dt: s.dt,
                t_start: self.st.stage_start,
                t_end: now,
                ke_per_particle: ke,
                layer_speed_m_s: sink,
                max_overlap_over_radius: overlap,
                wall_time_s: self.st.log.wall_fill_s
                    - self.st.log.fill.iter().map(|l| l.wall_time_s).sum::<f64>(),
            });
            if (stage as usize) + 1 < stages.len() {
                let next = stages[stage as usize + 1];
                // The next stage ramps the stiffness up from this one's (see `ramp`).
                self.st.fill_now = Some(s);
                self.st.phase = Phase::Fill { stage: stage + 1 };
                self.st.stage_start = now;
                self.progress.log(format!(
                    "fill stage {stage} settled at t = {now:.3} s (kinetic energy {ke:.2e} J per particle, layers moving at most {sink:.1e} m/s); ramping to k_n = {:.3e} N/m, dt = {:.3e} s over {} s",
                    next.kn, next.dt, scene.fill.stage_time
                ));
            } else {
                self.settled(ke)?;
            }
        } else if now >= scene.fill.max_time {
            return Err(RunError::Failed(format!(
                "the column did not settle: kinetic energy {ke:.3e} J per particle, fastest layer {sink:.2e} m/s, after fill.max_time = {} s (thresholds fill.ke_threshold = {:e} J, fill.max_layer_speed = {} m/s)",
                scene.fill.max_time, scene.fill.ke_threshold, scene.fill.max_layer_speed
            )));
        }
        Ok(())
    }

    /// The stiffness ramp of stiffening stage `stage` (≥ 1): over `fill.stage_time` from its
    /// start, k_n grows from the previous stage's k_a to this stage's k_b as
    /// k_a (k_b/k_a)^((j+1)/P) in piece j of P = [`RAMP_PIECES`] (Δt likewise, so the steps per
    /// contact stay the same), each switch made by [`fill::stiffen`] with its energy booked for
    /// the guard. A sudden switch by k_b/k_a = r leaves the packing ½ k_b δ² (1 − 1/r)² per
    /// contact to dissipate, about 8 times its elastic energy for r = 10; a ramp of P pieces
    /// leaves about (ln r / P)² of it per piece. Returns the end of the current piece (None once
    /// the ramp is done).
    fn ramp(&mut self, stage: u32, stages: &[FillStage]) -> Result<Option<f64>, RunError> {
        if stage == 0 {
            return Ok(None);
        }
        let (a, b) = (stages[stage as usize - 1], stages[stage as usize]);
        let current = self.st.fill_now.unwrap_or(b);
        if current.kn >= b.kn {
            return Ok(None);
        }
        let ramp = self.scene.fill.stage_time;
        let dt = self.sim.config().dt;
        let elapsed = self.sim.time() - self.st.stage_start;
        let pieces = RAMP_PIECES as f64;
        let j = if ramp > 0.0 {
            (((elapsed + 0.5 * dt) / ramp) * pieces)
                .floor()
                .clamp(0.0, pieces - 1.0)
        } else {
            pieces - 1.0
        };
        let p = (j + 1.0) / pieces;
        let target = if j + 1.0 >= pieces {
            b
        } else {
            FillStage {
                kn: a.kn * (b.kn / a.kn).powf(p),
                dt: a.dt * (b.dt / a.dt).powf(p),
            }
        };
        if target.kn > current.kn {
            let de = fill::stiffen(&mut self.sim, self.scene, current, target)?;
            self.st.guard.book_input(de);
        }
        self.st.fill_now = if target == b { None } else { Some(target) };
        Ok((ramp > 0.0).then_some(self.st.stage_start + p * ramp))
    }

    /// The fill has settled: take the settled state and either write it (`siloflow fill`) or
    /// open the outlet on it (through the same restore `run --from` uses).
    fn settled(&mut self, ke: f64) -> Result<(), RunError> {
        let scene = self.scene;
        let now = self.sim.time();
        // Count the time from here at the scene's Δt (the restore may use another Δt).
        self.sim.set_time_step(self.sim.config().dt)?;
        let report = fill::report(&self.sim, scene);
        for w in report["warnings"].as_array().into_iter().flatten() {
            self.progress
                .log(format!("warning: {}", w.as_str().unwrap_or_default()));
        }
        self.progress.log(format!(
            "settled at t = {now:.3} s (kinetic energy {ke:.2e} J per particle): top z = {:.4} m, bulk phi = {:.4}, largest overlap {:.2e} r_p",
            report["column_top_m"].as_f64().unwrap_or(f64::NAN),
            report["bulk_phi"].as_f64().unwrap_or(f64::NAN),
            report["max_overlap_over_radius"].as_f64().unwrap_or(f64::NAN),
        ));
        self.close_segment();
        let s = Settled {
            scene: scene.clone(),
            report,
            log: self.st.log.clone(),
            guard: self.st.guard.clone(),
            max_overlap_ratio: self.st.max_overlap_ratio,
            wall_time: self.st.wall_time,
            particle_steps: self.st.particle_steps,
        };
        let engine = self.sim.state();
        self.st.fill_report = s.report.clone();
        if self.st.fill_only {
            checkpoint::write(&self.opts.out.join(SETTLED_STATE), &s, &engine)?;
            write_particles(&self.opts.out.join(SETTLED_TABLE), &self.sim)?;
            self.st.phase = Phase::Done;
            return Ok(());
        }
        let fresh = DriverState {
            wall_time: self.st.wall_time,
            particle_steps: self.st.particle_steps,
            last_checkpoint: self.st.last_checkpoint,
            next_checkpoint: self.st.next_checkpoint,
            next_particle_snapshot: self.st.next_particle_snapshot,
            particle_snapshots: self.st.particle_snapshots,
            timing: self.st.timing,
            ..DriverState::new(scene, false)
        };
        let (st, sim) = open(scene, &s, &engine, self.threads, fresh)?;
        self.st = st;
        self.sim = sim;
        self.steps_at_sim = self.sim.steps();
        self.engine_mark = self.sim.timings();
        self.progress.log(format!("outlet open at t = {now:.3} s"));
        Ok(())
    }

    /// One chunk of the discharge (up to the next check, snapshot, output or `until`), with the
    /// crossings and re-insertions done inside the engine loop; then the snapshot and the
    /// stop rules when due.
    fn discharge_chunk(&mut self, until: f64) -> Result<(), RunError> {
        let scene = self.scene;
        let dt = self.sim.config().dt;
        let bound = self.window_bound();
        let mut next = self
            .st
            .next_check
            .min(bound)
            .min(until)
            .min(self.next_output_time());
        if self.st.phase == Phase::Sampling {
            next = next.min(self.st.next_snapshot).min(self.st.next_fine);
        }
        let steps = self.steps_to(next).min(scene.guard.interval_steps);
        let radius = scene.particles.radius;
        let mass = scene.material.material().sphere_mass(radius);
        let mut rng = Rng::from_state(self.st.rng);
        let mut obs = observer::Discharge {
            plane: (scene.outlet.radius > 0.0).then_some(self.sampler.plane),
            inv_mass: 1.0 / mass,
            mass,
            gravity: scene.gravity(),
            reinsert_below: scene.discharge.reinsert_below,
            container: scene.container.radius,
            radius,
            attempts: scene.discharge.max_insert_attempts,
            rng: &mut rng,
            crossings: &mut self.st.crossings,
            reinsertions: &mut self.st.reinsertions,
            injected: 0.0,
            error: None,
            interrupt: self.opts.interrupt.as_deref(),
            lowest: f64::NEG_INFINITY,
        };
        let stepped = self.sim.step_observed(steps, &mut obs);
        let (injected, error) = (obs.injected, obs.error.take());
        self.st.rng = rng.state();
        self.st.guard.book_input(injected);
        if let Err(e) = stepped {
            return Err(self.guard_stop(e.to_string()));
        }
        if let Some(e) = error {
            return Err(e);
        }
        let now = self.sim.time();
        if self.st.phase == Phase::Sampling && now >= self.st.next_snapshot - 0.5 * dt {
            let t0 = Instant::now();
            if let Some(s) = self.sampler.packing(&self.sim)? {
                self.st.snapshots.push(s);
            }
            self.st.timing.packing_s += t0.elapsed().as_secs_f64();
            self.st.max_overlap_ratio = self.st.max_overlap_ratio.max(self.sim.max_overlap_ratio());
            self.st.next_snapshot += scene.sampling.snapshot_interval;
        }
        if self.st.phase == Phase::Sampling && now >= self.st.next_fine - 0.5 * dt {
            let t0 = Instant::now();
            if let Some(s) = self.sampler.packing(&self.sim)? {
                self.st.fine.push(s);
            }
            self.st.timing.packing_s += t0.elapsed().as_secs_f64();
            while self.st.next_fine <= now + 0.5 * dt {
                self.st.next_fine += scene.sampling.correlation_interval;
            }
        }
        let due = now >= self.st.next_check - 0.5 * dt;
        if due {
            self.st.next_check += scene.sampling.flow_interval;
        }
        if due || now >= bound - 0.5 * dt {
            self.check_rules(now)?;
        }
        Ok(())
    }

    /// End of the current window at its longest: `discharge.transient` after the opening, or
    /// `discharge.duration` after the sampling started, s.
    fn window_bound(&self) -> f64 {
        let d = &self.scene.discharge;
        match self.st.phase {
            Phase::Transient => self.st.t_open + d.transient,
            Phase::Sampling => self.st.t_sample + d.duration,
            _ => f64::INFINITY,
        }
    }

    /// The clog test and the rules that end the transient and the sampling.
    fn check_rules(&mut self, now: f64) -> Result<(), RunError> {
        let scene = self.scene;
        let dt = self.sim.config().dt;
        let st = &mut self.st;
        let has_outlet = scene.outlet.radius > 0.0;
        // A sphere left through the outlet at a downward crossing (one bouncing back up and down
        // at the plane does not keep a clogged outlet open).
        let last = st
            .crossings
            .iter()
            .rev()
            .find(|c| c.is_down())
            .map_or(st.t_open, |c| c.0);
        if has_outlet && now - last > 1.0 && now - st.t_open > 1.0 {
            let msg = format!(
                "clogged: no sphere left through the outlet between t = {last:.3} s and t = {now:.3} s"
            );
            self.progress.log(format!("warning: outlet {msg}"));
            st.status = Some(msg);
            st.t_stop = now;
            st.phase = Phase::Done;
            return Ok(());
        }
        let mass = scene
            .material
            .material()
            .sphere_mass(scene.particles.radius);
        match st.phase {
            Phase::Transient => {
                let why = stop::transient_end(scene, &st.crossings, mass, st.t_open, now, dt)?;
                if let Some(why) = why {
                    self.progress
                        .log(format!("t = {now:.3} s: sampling starts ({why})"));
                    st.log.transient = Some(why);
                    st.t_sample = now;
                    st.phase = Phase::Sampling;
                    // The first snapshot at once, then one every snapshot_interval.
                    let t0 = Instant::now();
                    if let Some(s) = self.sampler.packing(&self.sim)? {
                        st.snapshots.push(s);
                    }
                    st.timing.packing_s += t0.elapsed().as_secs_f64();
                    st.next_snapshot = now + scene.sampling.snapshot_interval;
                    let fine = scene.sampling.correlation_interval;
                    if fine > 0.0 && scene.outlet.radius > 0.0 {
                        st.next_fine = now + 0.5 * fine;
                    }
                }
            }
            Phase::Sampling => {
                let snaps = st
                    .snapshots
                    .iter()
                    .filter(|s| s.time >= st.t_sample - 1e-9)
                    .count();
                let why =
                    stop::sampling_end(scene, &st.crossings, mass, st.t_sample, now, dt, snaps)?;
                if let Some(why) = why {
                    self.progress
                        .log(format!("t = {now:.3} s: sampling ends ({why})"));
                    st.log.sampling = Some(why);
                    st.t_stop = now;
                    st.phase = Phase::Done;
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// The next time at which a particle snapshot or a checkpoint is due, s.
    fn next_output_time(&self) -> f64 {
        let mut t = self.st.next_particle_snapshot;
        if self.scene.output.checkpoint_interval > 0.0 {
            t = t.min(self.st.next_checkpoint);
        }
        t
    }

    /// Particle snapshots and checkpoints that are due (timed as output).
    fn outputs(&mut self) -> Result<(), RunError> {
        let t0 = Instant::now();
        let r = self.due_outputs();
        self.st.timing.output_s += t0.elapsed().as_secs_f64();
        r
    }

    fn due_outputs(&mut self) -> Result<(), RunError> {
        let scene = self.scene;
        let dt = self.sim.config().dt;
        let now = self.sim.time();
        if now >= self.st.next_particle_snapshot - 0.5 * dt {
            let path = self.opts.out.join(format!(
                "particles_{:05}.parquet",
                self.st.particle_snapshots
            ));
            write_particles(&path, &self.sim)?;
            self.st.particle_snapshots += 1;
            while self.st.next_particle_snapshot <= now + 0.5 * dt {
                self.st.next_particle_snapshot += scene.output.particle_snapshot_interval;
            }
        }
        let by_time =
            scene.output.checkpoint_interval > 0.0 && now >= self.st.next_checkpoint - 0.5 * dt;
        let by_wall = self
            .checkpoint_timer
            .due(scene.output.checkpoint_wall_interval);
        if by_time {
            while self.st.next_checkpoint <= now + 0.5 * dt {
                self.st.next_checkpoint += scene.output.checkpoint_interval;
            }
        }
        if (by_time || by_wall) && self.st.phase != Phase::Done {
            self.write_checkpoint()?;
        }
        Ok(())
    }

    fn write_checkpoint(&mut self) -> Result<(), RunError> {
        // The totals in a checkpoint include this segment so far.
        let mut st = self.st.clone();
        st.timing.add_engine(&self.sim.timings(), &self.engine_mark);
        st.wall_time += self.t_wall.elapsed().as_secs_f64();
        st.particle_steps += self.segment_steps() as f64 * self.scene.particles.count as f64;
        st.last_checkpoint = Some(self.sim.time());
        self.st.last_checkpoint = st.last_checkpoint;
        checkpoint::write(&self.opts.out.join(CHECKPOINT), &st, &self.sim.state())?;
        self.checkpoint_timer.reset();
        Ok(())
    }

    fn show_progress(&mut self, until: f64) {
        let Some(b) = &self.progress.bar else { return };
        if self.progress.last.elapsed().as_secs_f64() < 0.2 {
            return;
        }
        self.progress.last = Instant::now();
        let scene = self.scene;
        let now = self.sim.time();
        let d = &scene.discharge;
        let total = if self.st.t_open.is_finite() {
            self.st.t_open + d.transient + d.duration
        } else if self.st.fill_only {
            scene.fill.max_time
        } else {
            scene.fill.max_time + d.transient + d.duration
        };
        b.set_position((1000.0 * now / total.min(until)).min(1000.0) as u64);
        let rate = self.segment_steps() as f64 * scene.particles.count as f64
            / self.t_wall.elapsed().as_secs_f64().max(1e-9);
        let mass = scene
            .material
            .material()
            .sphere_mass(scene.particles.radius);
        let w = if self.st.t_open.is_finite() && now > self.st.t_open {
            let net: i64 = self.st.crossings.iter().map(|c| c.8 as i64).sum();
            net as f64 * mass / (now - self.st.t_open)
        } else {
            0.0
        };
        b.set_message(format!(
            "{:?} t = {now:.3} s, {rate:.2e} particle-steps/s, W ≈ {w:.2} kg/s",
            self.st.phase
        ));
    }

    /// The summary of `siloflow fill`: the report, stages and costs (also `fill.json`).
    fn fill_summary(&self, complete: bool) -> serde_json::Value {
        let v = serde_json::json!({
            "siloflow_version": env!("CARGO_PKG_VERSION"),
            "build": crate::provenance::build_json(),
            "complete": complete,
            "status": self.st.status.clone().unwrap_or_else(|| if complete { "settled".into() } else { "stopped early (--until); continue with siloflow fill --resume".into() }),
            "seed": self.scene.run.seed,
            "threads": self.threads,
            "simulated_time_s": self.sim.time(),
            "wall_time_s": self.st.wall_time,
            "particle_steps": self.st.particle_steps,
            "particle_steps_per_s": self.st.particle_steps / self.st.wall_time.max(1e-9),
            "stages": self.st.log.fill,
            "timing": self.st.timing.to_json(self.st.wall_time),
            "report": self.st.fill_report,
            "guard": self.st.guard.to_json(&self.scene.guard),
        });
        if let Err(e) = files::write_json(&self.opts.out.join("fill.json"), &v) {
            self.progress.log(format!("warning: {e}"));
        }
        v
    }

    /// Stops a run on a guard event or an engine failure: the event goes into `run.json`
    /// (written with what was measured so far, `complete = false`), the state of this moment is
    /// not checkpointed (it is the failing one), and the error names the last good checkpoint.
    fn guard_stop(&mut self, reason: String) -> RunError {
        let t = self.sim.time();
        let st = &mut self.st;
        if !st.guard.events.iter().any(|e| reason.contains(&e.message)) {
            st.guard.events.push(crate::guard::GuardEvent {
                kind: if reason.contains("non-finite") {
                    "non_finite"
                } else {
                    "engine_error"
                }
                .into(),
                action: crate::guard::Action::Stop,
                first_time_s: t,
                first_step: self.sim.steps(),
                count: 1,
                worst_value: f64::NAN,
                threshold: f64::NAN,
                message: reason.clone(),
            });
        }
        let out = &self.opts.out;
        let resume = match st.last_checkpoint {
            Some(tc) => format!(
                "the last checkpoint (t = {tc:.4} s) is in {}; continue with --resume after changing the scene",
                out.join(CHECKPOINT).display()
            ),
            None => "no checkpoint was written before it".into(),
        };
        st.status = Some(format!("stopped by the guard: {reason}"));
        self.close_segment();
        let written = summary::finish(
            self.scene,
            &summary::Finished {
                st: &self.st,
                sim: &self.sim,
                threads: self.threads,
                complete: false,
            },
            out,
        )
        .map(|_| format!("run.json in {} has the event", out.display()))
        .unwrap_or_else(|e| format!("run.json could not be written: {e}"));
        RunError::Failed(format!(
            "run stopped at t = {t:.6} s (step {}): {reason}; {resume}; {written}",
            self.sim.steps()
        ))
    }
}

/// Writes the particles with the simulated time of the snapshot.
fn write_particles(path: &Path, sim: &Simulation) -> Result<(), RunError> {
    let p = sim.particles();
    let a3 = |v: &[dem_core::Vec3]| v.iter().map(|x| [x.x, x.y, x.z]).collect::<Vec<_>>();
    let (pos, vel, omega) = (a3(&p.pos), a3(&p.vel), a3(&p.omega));
    let batch = tables::particle_snapshot_batch(
        &ParticleColumns {
            id: &p.id,
            pos: &pos,
            vel: &vel,
            omega: &omega,
            radius: &p.radius,
            orientation: None,
        },
        sim.time(),
    )
    .map_err(arrow_err)?;
    files::write_parquet(path, &batch)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A crossing is stored as a 9-element array; the 8-element one of an older checkpoint
    /// (downward crossings only) reads as a downward crossing; anything else is refused. The
    /// values round-trip bit for bit (the JSON keeps every f64).
    #[test]
    fn crossing_records_read_both_layouts() {
        let c = CrossingRec(1.25, 7, 0.1, -0.2, 0.3, 0.4, -0.5, 0.6, ds::UP);
        let text = serde_json::to_string(&c).unwrap();
        assert_eq!(text, "[1.25,7,0.1,-0.2,0.3,0.4,-0.5,0.6,-1]");
        assert_eq!(serde_json::from_str::<CrossingRec>(&text).unwrap(), c);
        let old: CrossingRec = serde_json::from_str("[1.25,7,0.1,-0.2,0.3,0.4,-0.5,-0.6]").unwrap();
        assert_eq!(
            old,
            CrossingRec(1.25, 7, 0.1, -0.2, 0.3, 0.4, -0.5, -0.6, ds::DOWN)
        );
        assert!(serde_json::from_str::<CrossingRec>("[1.25,7,0.1]").is_err());
        let d: ds::Crossing = (&c).into();
        assert_eq!((d.direction, d.vz), (ds::UP, 0.6));
        assert_eq!(CrossingRec::from(&d), c);
        let (t, dir) = times_and_directions(&[c, old]);
        assert_eq!((t, dir), (vec![1.25, 1.25], vec![ds::UP, ds::DOWN]));
    }
}
