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

use arrow::pyarrow::{PyArrowType, ToPyArrow};
use arrow::record_batch::RecordBatch;
use dem_core::{Material, OverlapPolicy, ParticleInit, SceneConfig, Simulation, Vec3, Wall};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use siloflow::run::{RunError, RunOptions};
use siloflow::tables;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn arrow_error(e: arrow::error::ArrowError) -> PyErr {
    PyRuntimeError::new_err(format!("building a table: {e}"))
}

fn positive(name: &str, v: f64) -> PyResult<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(value_error(format!(
            "invalid {name} = {v}: allowed a finite number > 0"
        )))
    }
}

fn vec3(name: &str, v: (f64, f64, f64)) -> PyResult<Vec3> {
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
fn run_interruptible<T: Send + 'static>(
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

/// Contact material (SI units): see `dem_core::Material`.
#[pyclass(name = "Material", module = "siloflow._core", frozen, from_py_object)]
#[derive(Clone)]
struct PyMaterial {
    inner: Material,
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

/// A generic scene: material, time step, gravity and walls (particles are added to a
/// `Simulation`).
#[pyclass(name = "Scene", module = "siloflow._core", skip_from_py_object)]
#[derive(Clone)]
struct PyScene {
    cfg: SceneConfig,
}

#[pymethods]
impl PyScene {
    #[new]
    #[pyo3(signature = (material, dt, gravity=(0.0, 0.0, -10.0), orientations=false,
                        skin_fraction=0.1, sort_interval=1000))]
    fn new(
        material: PyMaterial,
        dt: f64,
        gravity: (f64, f64, f64),
        orientations: bool,
        skin_fraction: f64,
        sort_interval: u64,
    ) -> PyResult<Self> {
        let mut cfg = SceneConfig::new(material.inner, dt);
        cfg.gravity = vec3("gravity", gravity)?;
        cfg.track_orientation = orientations;
        cfg.skin_fraction = skin_fraction;
        cfg.sort_interval = sort_interval;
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

/// A running simulation of a generic scene.
#[pyclass(name = "Simulation", module = "siloflow._core")]
struct PySimulation {
    sim: Simulation,
    seed: u64,
}

fn f64s(name: &str, bytes: &[u8], n: usize) -> PyResult<Vec<f64>> {
    if bytes.len() != n * 8 {
        return Err(value_error(format!(
            "invalid {name}: {} bytes, allowed {} (n = {} float64 values)",
            bytes.len(),
            n * 8,
            n
        )));
    }
    Ok(bytes
        .chunks_exact(8)
        .map(|c| f64::from_ne_bytes(c.try_into().expect("8-byte chunk")))
        .collect())
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (scene, threads=1, seed=0))]
    fn new(scene: PyRef<'_, PyScene>, threads: usize, seed: u64) -> PyResult<Self> {
        let sim = Simulation::new(scene.cfg.clone(), threads).map_err(value_error)?;
        Ok(PySimulation { sim, seed })
    }

    /// Adds `n` spheres from packed native-endian float64 buffers: positions (n×3, m),
    /// radii (n, m), velocities (n×3, m/s), angular velocities (n×3, rad/s). Returns their ids.
    /// Overlaps above `Safeguards::max_initial_overlap` are refused unless `allow_overlaps`.
    #[pyo3(signature = (n, positions, radii, velocities, angular_velocities, allow_overlaps=false))]
    fn _add_particles(
        &mut self,
        n: usize,
        positions: &[u8],
        radii: &[u8],
        velocities: &[u8],
        angular_velocities: &[u8],
        allow_overlaps: bool,
    ) -> PyResult<Vec<u32>> {
        let x = f64s("positions", positions, 3 * n)?;
        let r = f64s("radius", radii, n)?;
        let v = f64s("velocities", velocities, 3 * n)?;
        let w = f64s("angular_velocities", angular_velocities, 3 * n)?;
        let v3 = |a: &[f64], k: usize| Vec3::new(a[3 * k], a[3 * k + 1], a[3 * k + 2]);
        let init: Vec<ParticleInit> = (0..n)
            .map(|k| ParticleInit {
                position: v3(&x, k),
                velocity: v3(&v, k),
                angular_velocity: v3(&w, k),
                radius: r[k],
            })
            .collect();
        let policy = if allow_overlaps {
            OverlapPolicy::Allow
        } else {
            OverlapPolicy::Refuse
        };
        self.sim
            .add_particles_with(&init, policy)
            .map_err(value_error)
    }

    /// Pushes overlapping spheres apart (positions only) until every overlap is at most
    /// `max_overlap` of the smaller radius: returns (iterations, largest overlap left as a
    /// fraction of the radius, largest displacement in m).
    #[pyo3(signature = (max_overlap=1e-3, max_iterations=10_000))]
    fn relax_overlaps(
        &mut self,
        py: Python<'_>,
        max_overlap: f64,
        max_iterations: usize,
    ) -> PyResult<(usize, f64, f64)> {
        let sim = &mut self.sim;
        let r = py
            .detach(|| sim.relax_overlaps(max_overlap, max_iterations))
            .map_err(value_error)?;
        Ok((r.iterations, r.max_overlap_ratio, r.max_displacement))
    }

    /// What a driver watches: steps, particles, largest overlap / radius, the first particle with
    /// a non-finite value (id, quantity) or None, and the total energy (J).
    fn health<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let h = self.sim.health();
        let d = PyDict::new(py);
        d.set_item("step", h.step)?;
        d.set_item("particles", h.particles)?;
        d.set_item("max_overlap_ratio", h.max_overlap_ratio)?;
        d.set_item("non_finite", h.non_finite.map(|v| (v.id, v.quantity)))?;
        d.set_item("energy", h.energy.total())?;
        Ok(d)
    }

    /// Advances `n` steps with the GIL released; Ctrl-C is honoured between chunks of steps.
    fn step(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        let mut left = n;
        let mut chunk: u64 = 16;
        while left > 0 {
            let k = chunk.min(left);
            let sim = &mut self.sim;
            let t0 = Instant::now();
            py.detach(|| sim.step(k)).map_err(value_error)?;
            left -= k;
            py.check_signals()?;
            // Aim at about 50 ms between signal checks.
            let took = t0.elapsed().as_secs_f64().max(1e-6);
            chunk = ((k as f64 * 0.05 / took) as u64).clamp(1, 1 << 20);
        }
        Ok(())
    }

    /// Moves particle `id` to `position` with `velocity`, zero spin and no contact history.
    fn relocate(
        &mut self,
        id: u32,
        position: (f64, f64, f64),
        velocity: (f64, f64, f64),
    ) -> PyResult<()> {
        self.sim
            .relocate(id, vec3("position", position)?, vec3("velocity", velocity)?)
            .map_err(value_error)
    }

    /// Simulated time, s.
    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }
    /// Steps taken.
    #[getter]
    fn steps(&self) -> u64 {
        self.sim.steps()
    }
    /// Time step, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.sim.config().dt
    }
    #[getter]
    fn threads(&self) -> usize {
        self.sim.threads()
    }
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }
    fn __len__(&self) -> usize {
        self.sim.particles().len()
    }

    /// Particle state as an Arrow record batch (ids ascending).
    fn _particles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let p = self.sim.particles();
        let mut order: Vec<usize> = (0..p.len()).collect();
        order.sort_unstable_by_key(|&k| p.id[k]);
        let a3 = |v: &[Vec3]| {
            order
                .iter()
                .map(|&k| [v[k].x, v[k].y, v[k].z])
                .collect::<Vec<_>>()
        };
        let id: Vec<u32> = order.iter().map(|&k| p.id[k]).collect();
        let radius: Vec<f64> = order.iter().map(|&k| p.radius[k]).collect();
        let (pos, vel, omega) = (a3(&p.pos), a3(&p.vel), a3(&p.omega));
        let orientation: Option<Vec<[f64; 4]>> = self.sim.config().track_orientation.then(|| {
            order
                .iter()
                .map(|&k| {
                    let q = self.sim.orientation(k);
                    [q.w, q.i, q.j, q.k]
                })
                .collect()
        });
        let batch = tables::particles_batch(&tables::ParticleColumns {
            id: &id,
            pos: &pos,
            vel: &vel,
            omega: &omega,
            radius: &radius,
            orientation: orientation.as_deref(),
        })
        .map_err(arrow_error)?;
        batch.to_pyarrow(py)
    }

    /// Current contacts as an Arrow record batch.
    fn _contacts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = self.sim.contacts();
        let batch = tables::contacts_batch(&tables::ContactColumns {
            i: &c.iter().map(|c| c.i).collect::<Vec<_>>(),
            j: &c.iter().map(|c| c.j).collect::<Vec<_>>(),
            overlap: &c.iter().map(|c| c.overlap).collect::<Vec<_>>(),
            fn_mag: &c.iter().map(|c| c.fn_mag).collect::<Vec<_>>(),
            ft_mag: &c.iter().map(|c| c.ft_mag).collect::<Vec<_>>(),
        })
        .map_err(arrow_error)?;
        batch.to_pyarrow(py)
    }

    /// Energy bookkeeping, J: kinetic (translational + rotational), gravitational potential
    /// (relative to z = 0) and elastic (normal and tangential springs).
    fn energy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.sim.energy();
        let d = PyDict::new(py);
        d.set_item("kinetic_translational", e.kinetic_translational)?;
        d.set_item("kinetic_rotational", e.kinetic_rotational)?;
        d.set_item("gravitational", e.gravitational)?;
        d.set_item("elastic_normal", e.elastic_normal)?;
        d.set_item("elastic_tangential", e.elastic_tangential)?;
        d.set_item("total", e.total())?;
        Ok(d)
    }

    /// Total linear momentum, kg·m/s.
    fn linear_momentum(&self) -> (f64, f64, f64) {
        let p = self.sim.linear_momentum();
        (p.x, p.y, p.z)
    }

    /// Total angular momentum about the origin, kg·m²/s.
    fn angular_momentum(&self) -> (f64, f64, f64) {
        let l = self.sim.angular_momentum();
        (l.x, l.y, l.z)
    }

    /// Largest overlap of the current state divided by the smaller radius.
    fn max_overlap_ratio(&self) -> f64 {
        self.sim.max_overlap_ratio()
    }
}

/// A silo study scene read from TOML (the same files as `siloflow run`).
#[pyclass(name = "Silo", module = "siloflow._core", skip_from_py_object)]
#[derive(Clone)]
struct PySilo {
    scene: siloflow::scene::Scene,
}

fn toml_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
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
        let scene = siloflow::scene::Scene::from_file(&path).map_err(value_error)?;
        Ok(PySilo { scene })
    }

    /// Parses and validates TOML text.
    #[staticmethod]
    fn from_toml_str(text: &str) -> PyResult<Self> {
        let scene = siloflow::scene::Scene::from_toml(text).map_err(value_error)?;
        Ok(PySilo { scene })
    }

    /// The scene as TOML text.
    fn to_toml(&self) -> String {
        self.scene.to_toml()
    }

    /// A copy with values replaced by dotted key, e.g. `{"run.dt": 5e-6, "material.kn": 1e7}`;
    /// the result is validated like a scene file (unknown keys are refused).
    fn replace(&self, overrides: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut root = toml::Value::try_from(&self.scene)
            .map_err(|e| PyRuntimeError::new_err(format!("scene to TOML: {e}")))?;
        for (k, v) in overrides.iter() {
            let key: String = k.extract()?;
            let value = toml_value(&key, &v)?;
            let mut node = &mut root;
            let parts: Vec<&str> = key.split('.').collect();
            for (i, part) in parts.iter().enumerate() {
                let table = node.as_table_mut().ok_or_else(|| {
                    value_error(format!(
                        "invalid key {key}: {} is not a section",
                        parts[..i].join(".")
                    ))
                })?;
                if i + 1 == parts.len() {
                    table.insert((*part).to_string(), value.clone());
                    break;
                }
                node = table
                    .entry((*part).to_string())
                    .or_insert_with(|| toml::Value::Table(Default::default()));
            }
        }
        let text = toml::to_string(&root)
            .map_err(|e| PyRuntimeError::new_err(format!("scene to TOML: {e}")))?;
        Self::from_toml_str(&text)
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
        if let Some(t) = until {
            if !(t.is_finite() && t > 0.0) {
                return Err(value_error(format!(
                    "invalid until = {t}: allowed a finite time > 0 s"
                )));
            }
        }
        let flag = Arc::new(AtomicBool::new(false));
        let opts = RunOptions {
            out,
            threads,
            until,
            progress,
            interrupt: Some(flag.clone()),
            wall_clock: siloflow::run::WallClock::System,
        };
        let scene = self.scene.clone();
        if settled.is_some() && (resume || fill_only) {
            return Err(value_error(
                "invalid settled: a run opened from a settled state cannot also resume or fill",
            ));
        }
        let r = run_interruptible(py, flag, move || match (&settled, fill_only) {
            (Some(dir), _) => siloflow::run::run_from(&scene, &opts, dir),
            (None, true) => siloflow::run::fill(&scene, &opts, resume),
            (None, false) => siloflow::run::run(&scene, &opts, resume),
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
fn cli(py: Python<'_>, argv: Vec<String>) -> PyResult<i32> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    match run_interruptible(py, flag, move || siloflow::cli::main_from(argv, Some(f))) {
        Ok(code) => Ok(code),
        // Ctrl-C: the run wrote its checkpoint and printed how to resume.
        Err(e) if e.is_instance_of::<PyKeyboardInterrupt>(py) => Ok(130),
        Err(e) => Err(e),
    }
}

/// Contact times of the linear spring–dashpot for stiffness `kn` (N/m), restitution `e` and
/// reduced mass `m_eff` (kg): returns (gamma_n in kg/s, t_c in s or None when overdamped).
#[pyfunction]
fn contact_time(kn: f64, restitution: f64, m_eff: f64) -> PyResult<(f64, Option<f64>)> {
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

/// Arrow schemas of the output tables, as (name, pyarrow.Schema) pairs.
#[pyfunction]
fn schemas<'py>(py: Python<'py>) -> PyResult<Vec<(&'static str, Bound<'py, PyAny>)>> {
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
fn window_results<'py>(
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
fn blocking_analysis<'py>(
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
fn velocity_profile<'py>(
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
            Ok(dem_sampling::Crossing {
                time: 0.0,
                id: 0,
                x: r,
                y: 0.0,
                r,
                vx: 0.0,
                vy: 0.0,
                vz,
                direction,
            })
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
fn snapshot_profile<'py>(py: Python<'py>, profiles: Vec<Vec<f64>>) -> PyResult<Bound<'py, PyDict>> {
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

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("BLOCKING_BASE_BLOCKS", dem_sampling::BLOCKING_BASE_BLOCKS)?;
    m.add("BLOCKING_MIN_BLOCKS", dem_sampling::BLOCKING_MIN_BLOCKS)?;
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
    Ok(())
}
