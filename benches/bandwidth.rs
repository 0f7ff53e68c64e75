//! Memory bandwidth of the machine, the ceiling of a memory-bound particle step.
//!
//! The STREAM triad a[i] = b[i] + s c[i] (McCalpin, IEEE TCCA Newsletter, 1995) over three f64
//! arrays, on a rayon pool of each thread count, counting 24 bytes per element as STREAM does
//! (the write-allocate read of `a` is not counted). Two sizes: arrays that together hold about
//! what the engine holds for a paper-scale scene (131 072 spheres at ~600 B each, 75 MiB), and
//! arrays far larger than any cache (1.5 GiB). The best of `--repeat` passes is reported.
//!
//! Set against the engine's bytes per particle (the `settled_packing` bench), the rate gives the
//! particle-steps per second at which a step that streams its state once would be memory bound.
//!
//! Usage: `cargo bench -p dem-core --bench bandwidth -- [--threads 1,2] [--repeat 10]`

#[path = "common/args.rs"]
mod args;

use rayon::prelude::*;
use std::time::Instant;

/// Best triad rate over `repeat` passes on arrays of `n` f64, GB/s (1e9 bytes).
fn triad(n: usize, threads: usize, repeat: usize) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let chunk = 1 << 16;
        let mut a = vec![0.0f64; n];
        let b: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let c: Vec<f64> = (0..n).map(|i| (n - i) as f64).collect();
        let s = 3.0;
        let mut best = f64::INFINITY;
        for _ in 0..repeat {
            let t0 = Instant::now();
            a.par_chunks_mut(chunk)
                .zip(b.par_chunks(chunk).zip(c.par_chunks(chunk)))
                .for_each(|(a, (b, c))| {
                    for ((a, b), c) in a.iter_mut().zip(b).zip(c) {
                        *a = b + s * c;
                    }
                });
            best = best.min(t0.elapsed().as_secs_f64());
        }
        // Keep the result observable.
        assert_eq!(a[n / 2], (n / 2) as f64 + s * (n - n / 2) as f64);
        24.0 * n as f64 / best / 1e9
    })
}

fn main() {
    let mut threads = vec![1usize, 2];
    let mut repeat = 10usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--threads" => threads = args::thread_list(args.next()),
            "--repeat" => {
                repeat = args
                    .next()
                    .and_then(|r| r.parse().ok())
                    .filter(|&r| r >= 1)
                    .expect("--repeat needs an integer >= 1")
            }
            _ => {}
        }
    }
    println!("| array set | bytes | threads | triad GB/s | parallel efficiency |");
    println!("|---|---|---|---|---|");
    for (label, bytes) in [
        ("paper-scale state", 75usize << 20),
        ("beyond any cache", 1536usize << 20),
    ] {
        let n = bytes / 24;
        let mut base: Option<(usize, f64)> = None;
        for &t in &threads {
            let rate = triad(n, t, repeat);
            let (t0, r0) = *base.get_or_insert((t, rate));
            let eff = (rate / r0) / (t as f64 / t0 as f64);
            println!(
                "| {label} | {} MiB | {t} | {rate:.1} | {eff:.2} |",
                bytes >> 20
            );
        }
    }
}
