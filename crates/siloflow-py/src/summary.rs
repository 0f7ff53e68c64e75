//! `run.json` and `fill.json` read through the crate's typed summary
//! ([`siloflow::summary`]): a file of any format comes back as the current format's JSON,
//! which `siloflow.summary` in Python turns into its dataclasses.

use crate::convert::value_error;
use pyo3::prelude::*;
use siloflow::summary::{FillSummary, RunSummary, SummaryFile};
use std::path::PathBuf;

/// The summary at `path` (`run.json`, or `fill.json` with `fill`) as JSON of the current
/// format; ValueError naming the file and the field for one that does not read.
#[pyfunction]
#[pyo3(signature = (path, fill = false))]
pub(crate) fn read_summary(path: PathBuf, fill: bool) -> PyResult<String> {
    let v = if fill {
        FillSummary::read(&path).map(|s| s.to_json())
    } else {
        RunSummary::read(&path).map(|s| s.to_json())
    };
    v.map(|v| v.to_string())
        .map_err(|e| value_error(e.to_string()))
}
