//! What the run-level tests share: a fresh temporary directory and the micro silo.

#![allow(dead_code)]

use siloflow::scene::Silo;
use std::path::{Path, PathBuf};

/// A fresh temporary directory (`tempfile`), removed when dropped. It reads as a [`Path`]
/// (`dir.join(..)`), converts into a [`PathBuf`] (`RunOptions::new(&dir)`), and the tests that
/// write into it may create or remove it first: the drop ignores a missing directory.
pub struct TmpDir(tempfile::TempDir);

impl std::ops::Deref for TmpDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.path()
    }
}

impl AsRef<Path> for TmpDir {
    fn as_ref(&self) -> &Path {
        self.0.path()
    }
}

impl From<&TmpDir> for PathBuf {
    fn from(d: &TmpDir) -> PathBuf {
        d.0.path().to_path_buf()
    }
}

/// A fresh, empty temporary directory for test `name` (the name is its prefix).
pub fn tmp(name: &str) -> TmpDir {
    TmpDir(
        tempfile::Builder::new()
            .prefix(&format!("siloflow-{name}-"))
            .tempdir()
            .expect("a temporary directory"),
    )
}

/// The micro silo: the tiny scene cut to 500 spheres, R_c = 6.4 r_p, R = 3.84 r_p, fixed windows
/// of a 0.1 s transient and 0.4 s of sampling (shorter than the steadiness test's 1 s, so they
/// must be fixed), on one thread (a few seconds a run). A test of the stop rules lengthens the
/// windows and sets `discharge.fixed_windows = false`.
pub fn micro() -> Silo {
    let mut s = Silo::from_file(Path::new(concat!(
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
