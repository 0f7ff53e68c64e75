"""Shared fixtures: the repository paths and one small silo run reused by several tests."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"

#: A silo small enough for the test suite (~3 s on one core): 500 spheres in a container of
#: 6.4 r_p radius with an outlet of 4.48 r_p, fixed windows of 0.1 s transient and 0.4 s of sampling. (An outlet
#: of 3.84 r_p arches: two of the seeds 1–4 clog within 0.3 s.)
MICRO = {
    "particles.count": 500,
    "container.radius": 0.1,
    "outlet.radius": 0.07,
    "discharge.transient": 0.1,
    "discharge.duration": 0.4,
    # Windows of fixed length: 0.1 s is shorter than the steadiness test's shortest series (1 s).
    "discharge.fixed_windows": True,
    "fill.max_time": 2.0,
    "sampling.snapshot_interval": 0.02,
    "output.checkpoint_interval": 0.2,
    "run.threads": 1,
}


@pytest.fixture(scope="session")
def readme_tables():
    """``scripts/readme_tables.py``, the script that prints the README's tables, as a module."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("readme_tables", ROOT / "scripts" / "readme_tables.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def micro_silo():
    import siloflow as sf

    return sf.Silo.from_toml(SCENES / "tiny_R04.toml").replace(MICRO)


@pytest.fixture(scope="session")
def micro_run(micro_silo, tmp_path_factory):
    """One finished run of the micro silo (shared, read-only)."""
    out = tmp_path_factory.mktemp("micro_run")
    return micro_silo.run(out=out)


@pytest.fixture(scope="session")
def cargo_binary():
    """The cargo-built `siloflow` binary when the Rust build is there (the README's test
    command builds it first)."""
    exe = ROOT / "target" / "release" / "siloflow"
    if not exe.is_file():
        pytest.skip("target/release/siloflow not built (run cargo build --release)")
    return exe


@pytest.fixture(scope="session")
def console_script():
    exe = shutil.which("siloflow")
    if exe is None:
        pytest.skip("the siloflow console command is not on PATH")
    return exe
