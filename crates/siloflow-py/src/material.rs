//! `Material`: the contact material, and the contact times of a spring–dashpot.

use crate::convert::{positive, value_error};
use dem_core::Material;
use pyo3::prelude::*;

/// Contact material (SI units): see `dem_core::Material`.
#[pyclass(name = "Material", module = "siloflow._core", frozen, from_py_object)]
#[derive(Clone)]
pub(crate) struct PyMaterial {
    pub(crate) inner: Material,
}

#[pymethods]
impl PyMaterial {
    #[new]
    #[pyo3(signature = (density=7520.0, kn=1e8, kt_over_kn=2.0/7.0, restitution=0.9, friction=0.5,
                        gamma_t_over_gamma_n=1.0/3.0, clip_attraction=false))]
    fn new(
        density: f64,
        kn: f64,
        kt_over_kn: f64,
        restitution: f64,
        friction: f64,
        gamma_t_over_gamma_n: f64,
        clip_attraction: bool,
    ) -> PyResult<Self> {
        let inner = Material {
            density,
            kn,
            kt_over_kn,
            restitution,
            friction,
            gamma_t_over_gamma_n,
            clip_attraction,
        };
        inner.validate().map_err(value_error)?;
        Ok(PyMaterial { inner })
    }

    /// The paper's steel beads.
    #[staticmethod]
    fn paper() -> Self {
        PyMaterial {
            inner: Material::paper(),
        }
    }

    #[getter]
    fn density(&self) -> f64 {
        self.inner.density
    }
    #[getter]
    fn kn(&self) -> f64 {
        self.inner.kn
    }
    #[getter]
    fn kt_over_kn(&self) -> f64 {
        self.inner.kt_over_kn
    }
    #[getter]
    fn restitution(&self) -> f64 {
        self.inner.restitution
    }
    #[getter]
    fn friction(&self) -> f64 {
        self.inner.friction
    }
    #[getter]
    fn gamma_t_over_gamma_n(&self) -> f64 {
        self.inner.gamma_t_over_gamma_n
    }
    #[getter]
    fn clip_attraction(&self) -> bool {
        self.inner.clip_attraction
    }

    /// Mass of a sphere of `radius` m, kg.
    fn sphere_mass(&self, radius: f64) -> PyResult<f64> {
        positive("radius", radius)?;
        Ok(self.inner.sphere_mass(radius))
    }

    /// Damping and contact time for reduced mass `m_eff` kg: (gamma_n kg/s, t_c s or None when
    /// overdamped, largest stable dt of the undamped spring 2/ω0 s).
    fn contact_times(&self, m_eff: f64) -> PyResult<(f64, Option<f64>, f64)> {
        positive("m_eff", m_eff)?;
        let ct = self.inner.contact_times(m_eff);
        Ok((ct.gamma_n, ct.t_c, ct.dt_crit))
    }

    fn __repr__(&self) -> String {
        let m = &self.inner;
        format!(
            "Material(density={}, kn={}, kt_over_kn={}, restitution={}, friction={}, gamma_t_over_gamma_n={}, clip_attraction={})",
            m.density, m.kn, m.kt_over_kn, m.restitution, m.friction, m.gamma_t_over_gamma_n,
            if m.clip_attraction { "True" } else { "False" }
        )
    }
}

/// Contact times of the linear spring–dashpot for stiffness `kn` (N/m), restitution `e` and
/// reduced mass `m_eff` (kg): returns (gamma_n in kg/s, t_c in s or None when overdamped).
#[pyfunction]
pub(crate) fn contact_time(kn: f64, restitution: f64, m_eff: f64) -> PyResult<(f64, Option<f64>)> {
    let mat = Material {
        kn,
        restitution,
        ..Material::paper()
    };
    mat.validate().map_err(value_error)?;
    positive("m_eff", m_eff)?;
    let ct = mat.contact_times(m_eff);
    Ok((ct.gamma_n, ct.t_c))
}
