"""Bad input raises ValueError with the command line's message; the console command and the
cargo-built binary share one parser, one set of messages and exit codes."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import siloflow as sf
from conftest import SCENES


def test_material_errors_name_field_value_and_range():
    with pytest.raises(ValueError, match=r"invalid material.kn = -1: allowed"):
        sf.Material(kn=-1.0)
    with pytest.raises(ValueError, match=r"material.restitution = 1.5"):
        sf.Material(restitution=1.5)
    with pytest.raises(ValueError, match=r"material.density = NaN|material.density = nan"):
        sf.Material(density=math.nan)


def test_scene_and_particle_errors():
    with pytest.raises(ValueError, match=r"invalid dt"):
        sf.SceneConfig(sf.Material(), dt=0.0)
    with pytest.raises(ValueError, match=r"gravity"):
        sf.SceneConfig(sf.Material(), dt=1e-6, gravity=(0.0, math.inf, 0.0))
    scene = sf.SceneConfig(sf.Material(), dt=1e-6)
    with pytest.raises(ValueError, match=r"plane.normal"):
        scene.add_plane(point=(0, 0, 0), normal=(0, 0, 0))
    with pytest.raises(ValueError, match=r"cylinder.radius"):
        scene.add_cylinder(radius=-1.0)
    sim = sf.Simulation(scene)
    with pytest.raises(ValueError, match=r"particles\[1\].position"):
        sim.add_particles([[0, 0, 0], [0, math.nan, 1]], radius=0.01)
    with pytest.raises(ValueError, match=r"positions: shape"):
        sim.add_particles(np.zeros((2, 2)), radius=0.01)
    with pytest.raises(ValueError, match=r"radius"):
        sim.add_particles([[0, 0, 0]], radius=-0.01)
    with pytest.raises(ValueError, match=r"velocities: shape"):
        sim.add_particles([[0, 0, 0]], radius=0.01, velocities=np.zeros((2, 3)))
    assert len(sim) == 0  # nothing was added by the failed calls
    with pytest.raises(ValueError, match=r"invalid n"):
        sim.step(-1)
    with pytest.raises(ValueError, match=r"id"):
        sim.relocate(7, (0, 0, 0))


def test_too_large_time_step_is_refused_before_the_run():
    # Paper spheres: t_c ≈ 7.7e-5 s; dt = 1e-4 s resolves no contact.
    scene = sf.SceneConfig(sf.Material(), dt=1e-4)
    sim = sf.Simulation(scene)
    with pytest.raises(ValueError, match=r"dt"):
        sim.add_particles([[0, 0, 0]], radius=1 / 64)


def _bad_scene(tmp_path):
    text = (SCENES / "tiny_R04.toml").read_text().replace("restitution = 0.9", "restitution = 1.7")
    assert "restitution = 1.7" in text
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


def _cli(cmd, *args):
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=120)


def test_python_error_is_the_cli_message(tmp_path, console_script):
    bad = _bad_scene(tmp_path)
    with pytest.raises(ValueError) as err:
        sf.Silo.from_toml(bad)
    out = _cli([console_script], "check", str(bad))
    assert out.returncode == 2
    assert out.stderr.splitlines()[0] == f"error: {err.value}"


@pytest.mark.parametrize(
    "args",
    [
        ["check", "{scenes}/tiny_R04.toml"],
        ["check", "{bad}"],
        ["check", "{scenes}/missing.toml"],
        ["run", "{scenes}/tiny_R04.toml"],
        ["run", "--until", "-1", "{scenes}/tiny_R04.toml", "--out", "{tmp}/o"],
        ["frobnicate"],
        ["--version"],
    ],
)
def test_console_command_and_cargo_binary_agree(args, tmp_path, console_script, cargo_binary):
    bad = _bad_scene(tmp_path)
    argv = [a.format(scenes=SCENES, bad=bad, tmp=tmp_path) for a in args]
    a = _cli([console_script], *argv)
    b = _cli([str(cargo_binary)], *argv)
    assert (a.returncode, a.stdout, a.stderr) == (b.returncode, b.stdout, b.stderr)
    assert a.returncode in (0, 2)


def test_python_only_commands(tmp_path, console_script, cargo_binary):
    b = _cli([str(cargo_binary)], "report", "out", "--png", "figs")
    assert b.returncode == 2 and "Python package" in b.stderr
    b = _cli([str(cargo_binary)], "converge", "scene.toml", "--out", "o")
    assert b.returncode == 2 and "siloflow converge is provided by the Python package" in b.stderr
    b = _cli([str(cargo_binary)], "sweep", "scene.toml", "--out", "o", "--seeds", "4")
    assert b.returncode == 2 and "siloflow sweep is provided by the Python package" in b.stderr
    a = _cli([console_script], "report", str(tmp_path / "nowhere"), "--png", str(tmp_path / "f"))
    assert a.returncode == 2 and a.stderr.startswith("error:")
    a = _cli([sys.executable, "-m", "siloflow.cli", "check", str(SCENES / "tiny_R04.toml")])
    assert a.returncode == 0 and "is valid" in a.stdout
