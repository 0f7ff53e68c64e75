"""siloflow: silo discharge DEM study — a Rust engine driven from Python.

The engine lives in the compiled module :mod:`siloflow._core`; this package adds the Pythonic
layer:

* :class:`Material`, :class:`SceneConfig` and :class:`Simulation` for generic scenes (planes,
  cylinders, plates with a hole, explicit particles), e.g. single-contact experiments;
* :class:`Silo`, :class:`Settled` and :class:`Run` for the paper's study from the same TOML
  scenes as the ``siloflow run`` command (:class:`Run` is also the run directory that
  :mod:`siloflow.analysis` reads); their ``run.json`` and ``fill.json`` are typed
  (:mod:`siloflow.summary`: :class:`RunSummary`, :class:`FillSummary`, :class:`RunStatus`);
* :mod:`siloflow.analysis` (profiles, collapses and fits with polars) and :mod:`siloflow.plots`
  (the paper's figures), and ``siloflow report`` on top of them;
* :mod:`siloflow.converge`: error against run time over a ladder of cheaper settings
  (``siloflow converge``; the package is callable, ``siloflow.converge(scene, out, ...)``), and
  :func:`contact_study`, the error order of a single contact;
* :func:`sweep`: scenes × seeds on a Dask cluster into Hive-partitioned Parquet
  (``siloflow sweep``).

Every table leaves the engine as Arrow (``pyarrow.Table``); units are SI and stored as each
field's ``unit`` metadata.
"""

from __future__ import annotations

import warnings
from typing import Any

# siloflow.converge is the convergence study's package; it can be called like its function,
# ``siloflow.converge(scene, out, ...)``. contact_study is its single-contact study.
from siloflow import converge, summary
from siloflow._core import Material, SceneConfig, __version__, contact_time, schemas
from siloflow.converge import contact_study
from siloflow.silo import Run, Settled, Silo
from siloflow.simulation import Simulation
from siloflow.summary import FillSummary, RunStatus, RunSummary

# Sweeps on Dask (``siloflow sweep``): ``siloflow.sweep(scenes, out, seeds=..., workers=...)``.
from siloflow.sweep import sweep  # noqa: E402

__all__ = [
    "FillSummary",
    "Material",
    "Run",
    "RunStatus",
    "RunSummary",
    "SceneConfig",
    "Settled",
    "Silo",
    "Simulation",
    "__version__",
    "contact_study",
    "contact_time",
    "converge",
    "schemas",
    "summary",
    "sweep",
]


def __getattr__(name: str) -> Any:
    # Former names, kept as deprecated aliases: ``Scene`` is the engine's configuration, which
    # the engine and the Rust crates call ``SceneConfig`` (the silo study's scene is ``Silo``).
    if name == "Scene":
        warnings.warn("siloflow.Scene is deprecated: use siloflow.SceneConfig", DeprecationWarning, stacklevel=2)
        return SceneConfig
    raise AttributeError(f"module 'siloflow' has no attribute {name!r}")
