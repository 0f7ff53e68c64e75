//! Throughput of a whole run's discharge, through the run driver: the engine with friction, the
//! outlet crossings before every step, re-insertion after it, packing snapshots, the guard and
//! the outputs, as `siloflow run` does them. It starts from a state that `siloflow` wrote:
//!
//! * `--from DIR`: a settled state (`siloflow fill SCENE --out DIR`), opened with the scene in
//!   `DIR/scene.toml` (or `--scene FILE`);
//! * `--resume DIR`: a run's checkpoint (`DIR/checkpoint.bin`, e.g. a discharge already flowing,
//!   where spheres are being re-inserted). The directory is copied first and left as it was.
//!
//! For each thread count it runs `--time` simulated seconds (default 0.01 s) and prints the
//! run's particle-steps per second (from its `run.json`: the whole segment, restore included),
//! the parallel efficiency against the first thread count given, and the run's timing breakdown
//! (`timing` in `run.json`) as percentages of its wall time. With `--from`, it then runs the
//! engine alone ([`run::open_engine`]: the same state, configuration and number of steps, with
//! no crossings, re-insertion, guard or outputs) and prints the run's throughput over the
//! engine's: the driver's cost. Within 0.01 s of the opening no sphere falls as far as the
//! re-insertion depth, so both follow the same trajectory.
//!
//! `--run-only` leaves the engine-alone comparison out, and `--out DIR` writes the runs under DIR
//! instead of `target/bench-discharge/` (so that two benches can run side by side:
//! `benches/workers_vs_threads.sh`).
//!
//! Usage: `cargo bench -p siloflow --bench discharge -- (--from DIR | --resume DIR)
//!        [--scene FILE] [--threads 1,2] [--time T] [--run-only] [--out DIR]`

#[path = "common/args.rs"]
mod args;

use siloflow::run::{self, RunOptions};
use siloflow::scene::Silo;
use std::path::{Path, PathBuf};

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// `cargo bench` runs in the crate's directory: paths on the command line are taken relative to
/// the workspace root, where the command is typed.
fn workspace(p: PathBuf) -> PathBuf {
    if p.is_absolute() {
        p
    } else {
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")).join(p)
    }
}

fn main() {
    let mut from: Option<PathBuf> = None;
    let mut resume: Option<PathBuf> = None;
    let mut scene_file: Option<PathBuf> = None;
    let mut threads = vec![1usize, 2];
    let mut time = 0.01f64;
    let mut run_only = false;
    let mut root = workspace(PathBuf::from("target/bench-discharge"));
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--from" => from = args.next().map(PathBuf::from).map(workspace),
            "--resume" => resume = args.next().map(PathBuf::from).map(workspace),
            "--scene" => scene_file = args.next().map(PathBuf::from).map(workspace),
            "--threads" => threads = args::thread_list(args.next()),
            "--time" => time = args.next().unwrap().parse().unwrap(),
            "--run-only" => run_only = true,
            "--out" => root = workspace(PathBuf::from(args.next().unwrap())),
            _ => {}
        }
    }
    let (dir, resuming) = match (&from, &resume) {
        (Some(d), None) => (d.clone(), false),
        (None, Some(d)) => (d.clone(), true),
        _ => {
            eprintln!("usage: discharge (--from SETTLED_DIR | --resume RUN_DIR) [--scene FILE] [--threads 1,2] [--time T] [--run-only] [--out DIR]");
            std::process::exit(2);
        }
    };
    let scene_path = scene_file.unwrap_or_else(|| dir.join("scene.toml"));
    let scene = Silo::from_file(&scene_path).unwrap_or_else(|e| panic!("{e}"));
    let start = if resuming {
        // The checkpoint's driver part (JSON after the 19-byte magic, the format and its
        // length) holds the time it was taken at.
        let b = std::fs::read(dir.join("checkpoint.bin")).expect("DIR/checkpoint.bin of a run");
        let n = u64::from_le_bytes(b[23..31].try_into().unwrap()) as usize;
        serde_json::from_slice::<serde_json::Value>(&b[31..31 + n]).unwrap()["last_checkpoint"]
            .as_f64()
    } else {
        let f = std::fs::read(dir.join("fill.json")).expect("DIR/fill.json of a settled state");
        serde_json::from_slice::<serde_json::Value>(&f).unwrap()["simulated_time_s"].as_f64()
    }
    .expect("the start time (simulated_time_s in fill.json or run.json)");
    println!(
        "{} spheres, {} s of discharge from t = {start:.4} s ({})",
        scene.particles.count,
        time,
        if resuming {
            "resumed run"
        } else {
            "settled state"
        }
    );
    println!("| threads | particle-steps/s | parallel efficiency | pairs % | neighbor % | walls % | integrate % | crossings % | reinsertion % | packing % | guard % | output % | other % | re-insertions in place / rebuilt |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut base: Option<(usize, f64)> = None;
    let mut against_engine = Vec::new();
    for &t in &threads {
        let out = root.join(format!("threads{t}"));
        let _ = std::fs::remove_dir_all(&out);
        let opts = RunOptions {
            threads: Some(t),
            until: Some(start + time),
            ..RunOptions::new(&out)
        };
        let v = if resuming {
            copy_dir(&dir, &out);
            run::run(&scene, &opts, true)
        } else {
            run::run_from(&scene, &opts, &dir)
        }
        .unwrap_or_else(|e| panic!("{e}"));
        let rate = v.particle_steps_per_s;
        let (t0, r0) = *base.get_or_insert((t, rate));
        let eff = (rate / r0) / (t as f64 / t0 as f64);
        let f = &v.timing.fraction_of_wall;
        let p = |k: &str| 100.0 * f.get(k).copied().unwrap_or(f64::NAN);
        println!(
            "| {t} | {rate:.3e} | {eff:.2} | {:.0} | {:.0} | {:.0} | {:.0} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {} / {} |",
            p("pairs"),
            p("neighbor"),
            p("walls"),
            p("integrate"),
            p("crossings"),
            p("reinsertion"),
            p("packing"),
            p("guard"),
            p("output"),
            p("other"),
            v.timing.relocations_in_place,
            v.timing.relocations_rebuilt,
        );
        if !resuming && !run_only {
            let mut sim = run::open_engine(&scene, &dir, t).unwrap_or_else(|e| panic!("{e}"));
            let steps = (time / scene.run.dt).round() as u64;
            let clock = std::time::Instant::now();
            sim.step(steps).unwrap_or_else(|e| panic!("{e}"));
            let engine =
                (steps * sim.particles().len() as u64) as f64 / clock.elapsed().as_secs_f64();
            against_engine.push((t, rate, engine));
        }
    }
    if !against_engine.is_empty() {
        println!();
        println!("| threads | the run (particle-steps/s) | the engine alone, same state and steps | run / engine |");
        println!("|---|---|---|---|");
        for (t, run, engine) in against_engine {
            println!("| {t} | {run:.3e} | {engine:.3e} | {:.3} |", run / engine);
        }
    }
}
