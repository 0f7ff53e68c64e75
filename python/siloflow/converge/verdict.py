"""The verdict of the convergence study: for a tolerance, the cheapest acceptable level of each
knob, the combined setting with its predicted speed-up, the predicted cost of the paper scene at
that setting, and the study's table and verdict as text."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Optional

import polars as pl

from siloflow.cmdline import one_line
from siloflow.converge.errors import QUANTITIES
from siloflow.converge.ladder import KNOBS, LEVEL_MEANING, _finest_to_cheapest
from siloflow.silo import Silo

__all__ = ["DEFAULT_TOLERANCE", "LevelChoice", "choose_levels", "table_text", "verdict_text"]

#: The default tolerance on the systematic relative error of W.
DEFAULT_TOLERANCE = 0.02


@dataclass(frozen=True)
class LevelChoice:
    """The verdict on one knob (:func:`choose_levels`): the chosen ``level`` and its variant's
    ``name`` (``"reference"`` when no cheaper level is accepted), its relative error (total,
    statistical, systematic, and the upper bound ``err_upper`` = systematic + 2 statistical),
    whether the statistics resolve the tolerance, the measured wall-time speed-up and the
    modelled cost factor against the reference, and why the next cheaper level was rejected
    (None when no level was)."""

    level: float
    name: str
    is_reference: bool
    err: float
    err_stat: float
    err_sys: float
    err_upper: float
    resolved: bool
    speedup: float
    cost_factor: float
    stopped_by: Optional[str]

    def to_dict(self) -> dict[str, Any]:
        """The fields by name, as verdict.json holds them."""
        return asdict(self)


def _ok(row: dict[str, Any]) -> bool:
    return bool(row["status"] == "finished")


def choose_levels(table: pl.DataFrame, tolerance: float, quantity: str = "w") -> dict[str, LevelChoice]:
    """For each knob of ``table`` (convergence.parquet), the cheapest level whose systematic
    ``quantity`` error is within ``tolerance``.

    The rule: walking from the reference (the finest level) towards cheaper levels, a level is
    accepted while its run finished (not clogged, failed or skipped) and its systematic error
    (:func:`error_parts`) is ≤ ``tolerance``; the first level that fails stops the walk, so a
    level that passes only by chance beyond a failing one is not taken. The chosen level is
    *resolved* when twice its statistical error is ≤ ``tolerance``; otherwise the noise is too
    large to tell a systematic error of size ``tolerance`` from zero and the verdict says so."""
    out: dict[str, LevelChoice] = {}
    rows = table.to_dicts()
    ref = next(r for r in rows if r["knob"] == "reference")
    for knob in [k for k in KNOBS if any(r["knob"] == k for r in rows)]:
        ladder = [r for r in _finest_to_cheapest(knob, [r for r in rows if r["knob"] == knob]) if not r["status"].startswith("skipped")]
        chosen = None
        stop = None
        for r in ladder:
            if knob == "window" and r["level"] == 1.0:
                continue
            sys_ = r[f"{quantity}_err_sys"]
            if not _ok(r):
                stop = f"{r['name']}: {r['status']}"
                break
            if not (math.isfinite(sys_) and sys_ <= tolerance):
                stat_r = r[f"{quantity}_err_stat"]
                stop = (f"{r['name']}: systematic error {sys_:.3g} > {tolerance:g}" if math.isfinite(sys_)
                        else f"{r['name']}: systematic error unknown (no standard error)")
                if math.isfinite(stat_r) and 2.0 * stat_r > tolerance:
                    stop += f", itself uncertain (2 sigma = {2.0 * stat_r:.3g} > tolerance)"
                break
            chosen = r
        if chosen is None:
            level = {"dt": ref["steps_per_contact"], "stiffness": 1.0, "size": 1.0, "window": 1.0}[knob]
            out[knob] = LevelChoice(
                level=level, name="reference", is_reference=True, err=0.0, err_stat=0.0,
                err_sys=0.0, err_upper=0.0, resolved=True, speedup=1.0, cost_factor=1.0,
                stopped_by=stop,
            )
            continue
        stat = chosen[f"{quantity}_err_stat"]
        out[knob] = LevelChoice(
            level=chosen["level"],
            name=chosen["name"],
            is_reference=False,
            err=chosen[f"{quantity}_err"],
            err_stat=stat,
            err_sys=chosen[f"{quantity}_err_sys"],
            err_upper=chosen[f"{quantity}_err_sys"] + 2.0 * stat,
            resolved=bool(2.0 * stat <= tolerance),
            speedup=chosen["speedup"],
            cost_factor=chosen["cost_factor"],
            stopped_by=stop,
        )
    return out


def _paper_cost(paper: Optional[Path], choice: Mapping[str, Mapping[str, Any]], pps: float, threads: float) -> dict[str, Any]:
    if paper is None:
        return {"available": False, "note": "no paper scene found (pass --paper SCENE)"}
    try:
        p = Silo.from_toml(paper)
        d = p.check()
    except Exception as e:  # a paper scene that does not parse is reported, not fatal
        return {"available": False, "scene": str(paper), "note": f"cannot read the paper scene: {one_line(e)}"}
    sc = p.scene
    steps = d.particle_steps * 1e6  # check() reports millions
    s_own = d.steps_per_contact
    sim = d.simulated_time  # fill.max_time + transient + duration (fill bounded above)
    dur = float(sc["discharge"]["duration"])
    f_dt = 1.0
    if "dt" in choice and not choice["dt"]["is_reference"]:
        f_dt = float(choice["dt"]["level"]) / s_own
    f_k = 1.0
    if "stiffness" in choice:
        f_k = 1.0 / math.sqrt(float(choice["stiffness"]["level"]))
    f_size = 1.0
    if "size" in choice:
        s = float(choice["size"]["level"])
        f_size = max(1, round(int(sc["particles"]["count"]) * s * s)) / int(sc["particles"]["count"])
    f_win = 1.0
    if "window" in choice:
        k = float(choice["window"]["level"])
        f_win = (sim - dur + dur / k) / sim
    factor = f_dt * f_k * f_size * f_win
    own_s = steps / pps
    return {
        "available": True,
        "scene": str(paper),
        "particle_steps_own": steps,
        "steps_per_contact_own": s_own,
        "simulated_time_s_bound": sim,
        "factors": {"dt": f_dt, "stiffness": f_k, "size": f_size, "window": f_win},
        "factor": factor,
        "particle_steps_per_s": pps,
        "threads": threads,
        "cost_own_s": own_s,
        "cost_own_h": own_s / 3600.0,
        "cost_dt_only_s": own_s * f_dt * f_k,
        "cost_dt_only_h": own_s * f_dt * f_k / 3600.0,
        "cost_s": own_s * factor,
        "cost_h": own_s * factor / 3600.0,
        "note": ("particle steps from `siloflow check` (fill counted at fill.max_time, an upper bound) "
                 "rescaled by the chosen setting, divided by the particle-steps/s of the reference run "
                 "(per-particle cost assumed independent of the particle count); the stiffness, size and "
                 "window factors are relative to the paper scene's own k_n, container and window, accepted "
                 "on the study scene"),
    }


def _verdict(table: pl.DataFrame, tolerance: float, paper: Optional[Path], contact_orders: Optional[list[dict[str, Any]]],
             study_wall: float) -> dict[str, Any]:
    rows = table.to_dicts()
    ref = next(r for r in rows if r["knob"] == "reference")
    # verdict.json holds each knob's LevelChoice as its fields by name.
    per_q = {q: {k: c.to_dict() for k, c in choose_levels(table, tolerance, q).items()} for q in QUANTITIES}
    choice = per_q["w"]
    speed = 1.0
    model = 1.0
    for c in choice.values():
        if math.isfinite(c["speedup"]):
            speed *= c["speedup"]
        model *= c["cost_factor"]
    sys_sum = sum(c["err_sys"] for c in choice.values())
    unresolved = [k for k, c in choice.items() if not c["resolved"]]
    ref_stat = ref["w_se"] / abs(ref["w"]) if math.isfinite(ref["w_se"]) and ref["w"] else math.nan
    # The other quantities at the W-chosen combined setting (their own errors per knob).
    at_choice = {}
    by_name = {r["name"]: r for r in rows}
    for q in ("v0", "phi0"):
        at_choice[q] = {
            k: {"err_sys": (by_name[c["name"]][f"{q}_err_sys"] if c["name"] in by_name and not c["is_reference"] else 0.0),
                "err_stat": (by_name[c["name"]][f"{q}_err_stat"] if c["name"] in by_name and not c["is_reference"] else 0.0)}
            for k, c in choice.items()
        }
    return {
        "tolerance": tolerance,
        "rule": ("per knob, the cheapest level reached from the reference through levels that all finished and "
                 "have a systematic error (|q - q_ref| beyond its statistical part) <= tolerance; 'resolved' "
                 "when 2 sigma <= tolerance, else the statistics cannot resolve the tolerance; the combined "
                 "setting takes every knob's level at once and assumes their errors add"),
        "reference": {
            "w": ref["w"], "w_se": ref["w_se"], "w_relative_se": ref_stat, "v0": ref["v0"], "v0_se": ref["v0_se"],
            "phi0": ref["phi0"], "phi0_se": ref["phi0_se"], "wall_time_s": ref["wall_time_s"],
            "particle_steps_per_s": ref["particle_steps_per_s"], "threads": ref["threads"],
            "steps_per_contact": ref["steps_per_contact"],
            "statistics_resolve_tolerance": bool(math.isfinite(ref_stat) and 2.0 * math.sqrt(2.0) * ref_stat <= tolerance),
        },
        "choice": choice,
        "choice_v0": per_q["v0"],
        "choice_phi0": per_q["phi0"],
        "v0_phi0_at_choice": at_choice,
        "combined": {
            "setting": {k: c["level"] for k, c in choice.items()},
            "speedup_measured": speed,
            "speedup_model": 1.0 / model if model > 0 else math.nan,
            "w_err_sys_sum": sys_sum,
            "within_tolerance_if_additive": bool(sys_sum <= tolerance),
            "unresolved_knobs": unresolved,
        },
        "paper": _paper_cost(paper, choice, ref["particle_steps_per_s"], ref["threads"]),
        "contact_orders": contact_orders,
        "study_wall_time_s": study_wall,
    }


def _fmt(x: Any, spec: str = ".4g") -> str:
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return str(x)
    return "-" if not math.isfinite(xf) else format(xf, spec)


def _pct(x: Any) -> str:
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return str(x)
    return "-" if not math.isfinite(xf) else f"{100 * xf:.2f}%"


def table_text(table: pl.DataFrame) -> str:
    """The study's table as aligned text."""
    head = ["knob", "level", "wall s", "W kg/s", "W se", "err W", "stat W", "sys W", "err v0", "sys v0",
            "err phi0", "sys phi0", "dt/tc", "ovl max", "status"]
    lines = [head]
    for r in table.to_dicts():
        wall = _fmt(r["wall_time_s"], ".3g") + (" (prorated)" if r["wall_prorated"] else "")
        lines.append([
            r["knob"], "" if r["knob"] == "reference" else _fmt(r["level"], "g"), wall, _fmt(r["w"], ".4g"),
            _fmt(r["w_se"], ".2g"), _pct(r["w_err"]), _pct(r["w_err_stat"]), _pct(r["w_err_sys"]), _pct(r["v0_err"]),
            _pct(r["v0_err_sys"]), _pct(r["phi0_err"]), _pct(r["phi0_err_sys"]), _fmt(r["dt_over_tc"], ".3g"),
            _fmt(r["max_overlap_ratio"], ".3g"), r["status"][:60],
        ])
    widths = [max(len(str(row[i])) for row in lines) for i in range(len(head))]
    return "\n".join("  ".join(str(c).ljust(w) for c, w in zip(row, widths)).rstrip() for row in lines)


def verdict_text(verdict: Mapping[str, Any], table: pl.DataFrame) -> str:
    """The verdict (verdict.json's content) and the study's table as the text of verdict.txt."""
    tol = verdict["tolerance"]
    ref = verdict["reference"]
    out = []
    out.append(f"Convergence study: error against run time (tolerance {100 * tol:g}% on W)")
    out.append("")
    out.append(table_text(table))
    out.append("")
    out.append(f"Reference: W = {_fmt(ref['w'])} ± {_fmt(ref['w_se'], '.2g')} kg/s (relative SE {_pct(ref['w_relative_se'])}), "
               f"v(0) = {_fmt(ref['v0'])} ± {_fmt(ref['v0_se'], '.2g')} m/s, phi(0) = {_fmt(ref['phi0'])} ± {_fmt(ref['phi0_se'], '.2g')}, "
               f"{_fmt(ref['steps_per_contact'], '.3g')} steps per contact, wall {_fmt(ref['wall_time_s'], '.3g')} s "
               f"on {_fmt(ref['threads'], 'g')} thread(s) ({_fmt(ref['particle_steps_per_s'], '.3g')} particle-steps/s).")
    if not ref["statistics_resolve_tolerance"]:
        out.append(f"  Note: two independent runs differ by 2 sigma = {_pct(2 * math.sqrt(2) * ref['w_relative_se'])} from noise alone, "
                   f"more than the tolerance: the statistics cannot resolve {100 * tol:g}% systematic errors; lengthen the window.")
    out.append("")
    out.append(f"Rule: {verdict['rule']}.")
    out.append("")
    out.append("Cheapest acceptable level per knob (W):")
    for k, c in verdict["choice"].items():
        lvl = "reference" if c["is_reference"] else f"{_fmt(c['level'], 'g')}"
        s = (f"  {k:10s} {lvl:>10s}  ({LEVEL_MEANING[k]})  systematic {_pct(c['err_sys'])}, statistical {_pct(c['err_stat'])}, "
             f"speed-up x{_fmt(c['speedup'], '.3g')}")
        if not c["resolved"]:
            s += "  [not resolved: 2 sigma > tolerance]"
        if c.get("stopped_by"):
            s += f"; next level rejected ({c['stopped_by']})"
        out.append(s)
    for q, label in (("choice_v0", "v(0)"), ("choice_phi0", "phi(0)")):
        parts = []
        for k, c in verdict[q].items():
            lvl = "reference" if c["is_reference"] else _fmt(c["level"], "g")
            parts.append(f"{k} {lvl}" + ("" if c["resolved"] else " (unresolved)"))
        out.append(f"  same rule on {label}: " + ", ".join(parts))
    cmb = verdict["combined"]
    out.append("")
    setting = ", ".join(f"{k} = " + ("reference" if verdict["choice"][k]["is_reference"] else _fmt(v, "g"))
                        for k, v in cmb["setting"].items())
    out.append(f"Combined cheapest setting: {setting}")
    out.append(f"  predicted speed-up x{_fmt(cmb['speedup_measured'], '.3g')} (product of the measured per-knob wall-time ratios; "
               f"x{_fmt(cmb['speedup_model'], '.3g')} from the particle-step count)")
    out.append(f"  predicted systematic W error if the knobs' errors add: {_pct(cmb['w_err_sys_sum'])}"
               + ("" if cmb["within_tolerance_if_additive"] else " (exceeds the tolerance: take a finer level of one knob)"))
    if cmb["unresolved_knobs"]:
        out.append(f"  unresolved knobs (statistical error too large for the tolerance): {', '.join(cmb['unresolved_knobs'])}")
    p = verdict["paper"]
    out.append("")
    if p.get("available"):
        f = p["factors"]
        out.append(f"Paper scene {p['scene']}: {p['particle_steps_own']:.4g} particle-steps at its own "
                   f"{p['steps_per_contact_own']:.3g} steps per contact (fill bounded by fill.max_time)")
        out.append(f"  at {_fmt(p['particle_steps_per_s'], '.3g')} particle-steps/s ({_fmt(p['threads'], 'g')} thread(s)): "
                   f"own setting {p['cost_own_s']:.4g} s = {p['cost_own_h']:.3g} h; "
                   f"dt and stiffness of the chosen setting {p['cost_dt_only_s']:.4g} s = {p['cost_dt_only_h']:.3g} h; "
                   f"full chosen setting {p['cost_s']:.4g} s = {p['cost_h']:.3g} h "
                   f"(factors dt {f['dt']:.3g}, stiffness {f['stiffness']:.3g}, size {f['size']:.3g}, window {f['window']:.3g})")
    else:
        out.append(f"Paper scene: {p.get('note')}")
    if verdict.get("contact_orders"):
        out.append("")
        out.append("Single head-on contact (paper spheres), error order p (|error| ~ dt^p, worst case over the contact's phase):")
        for o in verdict["contact_orders"]:
            model = o.get("order_model")
            expected = (f"; error expansion: {model:.3f} ± {o['order_model_tol']:.3f}"
                        if model is not None and math.isfinite(model) else "")
            out.append(f"  e = {o['restitution']:g}, {o['quantity']:4s}: p = {o['order']:.3f} ± {o['order_se']:.3f} "
                       f"(finest half: {o['order_fine']:.3f} ± {o['order_fine_se']:.3f}, {o['levels']} levels{expected})")
    out.append("")
    out.append(f"Study wall time {verdict['study_wall_time_s']:.1f} s.")
    return "\n".join(out)
