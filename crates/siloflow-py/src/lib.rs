//! Python bindings: the `siloflow._core` extension module. A thin layer over the Rust crates; the
//! Pythonic API lives in `python/siloflow`.

use pyo3::prelude::*;

/// Contact times of the linear spring–dashpot for stiffness `kn` (N/m), restitution `e` and
/// reduced mass `m_eff` (kg): returns (gamma_n in kg/s, t_c in s or None when overdamped).
#[pyfunction]
fn contact_time(kn: f64, restitution: f64, m_eff: f64) -> PyResult<(f64, Option<f64>)> {
    let mat = dem_core::Material {
        kn,
        restitution,
        ..dem_core::Material::paper()
    };
    mat.validate()
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    if !(m_eff.is_finite() && m_eff > 0.0) {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "invalid m_eff = {m_eff}: allowed a finite number > 0"
        )));
    }
    let ct = mat.contact_times(m_eff);
    Ok((ct.gamma_n, ct.t_c))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(contact_time, m)?)?;
    Ok(())
}
