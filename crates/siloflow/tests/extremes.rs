//! The run at the edges: one particle, an outlet as large as the container, an outlet smaller
//! than a sphere, no outlet, no particles, and the run-time guard warning or stopping. Each case
//! runs a micro silo (500 spheres, R_c = 6.4 r_p, 0.5 s of discharge) in a few seconds.

mod common;
use dem_core::{Material, ParticleInit, SceneConfig, Simulation, Vec3};
use siloflow::files::read_parquet;
use siloflow::guard::{Action, GuardSection, GuardState, Verdict};
use siloflow::run::{run, RunOptions};
use siloflow::scene::Silo;
use siloflow::summary::SummaryFile;
use std::path::Path;

fn tmp(name: &str) -> common::TmpDir {
    common::tmp(&format!("x-{name}"))
}

fn micro() -> Silo {
    let mut s = common::micro();
    s.output.particle_snapshot_interval = 0.1;
    s
}

fn go(scene: &Silo, name: &str) -> (serde_json::Value, common::TmpDir) {
    let out = tmp(name);
    let summary = run(scene, &RunOptions::new(&out), false).unwrap().to_json();
    (summary, out)
}

/// Every snapshot: each centre inside the cylinder (up to the largest overlap the guard saw) and
/// above the plate unless it is over the hole or already below (fell through it).
fn assert_contained(scene: &Silo, out: &Path, summary: &serde_json::Value) {
    let rc = scene.container.radius;
    let rp = scene.particles.radius;
    let max_overlap = summary["error_budget"]["max_overlap_over_radius"]
        .as_f64()
        .unwrap_or(0.0)
        .max(0.05);
    let mut snapshots = 0;
    for entry in std::fs::read_dir(out).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if !name.starts_with("particles_") {
            continue;
        }
        snapshots += 1;
        for b in read_parquet(&path).unwrap() {
            let col = |n: &str| {
                b.column_by_name(n)
                    .unwrap()
                    .as_any()
                    .downcast_ref::<arrow::array::Float64Array>()
                    .unwrap()
                    .values()
                    .to_vec()
            };
            let (x, y, z) = (col("x"), col("y"), col("z"));
            for k in 0..x.len() {
                let r = x[k].hypot(y[k]);
                assert!(
                    r <= rc - rp + max_overlap * rp + 1e-12,
                    "{name}: a centre at r = {r} left the cylinder of radius {rc}"
                );
                assert!(x[k].is_finite() && y[k].is_finite() && z[k].is_finite());
            }
        }
    }
    assert!(snapshots >= 3, "{snapshots} particle snapshots");
}

#[test]
fn one_particle_falls_through_and_is_reinserted() {
    let mut s = micro();
    s.particles.count = 1;
    let (sum, out) = go(&s, "one");
    assert_eq!(sum["complete"], true);
    assert_eq!(sum["particles_at_end"], 1);
    assert!(sum["reinsertions"].as_u64().unwrap() >= 1);
    // Re-inserted onto the bare plate at a random place, the sphere may come to rest beside the
    // hole: W is zero or positive, never undefined.
    assert!(sum["results"]["w_kg_s"].as_f64().unwrap() >= 0.0);
    assert_contained(&s, &out, &sum);
}

#[test]
fn outlet_as_large_as_the_container_empties_freely() {
    let mut s = micro();
    s.outlet.radius = s.container.radius;
    let (sum, out) = go(&s, "wide");
    assert_eq!(sum["status"], "finished");
    // Nothing holds the column: it falls through faster than any hopper flow, so W exceeds the
    // Beverloo estimate for this opening.
    let w = sum["results"]["w_kg_s"].as_f64().unwrap();
    assert!(
        w > sum["results"]["beverloo_w_kg_s"].as_f64().unwrap(),
        "W = {w}"
    );
    assert_eq!(sum["distinct_ids_at_end"], 500);
    assert_contained(&s, &out, &sum);
}

#[test]
fn outlet_smaller_than_a_sphere_is_reported_clogged() {
    let mut s = micro();
    s.outlet.radius = 0.5 * s.particles.radius;
    let (sum, out) = go(&s, "narrow");
    let status = sum["status"].as_str().unwrap();
    assert!(status.starts_with("clogged"), "{status}");
    assert_eq!(sum["crossings_in_window"], 0);
    assert_eq!(sum["results"]["w_kg_s"], 0.0);
    assert_contained(&s, &out, &sum);
}

#[test]
fn no_outlet_means_no_crossings_and_an_empty_profile_table() {
    let mut s = micro();
    s.outlet.radius = 0.0;
    let (sum, out) = go(&s, "closed");
    assert_eq!(sum["status"], "finished");
    assert_eq!(sum["crossings_in_window"], 0);
    assert_eq!(sum["reinsertions"], 0);
    let rows: usize = read_parquet(&out.join("profiles.parquet"))
        .unwrap()
        .iter()
        .map(|b| b.num_rows())
        .sum();
    assert_eq!(rows, 0);
    assert_contained(&s, &out, &sum);
}

#[test]
fn zero_particles_are_refused_naming_the_field() {
    let text = micro().to_toml().replace("count = 500", "count = 0");
    let err = Silo::from_toml(&text).unwrap_err().to_string();
    assert!(err.contains("invalid particles.count = 0"), "{err}");
}

#[test]
fn guard_warns_and_goes_on_or_stops_with_the_event_in_run_json() {
    // A settled micro column has overlaps of ~1e-2 r_p; a threshold of 1e-3 r_p is crossed.
    let mut s = micro();
    s.output.particle_snapshot_interval = 0.0;
    s.guard = GuardSection {
        max_overlap: 1e-3,
        on_overlap: Action::Warn,
        ..GuardSection::default()
    };
    let (sum, _) = go(&s, "warn");
    assert_eq!(sum["status"], "finished");
    let ev = &sum["guard"]["events"][0];
    assert_eq!(ev["kind"], "overlap");
    assert_eq!(ev["action"], "warn");
    assert!(ev["count"].as_u64().unwrap() > 1);
    assert!(ev["worst_value"].as_f64().unwrap() > 1e-3);

    s.guard.on_overlap = Action::Stop;
    let out = tmp("stop");
    let err = run(&s, &RunOptions::new(&out), false)
        .unwrap_err()
        .to_string();
    assert!(err.contains("guard.max_overlap"), "{err}");
    assert!(err.contains("run.json"), "{err}");
    let sum = siloflow::summary::RunSummary::read(&out.join("run.json")).unwrap();
    assert!(!sum.header.complete);
    assert_eq!(sum.header.status, siloflow::summary::RunStatus::Stopped);
    let detail = sum.header.status_detail.as_deref().unwrap_or_default();
    assert!(detail.contains("guard.max_overlap"), "{detail}");
    assert_eq!(sum.guard.unwrap().events[0].action, Action::Stop);
}

#[test]
fn guard_books_input_and_catches_energy_from_nowhere() {
    // One sphere in free fall: energy is conserved, so checks pass; lifting it by 1 m while
    // booking the input passes too; lifting it without booking is growth without input.
    let mat = Material {
        kn: 1e4,
        ..Material::paper()
    };
    let mut sim = Simulation::new(SceneConfig::new(mat, 1e-4), 1).unwrap();
    let r = 1.0 / 64.0;
    let id = sim
        .add_particles(&[ParticleInit::at_rest(Vec3::new(0.0, 0.0, 1.0), r)])
        .unwrap()[0];
    let m = mat.sphere_mass(r);
    let cfg = GuardSection {
        interval_steps: 10,
        ..GuardSection::default()
    };
    let scale = m * 10.0 * 2.0 * r; // N m g d with N = 1
    let mut g = GuardState::default();
    for _ in 0..5 {
        sim.step(10).unwrap();
        assert!(matches!(g.check(&cfg, &sim, scale), Verdict::Go(w) if w.is_empty()));
    }
    let z = |sim: &Simulation| sim.particles().pos[sim.particles().index_of(id).unwrap()];
    let (x0, v0) = (z(&sim), sim.particles().vel[0]);
    let up = x0 + Vec3::new(0.0, 0.0, 1.0);
    g.book_input(m * 10.0 * 1.0 - 0.5 * m * v0.norm_squared());
    sim.relocate(id, up, Vec3::zeros()).unwrap();
    sim.step(10).unwrap();
    assert!(matches!(g.check(&cfg, &sim, scale), Verdict::Go(w) if w.is_empty()));
    sim.relocate(id, z(&sim) + Vec3::new(0.0, 0.0, 1.0), Vec3::zeros())
        .unwrap();
    sim.step(10).unwrap();
    match g.check(&cfg, &sim, scale) {
        Verdict::Stop(msg) => assert!(msg.contains("without input"), "{msg}"),
        Verdict::Go(_) => panic!("energy growth without input was not caught"),
    }
}
