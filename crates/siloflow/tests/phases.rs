//! The run's phases on a micro silo (500 spheres, R_c = 6.4 r_p): re-insertion onto the free
//! surface, the stop rules, the staged fill, fill once / open many, and the checkpoint format.

mod common;
use siloflow::files::read_parquet;
use siloflow::run::{fill, run, run_from, RunOptions, WallClock};
use siloflow::scene::Silo;
use siloflow::summary::SummaryFile;
use std::path::Path;

fn tmp(name: &str) -> common::TmpDir {
    common::tmp(&format!("ph-{name}"))
}

use common::micro;

fn f64_column(dir: &Path, file: &str, name: &str) -> Vec<f64> {
    read_parquet(&dir.join(file))
        .unwrap()
        .iter()
        .flat_map(|b| {
            b.column_by_name(name)
                .unwrap()
                .as_any()
                .downcast_ref::<arrow::array::Float64Array>()
                .unwrap()
                .values()
                .to_vec()
        })
        .collect()
}

/// Re-inserted spheres land on the resting column, so the highest sphere stays within 10 r_p of
/// the settled column's top at every snapshot of the discharge (placing them above the highest
/// sphere, in flight or not, ratchets the insertion height up by ~2 r_p per insertion: after the
/// ~200 insertions of this run the top would be metres up). The same run checks the stop rules:
/// the transient ends by the online steadiness test before its 3 s bound, and the sampling by
/// the SE target once 5 snapshots are in, before its 3 s bound.
#[test]
fn reinsertion_lands_on_the_surface_and_the_stop_rules_end_the_phases() {
    let mut s = micro();
    // 4.2 r_p: micro's 3.84 r_p outlet can clog within the 3 s this test flows, and a wider one
    // (4.5 r_p, 70 % of this narrow container's radius) drains the column faster than the
    // re-inserted spheres settle onto it.
    s.outlet.radius = 0.065;
    s.output.particle_snapshot_interval = 0.1;
    s.discharge.transient = 3.0;
    s.discharge.duration = 3.0;
    s.discharge.fixed_windows = false;
    s.sampling.target_relative_se = 0.1;
    s.sampling.min_configurations = 5;
    let out = tmp("surface");
    let summary = run(&s, &RunOptions::new(&out), false).unwrap().to_json();
    assert_eq!(summary["complete"], true, "{}", summary["status"]);
    let r = s.particles.radius;
    let top = summary["fill"]["column_top_m"].as_f64().unwrap();
    let t_open = summary["t_open_s"].as_f64().unwrap();
    let mut checked = 0;
    let mut k = 0;
    while out.join(format!("particles_{k:05}.parquet")).exists() {
        let file = format!("particles_{k:05}.parquet");
        let t = f64_column(&out, &file, "time")[0];
        if t > t_open {
            let zmax = f64_column(&out, &file, "z")
                .into_iter()
                .fold(f64::MIN, f64::max);
            assert!(
                zmax < top + 10.0 * r,
                "t = {t}: highest sphere at {zmax} m, settled top {top} m"
            );
            checked += 1;
        }
        k += 1;
    }
    let reinsertions = summary["reinsertions"].as_u64().unwrap();
    assert!(
        checked >= 10 && reinsertions > 100,
        "{checked} snapshots, {reinsertions} insertions"
    );
    let phases = &summary["phases"];
    let transient = phases["transient_ended_by"].as_str().unwrap();
    let sampling = phases["sampling_ended_by"].as_str().unwrap();
    assert!(transient.starts_with("steady flow"), "{transient}");
    assert!(sampling.starts_with("target reached"), "{sampling}");
    let w = &summary["sampling_window_s"];
    let (t0, t1) = (w[0].as_f64().unwrap(), w[1].as_f64().unwrap());
    assert!(
        // Five snapshots 0.1 s apart need 0.4 s (to within half a step of the clock).
        t0 - t_open < 3.0 && t1 - t0 < 3.0 && t1 - t0 >= 0.4 - 0.5 * s.run.dt,
        "window {w}"
    );
    let rel = summary["error_budget"]["w_relative_se"].as_f64().unwrap();
    assert!(rel <= 0.1, "{rel}");
    assert!(summary["results"]["packing_snapshots"].as_u64().unwrap() >= 5);
    std::fs::remove_dir_all(out).unwrap();
}

/// `fill` then `run --from` gives the crossings of a single `run` bit for bit; the settled state
/// also opens scenes with another outlet, Δt, window and seed, and refuses one filled otherwise.
#[test]
fn fill_once_open_many() {
    let mut s = micro();
    // A wider outlet than the micro silo's (4.8 r_p rather than 3.84 r_p), which arches often.
    s.outlet.radius = 0.075;
    let (single, settled, opened) = (tmp("single"), tmp("settled"), tmp("opened"));
    let a = run(&s, &RunOptions::new(&single), false).unwrap().to_json();
    let f = fill(&s, &RunOptions::new(&settled), false)
        .unwrap()
        .to_json();
    assert_eq!(f["complete"], true);
    for file in ["settled.bin", "settled.parquet", "fill.json", "scene.toml"] {
        assert!(settled.join(file).exists(), "{file}");
    }
    let b = run_from(&s, &RunOptions::new(&opened), &settled)
        .unwrap()
        .to_json();
    let (ca, cb) = (
        read_parquet(&single.join("crossings.parquet")).unwrap(),
        read_parquet(&opened.join("crossings.parquet")).unwrap(),
    );
    let n = ca.iter().map(|b| b.num_rows()).sum::<usize>();
    assert!(n > 20, "{n} crossings");
    assert_eq!(ca, cb, "fill + run --from differs from a single run");
    assert_eq!(a["results"], b["results"]);
    assert_eq!(a["t_open_s"], b["t_open_s"]);
    // The settled table is the state at the opening.
    let z = f64_column(&settled, "settled.parquet", "z");
    assert_eq!(z.len(), 500);
    let t = f64_column(&settled, "settled.parquet", "time")[0];
    assert_eq!(Some(t), a["t_open_s"].as_f64());
    // What may differ: outlet, Δt (same k_n), windows, seed.
    let mut other = s.clone();
    other.outlet.radius = 0.065;
    other.run.dt = 8e-6;
    other.run.seed = 7;
    other.discharge.duration = 0.2;
    other.validate().unwrap();
    let other_out = tmp("other");
    let c = run_from(&other, &RunOptions::new(&other_out), &settled)
        .unwrap()
        .to_json();
    assert_eq!(c["complete"], true, "{}", c["status"]);
    assert_eq!(c["t_open_s"], a["t_open_s"]);
    // What must match is named when it does not.
    for (field, change) in [
        (
            "particles.count",
            Box::new(|s: &mut Silo| s.particles.count = 400) as Box<dyn Fn(&mut Silo)>,
        ),
        ("material.kn", Box::new(|s: &mut Silo| s.material.kn = 2e6)),
        (
            "fill.restitution",
            Box::new(|s: &mut Silo| s.fill.restitution = Some(0.5)),
        ),
        (
            "container.radius",
            Box::new(|s: &mut Silo| s.container.radius = 0.11),
        ),
    ] {
        let mut bad = s.clone();
        change(&mut bad);
        let bad_out = tmp("bad");
        let e = run_from(&bad, &RunOptions::new(&bad_out), &settled).unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(e, siloflow::run::RunError::Input(_))
                && msg.contains(field)
                && !msg.contains('\n'),
            "{field}: {msg}"
        );
    }
}

/// A staged fill: poured at k_n/16 and Δt·4, stiffened in two ramped stages to the scene's k_n
/// and Δt.
/// Each stage is logged with its stiffness and step, the time runs on across the Δt changes,
/// the energy jump of each stiffening is booked (the guard sees no unexplained growth), and the
/// last stage settles at the scene's stiffness with overlaps of that stiffness: a sphere at the
/// bottom carries about the column's weight over its share of the plate, δ ≈ p d² / k_n, and
/// contact forces in a packing have an exponential tail, so the largest of N is about ln N times
/// the mean (allowed twice that). A fill left at k_n/16 would have 16 times the overlaps.
#[test]
fn staged_fill_stiffens_to_the_scene() {
    let mut s = micro();
    s.fill.soften = 16.0;
    s.fill.stages = 2;
    s.validate().unwrap();
    let out = tmp("staged");
    let f = fill(&s, &RunOptions::new(&out), false).unwrap().to_json();
    assert_eq!(f["complete"], true, "{}", f["status"]);
    let stages = f["stages"].as_array().unwrap();
    assert_eq!(stages.len(), 3);
    let kn: Vec<f64> = stages.iter().map(|x| x["kn"].as_f64().unwrap()).collect();
    let dt: Vec<f64> = stages.iter().map(|x| x["dt"].as_f64().unwrap()).collect();
    assert_eq!(kn, vec![1e6 / 16.0, 1e6 / 4.0, 1e6]);
    assert_eq!(dt, vec![4e-5, 2e-5, 1e-5]);
    for w in stages.windows(2) {
        assert_eq!(w[0]["t_end"], w[1]["t_start"]);
        let length = w[1]["t_end"].as_f64().unwrap() - w[1]["t_start"].as_f64().unwrap();
        assert!(length >= s.fill.stage_time - 1e-5, "{length}");
    }
    assert_eq!(f["simulated_time_s"], stages[2]["t_end"]);
    let guard = &f["guard"];
    assert!(
        guard["events"]
            .as_array()
            .unwrap()
            .iter()
            .all(|e| e["kind"] != "energy_growth"),
        "{guard}"
    );
    let rep = &f["report"];
    assert_eq!(rep["warnings"], serde_json::json!([]), "{rep}");
    let p = rep["weight_over_area_pa"].as_f64().unwrap();
    let d = 2.0 * s.particles.radius;
    let delta_scale = p * d * d / s.material.kn / s.particles.radius;
    let worst = rep["max_overlap_over_radius"].as_f64().unwrap();
    let bound = 2.0 * (s.particles.count as f64).ln() * delta_scale;
    assert!(worst < bound, "overlap {worst} r_p, bound {bound} r_p");
    // Denser than the gas it was poured at, below the densest packing of spheres (π/√18); this
    // container is too narrow (6.4 r_p) for a bulk value free of the walls' layering.
    let phi = rep["bulk_phi"].as_f64().unwrap();
    assert!(
        phi > s.fill.gas_fraction && phi < std::f64::consts::PI / 18f64.sqrt(),
        "bulk phi {phi}"
    );
    // Stopped in the middle of the first stiffening ramp (between two of its pieces) and
    // resumed, the fill settles to the same state bit for bit: the ramp's current stiffness and
    // step are part of the checkpoint.
    let t_mid = stages[1]["t_start"].as_f64().unwrap() + 0.37 * s.fill.stage_time;
    let out2 = tmp("staged-resumed");
    let opts = RunOptions {
        until: Some(t_mid),
        ..RunOptions::new(&out2)
    };
    let part = fill(&s, &opts, false).unwrap().to_json();
    assert_eq!(part["complete"], false);
    let resumed = fill(&s, &RunOptions::new(&out2), true).unwrap().to_json();
    assert_eq!(resumed["report"], f["report"]);
    assert_eq!(resumed["simulated_time_s"], f["simulated_time_s"]);
    std::fs::remove_dir_all(out).unwrap();
    std::fs::remove_dir_all(out2).unwrap();
}

/// `fill.steps_per_contact` runs every fill stage at that many steps per contact of its own
/// stiffness (at the fill's restitution), and the discharge then at the scene's `run.dt`: the
/// fill log holds Δt = t_c/20 at k_n and Δt √f at k_n/f, and the particle-steps after the
/// opening are N (t_end − t_open)/run.dt to within a step per chunk (N is constant under
/// re-insertion). The settled overlaps are those of the scene's stiffness (bound as in
/// `staged_fill_stiffens_to_the_scene`).
#[test]
fn a_fill_at_its_own_steps_per_contact_opens_at_the_scene_step() {
    let mut s = micro();
    s.fill.soften = 16.0;
    s.fill.stages = 2;
    s.fill.steps_per_contact = Some(20.0);
    s.validate().unwrap();
    let mat = s.fill_material();
    let m = mat.sphere_mass(s.particles.radius);
    let t_c = mat
        .contact_times(dem_core::material::reduced_mass(m, m))
        .t_c
        .unwrap();
    let out = tmp("own-spc");
    let a = run(&s, &RunOptions::new(&out), false).unwrap().to_json();
    assert_eq!(a["complete"], true, "{}", a["status"]);
    let stages = a["phases"]["fill_stages"].as_array().unwrap();
    let dt: Vec<f64> = stages.iter().map(|x| x["dt"].as_f64().unwrap()).collect();
    let want = [4.0 * t_c / 20.0, 2.0 * t_c / 20.0, t_c / 20.0];
    for (got, want) in dt.iter().zip(want) {
        assert!((got / want - 1.0).abs() < 1e-12, "{dt:?} against {want}");
    }
    assert!(
        t_c / 20.0 > 3.0 * s.run.dt,
        "the test needs a coarser fill step"
    );
    let n = s.particles.count as f64;
    let discharge_steps =
        (a["particle_steps"].as_f64().unwrap() - a["fill_particle_steps"].as_f64().unwrap()) / n;
    let span = a["simulated_time_s"].as_f64().unwrap() - a["t_open_s"].as_f64().unwrap();
    let expected = span / s.run.dt;
    assert!(
        (discharge_steps - expected).abs() < 1e-6 * expected + 2.0,
        "{discharge_steps} steps after the opening, {expected} at run.dt"
    );
    let rep = &a["fill"];
    let p = rep["weight_over_area_pa"].as_f64().unwrap();
    let d = 2.0 * s.particles.radius;
    let delta_scale = p * d * d / s.material.kn / s.particles.radius;
    let worst = rep["max_overlap_over_radius"].as_f64().unwrap();
    let bound = 2.0 * n.ln() * delta_scale;
    assert!(worst < bound, "overlap {worst} r_p, bound {bound} r_p");
    std::fs::remove_dir_all(out).unwrap();
}

/// `fill.soft_ke_threshold` ends the softened stages at their own, lower threshold and the last
/// one at `fill.ke_threshold`: each stage's logged kinetic energy is below its threshold, and
/// the first stage ends no earlier than with the scene's threshold alone (the two fills are the
/// same trajectory until the looser one stops). `fill.max_layer_speed` holds the last stage until
/// no layer of the column moves faster, up or down.
#[test]
fn the_settling_tests_hold_each_stage_until_met() {
    let mut s = micro();
    s.fill.soften = 16.0;
    s.fill.stages = 2;
    s.validate().unwrap();
    let (a, b) = (tmp("soft-a"), tmp("soft-b"));
    let loose = fill(&s, &RunOptions::new(&a), false).unwrap().to_json();
    let soft = s.fill.ke_threshold / 20.0;
    s.fill.soft_ke_threshold = Some(soft);
    s.validate().unwrap();
    let strict = fill(&s, &RunOptions::new(&b), false).unwrap().to_json();
    assert_eq!(strict["complete"], true, "{}", strict["status"]);
    let stages = strict["stages"].as_array().unwrap();
    let ke = |x: &serde_json::Value| x["ke_per_particle"].as_f64().unwrap();
    assert!(ke(&stages[0]) < soft && ke(&stages[1]) < soft, "{stages:?}");
    assert!(ke(&stages[2]) < s.fill.ke_threshold, "{stages:?}");
    let end0 = |f: &serde_json::Value| f["stages"][0]["t_end"].as_f64().unwrap();
    assert!(end0(&strict) >= end0(&loose));
    // With fill.max_layer_speed the last stage also waits for the column to stop moving: a
    // tenth of what the looser fill ended with, so the test cannot pass by chance.
    let sink = |f: &serde_json::Value| f["stages"][2]["layer_speed_m_s"].as_f64().unwrap();
    let loose_sink = sink(&loose);
    assert!(loose_sink > 0.0, "{loose}");
    assert_eq!(
        loose["report"]["layer_speed_m_s"],
        loose["stages"][2]["layer_speed_m_s"]
    );
    s.fill.soft_ke_threshold = None;
    s.fill.max_layer_speed = 0.1 * loose_sink;
    s.validate().unwrap();
    let c = tmp("soft-c");
    let rest = fill(&s, &RunOptions::new(&c), false).unwrap().to_json();
    assert_eq!(rest["complete"], true, "{}", rest["status"]);
    assert!(sink(&rest) < s.fill.max_layer_speed, "{}", rest["stages"]);
    let end = |f: &serde_json::Value| f["stages"][2]["t_end"].as_f64().unwrap();
    assert!(end(&rest) > end(&loose));
    std::fs::remove_dir_all(c).unwrap();
    std::fs::remove_dir_all(a).unwrap();
    std::fs::remove_dir_all(b).unwrap();
}

/// Checkpoints by wall clock, and a checkpoint of another format refused with a clear message.
/// The clock is a stepping one (an hour per reading), so the test does not depend on the
/// machine's speed.
#[test]
fn wall_clock_checkpoints_and_old_formats() {
    let mut s = micro();
    s.output.checkpoint_interval = 0.0;
    s.output.checkpoint_wall_interval = 3600.0;
    // With no simulated-time checkpoints, and none written at the end of a finished fill, a
    // fill shorter than the wall interval (a microsecond per reading) leaves no checkpoint.
    let none = tmp("wall-none");
    let opts = RunOptions {
        wall_clock: WallClock::Stepping(1e-6),
        ..RunOptions::new(&none)
    };
    assert_eq!(fill(&s, &opts, false).unwrap().to_json()["complete"], true);
    assert!(!none.join("checkpoint.bin").exists());
    std::fs::remove_dir_all(none).unwrap();
    // A clock that passes the interval at every reading: the wall clock alone wrote it.
    let out = tmp("wall");
    let opts = RunOptions {
        wall_clock: WallClock::Stepping(3600.0),
        ..RunOptions::new(&out)
    };
    let f = fill(&s, &opts, false).unwrap().to_json();
    assert_eq!(f["complete"], true);
    assert!(out.join("checkpoint.bin").exists());
    // The old layout: a u64 length, the driver's JSON, the engine state.
    let mut old = 2u64.to_le_bytes().to_vec();
    old.extend_from_slice(b"{}");
    std::fs::write(out.join("checkpoint.bin"), old).unwrap();
    let e = fill(&s, &RunOptions::new(&out), true)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("older siloflow") && e.contains("format 3"),
        "{e}"
    );
    // The previous container (format 2: the driver as JSON, then the engine's own binary) is
    // refused by its format number, before anything is decoded.
    let mut v2 = b"SILOFLOW-CHECKPOINT".to_vec();
    v2.extend_from_slice(&2u32.to_le_bytes());
    v2.extend_from_slice(&2u64.to_le_bytes());
    v2.extend_from_slice(b"{}");
    std::fs::write(out.join("checkpoint.bin"), v2).unwrap();
    let e = fill(&s, &RunOptions::new(&out), true)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("checkpoint format 2, this version reads format 3 only"),
        "{e}"
    );
    std::fs::remove_dir_all(out).unwrap();
}
