//! `SceneConfig`: the engine's configuration of a generic scene (material, time step, gravity,
//! walls), the engine's `dem_core::SceneConfig`.

use crate::convert::{value_error, vec3};
use crate::material::PyMaterial;
use dem_core::{Precision, SceneConfig, Wall};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A generic scene: material, time step, gravity and walls (particles are added to a
/// `Simulation`).
#[pyclass(name = "SceneConfig", module = "siloflow._core", skip_from_py_object)]
#[derive(Clone)]
pub(crate) struct PyScene {
    pub(crate) cfg: SceneConfig,
}

#[pymethods]
impl PyScene {
    #[new]
    #[pyo3(signature = (material, dt, gravity=(0.0, 0.0, -10.0), orientations=false,
                        skin_fraction=0.1, sort_interval=1000, precision="f64"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        material: PyMaterial,
        dt: f64,
        gravity: (f64, f64, f64),
        orientations: bool,
        skin_fraction: f64,
        sort_interval: u64,
        precision: &str,
    ) -> PyResult<Self> {
        let mut cfg = SceneConfig::new(material.inner, dt);
        cfg.gravity = vec3("gravity", gravity)?;
        cfg.track_orientation = orientations;
        cfg.skin_fraction = skin_fraction;
        cfg.sort_interval = sort_interval;
        cfg.precision = Precision::parse("precision", precision).map_err(value_error)?;
        cfg.validate().map_err(value_error)?;
        Ok(PyScene { cfg })
    }

    /// Adds an infinite plane through `point`; `normal` points to the free side.
    fn add_plane(&mut self, point: (f64, f64, f64), normal: (f64, f64, f64)) -> PyResult<()> {
        let w = Wall::plane(vec3("plane.point", point)?, vec3("plane.normal", normal)?)
            .map_err(value_error)?;
        self.cfg.walls.push(w);
        Ok(())
    }

    /// Adds the inside of a vertical cylinder of `radius` m with its axis through `center`.
    #[pyo3(signature = (radius, center=(0.0, 0.0)))]
    fn add_cylinder(&mut self, radius: f64, center: (f64, f64)) -> PyResult<()> {
        let w = Wall::Cylinder {
            center_x: center.0,
            center_y: center.1,
            radius,
        };
        w.validate().map_err(value_error)?;
        self.cfg.walls.push(w);
        Ok(())
    }

    /// Adds a horizontal plate at height `z` m with a circular hole of `hole_radius` m
    /// (0 closes it) centred at `center`.
    #[pyo3(signature = (z, hole_radius, center=(0.0, 0.0)))]
    fn add_orifice_plate(&mut self, z: f64, hole_radius: f64, center: (f64, f64)) -> PyResult<()> {
        let w = Wall::OrificePlate {
            z,
            center_x: center.0,
            center_y: center.1,
            hole_radius,
        };
        w.validate().map_err(value_error)?;
        self.cfg.walls.push(w);
        Ok(())
    }

    #[getter]
    fn material(&self) -> PyMaterial {
        PyMaterial {
            inner: self.cfg.material,
        }
    }
    #[getter]
    fn dt(&self) -> f64 {
        self.cfg.dt
    }
    #[getter]
    fn gravity(&self) -> (f64, f64, f64) {
        let g = self.cfg.gravity;
        (g.x, g.y, g.z)
    }
    #[getter]
    fn orientations(&self) -> bool {
        self.cfg.track_orientation
    }
    /// The pair kernel's arithmetic: "f64" or "mixed".
    #[getter]
    fn precision(&self) -> &'static str {
        self.cfg.precision.name()
    }

    /// The walls as dictionaries (`kind` plus the geometry, m).
    fn walls<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.cfg
            .walls
            .iter()
            .map(|w| {
                let d = PyDict::new(py);
                match *w {
                    Wall::Plane { point, normal } => {
                        d.set_item("kind", "plane")?;
                        d.set_item("point", (point.x, point.y, point.z))?;
                        d.set_item("normal", (normal.x, normal.y, normal.z))?;
                    }
                    Wall::Cylinder {
                        center_x,
                        center_y,
                        radius,
                    } => {
                        d.set_item("kind", "cylinder")?;
                        d.set_item("center", (center_x, center_y))?;
                        d.set_item("radius", radius)?;
                    }
                    Wall::OrificePlate {
                        z,
                        center_x,
                        center_y,
                        hole_radius,
                    } => {
                        d.set_item("kind", "orifice_plate")?;
                        d.set_item("z", z)?;
                        d.set_item("center", (center_x, center_y))?;
                        d.set_item("hole_radius", hole_radius)?;
                    }
                }
                Ok(d)
            })
            .collect()
    }
}
