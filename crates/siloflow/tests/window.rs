//! The window statistics of a finished run (`siloflow::run::window`) are the function that writes
//! `run.json`'s `results`: evaluated on a micro run's own sampling window, from its tables, they
//! equal `run.json` exactly (the tables store every f64 as computed, so the inputs are the same
//! bits). The paper's and the centred prism's φ and the fine snapshots are not in the tables, so
//! those results are null there. A part of the window counts the crossings of [t0, t1) of the
//! table, and a bad window or table is refused with a message naming it.

mod common;
use siloflow::files::read_parquet;
use siloflow::run::window::window_of_run;
use siloflow::run::{run, RunError, RunOptions};
use siloflow::tables::crossings_from_batches;

/// The keys of `results` that the tables cannot give.
const NOT_IN_TABLES: [&str; 5] = [
    "w_from_profiles_paper_prism_kg_s",
    "w_from_profiles_paper_prism_se_kg_s",
    "w_from_profiles_centred_prism_kg_s",
    "w_from_profiles_centred_prism_se_kg_s",
    "flux_decomposition",
];

#[test]
fn the_window_of_a_run_is_its_run_json() {
    let mut s = common::micro();
    s.outlet.radius = 0.075; // 4.8 r_p: flows without arching
    let out = common::tmp("window-run");
    let sum = run(&s, &RunOptions::new(&out), false).unwrap();
    let ran = &sum["results"];
    assert!(ran["w_se_kg_s"].is_f64(), "the micro run has a blocking SE");
    let ws = window_of_run(&out, None, None).unwrap();
    let got = ws.results_json();
    let got = got.as_object().unwrap();
    for (key, value) in got {
        if NOT_IN_TABLES.contains(&key.as_str()) {
            continue;
        }
        assert_eq!(value, &ran[key], "results.{key}");
    }
    for key in NOT_IN_TABLES {
        assert!(got[key].is_null(), "{key} = {}", got[key]);
    }
    // Every window-dependent key of run.json is given.
    for key in [
        "w_kg_s",
        "w_se_kg_s",
        "w_block_length_s",
        "v0_m_s",
        "phi0_se",
        "packing_snapshots",
        "profile_se",
    ] {
        assert!(got.contains_key(key), "{key}");
    }
    assert_eq!(sum["crossings_in_window"], ws.crossings);
    assert_eq!(sum["net_crossings_in_window"], ws.net_crossings());
    // The profiles table is the window's profiles (checked by value: NaN bins compare unequal).
    let window = sum["sampling_window_s"].as_array().unwrap();
    let (t0, t1) = (window[0].as_f64().unwrap(), window[1].as_f64().unwrap());
    assert_eq!((ws.t0, ws.t1), (t0, t1));

    // Half the window: the crossings of [t0, tm) of the table, net.
    let tm = 0.5 * (t0 + t1);
    let half = window_of_run(&out, None, Some(tm)).unwrap();
    let table =
        crossings_from_batches(&read_parquet(&out.join("crossings.parquet")).unwrap()).unwrap();
    let inside: Vec<_> = table
        .iter()
        .filter(|c| c.time >= t0 && c.time < tm)
        .collect();
    assert_eq!(half.crossings, inside.len());
    let net: i64 = inside.iter().map(|c| c.direction as i64).sum();
    assert_eq!(half.net_crossings(), net);
    let mass = s.material.material().sphere_mass(s.particles.radius);
    let w = mass * net as f64 / (tm - t0);
    assert!((half.w - w).abs() <= 1e-12 * w.abs(), "{} vs {w}", half.w);

    // Refused: an empty window, and a crossings table without its time column.
    match window_of_run(&out, Some(t1), Some(t0)) {
        Err(RunError::Input(e)) => assert!(e.contains("allowed finite t0 < t1"), "{e}"),
        other => panic!("an empty window was accepted: {other:?}"),
    }
    std::fs::write(out.join("crossings.parquet"), b"not parquet").unwrap();
    assert!(window_of_run(&out, None, None).is_err());
    let _ = std::fs::remove_dir_all(&out);
}
