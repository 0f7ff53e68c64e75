//! The run's error: bad input (exit code 2), a failure while running, or a requested stop.

use crate::files;
use crate::scene::SceneError;
use dem_sampling as ds;

/// A run error: bad input (exit code 2) or a failure while running.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Invalid scene or options.
    #[error("{0}")]
    Input(String),
    /// Something failed while running or writing.
    #[error("{0}")]
    Failed(String),
    /// Stopped on request (the checkpoint of that moment is written).
    #[error("{0}")]
    Interrupted(String),
}

impl From<SceneError> for RunError {
    fn from(e: SceneError) -> Self {
        RunError::Input(e.0)
    }
}

impl From<dem_core::DemError> for RunError {
    fn from(e: dem_core::DemError) -> Self {
        RunError::Failed(e.to_string())
    }
}

impl From<ds::SamplingError> for RunError {
    fn from(e: ds::SamplingError) -> Self {
        RunError::Failed(format!("sampling: {e}"))
    }
}

impl From<files::FileError> for RunError {
    fn from(e: files::FileError) -> Self {
        RunError::Failed(e.to_string())
    }
}

/// A number for JSON, null when not finite.
pub(super) fn nan_as_json(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::Value::Null
    }
}

pub(super) fn arrow_err(e: arrow::error::ArrowError) -> RunError {
    RunError::Failed(format!("building a table: {e}"))
}
