//! The `siloflow` command line (`run`, `fill`, `write-data`, `check`, `demo`, and the names of
//! the Python-only commands), as a function of its arguments so that the binary and the Python
//! package's console command share one parser, one set of messages and one set of exit codes.
//!
//! Exit codes: 0 success, 1 a failure while running, 2 invalid input or usage (a one-line
//! reason first; also a scene that needs more memory than the machine has, [`crate::memory`]),
//! 130 interrupted (a checkpoint of the moment was written).

use crate::demo;
use crate::run::fill::FillReport;
use crate::run::{RunError, RunOptions, WallClock};
use crate::scene::Silo;
use crate::summary::SummaryFile;
use crate::summary::{RunStatus, Steadiness};
use clap::{Parser, Subcommand};
use std::ffi::OsString;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Subcommands provided by the Python package, not by this parser.
pub const PYTHON_COMMANDS: &[&str] = &["report", "converge", "export", "render", "sweep"];

#[derive(Parser)]
#[command(
    name = "siloflow",
    version,
    about = "Silo discharge DEM study (Maza et al. 2013) from a scene file"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene: fill, discharge, outlet sampling; writes Parquet tables and run.json.
    Run {
        /// Scene file (TOML). Not needed with --resume.
        scene: Option<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue the run checkpointed in this directory.
        #[arg(long, value_name = "DIR", conflicts_with = "scene")]
        resume: Option<PathBuf>,
        /// Open the outlet on the settled state that `siloflow fill` wrote into this directory.
        #[arg(long, value_name = "DIR", conflicts_with = "resume")]
        from: Option<PathBuf>,
        /// Fill from the spheres of this LAMMPS data file (atom style sphere, SI units) instead
        /// of the granular gas.
        #[arg(long, value_name = "FILE", conflicts_with_all = ["resume", "from"])]
        initial_data: Option<PathBuf>,
        /// Worker threads (default: the scene's run.threads).
        #[arg(long)]
        threads: Option<usize>,
        /// Stop at this simulated time, s (continue later with --resume).
        #[arg(long)]
        until: Option<f64>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Refuse the scene if it needs more than this memory (e.g. 64GB, 24GiB, bytes) rather
        /// than this machine's.
        #[arg(long, value_name = "BYTES_OR_GB")]
        memory: Option<String>,
    },
    /// Fill and settle a scene with the outlet closed; writes the settled state for `run --from`.
    Fill {
        /// Scene file (TOML). Not needed with --resume.
        scene: Option<PathBuf>,
        /// Output directory (settled.bin, settled.parquet, fill.json).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue the fill checkpointed in this directory.
        #[arg(long, value_name = "DIR", conflicts_with = "scene")]
        resume: Option<PathBuf>,
        /// Fill from the spheres of this LAMMPS data file (atom style sphere, SI units) instead
        /// of the granular gas.
        #[arg(long, value_name = "FILE", conflicts_with = "resume")]
        initial_data: Option<PathBuf>,
        /// Worker threads (default: the scene's run.threads).
        #[arg(long)]
        threads: Option<usize>,
        /// Stop at this simulated time, s (continue later with --resume).
        #[arg(long)]
        until: Option<f64>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Refuse the scene if it needs more than this memory (e.g. 64GB, 24GiB, bytes) rather
        /// than this machine's.
        #[arg(long, value_name = "BYTES_OR_GB")]
        memory: Option<String>,
    },
    /// Write the latest state of a run or fill directory (its checkpoint, or its settled state)
    /// as a LAMMPS data file: atom style sphere, SI units, with velocities.
    WriteData {
        /// Run or fill directory.
        dir: PathBuf,
        /// Data file to write (default: DIR/state.data).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// Validate a scene and print its derived quantities and the memory it needs.
    Check {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Check the memory need against this memory (e.g. 64GB, 24GiB, bytes: another
        /// machine's) rather than this machine's.
        #[arg(long, value_name = "BYTES_OR_GB")]
        memory: Option<String>,
    },
    /// Pour a few hundred spheres into a small silo, settle them, open the outlet.
    Demo {
        /// Number of spheres.
        #[arg(long, default_value_t = 400)]
        particles: usize,
        /// Worker threads.
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Settling time before the outlet opens, s.
        #[arg(long, default_value_t = 0.6)]
        settle: f64,
        /// Discharge time, s.
        #[arg(long, default_value_t = 0.5)]
        discharge: f64,
    },
    /// Figures and fits from finished runs (needs the Python package: `pip install .`).
    Report {
        /// Run directories, then --png DIR.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<OsString>,
    },
    /// Error against run time over a ladder of cheaper settings (needs the Python package).
    Converge {
        /// Scene file, then --out DIR and options.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<OsString>,
    },
    /// Particle snapshots and walls as VTK files for ParaView (needs the Python package).
    Export {
        /// Run directory, then --vtk and options.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<OsString>,
    },
    /// A picture of one particle snapshot's mid-plane (needs the Python package).
    Render {
        /// Run directory, then --png FILE and --snapshot K.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<OsString>,
    },
    /// Scenes x seeds on a Dask cluster, into Hive-partitioned Parquet (needs the Python package).
    Sweep {
        /// Scene files, then --out ROOT and options.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<OsString>,
    },
}

/// `--memory` in bytes, when given.
fn memory_limit(memory: Option<&str>) -> Result<Option<u64>, RunError> {
    memory
        .map(crate::memory::parse_size)
        .transpose()
        .map_err(RunError::Input)
}

fn check(path: &std::path::Path, memory: Option<&str>) -> Result<(), RunError> {
    let limit = memory_limit(memory)?;
    let scene = Silo::from_file(path)?;
    let d = scene.derived()?;
    let fmt_tc =
        |t: Option<f64>| t.map_or("none (overdamped)".to_string(), |t| format!("{t:.4e} s"));
    println!("scene {} is valid", path.display());
    println!(
        "  particles: {} spheres, r = {} m, m = {:.6} kg",
        scene.particles.count, scene.particles.radius, d.mass
    );
    println!(
        "  damping gamma_n: particle-particle {:.4} kg/s, particle-wall {:.4} kg/s",
        d.gamma_n_pp, d.gamma_n_pw
    );
    println!(
        "  contact time t_c: particle-particle {}, particle-wall {}",
        fmt_tc(d.t_c_pp),
        fmt_tc(d.t_c_pw)
    );
    println!(
        "  dt = {:e} s: {:.1} steps per contact (largest accepted dt {:.3e} s): stable",
        scene.run.dt, d.steps_per_contact, d.dt_max
    );
    if let Some(w) = &d.warning {
        println!("  warning: {w}");
    }
    println!(
        "  settled column height at phi = 0.6: {:.3} m (container radius {} m)",
        d.column_height, scene.container.radius
    );
    let at = |ps: f64| ps * 1e6 / 1e7;
    println!("  fill stages (k_n, dt, steps per contact at the fill's restitution):");
    for (k, st) in d.fill_stages.iter().enumerate() {
        println!(
            "    {k}: k_n = {:.3e} N/m, dt = {:.3e} s, {:.1} steps per contact",
            st.kn, st.dt, d.fill_steps_per_contact[k]
        );
    }
    println!(
        "  fill: expected {:.2} s simulated (at most fill.max_time = {} s), {:.3e} particle-steps (about {:.0} s at 1e7 particle-steps/s)",
        d.fill_expected_time,
        scene.fill.max_time,
        d.fill_expected_particle_steps * 1e6,
        at(d.fill_expected_particle_steps)
    );
    if scene.outlet.radius > 0.0 {
        println!("  Beverloo estimate W = {:.3} kg/s", d.beverloo_w);
        println!(
            "  discharge: expected {:.2} s simulated ({}; at most {:.2} s)",
            d.discharge_expected_time,
            if scene.discharge.fixed_windows {
                "fixed windows"
            } else {
                "stop rules"
            },
            scene.discharge.transient + scene.discharge.duration
        );
    } else {
        println!("  no outlet: the scene is a fill only (no discharge, no flow-rate estimate)");
    }
    println!(
        "  cost: expected {:.3e} particle-steps (about {:.0} s at 1e7 particle-steps/s); every phase at its upper bound: {:.2} s simulated, {:.3e} particle-steps",
        d.expected_particle_steps * 1e6,
        at(d.expected_particle_steps),
        d.simulated_time,
        d.particle_steps * 1e6
    );
    println!(
        "  {}",
        crate::memory::check(&scene, false, scene.run.threads, limit)?
    );
    Ok(())
}

/// The scene, output directory and resume flag of `run` or `fill` (`cmd`): a scene file with
/// --out, or --resume DIR (the scene written there; the output there unless --out says
/// otherwise); --until, when given, must be a time > 0 ([`RunOptions::check`]).
fn scene_and_out(
    cmd: &str,
    scene: Option<PathBuf>,
    out: Option<PathBuf>,
    resume: Option<PathBuf>,
    until: Option<f64>,
) -> Result<(Silo, PathBuf, bool), RunError> {
    RunOptions {
        until,
        ..RunOptions::new("")
    }
    .check()?;
    match (scene, resume) {
        (Some(s), None) => {
            let out =
                out.ok_or_else(|| RunError::Input(format!("siloflow {cmd} needs --out DIR")))?;
            Ok((Silo::from_file(&s)?, out, false))
        }
        (None, Some(dir)) => Ok((
            Silo::from_file(&dir.join("scene.toml"))?,
            out.unwrap_or(dir),
            true,
        )),
        _ => Err(RunError::Input(format!(
            "siloflow {cmd} needs a scene file or --resume DIR"
        ))),
    }
}

/// Parses `args` (the first one is the program name) and runs the command. `interrupt`, when set
/// by another thread, stops a `run` at the next step with a checkpoint (exit code 130).
pub fn main_from<I, T>(args: I, interrupt: Option<Arc<AtomicBool>>) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args: Vec<OsString> = args.into_iter().map(Into::into).collect();
    let args0: Vec<String> = args
        .iter()
        .skip(1)
        .take(1)
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    let cli = match Cli::try_parse_from(&args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    let result = match cli.command {
        Command::Fill { scene, out, resume, initial_data, threads, until, quiet, memory } => (|| {
            let limit = memory_limit(memory.as_deref())?;
            let (scene, out, resume) = scene_and_out("fill", scene, out, resume, until)?;
            crate::memory::check(&scene, true, threads.unwrap_or(scene.run.threads), limit)?;
            let opts = RunOptions { out: out.clone(), threads, until, progress: !quiet, interrupt, wall_clock: WallClock::System };
            let summary = match &initial_data {
                Some(f) => {
                    let spheres = crate::lammps::read_data(f).map_err(RunError::Input)?;
                    crate::run::of_fill(crate::run::start_from_spheres(&scene, &opts, true, &spheres)?)?
                }
                None => crate::run::fill(&scene, &opts, resume)?,
            };
            let r = summary.report.as_ref();
            let num = |f: fn(&FillReport) -> Option<f64>| r.and_then(f).unwrap_or(f64::NAN);
            println!(
                "{}: t = {:.3} s, top z = {:.4} m, bulk phi = {:.4}, coordination {:.2}, largest overlap {:.2e} r_p, bottom pressure / Janssen = {:.3}; {:.0} s wall; settled state in {}",
                summary.status_sentence(),
                summary.simulated_time_s,
                num(|r| Some(r.column_top_m)),
                num(|r| r.bulk_phi),
                num(|r| Some(r.coordination_number)),
                num(|r| Some(r.max_overlap_over_radius)),
                num(|r| r.bottom_over_janssen),
                summary.wall_time_s,
                out.display()
            );
            if summary.header.status == RunStatus::Interrupted {
                return Err(RunError::Interrupted(format!(
                    "interrupted at t = {} s; continue with: siloflow fill --resume {}",
                    summary.simulated_time_s,
                    out.display()
                )));
            }
            Ok(())
        })(),
        Command::Run { scene, out, resume, from, initial_data, threads, until, quiet, memory } => (|| {
            let limit = memory_limit(memory.as_deref())?;
            let (scene, out, resume) = scene_and_out("run", scene, out, resume, until)?;
            crate::memory::check(&scene, false, threads.unwrap_or(scene.run.threads), limit)?;
            let opts = RunOptions { out: out.clone(), threads, until, progress: !quiet, interrupt, wall_clock: WallClock::System };
            let summary = match (&from, &initial_data) {
                (Some(dir), _) => crate::run::run_from(&scene, &opts, dir)?,
                (None, Some(f)) => {
                    let spheres = crate::lammps::read_data(f).map_err(RunError::Input)?;
                    crate::run::of_run(crate::run::start_from_spheres(&scene, &opts, false, &spheres)?)?
                }
                (None, None) => crate::run::run(&scene, &opts, resume)?,
            };
            let r = &summary.results;
            let w = &r.window;
            let f = |x: Option<f64>| x.unwrap_or(f64::NAN);
            // v(0) is stored as v_z (negative: downward); said here as a downward speed.
            println!(
                "{}: W = {} kg/s (from profiles {} kg/s), v(0) = {} m/s downward (measured; {} sqrt(2gR), sqrt(2gR) = {:.3} m/s{}), phi(0) = {}; {}; outputs in {}",
                summary.status_sentence(),
                plus_minus(f(w.w_kg_s), f(w.w_se_kg_s)),
                plus_minus(f(w.w_from_profiles_kg_s), f(w.w_from_profiles_se_kg_s)),
                plus_minus(-f(w.v0_m_s), f(w.v0_se_m_s)),
                format_args!("{:.3}", f(r.v0_over_sqrt_2g_r)),
                f(r.sqrt_2g_r_m_s),
                if r.v0_within_10pct_of_sqrt_2g_r == Some(false) { ", outside the paper's 10 %" } else { "" },
                plus_minus(f(w.phi0), f(w.phi0_se)),
                steadiness_words(summary.steadiness.as_ref()),
                out.display()
            );
            if summary.header.status == RunStatus::Interrupted {
                return Err(RunError::Interrupted(format!(
                    "interrupted at t = {} s; continue with: siloflow run --resume {}",
                    summary.simulated_time_s,
                    out.display()
                )));
            }
            Ok(())
        })(),
        Command::WriteData { dir, out } => (|| {
            let (spheres, from, scene) = crate::run::latest_spheres(&dir)?;
            let out = out.unwrap_or_else(|| dir.join("state.data"));
            let rc = scene.container.radius;
            let title = format!(
                "siloflow state of {} ({}), atom style sphere, units si",
                dir.display(),
                from.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()
            );
            crate::lammps::write_data(
                &out,
                &spheres,
                dem_core::Vec3::new(-rc, -rc, 0.0),
                dem_core::Vec3::new(rc, rc, 0.0),
                &title,
            )?;
            println!("{} spheres written to {}", spheres.len(), out.display());
            Ok(())
        })(),
        Command::Check { scene, memory } => check(&scene, memory.as_deref()),
        Command::Demo { particles, threads, settle, discharge } => {
            demo::run(&demo::DemoParams { particles, threads, settle_time: settle, discharge_time: discharge }).map_err(RunError::from)
        }
        Command::Report { .. }
        | Command::Converge { .. }
        | Command::Export { .. }
        | Command::Render { .. }
        | Command::Sweep { .. } => Err(RunError::Input(format!(
            "siloflow {} is provided by the Python package: pip install . and run the `siloflow` command it installs",
            PYTHON_COMMANDS.iter().find(|c| args0.iter().any(|a| a == *c)).unwrap_or(&"report")
        ))),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            match e {
                RunError::Input(_) => 2,
                RunError::Failed(_) => 1,
                RunError::Interrupted(_) => 130,
            }
        }
    }
}

/// The final line's words for `run.json`'s `steadiness`: its flags, or that it has none.
fn steadiness_words(s: Option<&Steadiness>) -> String {
    match s {
        None => "steadiness: not assessed".into(),
        Some(s) if s.flags.is_empty() => "steadiness: no flags".into(),
        Some(s) => {
            let flags: Vec<&str> = s.flags.iter().map(|f| f.as_str()).collect();
            format!("steadiness flags: {}", flags.join(", "))
        }
    }
}

/// "value ± se" with the standard error to two significant digits and the value to the same
/// decimal place (the digits the error leaves meaningful); "value" with four significant digits
/// when the error is unknown or zero, "n/a" when the value is not a number.
pub fn plus_minus(value: f64, se: f64) -> String {
    if !value.is_finite() {
        return "n/a".into();
    }
    if !(se.is_finite() && se > 0.0) {
        return format!("{value:.3e}")
            .parse::<f64>()
            .map_or_else(|_| value.to_string(), |v| format!("{v}"));
    }
    let decimals = (1 - se.log10().floor() as i32).max(0) as usize;
    format!("{value:.decimals$} ± {se:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::plus_minus;

    #[test]
    fn a_value_is_printed_to_the_digits_its_error_leaves() {
        assert_eq!(
            plus_minus(50.46796792143761, 1.0747600662725074),
            "50.5 ± 1.1"
        );
        assert_eq!(plus_minus(1.2677115491661373, 0.0113), "1.268 ± 0.011");
        assert_eq!(plus_minus(0.4249286707229193, 0.05), "0.425 ± 0.050");
        assert_eq!(plus_minus(1234.4, 25.0), "1234 ± 25");
        assert_eq!(plus_minus(0.4249286707229193, f64::NAN), "0.4249");
        assert_eq!(plus_minus(f64::NAN, 1.0), "n/a");
    }
}
