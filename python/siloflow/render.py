"""``siloflow render DIR [--png FILE] [--snapshot K]``: a picture of one particle snapshot.

Draws the vertical mid-plane y = 0 of the silo: every sphere that the plane cuts (|y| < r) as
its cross-section, a disc of radius √(r² − y²) centred at (x, z), coloured by the sphere's speed
|v|; the cylinder wall (x = ±R_c) and the bottom plate at z = 0 with the outlet gap
(|x| < R) are drawn as lines. Reads ``DIR/particles_NNNNN.parquet`` and ``DIR/scene.toml``
(see :mod:`siloflow.export`); needs matplotlib only.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from .atomic import atomic_path
from .export import read_geometry, read_snapshot, snapshot_paths

PathLike = Union[str, Path]

__all__ = ["main", "render", "slice_sections"]


def slice_sections(position: np.ndarray, radius: np.ndarray, y: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the spheres cut by the plane y = ``y`` (|y_i − y| < r_i) and the radii of
    their cross-sections √(r_i² − (y_i − y)²), m."""
    dy = position[:, 1] - y
    cut = np.abs(dy) < radius
    idx = np.flatnonzero(cut)
    return idx, np.sqrt(radius[idx] ** 2 - dy[idx] ** 2)


def render(run_dir: PathLike, png: Optional[PathLike] = None, snapshot: Optional[int] = None) -> Path:
    """Draws snapshot ``snapshot`` (default: the last) of the run in ``run_dir`` into ``png``
    (default ``run_dir/slice_NNNNN.png``) and returns the path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import EllipseCollection
    from matplotlib.figure import Figure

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
    if snapshot is None:
        snapshot = max(paths)
    if snapshot not in paths:
        raise ValueError(
            f"invalid snapshot = {snapshot}: allowed one of the run's snapshots {min(paths)}..{max(paths)}"
        )
    s = read_snapshot(paths[snapshot], snapshot, geometry)
    idx, sec = slice_sections(s.position, s.radius)
    speed = s.speed[idx]
    rc, ro = geometry.container_radius, geometry.outlet_radius
    top = max(
        geometry.column_height(),
        float(np.max(s.position[:, 2] + s.radius)) if len(s.radius) else 0.0,
    )
    bottom = min(0.0, float(np.min(s.position[:, 2] - s.radius)) if len(s.radius) else 0.0)

    height = top - bottom
    fig = Figure(figsize=(max(3.0, 9.0 * 2 * rc / max(height, 2 * rc)) + 1.5, 9.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    coll = EllipseCollection(
        2 * sec,
        2 * sec,
        np.zeros_like(sec),
        units="xy",
        offsets=np.column_stack([s.position[idx, 0], s.position[idx, 2]]),
        offset_transform=ax.transData,
        cmap="viridis",
        linewidths=0,
    )
    coll.set_array(speed)
    if len(speed):
        coll.set_clim(0.0, max(float(np.max(speed)), 1e-12))
    ax.add_collection(coll)
    wall: dict[str, Any] = {"color": "0.2", "lw": 1.5}
    ax.plot([-rc, -rc], [0.0, top], **wall)
    ax.plot([rc, rc], [0.0, top], **wall)
    if ro > 0.0:
        ax.plot([-rc, -min(ro, rc)], [0.0, 0.0], **wall)
        ax.plot([min(ro, rc), rc], [0.0, 0.0], **wall)
    else:
        ax.plot([-rc, rc], [0.0, 0.0], **wall)
    pad = 2.0 * geometry.particle_radius
    ax.set_xlim(-rc - pad, rc + pad)
    ax.set_ylim(bottom - pad, top + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(f"snapshot {snapshot}, t = {s.time:.4f} s\n{len(idx)} spheres cut by y = 0", fontsize=10)
    fig.colorbar(coll, ax=ax, label="speed |v| (m/s)", shrink=0.6)
    out = run_dir / f"slice_{snapshot:05d}.png" if png is None else Path(png)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=120)
    return out


def _parser() -> Any:
    from .cmdline import ArgumentParser

    p = ArgumentParser(
        prog="siloflow render",
        description="Draw the vertical mid-plane of one particle snapshot: the spheres cut by "
        "y = 0 coloured by speed, with the container and the plate.",
    )
    p.add_argument("run_dir", metavar="DIR", help="run directory written by `siloflow run`")
    p.add_argument("--png", default=None, metavar="FILE", help="output image (default DIR/slice_NNNNN.png)")
    p.add_argument("--snapshot", type=int, default=None, metavar="K", help="snapshot index (default: the last)")
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``siloflow render``: 0 on success, 2 with a one-line ``error: ...`` on
    stderr for bad input."""
    from .cmdline import run_subcommand

    def work(args: Any) -> str:
        return f"wrote {render(args.run_dir, args.png, args.snapshot)}"

    return run_subcommand(_parser(), work, argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
