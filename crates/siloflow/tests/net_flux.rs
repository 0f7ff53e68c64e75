//! The outlet flux is counted net, down minus up: a sphere that bounces back above the outlet
//! plane and falls through again is one sphere through the outlet. At the driver's crossing
//! detection (`step_crossings`, run inside the engine loop) and on a whole micro discharge, whose
//! `run.json`, `crossings.parquet`, `flow.parquet` and `profiles.parquet` must agree on the net
//! count; a discharge checkpointed by a version without upward crossings is not resumed.

mod common;
use arrow::array::{Float64Array, Int64Array, Int8Array, UInt32Array};
use arrow::record_batch::RecordBatch;
use dem_core::{
    Material, ParticleInit, Particles, Relocation, SceneConfig, Simulation, StepObserver, Vec3,
};
use dem_sampling as ds;
use siloflow::files::read_parquet;
use siloflow::run::{fill, run, run_from, step_crossings, RunError, RunOptions};
use siloflow::summary::SummaryFile;
use std::path::Path;

/// Records the crossings before every step, and once the sphere is 4 mm below the plane kicks it
/// back up (its vertical velocity reversed, times 0.9: a collision under the plate).
struct Probe<'a> {
    plane: ds::OutletPlane,
    inv_mass: f64,
    found: &'a mut Vec<ds::Crossing>,
    kicked: bool,
}

impl StepObserver for Probe<'_> {
    fn before_step(&mut self, p: &Particles, time: f64, dt: f64) {
        let found = &mut *self.found;
        step_crossings(p, time, dt, &self.plane, self.inv_mass, |c| found.push(c)).unwrap();
    }
    fn after_step(&mut self, p: &Particles, _: f64, moves: &mut Vec<Relocation>) -> bool {
        if !self.kicked && p.pos[0].z < -0.004 {
            let v = p.vel[0];
            moves.push(Relocation {
                id: p.id[0],
                position: p.pos[0],
                velocity: Vec3::new(v.x, v.y, -0.9 * v.z),
            });
            self.kicked = true;
        }
        true
    }
}

/// One sphere in free fall (no walls) through z = 0, kicked back up under it: the driver's
/// detection records down, up, down, in time order, and the sphere counts once in the net W
/// (m / T exactly) and in v(r), where the up and the second down cancel: above the plane the
/// sphere flies ballistically (velocity Verlet is exact for a constant force), so it rises and
/// falls through the plane at equal and opposite speeds, and v(r) is the first passage's v_z to
/// rounding (relative 1e-12: some ten thousand steps of ~1e-16 each).
#[test]
fn a_recrossing_sphere_counts_once() {
    let material = Material::paper();
    let dt = 5e-6; // resolves the paper material's contact (not met here: no walls, one sphere)
    let mut sim = Simulation::new(SceneConfig::new(material, dt), 1).unwrap();
    let r = 1.0 / 64.0;
    let mut init = ParticleInit::at_rest(Vec3::new(0.003, -0.002, 0.01), r);
    init.velocity = Vec3::new(0.0, 0.0, -0.5);
    sim.add_particles(&[init]).unwrap();
    let mass = material.sphere_mass(r);
    let mut found = Vec::new();
    let mut probe = Probe {
        plane: ds::OutletPlane::new(0.0, 0.0, 0.0).unwrap(),
        inv_mass: 1.0 / mass,
        found: &mut found,
        kicked: false,
    };
    sim.step_observed(50_000, &mut probe).unwrap();
    assert!(probe.kicked);
    let dirs: Vec<i8> = found.iter().map(|c| c.direction).collect();
    assert_eq!(dirs, vec![ds::DOWN, ds::UP, ds::DOWN], "{found:?}");
    assert!(found.windows(2).all(|w| w[0].time < w[1].time));
    let t_end = sim.time();
    let times: Vec<f64> = found.iter().map(|c| c.time).collect();
    let w = ds::flow_rate(
        &times,
        ds::Masses::Directed {
            mass,
            direction: &dirs,
        },
        0.0,
        t_end,
    )
    .unwrap();
    assert_eq!(w.count, 1);
    assert_eq!(w.w, mass / t_end);
    let bins = ds::RadialBins::equal_width(0.01, 1).unwrap();
    let v = ds::velocity_profile(&found, &bins).unwrap();
    assert_eq!((v.count[0], v.crossings[0]), (1, 3));
    let first = found[0].vz;
    assert!(
        ((v.mean[0] - first) / first).abs() < 1e-12,
        "{} vs {first}",
        v.mean[0]
    );
}

fn column<'a, T: 'static>(b: &'a RecordBatch, name: &str) -> &'a T {
    b.column_by_name(name)
        .unwrap_or_else(|| panic!("no column {name}"))
        .as_any()
        .downcast_ref::<T>()
        .unwrap_or_else(|| panic!("column {name} has another type"))
}

/// (time, id, r, direction) of every row of `crossings.parquet`, in file order.
fn crossings(dir: &Path) -> Vec<(f64, u32, f64, i8)> {
    let mut out = Vec::new();
    for b in read_parquet(&dir.join("crossings.parquet")).unwrap() {
        let t = column::<Float64Array>(&b, "time");
        let id = column::<UInt32Array>(&b, "id");
        let r = column::<Float64Array>(&b, "r");
        let d = column::<Int8Array>(&b, "direction");
        for k in 0..b.num_rows() {
            out.push((t.value(k), id.value(k), r.value(k), d.value(k)));
        }
    }
    out
}

/// A profiles column as bit patterns (NaN-safe comparisons).
fn f64_column(dir: &Path, name: &str) -> Vec<u64> {
    read_parquet(&dir.join("profiles.parquet"))
        .unwrap()
        .iter()
        .flat_map(|b| column::<Float64Array>(b, name).values().to_vec())
        .map(f64::to_bits)
        .collect()
}

fn sum_i64(dir: &Path, file: &str, name: &str) -> i64 {
    read_parquet(&dir.join(file))
        .unwrap()
        .iter()
        .map(|b| column::<Int64Array>(b, name).values().iter().sum::<i64>())
        .sum()
}

/// Makes the checkpoint in `dir` look like one written before upward crossings were recorded:
/// no `net_crossings` flag, 8-element crossing records, no upward ones.
fn make_old_checkpoint(dir: &Path) {
    let path = dir.join("checkpoint.bin");
    let bytes = std::fs::read(&path).unwrap();
    let at = b"SILOFLOW-CHECKPOINT".len();
    // The document {driver, engine}, as a JSON value (the engine's numbers round-trip exactly).
    let mut doc: serde_json::Value = rmp_serde::from_slice(&bytes[at + 4..]).unwrap();
    let js = &mut doc["driver"];
    js.as_object_mut().unwrap().remove("net_crossings").unwrap();
    let old: Vec<serde_json::Value> = js["crossings"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c[8] == 1)
        .map(|c| serde_json::Value::Array(c.as_array().unwrap()[..8].to_vec()))
        .collect();
    js["crossings"] = serde_json::Value::Array(old);
    let mut out = bytes[..at + 4].to_vec();
    out.extend_from_slice(&rmp_serde::to_vec_named(&doc).unwrap());
    std::fs::write(&path, out).unwrap();
}

/// A micro discharge, stopped during the transient and resumed: the tables and `run.json` agree
/// on the net count exactly (integers; W to 1e-12 relative, the rounding of a sum of a few
/// hundred masses), each sphere's crossings alternate down and up (an upward crossing only ever
/// follows that sphere's downward one; after a re-insertion under the plate the next is down
/// again), and the same checkpoint made old is refused on resume with a message saying why.
#[test]
fn a_micro_discharge_counts_net_everywhere() {
    let mut s = common::micro();
    s.outlet.radius = 0.075; // 4.8 r_p: flows without arching
    let (settled, out, old) = (
        common::tmp("nf-settled"),
        common::tmp("nf-run"),
        common::tmp("nf-old"),
    );
    let f = fill(&s, &RunOptions::new(&settled), false)
        .unwrap()
        .to_json();
    let t_open = f["simulated_time_s"].as_f64().unwrap();
    let stop = RunOptions {
        until: Some(t_open + 0.05),
        ..RunOptions::new(&out)
    };
    let part = run_from(&s, &stop, &settled).unwrap().to_json();
    assert_eq!(part["complete"], false);
    std::fs::create_dir_all(&old).unwrap();
    for file in ["checkpoint.bin", "scene.toml"] {
        std::fs::copy(out.join(file), old.join(file)).unwrap();
    }
    make_old_checkpoint(&old);
    match run(&s, &RunOptions::new(&old), true) {
        Err(RunError::Input(e)) => assert!(
            e.contains("downward crossings only") && e.contains("start it anew"),
            "{e}"
        ),
        other => panic!("an old discharge checkpoint was not refused: {other:?}"),
    }
    let sum = run(&s, &RunOptions::new(&out), true).unwrap().to_json();
    assert_eq!(sum["complete"], true, "{}", sum["status"]);
    let all = crossings(&out);
    assert!(all.len() > 50, "{} crossings", all.len());
    // Per sphere, in time order: down first, and never up twice in a row.
    let mut by_id = std::collections::BTreeMap::<u32, Vec<(f64, i8)>>::new();
    for &(t, id, _, d) in &all {
        by_id.entry(id).or_default().push((t, d));
    }
    for (id, seq) in &by_id {
        assert!(seq.windows(2).all(|w| w[0].0 <= w[1].0), "sphere {id}");
        assert_eq!(seq[0].1, ds::DOWN, "sphere {id}: {seq:?}");
        assert!(
            seq.windows(2)
                .all(|w| !(w[0].1 == ds::UP && w[1].1 == ds::UP)),
            "sphere {id}: {seq:?}"
        );
    }
    // run.json against the table, over the sampling window [t0, t1).
    let win = &sum["sampling_window_s"];
    let (t0, t1) = (win[0].as_f64().unwrap(), win[1].as_f64().unwrap());
    let inw: Vec<_> = all.iter().filter(|c| c.0 >= t0 && c.0 < t1).collect();
    let up = inw.iter().filter(|c| c.3 == ds::UP).count() as i64;
    let down = inw.len() as i64 - up;
    let r = &sum["results"];
    assert_eq!(r["upward_crossings"].as_i64(), Some(up));
    assert_eq!(sum["crossings_in_window"].as_i64(), Some(down + up));
    assert_eq!(sum["net_crossings_in_window"].as_i64(), Some(down - up));
    let mass = s.material.material().sphere_mass(s.particles.radius);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
    let w = r["w_kg_s"].as_f64().unwrap();
    assert!(close(w, mass * (down - up) as f64 / (t1 - t0)), "W = {w}");
    let wd = r["w_down_only_kg_s"].as_f64().unwrap();
    assert!(close(wd, mass * down as f64 / (t1 - t0)), "W down = {wd}");
    // The profiles' net counts: the window's crossings inside the outlet radius.
    let inside: i64 = inw
        .iter()
        .filter(|c| c.2 <= s.outlet.radius)
        .map(|c| c.3 as i64)
        .sum();
    assert_eq!(sum_i64(&out, "profiles.parquet", "v_count"), inside);
    // The flux decomposition counts the same crossings, and its four terms add up to the gap
    // between the paper's estimate and the count (to the rounding of sums of a few hundred
    // terms: 1e-9 of W).
    let dec = &r["flux_decomposition"];
    let term = |k: &str| {
        dec[k]["kg_s"]
            .as_f64()
            .unwrap_or_else(|| panic!("{k}: {dec}"))
    };
    let wc = term("w_counted");
    assert!(
        close(wc, mass * inside as f64 / (t1 - t0)),
        "decomposition's count {wc}"
    );
    let sum_terms = term("position") + term("weighting") + term("correlation") + term("residual");
    let gap = term("w_paper_estimate") - wc;
    assert!((sum_terms - gap).abs() <= 1e-9 * wc, "{sum_terms} vs {gap}");
    // One interval per 0.01 s of the window; the paper's and the centred prisms from the same
    // snapshots, the scene's being the centred one (micro: prism_bottom = -r_p = -h/2).
    let intervals = dec["intervals"].as_u64().unwrap() as f64;
    assert!((intervals - (t1 - t0) / s.sampling.correlation_interval).abs() <= 1.0);
    assert_eq!(s.sampling.prism_bottom, -0.5 * s.sampling.prism_height);
    assert_eq!(
        f64_column(&out, "phi_mean"),
        f64_column(&out, "phi_centred_mean")
    );
    assert_ne!(
        f64_column(&out, "phi_paper_mean"),
        f64_column(&out, "phi_mean")
    );
    // The flow series' net counts: every crossing from the opening to the last whole interval.
    let fi = s.sampling.flow_interval;
    let n = sum_i64(&out, "flow.parquet", "count");
    let intervals = read_parquet(&out.join("flow.parquet"))
        .unwrap()
        .iter()
        .map(|b| b.num_rows())
        .sum::<usize>();
    let end = t_open + intervals as f64 * fi;
    let expect: i64 = all
        .iter()
        .filter(|c| c.0 >= t_open && c.0 < end)
        .map(|c| c.3 as i64)
        .sum();
    assert_eq!(n, expect);
    eprintln!(
        "micro discharge: {down} down, {up} up in the window; W = {w} kg/s net, {wd} kg/s downward only"
    );
    for d in [settled, out, old] {
        std::fs::remove_dir_all(d).unwrap();
    }
}
