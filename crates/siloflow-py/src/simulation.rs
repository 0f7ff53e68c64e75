//! `Simulation`: a running simulation of a generic scene; particles and contacts out as Arrow.

use crate::convert::{arrow_error, value_error, vec3};
use crate::scene::PyScene;
use arrow::pyarrow::ToPyArrow;
use dem_core::{OverlapPolicy, ParticleInit, Simulation, Vec3};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use siloflow::tables;
use std::time::Instant;

/// A running simulation of a generic scene.
#[pyclass(name = "Simulation", module = "siloflow._core")]
pub(crate) struct PySimulation {
    sim: Simulation,
    seed: u64,
}

pub(crate) fn f64s(name: &str, bytes: &[u8], n: usize) -> PyResult<Vec<f64>> {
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
