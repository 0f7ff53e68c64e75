//! What the run-level tests share: a fresh temporary directory and the micro silo.

#![allow(dead_code)]

use siloflow::scene::Scene;
use std::path::{Path, PathBuf};

/// A fresh, empty temporary directory for test `name`.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("siloflow-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The micro silo: the tiny scene cut to 500 spheres, R_c = 6.4 r_p, R = 3.84 r_p, fixed windows
/// of a 0.1 s transient and 0.4 s of sampling (shorter than the steadiness test's 1 s, so they
/// must be fixed), on one thread (a few seconds a run). A test of the stop rules lengthens the
/// windows and sets `discharge.fixed_windows = false`.
pub fn micro() -> Scene {
    let mut s = Scene::from_file(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/tiny_R04.toml"
    )))
    .unwrap();
    s.particles.count = 500;
    s.container.radius = 0.1;
    s.outlet.radius = 0.06;
    s.discharge.transient = 0.1;
    s.discharge.duration = 0.4;
    s.discharge.fixed_windows = true;
    s.fill.max_time = 2.0;
    s.run.threads = 1;
    s.validate().unwrap();
    s
}
