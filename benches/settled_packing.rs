//! Throughput of dem-core on a settled dense packing in the paper's silo container.
//!
//! The packing is made once per particle count (jittered lattice poured into the cylinder with a
//! softened, strongly damped material, then relaxed with the paper material) and cached under
//! `target/bench-cache/`. The timed part runs the paper material (k_n = 1e8 N/m, e = 0.9, μ = 0.5,
//! Δt = 1e-6 s) with the cylinder and the bottom plate (outlet closed: a settled state), and reports
//! particle-timesteps per second at each thread count, the parallel efficiency against the first
//! thread count given (speed-up / thread ratio), the engine's bytes per particle, and where the
//! step's time goes ([`dem_core::StepTimings`]: pairs, neighbour builds, walls, integration).
//!
//! With `--precision f64,mixed` each thread count runs in each of the pair kernel's arithmetics
//! (`dem_core::precision`), one after the other, so repeats interleave them.
//!
//! Usage: `cargo bench -p dem-core --bench settled_packing -- [N ...] [--threads 1,2,4,8,16] [--steps S] [--precision f64,mixed]`

#[path = "common/args.rs"]
mod args;
#[path = "common/packing.rs"]
mod packing;

use dem_core::{Material, ParticleInit, Precision, SceneConfig, Simulation, Vec3};
use packing::*;
use std::time::Instant;

fn paper_sim(pos: &[Vec3], threads: usize, precision: Precision) -> Simulation {
    let mut cfg = SceneConfig::new(Material::paper(), 1e-6);
    cfg.walls = walls(0.0);
    cfg.precision = precision;
    let mut sim = Simulation::new(cfg, threads).unwrap();
    let init: Vec<_> = pos.iter().map(|&x| ParticleInit::at_rest(x, R)).collect();
    sim.add_particles(&init).unwrap();
    sim
}

/// FNV-1a over the bits of every position and velocity, in id order: equal hashes mean
/// bit-identical states (whatever the thread count, and before and after an optimisation).
fn state_hash(sim: &Simulation) -> u64 {
    let p = sim.particles();
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_unstable_by_key(|&k| p.id[k]);
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for k in order {
        for c in p.pos[k].iter().chain(p.vel[k].iter()) {
            for b in c.to_bits().to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

fn main() {
    let mut counts = Vec::new();
    let mut threads = vec![1usize, 2];
    let mut steps = 2000u64;
    let mut precisions = vec![Precision::F64];
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--threads" => threads = args::thread_list(args.next()),
            "--precision" => {
                let list = args
                    .next()
                    .expect("--precision needs a list such as f64,mixed");
                precisions = list
                    .split(',')
                    .map(|p| {
                        Precision::parse("--precision", p.trim()).unwrap_or_else(|e| panic!("{e}"))
                    })
                    .collect();
            }
            "--steps" => steps = args.next().unwrap().parse().unwrap(),
            "--bench" => {}
            s => {
                if let Ok(n) = s.parse() {
                    counts.push(n)
                }
            }
        }
    }
    if counts.is_empty() {
        counts = vec![20_000, 131_072];
    }
    println!("| particles | threads | precision | steps | particle-steps/s | parallel efficiency | pairs % | neighbor % | walls % | integrate % | bytes/particle | pairs/particle | contacts/particle | rebuilds | state hash |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for &n in &counts {
        let pos = settled(n, *threads.iter().max().unwrap());
        let mut base: Vec<Option<(usize, f64)>> = vec![None; precisions.len()];
        for (&t, (k, &prec)) in threads
            .iter()
            .flat_map(|t| std::iter::repeat(t).zip(precisions.iter().enumerate()))
        {
            let mut sim = paper_sim(&pos, t, prec);
            sim.step(500).unwrap(); // warm up: lists, caches, thread pool
            let r0 = sim.stats().rebuilds;
            let s0 = sim.timings();
            let t0 = Instant::now();
            sim.step(steps).unwrap();
            let wall = t0.elapsed().as_secs_f64();
            let s1 = sim.timings();
            let rate = (n as f64 * steps as f64) / wall;
            let (t_base, r_base) = *base[k].get_or_insert((t, rate));
            let efficiency = (rate / r_base) / (t as f64 / t_base as f64);
            let pct = |a: f64, b: f64| 100.0 * (a - b) / wall;
            let contacts = sim.contacts().len();
            println!(
                "| {n} | {t} | {prec} | {steps} | {rate:.3e} | {efficiency:.2} | {:.0} | {:.0} | {:.0} | {:.0} | {} | {:.2} | {:.2} | {} | {:016x} |",
                pct(s1.pairs_s, s0.pairs_s),
                pct(s1.neighbor_s, s0.neighbor_s),
                pct(s1.walls_s, s0.walls_s),
                pct(s1.integrate_s, s0.integrate_s),
                sim.memory_bytes() / n,
                sim.stats().pairs as f64 / n as f64,
                contacts as f64 / n as f64,
                sim.stats().rebuilds - r0,
                state_hash(&sim),
            );
        }
    }
}
