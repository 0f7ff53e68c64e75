"""A run directory (``siloflow run --out DIR`` or :meth:`siloflow.Silo.run`) as one typed object:
``run.json`` with the scene's constants and the measured results, and the Parquet tables.

:class:`Run` is the type :meth:`siloflow.Silo.run` returns and the one the analysis reads:
``siloflow.Run`` and ``siloflow.analysis.Run`` are this class. ``Run(path)`` is the one way to open
a run directory (``Run.open``, ``read_run`` and ``load_run`` are deprecated aliases of it); its
``summary`` is the typed ``run.json`` (:class:`siloflow.summary.RunSummary`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq

from siloflow._typing import PathLike
from siloflow.analysis.profiles import packing_profile, split_profiles, velocity_profile
from siloflow.analysis.results import Estimate
from siloflow.summary import RunSummary, read_run_summary

__all__ = ["Run", "RunResults", "load_run", "load_runs", "read_run"]


def _key(d: Mapping[str, Any], dotted: str, where: str) -> Any:
    cur: Any = d
    for part in dotted.split("."):
        if not isinstance(cur, Mapping) or part not in cur:
            raise ValueError(f"{where}: run.json has no key {dotted!r}")
        cur = cur[part]
    return cur


@dataclass(frozen=True)
class RunResults:
    """The measured results of a run (``run.json["results"]``), each with its standard error (NaN
    where run.json has none): W from the counted crossings and from the profiles (kg/s), v(0)
    (m/s, negative downwards as the engine writes it) and φ(0)."""

    w: Estimate
    w_from_profiles: Estimate
    v0: Estimate
    phi0: Estimate


class Run:
    """A run directory: ``run.json`` (read when the run is opened) and the Parquet tables
    ``crossings``, ``packing``, ``flow``, ``profiles`` (read when asked for).

    ``crossings()``, ``packing()``, ``flow()`` and ``profiles()`` return the tables as written, as
    ``pyarrow.Table`` with their unit metadata; :meth:`frame` returns one as a polars DataFrame,
    read once and kept, for the analysis. The scene's constants (``R``, ``r_p``, ``rho``, ``g``
    ...) and the sampling window come from ``run.json``.
    """

    TABLES = ("crossings", "packing", "flow", "profiles")

    def __init__(self, out: PathLike, *, require_complete: bool = False) -> None:
        self.out = Path(out)
        if not self.out.is_dir():
            raise ValueError(f"{self.out}: not a run directory (does not exist or is not a directory)")
        path = self.out / "run.json"
        if not path.is_file():
            raise ValueError(f"invalid run directory {self.out}: no run.json (not a finished or checkpointed run)")
        #: ``run.json``, typed.
        self.summary: RunSummary = read_run_summary(path)
        self._frames: dict[str, pl.DataFrame] = {}
        # Fail early on the scene's keys every analysis needs.
        self.R, self.r_p, self.rho, self.g  # noqa: B018
        if require_complete and not self.complete:
            raise ValueError(
                f"{self.out}: run is not complete (run.json has no \"complete\": true; status = {self.summary.status_sentence!r})"
            )

    @classmethod
    def open(cls, out: PathLike) -> Run:
        """Deprecated: ``Run(out)``."""
        warnings.warn("Run.open(path) is deprecated: use Run(path)", DeprecationWarning, stacklevel=2)
        return cls(out)

    @property
    def path(self) -> Path:
        """The run directory (the same as ``out``)."""
        return self.out

    # run.json ---------------------------------------------------------------------------------

    @property
    def complete(self) -> bool:
        """True when the run reached its end (``run.json`` says ``"complete": true``)."""
        return self.summary.complete

    @property
    def results(self) -> dict[str, Any]:
        """The measured results with their standard errors as written (``run.json["results"]``),
        keyed by name; ``summary.results`` has them typed, :attr:`measured` as estimates."""
        results: dict[str, Any] = self.summary.raw.get("results", {})
        return results

    @property
    def measured(self) -> RunResults:
        """W, W from the profiles, v(0) and φ(0), each with its standard error."""
        r = self.result
        return RunResults(
            w=Estimate(r("w_kg_s"), r("w_se_kg_s")),
            w_from_profiles=Estimate(r("w_from_profiles_kg_s"), r("w_from_profiles_se_kg_s")),
            v0=Estimate(r("v0_m_s"), r("v0_se_m_s")),
            phi0=Estimate(r("phi0"), r("phi0_se")),
        )

    def get(self, dotted: str) -> Any:
        """``run.json`` value at a dotted key path, e.g. ``"scene.outlet.radius"``."""
        return _key(self.summary.raw, dotted, str(self.out))

    def result(self, key: str) -> float:
        """``run.json["results"][key]`` as a float (NaN when absent or null)."""
        v = self.results.get(key)
        return math.nan if v is None else float(v)

    @property
    def R(self) -> float:
        """Outlet radius R (m)."""
        return float(self.get("scene.outlet.radius"))

    @property
    def r_p(self) -> float:
        """Particle radius r_p (m)."""
        return float(self.get("scene.particles.radius"))

    @property
    def d(self) -> float:
        """Particle diameter d = 2 r_p (m)."""
        return 2.0 * self.r_p

    @property
    def rho(self) -> float:
        """Particle material density ρ (kg/m³)."""
        return float(self.get("scene.material.density"))

    @property
    def g(self) -> float:
        """Magnitude of gravity |g| (m/s²)."""
        return float(np.linalg.norm(np.asarray(self.get("scene.gravity"), dtype=float)))

    @property
    def particle_mass(self) -> float:
        """m = ρ (4/3) π r_p³ (kg)."""
        return self.rho * 4.0 / 3.0 * math.pi * self.r_p**3

    @property
    def window(self) -> tuple[float, float]:
        """Steady sampling window [t0, t1] (s)."""
        t0, t1 = self.summary.sampling_window_s
        if t0 is None or t1 is None:
            raise ValueError(f"{self.out}: run.json sampling_window_s must be [t0, t1], got {[t0, t1]!r}")
        return t0, t1

    @property
    def radial_bins(self) -> int:
        """Number of radial bins: ``scene.sampling.radial_bins``, else round(2R/r_p)."""
        try:
            return int(self.get("scene.sampling.radial_bins"))
        except ValueError:
            return max(1, int(round(2.0 * self.R / self.r_p)))

    # Tables -----------------------------------------------------------------------------------

    def has(self, name: str) -> bool:
        """True when the directory holds table ``name`` (``name.parquet``)."""
        return (self.out / f"{name}.parquet").is_file()

    def _table(self, name: str) -> pa.Table:
        path = self.out / f"{name}.parquet"
        if not path.is_file():
            raise ValueError(f"invalid run directory {self.out}: no {name}.parquet")
        return pq.read_table(path)

    def frame(self, name: str) -> pl.DataFrame:
        """Table ``name`` (one of :attr:`TABLES`) as a polars DataFrame, read once and kept;
        ValueError when the directory does not hold it."""
        if name not in self.TABLES:
            raise ValueError(f"invalid table {name!r}: allowed one of {', '.join(self.TABLES)}")
        if name not in self._frames:
            path = self.out / f"{name}.parquet"
            if not path.is_file():
                raise ValueError(f"{self.out}: {name}.parquet is missing")
            self._frames[name] = pl.read_parquet(path)
        return self._frames[name]

    def crossings(self) -> pa.Table:
        """Every crossing of the outlet plane: time (s), id, x, y, r (m), vx, vy, vz (m/s), direction
        (+1 down, −1 up; counts are net, down minus up)."""
        return self._table("crossings")

    def packing(self) -> pa.Table:
        """φ per radial bin and packing snapshot."""
        return self._table("packing")

    def flow(self) -> pa.Table:
        """Flow rate per interval: t_start, t_end (s), count, w (kg/s)."""
        return self._table("flow")

    def profiles(self) -> pa.Table:
        """v(r) and φ(r) averaged over the sampling window, with standard errors."""
        return self._table("profiles")

    def particle_snapshots(self) -> list[Path]:
        """Paths of the particle snapshots (``particles_NNNNN.parquet``), in order."""
        return sorted(self.out.glob("particles_*.parquet"))

    # Profiles ---------------------------------------------------------------------------------

    def velocity_profile(self, bins: int | Sequence[float] | None = None) -> pl.DataFrame:
        """v(r) from this run's crossings in its sampling window (see
        :func:`siloflow.analysis.velocity_profile`). With the run's own bins (``bins`` None),
        ``v_se`` is the engine's batch-means SE over time from ``profiles.parquet``: crossings
        come in correlated bursts, so s/√n (what other bins keep) understates the error."""
        prof = velocity_profile(
            self.frame("crossings"),
            self.R,
            bins=self.radial_bins if bins is None else bins,
            window=self.window,
        )
        return prof if bins is not None else self._engine_se(prof, "v_se")

    def packing_profile(self) -> pl.DataFrame:
        """φ(r) averaged over this run's snapshots in its window (see
        :func:`siloflow.analysis.packing_profile`), with the engine's batch-means ``phi_se``
        from ``profiles.parquet`` (consecutive snapshots are correlated)."""
        return self._engine_se(packing_profile(self.frame("packing"), window=self.window), "phi_se")

    def _engine_se(self, prof: pl.DataFrame, column: str) -> pl.DataFrame:
        """``prof`` with ``column`` (``v_se`` or ``phi_se``) replaced by ``profiles.parquet``'s
        batch-means SE of the same bins and window, when the run has that table and its bins are
        ``prof``'s (else ``prof`` as it is)."""
        if not self.has("profiles"):
            return prof
        v, phi = split_profiles(self.frame("profiles"))
        eng = v if column == "v_se" else phi
        same_bins = eng.height == prof.height and all(
            np.allclose(eng[c].to_numpy(), prof[c].to_numpy(), rtol=1e-12, atol=0.0) for c in ("r_lo", "r_hi")
        )
        if not same_bins:
            return prof
        return prof.with_columns(eng[column].alias(column))

    def phi0_prisms(self) -> dict[str, Estimate]:
        """φ in the innermost radial bin with each prism of ``profiles.parquet`` (docs/physics.md
        §8): ``"paper"`` (the paper's prism above the plate, z ∈ [0, 2 r_p]) and ``"centred"``
        (ours, centred on the plane), each with its batch-means SE; NaN where the run has no
        profiles table or the table predates the two prisms."""
        nan = Estimate(math.nan, math.nan)
        out = {"paper": nan, "centred": nan}
        if not self.has("profiles"):
            return out
        prof = self.frame("profiles").sort("bin")
        for k in out:
            m, e = f"phi_{k}_mean", f"phi_{k}_se"
            if m in prof.columns and e in prof.columns and prof.height:
                out[k] = Estimate(float(prof[m][0]), float(prof[e][0]))
        return out

    def __repr__(self) -> str:
        return f"Run({str(self.out)!r}, status={self.summary.status.value!r}, W={self.summary.results.w_kg_s} kg/s)"


def read_run(path: PathLike) -> Run:
    """Deprecated: ``Run(path)``."""
    warnings.warn("read_run(path) is deprecated: use Run(path)", DeprecationWarning, stacklevel=2)
    return Run(path)


def load_run(path: PathLike, *, require_complete: bool = False) -> Run:
    """Deprecated: ``Run(path, require_complete=...)``."""
    warnings.warn("load_run(path) is deprecated: use Run(path)", DeprecationWarning, stacklevel=2)
    return Run(path, require_complete=require_complete)


def load_runs(paths: Iterable[PathLike], *, require_complete: bool = False) -> list[Run]:
    """``Run(path)`` of each path, sorted by outlet radius R."""
    runs = [Run(p, require_complete=require_complete) for p in paths]
    return sorted(runs, key=lambda r: r.R)
