"""Single-contact experiments written purely against the Python API, checked against the
analytic linear spring–dashpot and rigid-body results.

Restitution tolerance (as in dem-core's Rust tests): the dashpot is second order (it uses the
velocity extrapolated to the force evaluation, and the steps in which the overlap opens and closes
are weighted by their fraction in contact), so |Δe| and |Δt_c|/t_c are bounded by the
second-order bounds of ``siloflow.converge.contact_error_bounds`` (the discrete contact's bulk
exactly, the terms of the touch and end phases at their worst; derived in dem-core's
``tests/restitution.rs``). The contact duration counted in whole steps is within one step of the
discrete one.

Rolling: below tan θ = (7/2) μ a solid sphere rolls without slipping, a = (5/7) g sin θ; above,
it slides with a = g (sin θ − μ cos θ). Starting at its equilibrium overlap the tangential spring
loads within ~1e-4 s and its oscillation decays within ~1e-3 s; measured between 0.02 s and 0.05 s
the transient is below e^−20 and what remains is round-off and the O(Δt²) integration error, so
a relative tolerance of 1e-6 holds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import siloflow as sf
from siloflow.converge import contact_error_bounds

R = 1 / 64
DT = 1e-6


def _impact(e: float, wall: bool):
    mat = sf.Material(restitution=e, friction=0.5)
    scene = sf.SceneConfig(mat, dt=DT, gravity=(0.0, 0.0, 0.0))
    v0 = 1.0
    gap = 0.5 * v0 * DT + 1e-9
    if wall:
        scene.add_plane(point=(0, 0, 0), normal=(0, 0, 1))
    sim = sf.Simulation(scene)
    if wall:
        sim.add_particles([[0, 0, R + gap]], radius=R, velocities=[[0, 0, -v0]])
    else:
        sim.add_particles([[-R - gap, 0, 0], [R + gap, 0, 0]], radius=R,
                          velocities=[[0.5 * v0, 0, 0], [-0.5 * v0, 0, 0]])
    in_contact = 0
    touched = False
    for _ in range(100_000):
        sim.step(1)
        n = sim.contacts().num_rows
        if n:
            touched = True
            in_contact += 1
        elif touched:
            # The step that closes the overlap applies its force in two half kicks: the free
            # velocity is that of the next step.
            sim.step(1)
            break
    p = sim.particles()
    if wall:
        v_after = p.column("vz")[0].as_py()
    else:
        vx = p.column("vx").to_numpy()
        v_after = vx[1] - vx[0]
    m = mat.sphere_mass(R)
    m_eff = m if wall else m / 2
    return v_after / v0, in_contact * DT, mat, m_eff


@pytest.mark.parametrize("e", [0.5, 0.9, 1.0])
@pytest.mark.parametrize("wall", [False, True])
def test_restitution_and_contact_time_match_the_spring_dashpot(e, wall):
    e_meas, t_meas, mat, m_eff = _impact(e, wall)
    _, t_c, _ = mat.contact_times(m_eff)
    omega0 = math.sqrt(mat.kn / m_eff)
    bounds = contact_error_bounds(e, omega0 * DT)
    assert abs(e_meas - e) <= bounds.e, (e_meas, e, bounds)
    assert abs(t_meas - t_c) <= DT + t_c * bounds.t_c + 1e-15, (t_meas, t_c)


def _slope_acceleration(theta_deg: float, mu: float) -> float:
    th = math.radians(theta_deg)
    g = 10.0
    mat = sf.Material(restitution=0.9, friction=mu)
    scene = sf.SceneConfig(mat, dt=DT, gravity=(g * math.sin(th), 0.0, -g * math.cos(th)))
    scene.add_plane(point=(0, 0, 0), normal=(0, 0, 1))
    sim = sf.Simulation(scene)
    m = mat.sphere_mass(R)
    z0 = R - m * g * math.cos(th) / mat.kn
    sim.add_particles([[0.0, 0.0, z0]], radius=R)
    sim.step(20_000)
    v1 = sim.particles().column("vx")[0].as_py()
    sim.step(30_000)
    v2 = sim.particles().column("vx")[0].as_py()
    return (v2 - v1) / 0.03


@pytest.mark.parametrize("theta,mu", [(30.0, 0.5), (10.0, 0.1)])
def test_sphere_rolls_without_slipping(theta, mu):
    th = math.radians(theta)
    assert math.tan(th) < 3.5 * mu
    a = _slope_acceleration(theta, mu)
    assert a == pytest.approx(5 / 7 * 10.0 * math.sin(th), rel=1e-6)


@pytest.mark.parametrize("theta,mu", [(70.0, 0.5), (40.0, 0.0)])
def test_sphere_slides_above_the_threshold(theta, mu):
    th = math.radians(theta)
    assert math.tan(th) > 3.5 * mu
    a = _slope_acceleration(theta, mu)
    assert a == pytest.approx(10.0 * (math.sin(th) - mu * math.cos(th)), rel=1e-6)


def test_free_fall_is_exact_and_momentum_is_reported():
    # A soft material so that dt = 1e-4 s still resolves a contact (the check applies anyway).
    scene = sf.SceneConfig(sf.Material(kn=1e4), dt=1e-4)
    sim = sf.Simulation(scene)
    sim.add_particles([[0, 0, 1.0]], radius=R, velocities=[[1.0, 0, 2.0]])
    sim.step(1000)
    t = sim.time
    p = sim.particles().to_pylist()[0]
    assert p["z"] == pytest.approx(1.0 + 2.0 * t - 5.0 * t * t, abs=1e-12)
    assert p["x"] == pytest.approx(t, abs=1e-12)
    m = sf.Material().sphere_mass(R)
    np.testing.assert_allclose(sim.linear_momentum(), (m, 0, m * (2.0 - 10.0 * t)), atol=1e-12)
