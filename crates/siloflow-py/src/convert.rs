//! Conversions and checks at the boundary: Python errors, finite vectors, positive numbers,
//! and long calls run with the GIL released and Ctrl-C polled.

use dem_core::Vec3;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

pub(crate) fn arrow_error(e: arrow::error::ArrowError) -> PyErr {
    PyRuntimeError::new_err(format!("building a table: {e}"))
}

pub(crate) fn positive(name: &str, v: f64) -> PyResult<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(value_error(format!(
            "invalid {name} = {v}: allowed a finite number > 0"
        )))
    }
}

pub(crate) fn vec3(name: &str, v: (f64, f64, f64)) -> PyResult<Vec3> {
    let x = Vec3::new(v.0, v.1, v.2);
    if x.iter().all(|c| c.is_finite()) {
        Ok(x)
    } else {
        Err(value_error(format!(
            "invalid {name} = {:?}: allowed finite components",
            [v.0, v.1, v.2]
        )))
    }
}

/// Runs `work` on a worker thread with the GIL released, checking for Ctrl-C every 100 ms. On
/// Ctrl-C the `interrupt` flag is raised and the worker is awaited (it stops at its next check),
/// then `KeyboardInterrupt` propagates.
pub(crate) fn run_interruptible<T: Send + 'static>(
    py: Python<'_>,
    interrupt: Arc<AtomicBool>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    let handle =
        std::thread::spawn(move || std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)));
    let mut pending: Option<PyErr> = None;
    loop {
        let done = py.detach(|| {
            let t0 = Instant::now();
            while !handle.is_finished() && t0.elapsed() < Duration::from_millis(100) {
                std::thread::sleep(Duration::from_millis(2));
            }
            handle.is_finished()
        });
        if done {
            break;
        }
        if pending.is_none() {
            if let Err(e) = py.check_signals() {
                interrupt.store(true, Ordering::Relaxed);
                pending = Some(e);
            }
        }
    }
    let result = py.detach(|| handle.join());
    match result {
        Ok(Ok(v)) => match pending {
            Some(e) => Err(e),
            None => Ok(v),
        },
        Ok(Err(panic)) | Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Err(PyRuntimeError::new_err(format!(
                "internal error in the engine: {msg}"
            )))
        }
    }
}
