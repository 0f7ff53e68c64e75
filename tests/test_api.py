"""The Python API end to end: the documented snippet, a silo run and its tables, resume."""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow as pa
import pytest

import siloflow as sf
from conftest import MICRO, SCENES


def test_documented_snippet_runs_as_written(tmp_path, monkeypatch):
    """The README/issue snippet, verbatim except that the silo is the micro scene and the run
    stops at 0.3 s (the paper scene to 2 s takes hours)."""
    monkeypatch.chdir(tmp_path)
    positions = np.array([[0.3, 0.0, 0.05], [0.0, 0.3, 0.05]])
    mat = sf.Material(density=7520.0, kn=1e8, kt_over_kn=2 / 7, restitution=0.9,
                      friction=0.5, gamma_t_over_gamma_n=1 / 3, clip_attraction=False)
    scene = sf.SceneConfig(material=mat, dt=1e-6, gravity=(0.0, 0.0, -10.0),
                     orientations=False)                # generic scene, no walls yet
    scene.add_plane(point=(0, 0, 0), normal=(0, 0, 1))   # normal points to the free side
    scene.add_cylinder(radius=0.5)                      # vertical, axis through the origin
    scene.add_orifice_plate(z=0.0, hole_radius=0.2)     # plate with a centred circular hole
    sim = sf.Simulation(scene, threads=1, seed=0)
    sim.add_particles(positions, radius=1 / 64, velocities=None, angular_velocities=None)
    sim.step(1000)
    assert sim.time == pytest.approx(1000 * 1e-6, rel=1e-12)
    parts = sim.particles()
    assert parts.column_names[:10] == ["id", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz"]
    # Free fall from rest for 1 ms, exact for velocity Verlet under constant force.
    z = parts.column("z").to_numpy()
    np.testing.assert_allclose(z, 0.05 - 0.5 * 10.0 * 1e-3**2, rtol=0, atol=1e-15)
    contacts = sim.contacts()
    assert contacts.column_names == ["i", "j", "overlap", "fn", "ft"]
    assert contacts.num_rows == 0
    silo = sf.Silo.from_toml(SCENES / "paper_R09.toml")
    assert silo.scene["outlet"]["radius"] == pytest.approx(9 / 64)
    silo = sf.Silo.from_toml(SCENES / "tiny_R04.toml").replace(MICRO)
    run = silo.run(until=0.3, progress=True, out="out/")
    assert (tmp_path / "out" / "checkpoint.bin").is_file()
    assert not run.complete and run.summary.status is sf.RunStatus.STOPPED_EARLY
    assert "resume" in run.summary.status_detail and run.summary.status.resumable
    for t in (run.crossings(), run.packing(), run.flow(), run.profiles()):
        assert isinstance(t, pa.Table)
    assert isinstance(run.summary, sf.RunSummary)


def test_wall_contacts_report_the_wall_codes():
    mat = sf.Material(restitution=0.5, friction=0.0)
    scene = sf.SceneConfig(mat, dt=1e-6)
    scene.add_plane(point=(0, 0, 0), normal=(0, 0, 1))
    scene.add_cylinder(radius=0.1)
    scene.add_orifice_plate(z=0.5, hole_radius=0.02)
    sim = sf.Simulation(scene)
    r = 0.01
    # One sphere resting on the plane touching the cylinder, one on the plate.
    sim.add_particles([[0.1 - r + 1e-4, 0.0, r - 1e-4], [0.05, 0.0, 0.5 + r - 1e-4]], radius=r)
    sim.step(1)
    c = sim.contacts().to_pydict()
    assert sorted(c["j"]) == [-3, -2, -1]
    assert all(f > 0 for f in c["fn"])
    np.testing.assert_allclose(sorted(c["overlap"]), [1e-4, 1e-4, 1e-4], rtol=0.02)


def test_orientations_are_output_only_when_tracked():
    for orient in (False, True):
        scene = sf.SceneConfig(sf.Material(), dt=1e-6, orientations=orient)
        sim = sf.Simulation(scene)
        sim.add_particles([[0, 0, 0]], radius=0.01, angular_velocities=[[0.0, 0.0, 10.0]])
        sim.step(1000)
        t = sim.particles()
        assert ("qw" in t.column_names) is orient
        if orient:
            # A free sphere spinning at 10 rad/s about z for 1 ms turns by 0.01 rad.
            qw, qz = t.column("qw")[0].as_py(), t.column("qz")[0].as_py()
            assert 2 * math.atan2(qz, qw) == pytest.approx(0.01, rel=1e-9)


def test_silo_run_writes_every_table_and_a_summary(micro_run):
    run = micro_run
    assert run.complete and run.summary.status == "finished" and run.summary.finished
    for name in ("crossings", "packing", "flow", "profiles"):
        assert (run.out / f"{name}.parquet").is_file()
    cr = run.crossings()
    assert cr.num_rows > 20
    vz = cr.column("vz").to_numpy()
    assert (vz < 0).all()
    r = run.results
    # W from counting crossings in the window is m · N / T.
    t0, t1 = run.window
    t = cr.column("time").to_numpy()
    n = int(((t >= t0) & (t < t1)).sum())
    m = sf.Material.paper().sphere_mass(1 / 64)
    assert r["w_kg_s"] == pytest.approx(m * n / (t1 - t0), rel=0.02)
    # The file is the summary: every key of it, and nothing else, typed.
    on_disk = json.loads((run.out / "run.json").read_text())
    assert on_disk == run.summary.raw
    assert on_disk["format"] == sf.summary.FORMAT
    assert sf.Run(run.out).summary == run.summary
    assert run.summary.results.w_kg_s == r["w_kg_s"]
    # Read as the dict it used to be: the same values, with a warning.
    with pytest.warns(DeprecationWarning, match=r"use its attributes \(\.status\)"):
        assert run.summary["status"] == "finished"


def test_until_then_resume_finishes_with_the_same_crossings(micro_silo, micro_run, tmp_path):
    part = micro_silo.run(until=0.8, out=tmp_path)
    assert not part.complete
    done = micro_silo.run(out=tmp_path, resume=True)
    assert done.complete
    a, b = done.crossings(), micro_run.crossings()
    assert a.equals(b)


def test_replace_and_check(micro_silo):
    s = micro_silo.replace({"run.dt": 5e-6})
    assert s.scene["run"]["dt"] == 5e-6
    d = s.check()
    assert isinstance(d, sf.silo.SceneCheck) and d.fill_stages[0].kn > 0
    assert d.steps_per_contact == pytest.approx(2 * micro_silo.check().steps_per_contact)
    assert sf.Silo.from_toml_str(s.to_toml()).scene == s.scene
    with pytest.raises(ValueError, match="unknown field"):
        micro_silo.replace({"run.dtt": 1e-6})
    with pytest.raises(ValueError, match="run.dt"):
        micro_silo.replace({"run.dt": -1.0})


def test_the_engine_configuration_has_the_engines_name_and_the_old_one_warns():
    # One name per layer in both languages: SceneConfig is the engine's configuration
    # (dem_core::SceneConfig), Silo the study's scene (siloflow::scene::Silo).
    assert sf.SceneConfig.__name__ == "SceneConfig"
    with pytest.warns(DeprecationWarning, match="use siloflow.SceneConfig"):
        assert sf.Scene is sf.SceneConfig
    with pytest.raises(AttributeError):
        sf.NoSuchName  # noqa: B018
