"""The pair kernel's arithmetic from Python: ``SceneConfig(precision=...)`` and a silo scene's
``run.precision`` (docs/physics.md §6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import siloflow as sf


def test_scene_config_takes_the_precision_and_refuses_others():
    mat = sf.Material.paper()
    assert sf.SceneConfig(mat, 1e-6).precision == "f64"
    assert sf.SceneConfig(mat, 1e-6, precision="mixed").precision == "mixed"
    with pytest.raises(ValueError, match=r'precision.*"f32".*"f64" or "mixed"'):
        sf.SceneConfig(mat, 1e-6, precision="f32")


def _pair(precision: str) -> sf.Simulation:
    """Two paper spheres meeting head on at 1 m/s, stepped through their contact."""
    mat = sf.Material.paper()
    r = 1.0 / 64.0
    sim = sf.Simulation(sf.SceneConfig(mat, 1e-6, gravity=(0.0, 0.0, 0.0), precision=precision))
    # Each surface 0.65 v Δt from the contact point, so that the touch falls inside a step: where
    # a step ends exactly at the touch (δ_n = v Δt), which kernel counts that step as the opening
    # one is decided by rounding, and the two may then differ by the scheme's own O((ω₀Δt)²).
    gap = 0.65e-6
    sim.add_particles(
        np.array([[-r - gap, 0.0, 0.0], [r + gap, 0.0, 0.0]]),
        np.array([r, r]),
        velocities=np.array([[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]]),
    )
    sim.step(300)
    return sim


def test_mixed_precision_pair_rebounds_like_f64_within_the_f32_bound():
    """The restitution of the two kernels agrees to K u (2 + 6ζ) (u = 2⁻²⁴, K = 32; derived in
    crates/dem-core/tests/mixed_precision.rs), and the bits differ: the mixed kernel ran."""
    a, b = _pair("f64"), _pair("mixed")
    va, vb = (s.particles()["vx"].to_numpy() for s in (a, b))
    # Relative speed after / before (1 m/s): the restitution.
    ea, eb = va[1] - va[0], vb[1] - vb[0]
    assert 0.85 < ea < 0.95
    m = sf.Material.paper()
    zeta = -math.log(m.restitution) / math.hypot(math.pi, math.log(m.restitution))
    assert abs(eb - ea) <= 32 * 2.0**-24 * (2 + 6 * zeta)
    assert eb != ea


def test_a_silo_scene_runs_its_discharge_in_mixed_precision_on_the_f64_fill(micro_silo, micro_run, tmp_path):
    """``run.precision = "mixed"`` leaves the fill in f64: the sweep's fill key is the same and
    the settled state is the same bits. The discharge then differs, and its W agrees with the
    f64 run's within 4 combined SEs (the two are estimates of one mean; their shared start only
    makes them closer)."""
    from siloflow.sweep import _fill_key

    mixed = micro_silo.replace({"run.precision": "mixed"})
    assert mixed.scene["run"]["precision"] == "mixed"
    assert "precision" not in micro_silo.scene["run"]
    assert _fill_key(mixed) == _fill_key(micro_silo)
    with pytest.raises(ValueError, match="precision"):
        micro_silo.replace({"run.precision": "half"})
    run = mixed.run(out=tmp_path / "mixed")
    assert run.summary.complete
    # The fill's record, to the last digit (the settled report, the stages' ends).
    assert run.summary.fill == micro_run.summary.fill
    assert run.summary.t_open_s == micro_run.summary.t_open_s
    assert run.summary.fill_particle_steps == micro_run.summary.fill_particle_steps
    ra, rb = micro_run.summary.results, run.summary.results
    assert ra.w_kg_s is not None and rb.w_kg_s is not None
    assert ra.w_se_kg_s is not None and rb.w_se_kg_s is not None
    assert rb.w_kg_s != ra.w_kg_s
    assert abs(rb.w_kg_s - ra.w_kg_s) <= 4 * math.hypot(ra.w_se_kg_s, rb.w_se_kg_s)
