"""The paper's study: a :class:`Silo` scene (the TOML files of ``siloflow run``), the
:class:`Settled` state its fill leaves and the :class:`Run` it produces (Parquet tables and
``run.json`` in an output directory; the class is :class:`siloflow.analysis.Run`)."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import pyarrow as pa
import pyarrow.parquet as pq

from siloflow import _core
from siloflow._records import DictAccess, from_json
from siloflow._typing import PathLike
from siloflow.analysis.run import Run
from siloflow.summary import FillSummary, read_fill_summary

__all__ = ["FillStage", "Run", "SceneCheck", "Settled", "Silo"]


class Settled:
    """A settled state written by ``siloflow fill`` or :meth:`Silo.fill`."""

    def __init__(self, out: PathLike) -> None:
        self.out = Path(out)
        path = self.out / "fill.json"
        if not path.is_file():
            raise ValueError(f"invalid settled-state directory {self.out}: no fill.json")
        #: ``fill.json``, typed.
        self.summary: FillSummary = read_fill_summary(path)

    @property
    def complete(self) -> bool:
        """True when the column settled (False for a fill stopped early)."""
        return self.summary.complete

    @property
    def report(self) -> dict[str, Any]:
        """The packing check as written, keyed by name (``summary.report`` has it typed): column
        top, bulk φ, coordination, largest overlap, plate pressure against Janssen's."""
        report: dict[str, Any] = self.summary.raw.get("report") or {}
        return report

    def particles(self) -> pa.Table:
        """The settled particles (``settled.parquet``), with the simulated time."""
        return pq.read_table(self.out / "settled.parquet")

    def __fspath__(self) -> str:
        return os.fspath(self.out)

    def __repr__(self) -> str:
        return f"Settled({str(self.out)!r}, status={self.summary.status.value!r})"


@dataclass(frozen=True)
class FillStage:
    """One stage of the fill: k_n (N/m) and Δt (s)."""

    kn: float
    dt: float


@dataclass(frozen=True)
class SceneCheck(DictAccess):
    """Quantities derived from a scene (``siloflow check``), SI units."""

    #: Particle mass, kg.
    mass: float
    #: Particle–particle and particle–wall damping γ_n, kg/s.
    gamma_n_pp: float
    gamma_n_pw: float
    #: Particle–particle and particle–wall contact time, s (None when overdamped).
    t_c_pp: Optional[float]
    t_c_pw: Optional[float]
    #: Fewest steps per contact, and the largest accepted Δt (s).
    steps_per_contact: float
    dt_max: float
    #: The time-step check's warning, if any.
    warning: Optional[str]
    #: Height of a settled column at φ = 0.6, m.
    column_height: float
    #: Simulated time (s) and particle-steps (millions) with every phase at its upper bound.
    simulated_time: float
    particle_steps: float
    #: The fill's stages, softest first, and the fewest steps per contact in each.
    fill_stages: list[FillStage]
    fill_steps_per_contact: list[float]
    #: Expected simulated time (s) and particle-steps (millions) of the fill.
    fill_expected_time: float
    fill_expected_particle_steps: float
    #: Expected simulated time of the discharge under the stop rules, s.
    discharge_expected_time: float
    #: Expected particle-steps of the whole run, millions.
    expected_particle_steps: float
    #: Beverloo estimate of W, kg/s.
    beverloo_w: float
    _raw: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)


class Silo:
    """A silo study scene, validated exactly like ``siloflow check``."""

    def __init__(self, core: _core.Silo) -> None:
        self._core = core

    @classmethod
    def from_toml(cls, path: PathLike) -> Silo:
        """Reads a scene file (e.g. ``scenes/paper_R09.toml``)."""
        return cls(_core.Silo.from_toml(os.fspath(path)))

    @classmethod
    def from_toml_str(cls, text: str) -> Silo:
        """Parses scene TOML text."""
        return cls(_core.Silo.from_toml_str(text))

    def to_toml(self) -> str:
        """The scene as TOML text."""
        return self._core.to_toml()

    def replace(self, overrides: Optional[dict[str, Any]] = None, **kw: Any) -> Silo:
        """A copy with values replaced by dotted key, e.g.
        ``silo.replace({"run.dt": 5e-6, "outlet.radius": 0.1})``; validated like a file."""
        d = dict(overrides or {})
        d.update(kw)
        return Silo(self._core.replace(d))

    @property
    def scene(self) -> dict[str, Any]:
        """The scene as a dictionary (the ``scene`` entry of ``run.json``)."""
        scene: dict[str, Any] = json.loads(self._core._scene_json())
        return scene

    def check(self) -> SceneCheck:
        """What ``siloflow check`` prints: masses, γ_n, t_c, steps per contact, stability, cost."""
        return from_json(SceneCheck, json.loads(self._core._derived_json()), "check")

    def run(
        self,
        until: Optional[float] = None,
        progress: bool = False,
        out: Optional[PathLike] = None,
        threads: Optional[int] = None,
        resume: bool = False,
        settled: Optional[PathLike] = None,
    ) -> Run:
        """Runs the study (same outputs as ``siloflow run``) into ``out`` (a new temporary
        directory when None). ``until`` stops at that simulated time with a checkpoint;
        ``resume=True`` continues the run checkpointed in ``out``. ``settled`` opens the outlet
        on the settled state that :meth:`fill` wrote into that directory (``siloflow run
        --from``) instead of filling. Ctrl-C stops with a checkpoint and raises
        KeyboardInterrupt."""
        if out is None:
            if resume:
                raise ValueError("invalid out = None: resume needs the run's directory")
            out = tempfile.mkdtemp(prefix="siloflow-run-")
        self._core._run(
            os.fspath(out),
            until=until,
            progress=progress,
            threads=threads,
            resume=resume,
            settled=None if settled is None else os.fspath(settled),
        )
        return Run(out)

    def fill(
        self,
        out: Optional[PathLike] = None,
        until: Optional[float] = None,
        progress: bool = False,
        threads: Optional[int] = None,
        resume: bool = False,
    ) -> Settled:
        """Fills and settles the scene with the outlet closed (``siloflow fill``) and writes the
        settled state into ``out`` (a new temporary directory when None), for any number of
        :meth:`run` calls with ``settled=out``; scenes that differ only in the outlet, Δt,
        discharge, sampling, output or seed share it."""
        if out is None:
            if resume:
                raise ValueError("invalid out = None: resume needs the fill's directory")
            out = tempfile.mkdtemp(prefix="siloflow-fill-")
        self._core._run(os.fspath(out), until=until, progress=progress, threads=threads, resume=resume, fill_only=True)
        return Settled(out)

    def __repr__(self) -> str:
        s = self.scene
        return f"Silo(N={s['particles']['count']}, R={s['outlet']['radius']} m, container={s['container']['radius']} m)"
