//! A run stopped with --until and resumed gives the same crossings, bit for bit, as an
//! uninterrupted run with the same seed (also when resumed on another thread count); and the
//! uninterrupted run gives the committed numbers of `results/tiny_R04/`, bit for bit.

use siloflow::files::read_parquet;
use siloflow::run::{run, RunOptions};
use siloflow::scene::Silo;
use siloflow::summary::SummaryFile;
use std::path::Path;

mod common;
use common::tmp;

fn crossings(dir: &Path) -> Vec<arrow::record_batch::RecordBatch> {
    read_parquet(&dir.join("crossings.parquet")).unwrap()
}

#[test]
fn resumed_run_reproduces_the_uninterrupted_crossings() {
    let scene = Silo::from_file(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/tiny_R04.toml"
    )))
    .unwrap();
    let (a, b) = (tmp("full"), tmp("split"));
    let opts = |out: &Path, threads, until| RunOptions {
        out: out.to_path_buf(),
        threads: Some(threads),
        until,
        progress: false,
        ..RunOptions::new(out)
    };
    let full = run(&scene, &opts(&a, 2, None), false).unwrap().to_json();
    // Stop during the discharge, between checkpoints, and resume on one thread.
    let part = run(&scene, &opts(&b, 2, Some(1.13)), false)
        .unwrap()
        .to_json();
    assert_eq!(part["complete"], false);
    let rest = run(&scene, &opts(&b, 1, None), true).unwrap().to_json();
    assert_eq!(rest["complete"], true);
    let (ca, cb) = (crossings(&a), crossings(&b));
    let rows: usize = ca.iter().map(|b| b.num_rows()).sum();
    assert!(rows > 100, "only {rows} crossings");
    assert_eq!(ca, cb, "crossings differ after resume");
    matches_the_committed_numbers(&a, &full);
    assert_eq!(full["results"], rest["results"]);
    assert_eq!(full["reinsertions"], rest["reinsertions"]);
    for d in [a, b] {
        for f in ["crossings", "packing", "flow", "profiles"] {
            assert!(d.join(format!("{f}.parquet")).exists(), "{f} missing");
        }
        assert!(d.join("run.json").exists());
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// The committed run of the tiny scene (`bash scripts/reproduce.sh tiny_R04`, on two threads as
/// here): its crossings table and its results, bit for bit. A change that moves results fails
/// here; one meant to move them remakes the folder with that command.
fn matches_the_committed_numbers(dir: &Path, summary: &serde_json::Value) {
    let committed = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../results/tiny_R04"
    ));
    let remake = "the tiny scene's results moved: if that is intended, remake them with `bash scripts/reproduce.sh tiny_R04`";
    let (got, want) = (
        crossings(dir),
        read_parquet(&committed.join("crossings.parquet")).unwrap(),
    );
    let concat = |b: &[arrow::record_batch::RecordBatch]| {
        arrow::compute::concat_batches(&b[0].schema(), b).unwrap()
    };
    let (got, want) = (concat(&got), concat(&want));
    assert_eq!(got.num_rows(), want.num_rows(), "{remake}: crossing count");
    for (i, field) in want.schema().fields().iter().enumerate() {
        let (g, w) = (got.column(i), want.column(i));
        assert_eq!(
            got.schema().field(i).name(),
            field.name(),
            "{remake}: columns"
        );
        if let (Some(g), Some(w)) = (
            g.as_any().downcast_ref::<arrow::array::Float64Array>(),
            w.as_any().downcast_ref::<arrow::array::Float64Array>(),
        ) {
            let bits = |a: &arrow::array::Float64Array| {
                a.values().iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            };
            assert_eq!(bits(g), bits(w), "{remake}: column {}", field.name());
        } else {
            assert_eq!(g, w, "{remake}: column {}", field.name());
        }
    }
    let text = std::fs::read_to_string(committed.join("run.json")).unwrap();
    let want: serde_json::Value = serde_json::from_str(&text).unwrap();
    // serde_json writes the shortest representation that reads back to the same f64, so equal
    // JSON numbers are equal bits.
    assert_eq!(
        summary["results"], want["results"],
        "{remake}: run.json results"
    );
    assert_eq!(
        summary["steadiness"], want["steadiness"],
        "{remake}: run.json steadiness"
    );
    for key in [
        "reinsertions",
        "particle_steps",
        "simulated_time_s",
        "crossings_in_window",
        "t_open_s",
    ] {
        assert_eq!(summary[key], want[key], "{remake}: run.json {key}");
    }
}
