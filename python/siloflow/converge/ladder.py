"""The ladder of the convergence study: the knobs, their default levels, and the variants (a knob
at one level, as overrides of the reference scene) built for a scene."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Optional

__all__ = ["DEFAULT_LADDER", "KNOBS", "LEVEL_MEANING", "Variant", "build_variants"]

#: The knobs, in the order they are run and reported.
KNOBS = ("dt", "stiffness", "size", "window")

#: Default levels of each knob (the reference level — the scene's own steps per contact, f = 1,
#: s = 1, k = 1 — is always included and need not be listed).
DEFAULT_LADDER: dict[str, tuple[float, ...]] = {
    "dt": (40, 20, 12),
    "stiffness": (4, 16, 64),
    "size": (0.85, 0.7),
    "window": (1, 2, 4, 8),
}

#: What a knob's level means, for the tables and the verdict.
LEVEL_MEANING = {
    "dt": "steps per contact t_c/dt",
    "stiffness": "k_n divided by f (dt times sqrt f)",
    "size": "container radius times s, particle count times s^2",
    "window": "sampling window T/k",
}


@dataclass
class Variant:
    """One setting of the study: a knob at one level, as overrides of the reference scene."""

    knob: str
    level: float
    name: str
    overrides: dict[str, Any] = field(default_factory=dict)
    cost_factor: float = 1.0  # modelled cost relative to the reference (particle-steps)
    skip: Optional[str] = None  # why the level is not run


def _level_name(knob: str, level: float) -> str:
    s = f"{level:g}"
    return f"{knob}_{s}"


def _fmt_level(level: float) -> str:
    return f"{level:g}"


def _normalise_ladder(ladder: Optional[Mapping[str, Iterable[float]]]) -> dict[str, list[float]]:
    out = {k: list(v) for k, v in DEFAULT_LADDER.items()}
    for k, v in (ladder or {}).items():
        if k not in KNOBS:
            raise ValueError(f"invalid ladder knob {k!r}: allowed {', '.join(KNOBS)}")
        levels = []
        for x in v:
            try:
                xf = float(x)
            except (TypeError, ValueError):
                raise ValueError(f"invalid {k} level {x!r}: allowed a number") from None
            if not (math.isfinite(xf) and xf > 0):
                raise ValueError(f"invalid {k} level {x!r}: allowed a finite number > 0")
            levels.append(xf)
        out[k] = levels
    return out


def build_variants(base: Any, knobs: Sequence[str], ladder: Mapping[str, Sequence[float]]) -> list[Variant]:
    """The non-reference variants of ``knobs`` (the window ones included, even k = 1) for the
    reference scene ``base`` (a :class:`siloflow.Silo`)."""
    scene = base.scene
    derived = base.check()
    dt = float(scene["run"]["dt"])
    tc = float(derived.t_c_pp) if derived.t_c_pp is not None else math.nan
    s_ref = tc / dt
    kn = float(scene["material"]["kn"])
    rc = float(scene["container"]["radius"])
    n = int(scene["particles"]["count"])
    rp = float(scene["particles"]["radius"])
    ro = float(scene["outlet"]["radius"])
    out: list[Variant] = []
    for knob in knobs:
        levels = sorted(set(ladder[knob]))
        if knob == "dt":
            for s in sorted(levels, reverse=True):
                v = Variant("dt", s, _level_name("dt", s), {"run.dt": tc / s}, cost_factor=s / s_ref)
                if s >= s_ref * (1 - 1e-9):
                    v.skip = f"skipped: {s:g} steps per contact is not coarser than the reference's {s_ref:.4g}"
                out.append(v)
        elif knob == "stiffness":
            for f in levels:
                if f == 1.0:
                    continue
                v = Variant("stiffness", f, _level_name("stiffness", f),
                            {"material.kn": kn / f, "run.dt": dt * math.sqrt(f)}, cost_factor=1.0 / math.sqrt(f))
                if f < 1.0:
                    v.skip = f"skipped: f = {f:g} < 1 stiffens the contact (not cheaper than the reference)"
                out.append(v)
        elif knob == "size":
            for s in sorted(levels, reverse=True):
                if s == 1.0:
                    continue
                rc_s = rc * s
                n_s = max(1, int(round(n * s * s)))
                v = Variant("size", s, _level_name("size", s),
                            {"container.radius": rc_s, "particles.count": n_s}, cost_factor=n_s / n)
                if s > 1.0:
                    v.skip = f"skipped: s = {s:g} > 1 enlarges the silo (not cheaper than the reference)"
                elif not rc_s > ro + 2.0 * rp:
                    v.skip = (f"skipped: container radius {rc_s:.4g} m is not larger than outlet + 2 r_p = "
                              f"{ro + 2 * rp:.4g} m")
                out.append(v)
        elif knob == "window":
            for k in sorted(set(levels) | {1.0}):
                v = Variant("window", k, _level_name("window", k), {})
                if k < 1.0:
                    v.skip = f"skipped: k = {k:g} < 1 would lengthen the window beyond the reference run"
                out.append(v)
        else:  # pragma: no cover - validated before
            raise ValueError(f"invalid knob {knob!r}")
    return out


def _finest_to_cheapest(knob: str, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The table rows of ``knob`` from its finest level to its cheapest (more steps per contact
    and a larger silo are finer; a higher softening f or window divisor k is cheaper)."""
    rev = knob in ("dt", "size")
    return sorted(rows, key=lambda r: r["level"], reverse=rev)
