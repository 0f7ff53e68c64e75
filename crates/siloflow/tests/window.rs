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
use siloflow::summary::WindowResults;
use siloflow::tables::crossings_from_batches;

/// The keys of `results` that the tables cannot give.
#[test]
fn the_window_of_a_run_is_its_run_json() {
    let mut s = common::micro();
    s.outlet.radius = 0.075; // 4.8 r_p: flows without arching
    let out = common::tmp("window-run");
    let sum = run(&s, &RunOptions::new(&out), false).unwrap();
    let ran = &sum.results.window;
    assert!(ran.w_se_kg_s.is_some(), "the micro run has a blocking SE");
    let ws = window_of_run(&out, None, None).unwrap();
    // Every result of the window equals run.json's, bit for bit, except those the tables do
    // not carry: the paper's and the centred prism's φ and the fine snapshots.
    let expected = WindowResults {
        w_from_profiles_paper_prism_kg_s: None,
        w_from_profiles_paper_prism_se_kg_s: None,
        w_from_profiles_centred_prism_kg_s: None,
        w_from_profiles_centred_prism_se_kg_s: None,
        flux_decomposition: None,
        ..ran.clone()
    };
    assert_eq!(ws.results(), expected);
    assert_eq!(sum.crossings_in_window, ws.crossings as u64);
    assert_eq!(sum.net_crossings_in_window, ws.net_crossings());
    let [Some(t0), Some(t1)] = sum.sampling_window_s else {
        panic!("no window: {:?}", sum.sampling_window_s)
    };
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
