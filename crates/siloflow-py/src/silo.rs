//! `Silo`: a silo study scene read from TOML, its overrides and its run; the command line.

use crate::convert::{run_interruptible, value_error};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use siloflow::run::{RunError, RunOptions};
use siloflow::summary::SummaryFile;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// A silo study scene read from TOML (the same files as `siloflow run`).
#[pyclass(name = "Silo", module = "siloflow._core", skip_from_py_object)]
#[derive(Clone)]
pub(crate) struct PySilo {
    scene: siloflow::scene::Silo,
}

pub(crate) fn toml_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if let Ok(b) = v.cast::<pyo3::types::PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(toml::Value::String(s));
    }
    if let Ok(l) = v.extract::<Vec<f64>>() {
        return Ok(toml::Value::Array(
            l.into_iter().map(toml::Value::Float).collect(),
        ));
    }
    Err(value_error(format!(
        "invalid {key}: allowed a bool, int, float, str or list of floats"
    )))
}

#[pymethods]
impl PySilo {
    /// Reads and validates a scene file.
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<Self> {
        let scene = siloflow::scene::Silo::from_file(&path).map_err(value_error)?;
        Ok(PySilo { scene })
    }

    /// Parses and validates TOML text.
    #[staticmethod]
    fn from_toml_str(text: &str) -> PyResult<Self> {
        let scene = siloflow::scene::Silo::from_toml(text).map_err(value_error)?;
        Ok(PySilo { scene })
    }

    /// The scene as TOML text.
    fn to_toml(&self) -> String {
        self.scene.to_toml()
    }

    /// A copy with values replaced by dotted key, e.g. `{"run.dt": 5e-6, "material.kn": 1e7}`;
    /// the result is validated like a scene file (unknown keys are refused).
    fn replace(&self, overrides: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut pairs = Vec::with_capacity(overrides.len());
        for (k, v) in overrides.iter() {
            let key: String = k.extract()?;
            let value = toml_value(&key, &v)?;
            pairs.push((key, value));
        }
        let scene = self.scene.with_overrides(pairs).map_err(value_error)?;
        Ok(PySilo { scene })
    }

    /// The scene as a JSON string (the `scene` entry of `run.json`).
    fn _scene_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.scene).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// What `siloflow check` prints, as a JSON string.
    fn _derived_json(&self) -> PyResult<String> {
        let d = self.scene.derived().map_err(value_error)?;
        serde_json::to_string(&d).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// Runs (or resumes) the study into `out`; returns the summary (`run.json`) as a JSON string.
    /// Ctrl-C stops the run with a checkpoint (continue with `resume=True`).
    #[pyo3(signature = (out, until=None, progress=false, threads=None, resume=false, settled=None, fill_only=false))]
    #[allow(clippy::too_many_arguments)]
    fn _run(
        &self,
        py: Python<'_>,
        out: PathBuf,
        until: Option<f64>,
        progress: bool,
        threads: Option<usize>,
        resume: bool,
        settled: Option<PathBuf>,
        fill_only: bool,
    ) -> PyResult<String> {
        let flag = Arc::new(AtomicBool::new(false));
        let opts = RunOptions {
            out,
            threads,
            until,
            progress,
            interrupt: Some(flag.clone()),
            wall_clock: siloflow::run::WallClock::System,
        };
        opts.check().map_err(value_error)?;
        let scene = self.scene.clone();
        if settled.is_some() && (resume || fill_only) {
            return Err(value_error(
                "invalid settled: a run opened from a settled state cannot also resume or fill",
            ));
        }
        let r = run_interruptible(py, flag, move || match (&settled, fill_only) {
            (Some(dir), _) => siloflow::run::run_from(&scene, &opts, dir).map(|s| s.to_json()),
            (None, true) => siloflow::run::fill(&scene, &opts, resume).map(|s| s.to_json()),
            (None, false) => siloflow::run::run(&scene, &opts, resume).map(|s| s.to_json()),
        })?;
        match r {
            Ok(summary) => Ok(summary.to_string()),
            Err(RunError::Input(e)) => Err(value_error(e)),
            Err(RunError::Failed(e)) => Err(PyRuntimeError::new_err(e)),
            Err(RunError::Interrupted(e)) => Err(PyKeyboardInterrupt::new_err(e)),
        }
    }
}

/// The `siloflow` command line inside the extension: `argv` includes the program name. Returns
/// the exit code (identical to the cargo-built binary's).
#[pyfunction]
pub(crate) fn cli(py: Python<'_>, argv: Vec<String>) -> PyResult<i32> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    match run_interruptible(py, flag, move || siloflow::cli::main_from(argv, Some(f))) {
        Ok(code) => Ok(code),
        // Ctrl-C: the run wrote its checkpoint and printed how to resume.
        Err(e) if e.is_instance_of::<PyKeyboardInterrupt>(py) => Ok(130),
        Err(e) => Err(e),
    }
}
