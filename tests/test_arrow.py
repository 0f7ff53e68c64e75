"""Tables cross the boundary as Arrow: schemas with units, and numpy views without copies."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

import siloflow as sf


def _sim(n: int = 50, orientations: bool = False) -> sf.Simulation:
    scene = sf.SceneConfig(sf.Material(), dt=1e-6, orientations=orientations)
    sim = sf.Simulation(scene)
    rng = np.random.default_rng(0)
    x = np.stack([np.arange(n) * 0.05, rng.uniform(0, 1, n), rng.uniform(0, 1, n)], axis=1)
    sim.add_particles(x, radius=0.01, velocities=rng.normal(size=(n, 3)))
    return sim


def test_particle_and_contact_schemas_match_the_documented_ones():
    documented = dict(sf.schemas())
    full = documented["particles"]
    t = _sim(orientations=True).particles()
    assert t.schema.equals(full, check_metadata=True)
    # Without orientations the quaternion columns are left out, the rest is identical.
    t = _sim().particles()
    without_q = pa.schema([f for f in full if f.name not in ("qw", "qx", "qy", "qz")])
    assert t.schema.equals(without_q, check_metadata=True)
    c = _sim().contacts()
    assert c.schema.equals(documented["contacts"], check_metadata=True)
    for field in documented["particles"]:
        assert b"unit" in field.metadata


def test_run_tables_carry_the_documented_schemas(micro_run):
    documented = dict(sf.schemas())
    for name in ("crossings", "packing", "flow", "profiles"):
        schema = pq.read_schema(micro_run.out / f"{name}.parquet")
        assert schema.remove_metadata().equals(documented[name].remove_metadata()), name
        for field in schema:
            assert field.metadata and b"unit" in field.metadata, (name, field.name)


def test_float_columns_are_numpy_views_without_copies():
    t = _sim(1000).particles()
    for name in ("x", "vz", "radius"):
        chunked = t.column(name)
        assert chunked.num_chunks == 1
        arr = chunked.chunk(0)
        view = arr.to_numpy(zero_copy_only=True)
        data = arr.buffers()[1]
        assert view.__array_interface__["data"][0] == data.address + arr.offset * 8
        assert not view.flags.owndata


def test_values_round_trip_exactly():
    sim = _sim(10)
    before = sim.particles()
    ids = before.column("id").to_numpy()
    assert (ids == np.arange(10)).all()
    assert isinstance(before, pa.Table)
    # No step: the table reports what went in.
    np.testing.assert_array_equal(before.column("x").to_numpy(), np.arange(10) * 0.05)
