//! The silo discharge study as a sequence of phases, each a type with its own checkpointable
//! state ([`phase`]), driven by one loop that makes every transition in one `match`
//! ([`driver`]):
//!
//! 1. **Fill** ([`fill`], [`phase`]): a random granular gas settles on the closed plate, in
//!    stages from a softened contact to the scene's stiffness.
//! 2. **Settle** ([`settled`]): the settled state (the particles, their contact history and the
//!    fill report), which `siloflow fill` writes to disk.
//! 3. **Open** ([`settled`]): the hole opens on a settled state, freshly taken or read back
//!    (`siloflow run --from`); both go through the same restore, so they give the same bits.
//! 4. **Transient**: every sphere that falls `discharge.reinsert_below` under the plate is
//!    re-inserted onto the free surface ([`reinsert`]); the phase ends at the first check at which
//!    the flow so far is steady ([`stop`]), or at `discharge.transient`.
//! 5. **Sampling**: crossings of z = 0 at their exact instant, downward and upward (W and v(r)
//!    are net: down minus up), and packing snapshots in the prism; ends when W's relative SE
//!    reaches `sampling.target_relative_se` with enough snapshots, or at `discharge.duration`.
//!    `discharge.fixed_windows` makes both windows fixed. Either discharge phase ends early when
//!    the outlet clogs ([`stop::clogged`]).
//! 6. **Done**: the summary ([`summary`]): v(r), φ(r), W ± SE, W from the profiles, the tables
//!    and `run.json`, which says which rule ended each phase.
//!
//! What the run carries across phases is its [`study`]; a checkpoint holds the phase and the
//! study as one record ([`record`]) next to the engine state ([`checkpoint`]). The per-step work
//! of the discharge (crossings, re-insertion) runs inside the engine loop ([`observer`]).
//! Checkpoints and particle snapshots are written by [`outputs`], every
//! `output.checkpoint_interval` of simulated time and every `output.checkpoint_wall_interval` of
//! wall time; `--resume` continues any phase.

mod checkpoint;
pub use checkpoint::WallClock;
mod driver;
mod error;
pub mod fill;
mod finish;
mod observer;
mod outputs;
mod phase;
mod progress;
mod record;
pub mod reinsert;
mod settled;
mod stop;
mod study;
pub mod timing;
pub mod window;

pub use error::RunError;
pub use observer::step_crossings;

use crate::files;
use crate::lammps::DataSphere;
use crate::rng::Rng;
use crate::scene::{FillStage, Silo};
use crate::summary::{FillSummary, RunSummary, Summary};
use dem_core::{EngineState, ParticleInit, SceneConfig, Simulation, Vec3};
use driver::Driver;
use error::{arrow_err, nan_as_json};
use outputs::write_particles;
use phase::{Filling, Phase};
use record::CheckpointRecord;
use settled::{open, read_settled};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use study::Study;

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
    /// Checks the options: `until`, when given, is a finite time > 0 s (`--until` on the
    /// command line); `threads`, when given, is in 1..=1024.
    pub fn check(&self) -> Result<(), RunError> {
        if let Some(t) = self.until {
            if !(t.is_finite() && t > 0.0) {
                return Err(RunError::Input(format!(
                    "invalid until = {t} (--until): allowed a finite time > 0 s"
                )));
            }
        }
        if let Some(t) = self.threads {
            check_threads(t)?;
        }
        Ok(())
    }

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

const CHECKPOINT: &str = "checkpoint.bin";
/// The settled state written by `siloflow fill` (driver part and engine state).
pub const SETTLED_STATE: &str = "settled.bin";
/// The settled particles as a table.
pub const SETTLED_TABLE: &str = "settled.parquet";
/// Stream of the random numbers used for re-insertion (the fill's gas uses the seed itself), so
/// that a discharge's re-insertions depend only on the seed, not on how the fill went.
const REINSERT_STREAM: u64 = 0x005E_ED0F_2E1D_5E27;

/// The engine's scene: a fill stage's stiffness and Δt with the outlet closed (`fill`), or the
/// discharge's material and Δt with the outlet open (None).
fn engine_config(scene: &Silo, fill: Option<FillStage>) -> SceneConfig {
    // The fill runs in f64 whatever run.precision says, so that scenes that differ only in it
    // share one settled state.
    let (material, dt, open, precision) = match fill {
        Some(st) => {
            let mut m = scene.fill_material();
            m.kn = st.kn;
            (m, st.dt, false, dem_core::Precision::F64)
        }
        None => (
            scene.material.material(),
            scene.run.dt,
            true,
            scene.run.precision,
        ),
    };
    SceneConfig {
        material,
        dt,
        gravity: scene.gravity(),
        track_orientation: false,
        skin_fraction: scene.run.skin_fraction,
        sort_interval: 1000,
        walls: scene.walls(open),
        precision,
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

/// Runs (or resumes) a scene — fill, opening, transient, sampling — writing the outputs into
/// `opts.out`. Returns the summary (`run.json`).
pub fn run(scene: &Silo, opts: &RunOptions, resume: bool) -> Result<RunSummary, RunError> {
    start(scene, opts, resume, false, None).and_then(of_run)
}

/// The summary of a run, which the driver of a study that is not a fill returns.
pub fn of_run(s: Summary) -> Result<RunSummary, RunError> {
    match s {
        Summary::Run(r) => Ok(r),
        Summary::Fill(_) => Err(RunError::Failed(
            "internal error: a run returned a fill's summary".into(),
        )),
    }
}

/// The summary of a fill.
pub fn of_fill(s: Summary) -> Result<FillSummary, RunError> {
    match s {
        Summary::Fill(f) => Ok(f),
        Summary::Run(_) => Err(RunError::Failed(
            "internal error: a fill returned a run's summary".into(),
        )),
    }
}

/// Runs a scene like [`run`] (or fills it like [`fill`], with `fill_only`), its fill starting
/// from `initial` instead of the granular gas: for example the spheres of a LAMMPS data file
/// ([`crate::lammps::read_data`]). The spheres must be the scene's: `particles.count` of them,
/// each of diameter 2 `particles.radius` and density `material.density`. The fill then settles
/// them as it settles the gas.
pub fn start_from_spheres(
    scene: &Silo,
    opts: &RunOptions,
    fill_only: bool,
    initial: &[DataSphere],
) -> Result<Summary, RunError> {
    let init = initial_spheres(scene, initial)?;
    start(scene, opts, false, fill_only, Some(init))
}

/// The engine's particles for the spheres of a data file, in ascending atom id, after checking
/// that they are the scene's.
fn initial_spheres(scene: &Silo, spheres: &[DataSphere]) -> Result<Vec<ParticleInit>, RunError> {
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
pub fn latest_spheres(dir: &Path) -> Result<(Vec<DataSphere>, PathBuf, Silo), RunError> {
    let scene = Silo::from_file(&dir.join("scene.toml"))?;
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
pub fn fill(scene: &Silo, opts: &RunOptions, resume: bool) -> Result<FillSummary, RunError> {
    start(scene, opts, resume, true, None).and_then(of_fill)
}

fn start(
    scene: &Silo,
    opts: &RunOptions,
    resume: bool,
    fill_only: bool,
    initial: Option<Vec<ParticleInit>>,
) -> Result<Summary, RunError> {
    opts.check()?;
    let threads = opts.threads.unwrap_or(scene.run.threads);
    check_threads(threads)?;
    create_out(&opts.out)?;
    let (phase, study, sim) = if resume {
        let (record, engine): (CheckpointRecord, EngineState) =
            checkpoint::read(&opts.out.join(CHECKPOINT), "resume from")?;
        let (phase, st) = record.into_parts()?;
        if st.fill_only != fill_only {
            return Err(RunError::Input(format!(
                "cannot resume {}: it holds a {} (continue it with siloflow {} --resume)",
                opts.out.display(),
                if st.fill_only { "fill" } else { "run" },
                if st.fill_only { "fill" } else { "run" }
            )));
        }
        if !st.net_crossings && matches!(phase, Phase::Transient(_) | Phase::Sampling(_)) {
            return Err(RunError::Input(format!(
                "cannot resume {}: its discharge was checkpointed by a siloflow that recorded downward crossings only, and the flow rate is now counted net (down minus up); finish it with the version that wrote it, or start it anew (siloflow run --from its settled state)",
                opts.out.display()
            )));
        }
        let sim = Simulation::from_state(
            engine_config(scene, phase.fill_stage(scene)),
            threads,
            &engine,
        )?;
        (phase, st, sim)
    } else {
        files::write_bytes_atomic(&opts.out.join("scene.toml"), scene.to_toml().as_bytes())?;
        let phase = Phase::Fill(Filling::first());
        let mut st = Study::new(scene, fill_only);
        let mut rng = Rng::from_state(st.rng);
        let gas = match initial {
            Some(spheres) => spheres,
            None => fill::granular_gas(scene, &mut rng)?,
        };
        st.rng = rng.state();
        let mut sim = Simulation::new(engine_config(scene, phase.fill_stage(scene)), threads)?;
        sim.add_particles(&gas)?;
        (phase, st, sim)
    };
    Driver::new(scene, opts, threads, (phase, study), sim)?.drive()
}

/// Opens the outlet on the settled state written by [`fill`] into `settled` and runs the
/// discharge into `opts.out`. The settled state must have been filled with the same particles,
/// material, container, gravity and fill settings as `scene`; the outlet, Δt, discharge,
/// sampling, output and seed may differ.
pub fn run_from(scene: &Silo, opts: &RunOptions, settled: &Path) -> Result<RunSummary, RunError> {
    opts.check()?;
    let threads = opts.threads.unwrap_or(scene.run.threads);
    check_threads(threads)?;
    let (s, engine) = read_settled(scene, settled)?;
    create_out(&opts.out)?;
    files::write_bytes_atomic(&opts.out.join("scene.toml"), scene.to_toml().as_bytes())?;
    let (transient, mut st, sim) = open(scene, &s, &engine, threads, Study::new(scene, false))?;
    // The simulation holds the state now: free the file's copy (a quarter of the engine's
    // memory) before the discharge.
    drop((s, engine));
    st.from = Some(settled.to_path_buf());
    Driver::new(scene, opts, threads, (Phase::Transient(transient), st), sim)?
        .drive()
        .and_then(of_run)
}

/// The engine alone at the opening of the settled state in `settled`, configured as a run's
/// discharge starts from it (the scene's open outlet, material and Δt), without the driver: no
/// crossings, re-insertion, guard or outputs. For benchmarks that compare a run's throughput
/// with the engine's on the same state (`benches/discharge.rs`).
pub fn open_engine(scene: &Silo, settled: &Path, threads: usize) -> Result<Simulation, RunError> {
    check_threads(threads)?;
    let (_, engine) = read_settled(scene, settled)?;
    Ok(Simulation::from_state(
        engine_config(scene, None),
        threads,
        &engine,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `until` must be a finite time > 0 s and `threads` in 1..=1024; the error names the field
    /// and the allowed range.
    #[test]
    fn run_options_are_checked_with_the_field_named() {
        assert!(RunOptions::new("x").check().is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let o = RunOptions {
                until: Some(bad),
                ..RunOptions::new("x")
            };
            let e = o.check().unwrap_err().to_string();
            assert!(e.contains("invalid until") && e.contains("> 0 s"), "{e}");
        }
        let o = RunOptions {
            threads: Some(0),
            ..RunOptions::new("x")
        };
        assert!(o.check().unwrap_err().to_string().contains("threads = 0"));
    }
}
