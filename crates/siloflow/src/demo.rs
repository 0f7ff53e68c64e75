//! A small pour-and-discharge demonstration: a few hundred spheres are dropped into a cylinder
//! closed by a plate, left to settle, and then the hole is opened.

use dem_core::{Material, ParticleInit, SceneConfig, Simulation, Vec3, Wall};
use std::time::Instant;

/// Parameters of the demo (SI units).
pub struct DemoParams {
    /// Number of spheres.
    pub particles: usize,
    /// Worker threads.
    pub threads: usize,
    /// Seconds to settle before opening the hole.
    pub settle_time: f64,
    /// Seconds of discharge.
    pub discharge_time: f64,
}

/// Runs the demo and prints what happened.
pub fn run(p: &DemoParams) -> dem_core::Result<()> {
    let r = 1.0 / 64.0;
    // The paper's steel beads softened 100x (k_n = 1e6 N/m), with Δt 10x larger so that a contact
    // still takes ~77 steps.
    let mat = Material {
        kn: 1e6,
        ..Material::paper()
    };
    let mut cfg = SceneConfig::new(mat, 1e-5);
    let container = 8.0 * r;
    let hole = 5.0 * r;
    cfg.walls = Wall::silo(container, 0.0);
    let mut sim = Simulation::new(cfg, p.threads)?;
    // A loose lattice with small pseudo-random velocities.
    let a = 2.2 * r;
    let mut init = Vec::new();
    let mut k = 0u64;
    'fill: for iz in 0.. {
        for ix in -4i32..=4 {
            for iy in -4i32..=4 {
                let (x, y) = (ix as f64 * a, iy as f64 * a);
                if x.hypot(y) > container - 1.1 * r {
                    continue;
                }
                if init.len() == p.particles {
                    break 'fill;
                }
                k = k
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (k >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                init.push(ParticleInit {
                    velocity: Vec3::new(0.3 * u, -0.2 * u, 0.0),
                    ..ParticleInit::at_rest(Vec3::new(x, y, 1.5 * r + iz as f64 * a), r)
                });
            }
        }
    }
    sim.add_particles(&init)?;
    let (pp, pw) = sim.contact_times(None).expect("particles present");
    println!(
        "siloflow demo: {} spheres (r = {r:.5} m) in a cylinder of radius {container:.3} m, k_n = {:.0e} N/m, dt = {:.0e} s",
        init.len(),
        mat.kn,
        sim.config().dt
    );
    println!(
        "  contact times: particle-particle {:.3e} s ({:.0} steps), particle-wall {:.3e} s ({:.0} steps)",
        pp.t_c.unwrap(),
        pp.steps_per_contact(sim.config().dt),
        pw.t_c.unwrap(),
        pw.steps_per_contact(sim.config().dt)
    );
    let t0 = Instant::now();
    let dt = sim.config().dt;
    let settle_steps = (p.settle_time / dt).round() as u64;
    sim.step(settle_steps)?;
    let e = sim.energy();
    let top = sim
        .particles()
        .pos
        .iter()
        .map(|x| x.z)
        .fold(f64::NEG_INFINITY, f64::max);
    println!(
        "  settled for {:.2} s: kinetic energy {:.3e} J ({:.2e} J per particle), column top z = {top:.3} m, max overlap {:.2} % of r",
        p.settle_time,
        e.kinetic_translational + e.kinetic_rotational,
        (e.kinetic_translational + e.kinetic_rotational) / init.len() as f64,
        100.0 * sim.max_overlap_ratio()
    );
    sim.set_walls(Wall::silo(container, hole))?;
    let discharge_steps = (p.discharge_time / dt).round() as u64;
    let chunk = (discharge_steps / 10).max(1);
    let mut done = 0;
    while done < discharge_steps {
        let n = chunk.min(discharge_steps - done);
        sim.step(n)?;
        done += n;
        let below = sim.particles().pos.iter().filter(|x| x.z < 0.0).count();
        println!(
            "  t = {:.3} s after opening a hole of radius {hole:.4} m: {below} spheres have left",
            done as f64 * dt
        );
    }
    let wall = t0.elapsed().as_secs_f64();
    let steps = settle_steps + discharge_steps;
    println!(
        "  {} steps in {wall:.2} s wall time on {} thread(s): {:.3e} particle-steps/s ({} neighbour-list builds)",
        steps,
        p.threads,
        steps as f64 * init.len() as f64 / wall,
        sim.stats().rebuilds
    );
    Ok(())
}
