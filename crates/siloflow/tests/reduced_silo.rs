//! The reduced silo (scenes/reduced_R06.toml) discharges steadily with the paper's outlet
//! physics. Tolerances: the paper finds v(0) within 10 % of √(2gR) on its full scene; the reduced
//! scene (half the container, softened contacts) is allowed 15 % (issue tracker). φ(0) must stay
//! below the random-close-packed bulk value 0.64, the outlet being dilated.

use dem_sampling::FlowInterval;
use siloflow::run::{run, RunOptions};
use siloflow::scene::Silo;
use siloflow::summary::SummaryFile;
use std::path::Path;

#[test]
fn reduced_silo_discharges_with_the_paper_scaling() {
    let scene = Silo::from_file(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/reduced_R06.toml"
    )))
    .unwrap();
    let tmp = tempfile::Builder::new()
        .prefix("siloflow-reduced-")
        .tempdir()
        .unwrap();
    let out = tmp.path().to_path_buf();
    let s = run(
        &scene,
        &RunOptions {
            out: out.clone(),
            threads: Some(2),
            until: None,
            progress: false,
            ..RunOptions::new(&out)
        },
        false,
    )
    .unwrap()
    .to_json();
    let r = &s["results"];
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} missing: {r}"));
    assert_eq!(s["complete"], true, "{}", s["status"]);
    // N is conserved by re-insertion.
    assert_eq!(s["particles_at_end"], 8000);
    assert_eq!(s["distinct_ids_at_end"], 8000);
    assert!(
        s["reinsertions"].as_u64().unwrap() > 500,
        "{}",
        s["reinsertions"]
    );
    // v(0) ≈ √(2gR).
    let (v0, scale) = (-f("v0_m_s"), f("sqrt_2gR_m_s"));
    assert!(
        (v0 / scale - 1.0).abs() < 0.15,
        "v(0) = {v0} vs sqrt(2gR) = {scale}"
    );
    // The outlet is dilated.
    let phi0 = f("phi0");
    assert!(phi0 > 0.1 && phi0 < 0.64, "phi(0) = {phi0}");
    // Steady flow over the sampling window: the least-squares slope of the 0.1 s flow series and
    // the difference between its two halves' means are each within 3 standard errors of zero
    // (`steady_state` with the whole window as its only candidate, so no truncation is tried).
    // For a stationary series of independent intervals each test fails with probability 0.27 %
    // (the intervals are longer than W's blocking length, at most 1/32 of the window). The
    // run's own check, whose transient search by MSER can put its truncation point in the second
    // half of a stationary series after a burst of flow (then it reports "not steady"), decides
    // only when sampling starts, not whether the flow is steady.
    let (t0, t1) = (
        s["sampling_window_s"][0].as_f64().unwrap(),
        s["sampling_window_s"][1].as_f64().unwrap(),
    );
    let flow = flow_series(&out.join("flow.parquet"));
    let window: Vec<_> = flow
        .into_iter()
        .filter(|i| i.t_start >= t0 - 1e-9 && i.t_end <= t1 + 1e-9)
        .collect();
    assert!(
        window.len() >= 10,
        "{} intervals in the window",
        window.len()
    );
    let criteria = dem_sampling::SteadyCriteria {
        z: 3.0,
        min_intervals: window.len(),
    };
    let st = dem_sampling::steady_state(&window, &criteria).unwrap();
    assert!(st.steady, "{st:?}");
    let (w, se) = (f("w_kg_s"), f("w_se_kg_s"));
    assert!(se > 0.0 && se < 0.1 * w, "W = {w} ± {se}");
    assert!(
        (w - st.mean_w).abs() < 4.0 * se + 0.1 * w,
        "W = {w}, {st:?}"
    );
    // Continuity: W from the profiles, ρ ∫ φ(r) v(r) 2πr dr, agrees with the counted W within
    // three combined standard errors.
    let (wp, sep) = (f("w_from_profiles_kg_s"), f("w_from_profiles_se_kg_s"));
    assert!(
        (w - wp).abs() < 3.0 * (se * se + sep * sep).sqrt(),
        "W = {w} ± {se}, from profiles {wp} ± {sep}"
    );
    // Every table is there.
    for t in ["crossings", "packing", "flow", "profiles"] {
        assert!(out.join(format!("{t}.parquet")).exists(), "{t}");
    }
    std::fs::remove_dir_all(&out).unwrap();
}

/// The flow series of a run's `flow.parquet`.
fn flow_series(path: &Path) -> Vec<FlowInterval> {
    use arrow::array::{Array, Float64Array, Int64Array};
    let mut out = Vec::new();
    for b in siloflow::files::read_parquet(path).unwrap() {
        let f = |name: &str| {
            b.column_by_name(name)
                .unwrap()
                .as_any()
                .downcast_ref::<Float64Array>()
                .unwrap()
                .values()
                .to_vec()
        };
        let (t_start, t_end, w) = (f("t_start"), f("t_end"), f("w"));
        let count = b.column_by_name("count").unwrap();
        let count = count.as_any().downcast_ref::<Int64Array>().unwrap();
        for k in 0..b.num_rows() {
            out.push(FlowInterval {
                t_start: t_start[k],
                t_end: t_end[k],
                count: count.value(k),
                w: w[k],
            });
        }
    }
    out
}
