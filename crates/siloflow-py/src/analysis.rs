//! The analysis functions over a run's tables: window statistics, blocking analysis, v(r)
//! and φ(r) profiles; the output schemas.

use crate::convert::value_error;
use arrow::pyarrow::{PyArrowType, ToPyArrow};
use arrow::record_batch::RecordBatch;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use siloflow::tables;

/// Arrow schemas of the output tables, as (name, pyarrow.Schema) pairs.
#[pyfunction]
pub(crate) fn schemas<'py>(py: Python<'py>) -> PyResult<Vec<(&'static str, Bound<'py, PyAny>)>> {
    tables::all_schemas()
        .into_iter()
        .map(|(name, s)| Ok((name, s.as_ref().to_pyarrow(py)?)))
        .collect()
}

/// The window statistics of a finished run over [t0, t1) (default: the run's own sampling
/// window), from its run.json text and its crossings and packing tables (record batches), computed
/// by the same Rust function as the run's own `run.json` (`siloflow::run::window`). Returns a
/// dict: `results` (run.json's `results` keys that depend on the window, NaN as None), the window
/// (`t0_s`, `t1_s`), the crossing counts, `v0_bins`, the small-window blocking SE and the
/// `profiles` columns.
#[pyfunction]
#[pyo3(signature = (run_json, crossings, packing, t0=None, t1=None))]
pub(crate) fn window_results<'py>(
    py: Python<'py>,
    run_json: &str,
    crossings: Vec<PyArrowType<RecordBatch>>,
    packing: Vec<PyArrowType<RecordBatch>>,
    t0: Option<f64>,
    t1: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let summary: serde_json::Value =
        serde_json::from_str(run_json).map_err(|e| value_error(format!("run.json: {e}")))?;
    let crossings: Vec<RecordBatch> = crossings.into_iter().map(|b| b.0).collect();
    let packing: Vec<RecordBatch> = packing.into_iter().map(|b| b.0).collect();
    let stats = py
        .detach(|| siloflow::run::window::window_of_tables(&summary, &crossings, &packing, t0, t1))
        .map_err(value_error)?;
    let text = serde_json::to_string(&stats.to_json()).map_err(value_error)?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Flyvbjerg–Petersen blocking analysis of the net W = m Σ d / (t1 − t0) over [t0, t1)
/// (dem-sampling's `blocking_analysis` with `Masses::Directed`): `base_blocks` equal blocks
/// merged pairwise down to `min_blocks` (powers of two, 4 ≤ min_blocks ≤ base_blocks). Returns a
/// dict: w (kg/s), se (kg/s), block_len (s), n_blocks, plateau, count (net crossings in the
/// window).
#[pyfunction]
#[pyo3(signature = (times, mass, t0, t1, base_blocks=dem_sampling::BLOCKING_BASE_BLOCKS, min_blocks=dem_sampling::BLOCKING_MIN_BLOCKS, direction=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn blocking_analysis<'py>(
    py: Python<'py>,
    times: Vec<f64>,
    mass: f64,
    t0: f64,
    t1: f64,
    base_blocks: usize,
    min_blocks: usize,
    direction: Option<Vec<i64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let direction: Vec<i8> = match direction {
        None => vec![1; times.len()],
        Some(d) => {
            if d.len() != times.len() {
                return Err(value_error(format!(
                    "direction has {} entries, times {}: allowed the same",
                    d.len(),
                    times.len()
                )));
            }
            d.iter()
                .enumerate()
                .map(|(i, &x)| match x {
                    1 => Ok(1i8),
                    -1 => Ok(-1i8),
                    _ => Err(value_error(format!(
                        "direction[{i}] = {x}: allowed +1 (down) or -1 (up)"
                    ))),
                })
                .collect::<PyResult<_>>()?
        }
    };
    let b = dem_sampling::blocking_analysis(
        &times,
        dem_sampling::Masses::Directed {
            mass,
            direction: &direction,
        },
        t0,
        t1,
        base_blocks,
        min_blocks,
    )
    .map_err(value_error)?;
    let count: i64 = times
        .iter()
        .zip(&direction)
        .filter(|(&t, _)| t >= t0 && t < t1)
        .map(|(_, &d)| d as i64)
        .sum();
    let out = PyDict::new(py);
    out.set_item("w", b.w)?;
    out.set_item("se", b.se)?;
    out.set_item("block_len", b.block_len)?;
    out.set_item("n_blocks", b.n_blocks)?;
    out.set_item("plateau", b.plateau)?;
    out.set_item("count", count)?;
    Ok(out)
}

/// v(r) of crossings (dem-sampling's `velocity_profile`): per bin of `edges` (m; bin k is
/// [r_k, r_{k+1}), the last also holds r = R, others are dropped), with d = ±1 the direction,
/// v_k = Σ v_z / N_k (negative downwards), N_k = Σ d, and the ratio-estimator SE
/// √(n_k/(n_k − 1) Σ (v_z − v_k d)²) / N_k. Returns a dict of lists: mean (m/s, NaN as None),
/// se, count (net), crossings (either direction), r_mean (Σ d r / N_k, m).
#[pyfunction]
pub(crate) fn velocity_profile<'py>(
    py: Python<'py>,
    r: Vec<f64>,
    vz: Vec<f64>,
    direction: Vec<i64>,
    edges: Vec<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    for (name, len) in [("vz", vz.len()), ("direction", direction.len())] {
        if len != r.len() {
            return Err(value_error(format!(
                "{name} has {len} entries, r {}: allowed the same",
                r.len()
            )));
        }
    }
    let bins = dem_sampling::RadialBins::from_edges(&edges).map_err(value_error)?;
    let crossings = r
        .iter()
        .zip(&vz)
        .zip(&direction)
        .enumerate()
        .map(|(i, ((&r, &vz), &d))| {
            let direction = match d {
                1 => 1i8,
                -1 => -1i8,
                _ => {
                    return Err(value_error(format!(
                        "direction[{i}] = {d}: allowed +1 (down) or -1 (up)"
                    )))
                }
            };
            Ok(dem_sampling::Crossing::on_x_axis(0.0, r, vz, direction))
        })
        .collect::<PyResult<Vec<_>>>()?;
    let p = dem_sampling::velocity_profile(&crossings, &bins).map_err(value_error)?;
    let out = PyDict::new(py);
    out.set_item("mean", p.mean)?;
    out.set_item("se", p.se)?;
    out.set_item("count", p.count)?;
    out.set_item("crossings", p.crossings)?;
    out.set_item("r_mean", p.r_mean)?;
    Ok(out)
}

/// φ(r) averaged over snapshots (dem-sampling's `ProfileAccumulator`): `profiles` holds one
/// list of φ per bin per snapshot, all of the same length; NaN marks an empty bin and is skipped.
/// Returns a dict of lists: mean, se (s/√N, NaN with N < 2), counts (N, values per bin).
#[pyfunction]
pub(crate) fn snapshot_profile<'py>(
    py: Python<'py>,
    profiles: Vec<Vec<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let nb = profiles.first().map_or(0, Vec::len);
    let mut acc = dem_sampling::ProfileAccumulator::new(nb).map_err(value_error)?;
    for (i, p) in profiles.iter().enumerate() {
        acc.add(p)
            .map_err(|e| value_error(format!("snapshot {i}: {e}")))?;
    }
    let out = PyDict::new(py);
    out.set_item("mean", acc.mean())?;
    out.set_item("se", acc.standard_error())?;
    out.set_item("counts", acc.counts())?;
    Ok(out)
}
