"""Error against run time: how coarse can a silo run be before its results move?

``siloflow converge SCENE --out DIR`` (and :func:`converge` here) runs one scene over a ladder of
cheaper settings, each knob varied alone from the reference (the scene as given, taken as the
finest setting):

* ``dt``: the time step as a fraction of the particle–particle contact duration, Δt = t_c/s for s
  steps per contact (the engine refuses s < 10);
* ``stiffness``: k_n/f with Δt·√f, which keeps the steps per contact (t_c ∝ 1/√k_n) and so costs
  √f times fewer steps;
* ``size``: container radius × s and particle count × s² (the same column height) with the outlet
  unchanged; a level where the container is not wider than outlet + 2 r_p is skipped;
* ``window``: the sampling window shortened to T/k. This is not rerun: a run is deterministic, so
  a run with ``discharge.duration = T/k`` is bit-identical to the reference up to its end, and its
  results are those of the reference's tables restricted to [t0, t0 + T/k). Its wall time is
  prorated from the reference: wall(T/k) = wall_fill+transient + wall_sampling/k, the two parts
  split by simulated time.

Every variant's W (with its blocking-analysis standard error, computed exactly as the engine does),
W from the profiles, v(0), φ(0), the shapes of v(r) and φ(r), the time-step numbers of run.json's
error budget and its wall time go to ``convergence.parquet``, with the error against the reference
split into a statistical and a systematic part (:func:`error_parts`). ``work_precision.png`` plots
the errors against wall time; ``verdict.txt``/``verdict.json`` give, for a tolerance, the cheapest
acceptable level of each knob, the combined setting, its predicted speed-up and the predicted cost
of the paper scene at that setting.

:func:`contact_study` measures the same question on a single head-on contact, where the exact
answer is known: the restitution coefficient and the contact duration against Δt, and their
orders of convergence.

The package's modules, one concern each (every public name is importable from here):

* :mod:`~siloflow.converge.ladder`: the knobs, their levels and the variants of a scene;
* :mod:`~siloflow.converge.window`: a run's results over a window, as the engine computes them;
* :mod:`~siloflow.converge.errors`: the error against the reference, statistical and systematic;
* :mod:`~siloflow.converge.verdict`: the cheapest acceptable setting and the predicted costs;
* :mod:`~siloflow.converge.plots`: the work–precision and contact-order figures;
* :mod:`~siloflow.converge.expansion`: the error expansion of a single contact;
* :mod:`~siloflow.converge.contact`: the single-contact study;
* :mod:`~siloflow.converge.paired`: paired runs (one fill per seed, reference and cheaper setting),
  their differences with ensemble SEs and 95 % bounds (``python -m siloflow.converge.paired``);
* :mod:`~siloflow.converge.driver`: :func:`converge`, which runs the study and writes its files;
* :mod:`~siloflow.converge.cli`: the ``siloflow converge`` command line.

The package itself can be called like :func:`converge`: ``siloflow.converge(scene, out, ...)``
is ``siloflow.converge.converge(scene, out, ...)``.
"""

from __future__ import annotations

import sys
import types
from typing import Any

from siloflow.converge.cli import main
from siloflow.converge.contact import CONTACT_STEPS, contact_study
from siloflow.converge.driver import ConvergenceStudy, converge, study
from siloflow.converge.errors import QUANTITIES, ErrorParts, error_parts
from siloflow.converge.expansion import ContactErrorBounds, contact_error_bounds, contact_error_terms, error_orders
from siloflow.converge.ladder import DEFAULT_LADDER, KNOBS, LEVEL_MEANING, Variant, build_variants
from siloflow.converge.plots import contact_order_plot, work_precision_plot
from siloflow.converge.verdict import DEFAULT_TOLERANCE, LevelChoice, choose_levels, table_text, verdict_text
from siloflow.converge.window import (
    BASE_BLOCKS,
    MIN_BLOCKS,
    Blocking,
    WindowResult,
    blocking_analysis,
    window_results,
)

__all__ = [
    "BASE_BLOCKS",
    "CONTACT_STEPS",
    "DEFAULT_LADDER",
    "DEFAULT_TOLERANCE",
    "KNOBS",
    "LEVEL_MEANING",
    "MIN_BLOCKS",
    "QUANTITIES",
    "Blocking",
    "ContactErrorBounds",
    "ConvergenceStudy",
    "ErrorParts",
    "LevelChoice",
    "Variant",
    "WindowResult",
    "blocking_analysis",
    "build_variants",
    "choose_levels",
    "contact_error_bounds",
    "contact_error_terms",
    "contact_order_plot",
    "contact_study",
    "converge",
    "error_orders",
    "error_parts",
    "main",
    "study",
    "table_text",
    "verdict_text",
    "window_results",
    "work_precision_plot",
]


class _CallableModule(types.ModuleType):
    """This package's module type: calling the module runs :func:`converge`, so that
    ``siloflow.converge(scene, out, ...)`` keeps working while ``siloflow.converge`` stays the
    module (``import siloflow.converge as cv`` and ``from siloflow.converge import X`` alike)."""

    def __call__(self, *args: Any, **kwargs: Any) -> ConvergenceStudy:
        return converge(*args, **kwargs)


# Documented in the data model ("Customizing module attribute access"): a module's class may be
# replaced by a subclass of ModuleType.
sys.modules[__name__].__class__ = _CallableModule
