"""``siloflow export DIR --vtk``: a run's particle snapshots and the silo's walls for ParaView.

A run writes particle snapshots ``DIR/particles_NNNNN.parquet`` when its scene sets
``output.particle_snapshot_interval`` > 0. :func:`export_vtk` turns them into VTK XML files in
``DIR/vtk/`` (or ``out``), written by :mod:`meshio`:

* ``particles_NNNNN.vtu``: one point per sphere at its centre (a ``vertex`` cell each) with the
  point arrays ``id`` (uint32), ``radius`` (m), ``velocity`` (m/s, 3 components),
  ``angular_velocity`` (rad/s, 3 components) and ``speed`` (m/s); the snapshot's simulated time
  is stored as the field array ``TimeValue`` (s), which ParaView reads as the dataset's time;
* ``particles.pvd``: the time series, one ``DataSet`` per snapshot with its time (s) — open this
  one in ParaView and draw the points as spheres (*Point Gaussian* representation scaled by
  ``radius``, or a *Glyph* filter);
* ``container.vtu``: the cylinder wall, triangulated from z = 0 up to the highest sphere top of
  any snapshot (the engine's cylinder has no top);
* ``plate.vtu``: the bottom plate at z = 0, triangulated as the annulus between the outlet rim
  and the cylinder (the plate is closed while the column fills; this is the open outlet).

The files are VTK XML *UnstructuredGrid* (``.vtu``): meshio writes that format but not the
PolyData (``.vtp``) variant, and ParaView treats a grid of vertex cells exactly like a point
cloud. Lengths come from ``DIR/scene.toml``; the snapshot time is the table's ``time`` column
(s) when it has one, otherwise the nominal k × ``output.particle_snapshot_interval``.
"""

from __future__ import annotations

import math
import re
import sys
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Union

import meshio
import numpy as np
import pyarrow.parquet as pq

from .atomic import atomic_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.9/3.10
    import tomli as tomllib

PathLike = Union[str, Path]

__all__ = [
    "Geometry",
    "Snapshot",
    "cylinder_mesh",
    "export_vtk",
    "main",
    "plate_mesh",
    "read_geometry",
    "read_pvd",
    "read_snapshot",
    "snapshot_paths",
]

#: ``particles_NNNNN.parquet``: the snapshot index is the number in the name.
SNAPSHOT_RE = re.compile(r"^particles_(\d+)\.parquet$")

#: Segments of the triangulated circles (the cylinder and both edges of the plate).
SEGMENTS = 96


@dataclass(frozen=True)
class Geometry:
    """The silo's walls and the snapshot schedule, from a run's ``scene.toml`` (SI units)."""

    container_radius: float
    outlet_radius: float
    particle_radius: float
    particle_count: int
    snapshot_interval: float

    def column_height(self) -> float:
        """Height of the settled column at a volume fraction of 0.6, m (a lower bound for the
        height of the drawn cylinder)."""
        v = self.particle_count * 4.0 / 3.0 * math.pi * self.particle_radius**3
        return v / (0.6 * math.pi * self.container_radius**2)


@dataclass(frozen=True)
class Snapshot:
    """One particle snapshot: arrays in SI units, one row per sphere."""

    index: int
    time: float
    id: np.ndarray
    position: np.ndarray  # (n, 3), m
    velocity: np.ndarray  # (n, 3), m/s
    angular_velocity: np.ndarray  # (n, 3), rad/s
    radius: np.ndarray  # (n,), m

    @property
    def speed(self) -> np.ndarray:
        """|v|, m/s."""
        speed: np.ndarray = np.sqrt(np.einsum("ij,ij->i", self.velocity, self.velocity))
        return speed


def read_geometry(run_dir: PathLike) -> Geometry:
    """Reads the walls and the snapshot interval from ``run_dir/scene.toml``."""
    path = Path(run_dir) / "scene.toml"
    if not path.is_file():
        raise ValueError(f"{path}: no such file (the scene a run writes into its directory)")
    with open(path, "rb") as f:
        scene: dict[str, Any] = tomllib.load(f)
    try:
        return Geometry(
            container_radius=float(scene["container"]["radius"]),
            outlet_radius=float(scene["outlet"]["radius"]),
            particle_radius=float(scene["particles"]["radius"]),
            particle_count=int(scene["particles"]["count"]),
            snapshot_interval=float(scene.get("output", {}).get("particle_snapshot_interval", 0.0)),
        )
    except KeyError as e:
        raise ValueError(f"{path}: missing key {e}") from None


def snapshot_paths(run_dir: PathLike) -> dict[int, Path]:
    """The run's particle snapshots by index, in index order."""
    found = {}
    for p in Path(run_dir).iterdir():
        m = SNAPSHOT_RE.match(p.name)
        if m and p.is_file():
            found[int(m.group(1))] = p
    return dict(sorted(found.items()))


def _vec(table: Any, names: Sequence[str]) -> np.ndarray:
    return np.column_stack([table.column(n).to_numpy().astype(np.float64) for n in names])


def read_snapshot(path: PathLike, index: int, geometry: Geometry) -> Snapshot:
    """Reads one ``particles_NNNNN.parquet``. The time is the table's ``time`` column (s, the
    same on every row) when present, else ``index`` × the scene's snapshot interval."""
    t = pq.read_table(path)
    names = set(t.column_names)
    missing = [c for c in ("id", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "radius") if c not in names]
    if missing:
        raise ValueError(f"{path}: not a particle snapshot (missing columns {', '.join(missing)})")
    time = index * geometry.snapshot_interval
    if "time" in names and t.num_rows > 0:
        time = float(t.column("time")[0].as_py())
    return Snapshot(
        index=index,
        time=time,
        id=t.column("id").to_numpy().astype(np.uint32),
        position=_vec(t, ("x", "y", "z")),
        velocity=_vec(t, ("vx", "vy", "vz")),
        angular_velocity=_vec(t, ("wx", "wy", "wz")),
        radius=t.column("radius").to_numpy().astype(np.float64),
    )


def _circle(radius: float, z: float, segments: int) -> np.ndarray:
    a = 2.0 * np.pi * np.arange(segments) / segments
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(segments, z)])


def _band(inner: np.ndarray, outer: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangles joining two closed rings of the same number of points."""
    n = len(inner)
    k = np.arange(n)
    k1 = (k + 1) % n
    a, b, c, d = k, k1, n + k1, n + k
    tri = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return np.concatenate([inner, outer]), tri


def cylinder_mesh(geometry: Geometry, height: float, segments: int = SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Points and triangles of the cylinder wall from z = 0 to ``height`` (m)."""
    rc = geometry.container_radius
    return _band(_circle(rc, 0.0, segments), _circle(rc, height, segments))


def plate_mesh(geometry: Geometry, segments: int = SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Points and triangles of the plate at z = 0 between the outlet rim and the cylinder (a
    triangle fan about the axis when there is no outlet)."""
    rc, r = geometry.container_radius, geometry.outlet_radius
    if r > 0.0:
        return _band(_circle(min(r, rc), 0.0, segments), _circle(rc, 0.0, segments))
    ring = _circle(rc, 0.0, segments)
    k = np.arange(segments)
    tri = np.column_stack([np.full(segments, segments), k, (k + 1) % segments])
    return np.concatenate([ring, [[0.0, 0.0, 0.0]]]), tri


def _write_vtu(path: Path, mesh: meshio.Mesh, time: Optional[float] = None) -> None:
    """meshio's VTU writer, then the snapshot time as the VTK field array ``TimeValue`` (meshio
    reads field arrays back but does not write them)."""
    with atomic_path(path) as tmp:
        meshio.write(tmp, mesh, file_format="vtu")
        if time is not None:
            text = tmp.read_text(encoding="utf-8")
            tag = "<UnstructuredGrid>"
            if text.count(tag) != 1:
                raise RuntimeError(f"{path}: unexpected VTU layout from meshio")
            field = (
                '<FieldData>\n<DataArray type="Float64" Name="TimeValue" NumberOfTuples="1" '
                f'format="ascii">\n{time!r}\n</DataArray>\n</FieldData>\n'
            )
            tmp.write_text(text.replace(tag, tag + "\n" + field), encoding="utf-8")


def _write_pvd(path: Path, entries: Sequence[tuple[float, str]]) -> None:
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    for t, name in entries:
        ET.SubElement(coll, "DataSet", timestep=repr(t), group="", part="0", file=name)
    ET.indent(root)
    with atomic_path(path) as tmp:
        ET.ElementTree(root).write(tmp, encoding="utf-8", xml_declaration=True)


def read_pvd(path: PathLike) -> list[tuple[float, str]]:
    """The (time, file) entries of a ``.pvd`` collection, in file order."""
    root = ET.parse(path).getroot()
    return [(float(d.attrib["timestep"]), d.attrib["file"]) for d in root.iter("DataSet")]


def export_vtk(run_dir: PathLike, out: Optional[PathLike] = None, *, segments: int = SEGMENTS) -> Path:
    """Writes the run's particle snapshots and walls as VTK XML files into ``out`` (default
    ``run_dir/vtk``) and returns the path of ``particles.pvd``. See the module documentation
    for the files and arrays."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ValueError(f"{run_dir}: no such run directory")
    geometry = read_geometry(run_dir)
    paths = snapshot_paths(run_dir)
    if not paths:
        raise ValueError(
            f"{run_dir}: no particle snapshots (particles_NNNNN.parquet); run the scene with "
            "output.particle_snapshot_interval > 0"
        )
    if segments < 3:
        raise ValueError(f"invalid segments = {segments}: allowed >= 3")
    out = run_dir / "vtk" if out is None else Path(out)
    out.mkdir(parents=True, exist_ok=True)
    entries = []
    top = geometry.column_height()
    for k, p in paths.items():
        s = read_snapshot(p, k, geometry)
        n = len(s.id)
        if n:
            top = max(top, float(np.max(s.position[:, 2] + s.radius)))
        mesh = meshio.Mesh(
            s.position,
            [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))] if n else [],
            point_data={
                "id": s.id,
                "radius": s.radius,
                "velocity": s.velocity,
                "angular_velocity": s.angular_velocity,
                "speed": s.speed,
            },
        )
        name = f"particles_{k:05d}.vtu"
        _write_vtu(out / name, mesh, s.time)
        entries.append((s.time, name))
    _write_pvd(out / "particles.pvd", entries)
    pts, tri = cylinder_mesh(geometry, top, segments)
    _write_vtu(out / "container.vtu", meshio.Mesh(pts, [("triangle", tri)]))
    pts, tri = plate_mesh(geometry, segments)
    _write_vtu(out / "plate.vtu", meshio.Mesh(pts, [("triangle", tri)]))
    return out / "particles.pvd"


def _parser() -> Any:
    from .cmdline import ArgumentParser

    p = ArgumentParser(
        prog="siloflow export",
        description="Convert a run's particle snapshots (particles_NNNNN.parquet) and the silo's "
        "walls to VTK XML files (.vtu, with a particles.pvd time series) for ParaView.",
    )
    p.add_argument("run_dir", metavar="DIR", help="run directory written by `siloflow run`")
    p.add_argument("--vtk", action="store_true", required=True, help="write VTK XML files (the only format)")
    p.add_argument("--out", default=None, metavar="VTKDIR", help="output directory (default DIR/vtk)")
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``siloflow export``: 0 on success, 2 with a one-line ``error: ...`` on
    stderr for bad input."""
    from .cmdline import run_subcommand

    def work(args: Any) -> str:
        pvd = export_vtk(args.run_dir, args.out)
        return f"wrote {pvd} ({len(read_pvd(pvd))} snapshots), {pvd.parent / 'container.vtu'}, {pvd.parent / 'plate.vtu'}"

    return run_subcommand(_parser(), work, argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
