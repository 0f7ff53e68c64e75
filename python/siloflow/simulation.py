"""A generic simulation: any walls, explicit particles, stepping and Arrow tables out."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Optional, cast

import numpy as np
import numpy.typing as npt
import pyarrow as pa

from siloflow import _core

ArrayLike = npt.ArrayLike


def _vectors(name: str, value: Optional[ArrayLike], n: int) -> np.ndarray:
    """`value` as a C-contiguous (n, 3) float64 array (zeros when None)."""
    if value is None:
        return np.zeros((n, 3), dtype=np.float64)
    a = np.ascontiguousarray(np.asarray(value, dtype=np.float64))
    if a.ndim == 1 and a.shape == (3,) and n == 1:
        a = a.reshape(1, 3)
    if a.shape != (n, 3):
        raise ValueError(f"invalid {name}: shape {a.shape}, allowed ({n}, 3)")
    return a


class Simulation:
    """A running simulation of a :class:`siloflow.SceneConfig`.

    ``threads`` worker threads step the engine (results are bit-identical for any count);
    ``seed`` is kept with the simulation for the caller's own random choices (the engine's
    steps are deterministic and draw no random numbers).
    """

    def __init__(self, scene: _core.SceneConfig, threads: int = 1, seed: int = 0) -> None:
        self._sim = _core.Simulation(scene, threads=threads, seed=seed)
        self.scene = scene

    def add_particles(
        self,
        positions: ArrayLike,
        radius: ArrayLike,
        velocities: Optional[ArrayLike] = None,
        angular_velocities: Optional[ArrayLike] = None,
        allow_overlaps: bool = False,
    ) -> np.ndarray:
        """Adds spheres: ``positions`` (n, 3) m, ``radius`` m (scalar or n values),
        ``velocities`` (n, 3) m/s and ``angular_velocities`` (n, 3) rad/s (zero when None).
        All are validated before any is added. A sphere overlapping another sphere or a wall by
        more than 5 % of the smaller radius is refused (ValueError naming both), unless
        ``allow_overlaps``: then call :meth:`relax_overlaps` before stepping. Returns the new
        particles' ids."""
        x = np.ascontiguousarray(np.asarray(positions, dtype=np.float64))
        if x.ndim == 1 and x.shape == (3,):
            x = x.reshape(1, 3)
        if x.ndim != 2 or x.shape[1] != 3:
            raise ValueError(f"invalid positions: shape {x.shape}, allowed (n, 3)")
        n = x.shape[0]
        r = np.asarray(radius, dtype=np.float64)
        if r.ndim == 0:
            r = np.full(n, float(r))
        r = np.ascontiguousarray(r)
        if r.shape != (n,):
            raise ValueError(f"invalid radius: shape {r.shape}, allowed a scalar or ({n},)")
        v = _vectors("velocities", velocities, n)
        w = _vectors("angular_velocities", angular_velocities, n)
        ids = self._sim._add_particles(
            n, x.tobytes(), r.tobytes(), v.tobytes(), w.tobytes(), allow_overlaps=bool(allow_overlaps)
        )
        return np.asarray(ids, dtype=np.uint32)

    def step(self, n: int = 1) -> None:
        """Advances ``n`` steps (the GIL is released; Ctrl-C stops between chunks)."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"invalid n = {n!r}: allowed an integer >= 0")
        self._sim.step(int(n))

    def run_for(self, seconds: float) -> None:
        """Advances by ``seconds`` of simulated time (rounded to whole steps)."""
        if not (np.isfinite(seconds) and seconds >= 0):
            raise ValueError(f"invalid seconds = {seconds!r}: allowed a finite time >= 0 s")
        self.step(int(round(seconds / self.dt)))

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self._sim.time

    @property
    def steps(self) -> int:
        """Steps taken."""
        return self._sim.steps

    @property
    def dt(self) -> float:
        """Time step, s."""
        return self._sim.dt

    @property
    def threads(self) -> int:
        return self._sim.threads

    @property
    def seed(self) -> int:
        return self._sim.seed

    def __len__(self) -> int:
        return len(self._sim)

    def particles(self) -> pa.Table:
        """The particles (ascending id): id, x, y, z (m), vx, vy, vz (m/s), wx, wy, wz (rad/s),
        radius (m), and qw, qx, qy, qz when the scene tracks orientations."""
        return pa.Table.from_batches([self._sim._particles()])

    def contacts(self) -> pa.Table:
        """Current contacts: i, j (partner id, or −1 plane, −2 cylinder, −3 plate), overlap (m),
        fn (normal force on i, N, positive repulsive), ft (tangential force magnitude, N)."""
        return pa.Table.from_batches([self._sim._contacts()])

    def energy(self) -> dict[str, float]:
        """Energy bookkeeping, J (kinetic, gravitational about z = 0, elastic, total)."""
        return dict(self._sim.energy())

    def linear_momentum(self) -> tuple[float, float, float]:
        """Total linear momentum, kg·m/s."""
        return self._sim.linear_momentum()

    def angular_momentum(self) -> tuple[float, float, float]:
        """Total angular momentum about the origin, kg·m²/s."""
        return self._sim.angular_momentum()

    def relax_overlaps(self, max_overlap: float = 1e-3, max_iterations: int = 10_000) -> dict[str, float]:
        """Pushes overlapping spheres apart (positions only, velocities kept) until every overlap
        is at most ``max_overlap`` of the smaller radius. Returns the iterations used, the
        largest overlap left and the largest displacement (m); ValueError when it cannot."""
        it, left, moved = self._sim.relax_overlaps(max_overlap, max_iterations)
        return {"iterations": it, "max_overlap_ratio": left, "max_displacement": moved}

    def health(self) -> dict[str, object]:
        """Step, particle count, largest overlap / radius, the first non-finite particle
        ``(id, quantity)`` or None, and the total energy (J)."""
        return dict(self._sim.health())

    def max_overlap_ratio(self) -> float:
        """Largest overlap divided by the smaller radius of the contact."""
        return self._sim.max_overlap_ratio()

    def relocate(self, id: int, position: Iterable[float], velocity: Iterable[float] = (0.0, 0.0, 0.0)) -> None:
        """Moves particle ``id`` to ``position`` (m) with ``velocity`` (m/s), no spin, no
        contact history."""
        # The engine checks that each is three numbers.
        p = cast("tuple[float, float, float]", tuple(map(float, position)))
        v = cast("tuple[float, float, float]", tuple(map(float, velocity)))
        self._sim.relocate(int(id), p, v)

    def __repr__(self) -> str:
        return f"Simulation({len(self)} particles, t = {self.time:.6g} s, dt = {self.dt:g} s)"
