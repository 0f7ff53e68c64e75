//! Python bindings: the `siloflow._core` extension module, a thin layer over the Rust crates.
//! The Pythonic API (argument coercion with numpy, the `Run` object, analysis, plots) lives in
//! `python/siloflow`; this module only converts, validates through the engine and releases the
//! GIL while the engine works.
//!
//! * Tables leave Rust as Arrow record batches through the C data interface (no per-row Python
//!   objects; float columns are numpy-viewable without copies).
//! * Every engine or scene error becomes `ValueError` carrying the same message the command line
//!   prints; a Rust panic becomes a Python exception (PyO3 catches it at the boundary).
//! * Long calls (`Simulation.step`, `Silo.run`, `cli`) poll for Ctrl-C: `step` returns between
//!   chunks of steps, `run` stops at the next step with a checkpoint.
//!
//! One file per class: `material.rs` (`Material`), `scene.rs` (`SceneConfig`), `simulation.rs`
//! (`Simulation`), `silo.rs` (`Silo` and the command line); `analysis.rs` holds the functions over
//! a run's tables, `convert.rs` the checks and conversions at the boundary, `summary.rs` the reader of `run.json`
//! and `fill.json`.

mod analysis;
mod convert;
mod material;
mod scene;
mod silo;
mod simulation;
mod summary;

use analysis::{blocking_analysis, schemas, snapshot_profile, velocity_profile, window_results};
use material::{contact_time, PyMaterial};
use pyo3::prelude::*;
use scene::PyScene;
use silo::{cli, PySilo};
use simulation::PySimulation;
use summary::read_summary;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("BLOCKING_BASE_BLOCKS", dem_sampling::BLOCKING_BASE_BLOCKS)?;
    m.add("BLOCKING_MIN_BLOCKS", dem_sampling::BLOCKING_MIN_BLOCKS)?;
    m.add("SUMMARY_FORMAT", siloflow::summary::FORMAT)?;
    m.add_class::<PyMaterial>()?;
    m.add_class::<PyScene>()?;
    m.add_class::<PySimulation>()?;
    m.add_class::<PySilo>()?;
    m.add_function(wrap_pyfunction!(contact_time, m)?)?;
    m.add_function(wrap_pyfunction!(schemas, m)?)?;
    m.add_function(wrap_pyfunction!(cli, m)?)?;
    m.add_function(wrap_pyfunction!(window_results, m)?)?;
    m.add_function(wrap_pyfunction!(blocking_analysis, m)?)?;
    m.add_function(wrap_pyfunction!(velocity_profile, m)?)?;
    m.add_function(wrap_pyfunction!(snapshot_profile, m)?)?;
    m.add_function(wrap_pyfunction!(read_summary, m)?)?;
    Ok(())
}
