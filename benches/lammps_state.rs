//! Throughput of dem-core on a state given as a file: the siloflow side of the comparison with
//! LAMMPS (`benches/lammps/compare.sh`, which writes the file and runs LAMMPS on the same state).
//!
//! The state is a CSV file with the header `id,x,y,z,radius` (SI units, one sphere a line; the
//! spheres start at rest, with no tangential history, as in the LAMMPS data file), or with the
//! header `id,x,y,z,radius,vx,vy,vz,wx,wy,wz` to start from these velocities. The scene is
//! the paper material ([`Material::paper`]: k_n = 1e8 N/m, e = 0.9, μ = 0.5, k_t/k_n = 2/7,
//! γ_t/γ_n = 1/3, ρ = 7520 kg/m³), gravity −10 m/s² along z, the container cylinder of radius
//! `--container` about the z axis and the bottom plate at z = 0 with a centred hole of radius
//! `--hole` (0: closed), the Verlet skin `--skin-fraction` × the diameter (siloflow's default 0.2),
//! orientations off, the pair kernel's arithmetic `--precision` (`f64`, the default, or `mixed`:
//! [`dem_core::Precision`]).
//!
//! It runs `--warmup` steps (lists, caches, thread pool), then times `sim.step(steps)` alone and
//! prints particle-steps per second, N × steps / wall time, as a line
//! `RESULT threads=T precision=P particles=N steps=S wall_s=… rate=… pair_contacts=… wall_contacts=… ke_trans=… ke_rot=… rebuilds=…`
//! for the script, after the state counts of the end of the run. With `--dump FILE` the final
//! positions and velocities are written as CSV (`id,x,y,z,vx,vy,vz,wx,wy,wz`, ids as in the input).
//!
//! Usage: `cargo bench -p dem-core --bench lammps_state -- --positions FILE [--container 0.5]
//!        [--hole 0] [--threads 1] [--steps 2000] [--warmup 200] [--dt 1e-6]
//!        [--skin-fraction 0.2] [--precision f64] [--dump FILE]`

use dem_core::{Material, ParticleInit, Precision, SceneConfig, Simulation, Vec3, Wall};
use std::io::{BufRead, Write};
use std::time::Instant;

struct Args {
    positions: String,
    container: f64,
    hole: f64,
    threads: usize,
    steps: u64,
    warmup: u64,
    dt: f64,
    skin_fraction: f64,
    precision: Precision,
    dump: Option<String>,
}

fn parse_args() -> Args {
    let mut a = Args {
        positions: String::new(),
        container: 0.5,
        hole: 0.0,
        threads: 1,
        steps: 2000,
        warmup: 200,
        dt: 1e-6,
        skin_fraction: 0.2,
        precision: Precision::F64,
        dump: None,
    };
    let mut args = std::env::args().skip(1);
    while let Some(k) = args.next() {
        let mut val = || args.next().unwrap_or_else(|| panic!("{k} needs a value"));
        match k.as_str() {
            "--positions" => a.positions = val(),
            "--container" => a.container = val().parse().unwrap(),
            "--hole" => a.hole = val().parse().unwrap(),
            "--threads" => a.threads = val().parse().unwrap(),
            "--steps" => a.steps = val().parse().unwrap(),
            "--warmup" => a.warmup = val().parse().unwrap(),
            "--dt" => a.dt = val().parse().unwrap(),
            "--skin-fraction" => a.skin_fraction = val().parse().unwrap(),
            "--precision" => {
                a.precision = Precision::parse("--precision", &val()).unwrap_or_else(|e| {
                    eprintln!("{e}");
                    std::process::exit(2)
                })
            }
            "--dump" => a.dump = Some(val()),
            "--bench" => {}
            other => panic!("unknown argument {other}"),
        }
    }
    if a.positions.is_empty() {
        eprintln!("usage: lammps_state --positions FILE [--container R_c] [--hole R] [--threads T] [--steps S] [--warmup W] [--dt DT] [--skin-fraction F] [--precision f64|mixed] [--dump FILE]");
        std::process::exit(2);
    }
    a
}

/// (ids, spheres) from the CSV `id,x,y,z,radius`, at rest, or `id,x,y,z,radius,vx,vy,vz,wx,wy,wz`.
fn read_state(path: &str) -> (Vec<i64>, Vec<ParticleInit>) {
    let f = std::fs::File::open(path).unwrap_or_else(|e| panic!("cannot open {path}: {e}"));
    let mut ids = Vec::new();
    let mut init = Vec::new();
    for (k, line) in std::io::BufReader::new(f).lines().enumerate() {
        let line = line.unwrap();
        if k == 0 || line.trim().is_empty() {
            continue; // header
        }
        let v: Vec<f64> = line.split(',').map(|s| s.trim().parse().unwrap()).collect();
        assert!(
            v.len() == 5 || v.len() == 11,
            "{path}:{}: expected id,x,y,z,radius[,vx,vy,vz,wx,wy,wz]",
            k + 1
        );
        ids.push(v[0] as i64);
        let mut p = ParticleInit::at_rest(Vec3::new(v[1], v[2], v[3]), v[4]);
        if v.len() == 11 {
            p.velocity = Vec3::new(v[5], v[6], v[7]);
            p.angular_velocity = Vec3::new(v[8], v[9], v[10]);
        }
        init.push(p);
    }
    (ids, init)
}

fn main() {
    let a = parse_args();
    let (ids, init) = read_state(&a.positions);
    let n = init.len();
    let mut cfg = SceneConfig::new(Material::paper(), a.dt);
    cfg.skin_fraction = a.skin_fraction;
    cfg.walls = Wall::silo(a.container, a.hole);
    cfg.precision = a.precision;
    let mut sim = Simulation::new(cfg, a.threads).unwrap();
    sim.add_particles(&init).unwrap();

    sim.step(a.warmup).unwrap();
    let r0 = sim.stats().rebuilds;
    let t0 = Instant::now();
    sim.step(a.steps).unwrap();
    let wall = t0.elapsed().as_secs_f64();
    let rate = n as f64 * a.steps as f64 / wall;

    let contacts = sim.contacts();
    let pair_contacts = contacts
        .iter()
        .filter(|c| c.wall.is_none() && c.overlap > 0.0)
        .count();
    let wall_contacts = contacts
        .iter()
        .filter(|c| c.wall.is_some() && c.overlap > 0.0)
        .count();
    let e = sim.energy();
    println!(
        "RESULT threads={} precision={} particles={n} steps={} wall_s={wall:.6} rate={rate:.6e} pair_contacts={pair_contacts} wall_contacts={wall_contacts} ke_trans={:.6e} ke_rot={:.6e} rebuilds={}",
        a.threads,
        a.precision.name(),
        a.steps,
        e.kinetic_translational,
        e.kinetic_rotational,
        sim.stats().rebuilds - r0
    );
    if let Some(path) = &a.dump {
        let p = sim.particles();
        let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
        writeln!(f, "id,x,y,z,vx,vy,vz,wx,wy,wz").unwrap();
        for (k, id) in ids.iter().enumerate() {
            let i = p.index_of(k as u32).unwrap();
            let (x, v, w) = (p.pos[i], p.vel[i], p.omega[i]);
            writeln!(
                f,
                "{id},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
                x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z
            )
            .unwrap();
        }
    }
}
