//! What each feature of a scene costs, and what it costs when it is switched off.
//!
//! One settled packing (the paper container and material, Δt = 1e-6 s; see `common/packing.rs`)
//! is stepped in variants that differ by one feature:
//!
//! * **friction**: μ = 0.5 (tangential springs with history, torques) or μ = 0 (no history is
//!   stored, no torque is computed: the engine's frictionless instantiation);
//! * **orientations**: quaternions integrated or not (only needed when they are output);
//! * **sampling**: the outlet crossing detection of the run driver before every step, or none;
//! * **outlet**: the bottom plate with the paper's hole (R = 9 r_p) or closed (no hole: a scene
//!   without an outlet has nothing to sample).
//!
//! Every variant starts from the same packing; 500 warm-up steps, then `--steps` timed steps,
//! repeated `--reps` times round-robin over the variants (so that drifts of the machine hit all
//! alike) and the best repetition kept. Every step is a `step(1)` call, as in the run driver.
//!
//! Two extra rows measure what a switched-off feature costs against code without it:
//! * sampling switched off at run time vs the same loop compiled without the sampling call;
//! * friction and orientations are const-generic parameters of the engine's step loop, chosen
//!   once per `step` call: the switched-off path is a separate instantiation without that code,
//!   and what remains is the per-call overhead, measured as `step(1)` × n against `step(n)`.
//!
//! Usage: `cargo bench -p siloflow --bench feature_cost -- [N] [--threads 1,2] [--steps S] [--reps K]`

#[path = "common/args.rs"]
mod args;
#[path = "common/packing.rs"]
mod packing;

use dem_core::{Material, ParticleInit, SceneConfig, Simulation, Vec3};
use dem_sampling as ds;
use packing::*;
use std::time::Instant;

#[derive(Clone, Copy)]
struct Variant {
    name: &'static str,
    friction: bool,
    orientations: bool,
    sampling: bool,
    outlet: bool,
}

const VARIANTS: [Variant; 6] = [
    Variant {
        name: "full",
        friction: true,
        orientations: true,
        sampling: true,
        outlet: true,
    },
    Variant {
        name: "no orientations",
        friction: true,
        orientations: false,
        sampling: true,
        outlet: true,
    },
    Variant {
        name: "no friction",
        friction: false,
        orientations: true,
        sampling: true,
        outlet: true,
    },
    Variant {
        name: "no sampling",
        friction: true,
        orientations: true,
        sampling: false,
        outlet: true,
    },
    Variant {
        name: "no outlet (no sampling)",
        friction: true,
        orientations: true,
        sampling: false,
        outlet: false,
    },
    Variant {
        name: "minimal",
        friction: false,
        orientations: false,
        sampling: false,
        outlet: false,
    },
];

fn build(pos: &[Vec3], v: &Variant, threads: usize) -> Simulation {
    let mat = Material {
        friction: if v.friction { 0.5 } else { 0.0 },
        ..Material::paper()
    };
    let mut cfg = SceneConfig::new(mat, 1e-6);
    cfg.track_orientation = v.orientations;
    cfg.walls = if v.outlet { walls(9.0 * R) } else { walls(0.0) };
    let mut sim = Simulation::new(cfg, threads).unwrap();
    let init: Vec<_> = pos.iter().map(|&x| ParticleInit::at_rest(x, R)).collect();
    sim.add_particles(&init).unwrap();
    sim
}

/// Steps `steps` times, running the crossing detection before each step when `SAMPLING` (known
/// at compile time) and `sampling` (known at run time) are both true. Returns the seconds taken.
fn timed<const SAMPLING: bool>(sim: &mut Simulation, steps: u64, sampling: bool) -> (f64, usize) {
    let plane = ds::OutletPlane::new(0.0, 0.0, 0.0).unwrap();
    let inv_mass = 1.0 / Material::paper().sphere_mass(R);
    let mut found = 0usize;
    let t0 = Instant::now();
    for _ in 0..steps {
        if SAMPLING && sampling {
            let (time, dt) = (sim.time(), sim.config().dt);
            siloflow::run::step_crossings(sim.particles(), time, dt, &plane, inv_mass, |_| {
                found += 1
            })
            .unwrap();
        }
        sim.step(1).unwrap();
    }
    (t0.elapsed().as_secs_f64(), found)
}

fn main() {
    let mut n = 20_000usize;
    let mut threads = vec![1usize, 2];
    let mut steps = 1000u64;
    let mut reps = 5usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--threads" => threads = args::thread_list(args.next()),
            "--steps" => steps = args.next().unwrap().parse().unwrap(),
            "--reps" => reps = args.next().unwrap().parse().unwrap(),
            "--bench" => {}
            s => {
                if let Ok(v) = s.parse() {
                    n = v
                }
            }
        }
    }
    let pos = settled(n, *threads.iter().max().unwrap());
    println!("{n} spheres, {steps} timed steps, best of {reps} repetitions\n");
    println!("| variant | friction | orientations | sampling | outlet | threads | particle-steps/s | vs full | bytes/particle |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let yn = |b: bool| if b { "on" } else { "off" };
    for &t in &threads {
        // Round-robin repetitions; keep each variant's best time.
        let mut best = vec![f64::INFINITY; VARIANTS.len() + 2];
        let mut bytes = vec![0usize; VARIANTS.len()];
        let mut overhead = (f64::INFINITY, f64::INFINITY);
        for _ in 0..reps {
            for (k, v) in VARIANTS.iter().enumerate() {
                let mut sim = build(&pos, v, t);
                sim.step(500).unwrap();
                let (s, _) = timed::<true>(&mut sim, steps, v.sampling);
                best[k] = best[k].min(s);
                bytes[k] = sim.memory_bytes() / n;
            }
            // Sampling switched off at run time vs compiled out (the "no sampling" variant).
            let v = VARIANTS[3];
            let mut sim = build(&pos, &v, t);
            sim.step(500).unwrap();
            let (s, _) = timed::<false>(&mut sim, steps, false);
            best[VARIANTS.len()] = best[VARIANTS.len()].min(s);
            // Per-call overhead of the run-time dispatch: step(1) × n against step(n).
            let v = VARIANTS[5];
            let mut sim = build(&pos, &v, t);
            sim.step(500).unwrap();
            let (s1, _) = timed::<false>(&mut sim, steps, false);
            let mut sim = build(&pos, &v, t);
            sim.step(500).unwrap();
            let t0 = Instant::now();
            sim.step(steps).unwrap();
            let sn = t0.elapsed().as_secs_f64();
            overhead = (overhead.0.min(s1), overhead.1.min(sn));
        }
        let rate = |s: f64| (n as f64 * steps as f64) / s;
        for (k, v) in VARIANTS.iter().enumerate() {
            println!(
                "| {} | {} | {} | {} | {} | {t} | {:.3e} | {:.3} | {} |",
                v.name,
                yn(v.friction),
                yn(v.orientations),
                yn(v.sampling),
                yn(v.outlet),
                rate(best[k]),
                best[0] / best[k],
                bytes[k]
            );
        }
        println!(
            "| no sampling, switched off at run time vs compiled out | | | | | {t} | {:.3e} vs {:.3e} | cost {:+.2} % | |",
            rate(best[3]),
            rate(best[VARIANTS.len()]),
            100.0 * (best[3] / best[VARIANTS.len()] - 1.0)
        );
        println!(
            "| minimal, step(1) × n vs step(n) (per-call overhead: dispatch and thread-pool entry) | | | | | {t} | {:.3e} vs {:.3e} | cost {:+.2} % | |",
            rate(overhead.0),
            rate(overhead.1),
            100.0 * (overhead.0 / overhead.1 - 1.0)
        );
    }
}
