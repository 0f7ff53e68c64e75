//! The `siloflow` command line: `run`, `check` and `demo`.

mod demo;

use clap::{Parser, Subcommand};
use siloflow::run::{RunError, RunOptions};
use siloflow::scene::Scene;
use std::path::PathBuf;
use std::process::ExitCode;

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
        /// Worker threads (default: the scene's run.threads).
        #[arg(long)]
        threads: Option<usize>,
        /// Stop at this simulated time, s (continue later with --resume).
        #[arg(long)]
        until: Option<f64>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Validate a scene and print its derived quantities.
    Check {
        /// Scene file (TOML).
        scene: PathBuf,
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
    /// Figures from finished runs (needs the Python package: `pip install .`).
    Report {
        /// Run directories.
        dirs: Vec<PathBuf>,
    },
}

fn check(path: &std::path::Path) -> Result<(), RunError> {
    let scene = Scene::from_file(path)?;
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
    println!("  Beverloo estimate W = {:.3} kg/s", d.beverloo_w);
    println!(
        "  cost: at most {:.2} s simulated, {:.3e} particle-steps (about {:.0} s at 1e7 particle-steps/s)",
        d.simulated_time,
        d.particle_steps * 1e6,
        d.particle_steps * 1e6 / 1e7
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run { scene, out, resume, threads, until, quiet } => (|| {
            let (scene, out, resume) = match (scene, resume) {
                (Some(s), None) => {
                    let out = out.ok_or_else(|| RunError::Input("siloflow run needs --out DIR".into()))?;
                    (Scene::from_file(&s)?, out, false)
                }
                (None, Some(dir)) => (Scene::from_file(&dir.join("scene.toml"))?, out.unwrap_or(dir), true),
                _ => return Err(RunError::Input("siloflow run needs a scene file or --resume DIR".into())),
            };
            if let Some(t) = until {
                if !(t.is_finite() && t > 0.0) {
                    return Err(RunError::Input(format!("invalid --until = {t}: allowed a finite time > 0 s")));
                }
            }
            let summary = siloflow::run::run(&scene, &RunOptions { out: out.clone(), threads, until, progress: !quiet }, resume)?;
            let r = &summary["results"];
            println!(
                "{}: W = {} ± {} kg/s (from profiles {}), v(0) = {} m/s (sqrt(2gR) = {:.4}), phi(0) = {}; outputs in {}",
                summary["status"].as_str().unwrap_or(""),
                r["w_kg_s"],
                r["w_se_kg_s"],
                r["w_from_profiles_kg_s"],
                r["v0_m_s"],
                r["sqrt_2gR_m_s"].as_f64().unwrap_or(f64::NAN),
                r["phi0"],
                out.display()
            );
            Ok(())
        })(),
        Command::Check { scene } => check(&scene),
        Command::Demo { particles, threads, settle, discharge } => {
            demo::run(&demo::DemoParams { particles, threads, settle_time: settle, discharge_time: discharge }).map_err(RunError::from)
        }
        Command::Report { .. } => Err(RunError::Input(
            "siloflow report is provided by the Python package: pip install . and run the `siloflow` command it installs".into(),
        )),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(RunError::Input(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
        Err(RunError::Failed(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
