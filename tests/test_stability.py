"""The engine at the edges, driven from Python: non-finite input refused, dense overlaps refused
or relaxed, a NaN that appears during a run stops it with the particle and the step, very stiff
springs and very fast impacts stay correct. (dem-core's `tests/stability.rs` covers each case in
depth; these check that the Python surface reports them.)"""

from __future__ import annotations

import math

import numpy as np
import pytest

import siloflow as sf
from siloflow.converge import contact_error_bounds

R = 1 / 64


@pytest.mark.parametrize("field", ["density", "kn", "kt_over_kn", "restitution", "friction", "gamma_t_over_gamma_n"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_material_parameters_are_refused(field, bad):
    with pytest.raises(ValueError, match=rf"material\.{field}"):
        sf.Material(**{field: bad})


@pytest.mark.parametrize("what", ["positions", "velocities", "angular_velocities", "radius"])
def test_non_finite_particle_values_are_refused(what):
    sim = sf.Simulation(sf.SceneConfig(sf.Material(), dt=1e-6))
    kw = {"positions": [[0.0, 0.0, 0.0]], "radius": R}
    if what == "radius":
        kw["radius"] = math.inf
    else:
        v = [[0.0, 0.0, 0.0]]
        v[0][1] = math.nan
        kw[what] = v
    with pytest.raises(ValueError, match="invalid particles\\[0\\]"):
        sim.add_particles(**kw)
    assert len(sim) == 0


def _dense_block(n_side: int = 5, overlap: float = 0.3) -> np.ndarray:
    """A cubic block whose neighbours overlap by `overlap` of the radius."""
    a = (2.0 - overlap) * R
    g = np.arange(n_side) * a
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)


def test_dense_initial_overlaps_are_refused_or_relaxed():
    mat = sf.Material(kn=1e6, restitution=0.5)
    scene = sf.SceneConfig(mat, dt=1e-5, gravity=(0.0, 0.0, 0.0))
    sim = sf.Simulation(scene)
    x = _dense_block()
    with pytest.raises(ValueError, match=r"overlap = 0\.3000 of the smaller radius, allowed <= 0\.05"):
        sim.add_particles(x, radius=R)
    assert len(sim) == 0
    sim.add_particles(x, radius=R, allow_overlaps=True)
    assert sim.health()["max_overlap_ratio"] == pytest.approx(0.3, rel=1e-9)
    report = sim.relax_overlaps(max_overlap=1e-3)
    assert report["max_overlap_ratio"] <= 1e-3
    e0 = sim.health()["energy"]
    # Released elastic energy bound: every contact holds at most ½ k_n (1e-3 R)²; what is
    # left only dissipates (no gravity, no walls), up to Verlet's O((ω₀Δt)²) fluctuation.
    n_pairs = 3 * len(x)
    bound = n_pairs * 0.5 * mat.kn * (1e-3 * R) ** 2
    assert e0 <= bound
    sim.step(5000)
    h = sim.health()
    assert h["non_finite"] is None
    assert h["energy"] <= e0 * 1.01 + 1e-12
    assert h["max_overlap_ratio"] <= 1e-3 * 1.01


def test_a_nan_during_the_run_stops_it_naming_particle_and_step():
    # A legitimate but absurd input: a sphere of radius 2 m spinning at 1e308 rad/s on a
    # frictional plane. Its surface speed ω r overflows, the first force evaluation is NaN, and
    # the engine's periodic scan (every 100 steps) stops the run.
    scene = sf.SceneConfig(sf.Material(), dt=1e-3)
    scene.add_plane(point=(0, 0, 0), normal=(0, 0, 1))
    sim = sf.Simulation(scene)
    sim.add_particles([[10.0, 0, 0.5]], radius=0.5)
    sim.add_particles([[0, 0, 0.999 * 2.0]], radius=2.0, angular_velocities=[[1e308, 0, 0]])
    with pytest.raises(ValueError, match=r"non-finite position of particle id 1 at step 100"):
        sim.step(1000)
    assert sim.steps == 100  # the state is left where it was found
    assert sim.health()["non_finite"] == (1, "position")


def test_very_stiff_contact_keeps_its_restitution():
    # k_n = 1e12 N/m, Δt = t_c/50: the second-order restitution bound (contact_error_bounds, see
    # tests/test_experiments.py) depends on ω₀Δt only, so it is what it is at any stiffness.
    e = 0.9
    mat = sf.Material(kn=1e12, restitution=e)
    m = mat.sphere_mass(R)
    _, t_c, _ = mat.contact_times(m)
    dt = t_c / 50
    scene = sf.SceneConfig(mat, dt=dt, gravity=(0.0, 0.0, 0.0))
    scene.add_plane(point=(0, 0, 0), normal=(0, 0, 1))
    sim = sf.Simulation(scene)
    sim.add_particles([[0, 0, R + 0.5 * dt]], radius=R, velocities=[[0, 0, -1.0]])
    sim.step(200)
    vz = sim.particles().column("vz")[0].as_py()
    omega0 = math.sqrt(mat.kn / m)
    tol = contact_error_bounds(e, omega0 * dt).e
    assert abs(vz - e) <= tol


@pytest.mark.parametrize("speed", [10.0, 100.0])
def test_fast_impact_on_the_plate_does_not_tunnel(speed):
    # Softened spheres (k_n = 1e6): at 100 m/s the overlap v/ω₀ exceeds the radius, yet the
    # sphere must come back on the side it came from.
    mat = sf.Material(kn=1e6, restitution=0.9, friction=0.5)
    m = mat.sphere_mass(R)
    _, t_c, _ = mat.contact_times(m)
    dt = t_c / 50
    scene = sf.SceneConfig(mat, dt=dt, gravity=(0.0, 0.0, 0.0))
    scene.add_orifice_plate(z=0.0, hole_radius=0.05)
    sim = sf.Simulation(scene)
    sim.add_particles([[0.2, 0.0, R + 0.5 * speed * dt]], radius=R, velocities=[[0, 0, -speed]])
    peak = 0.0
    for _ in range(100):
        sim.step(2)
        peak = max(peak, sim.max_overlap_ratio())
    p = sim.particles().to_pylist()[0]
    assert p["z"] > R and p["vz"] > 0
    expected_peak = speed / math.sqrt(mat.kn / m) / R  # undamped estimate v/ω₀
    assert 0.7 * expected_peak < peak < 1.0 * expected_peak + 0.05
