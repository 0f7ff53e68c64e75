//! The `siloflow` command line.

mod demo;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "siloflow", version, about = "Silo discharge DEM study")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo {
            particles,
            threads,
            settle,
            discharge,
        } => demo::run(&demo::DemoParams {
            particles,
            threads,
            settle_time: settle,
            discharge_time: discharge,
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
