"""Prints the README's tables of a sweep's committed results (Markdown), so that every number the
README quotes from them can be remade from the files:

    python3 scripts/readme_tables.py results/reduced_sweep_seeds
    python3 scripts/readme_tables.py results/converge_R06
    python3 scripts/readme_tables.py results/paper --paper

Reads ``runs.parquet``, ``report/fits.json``, ``report/ensemble.parquet`` and each run's
``runs/<R>_seed<k>/run.json``. Means over seeds are plain means, with the SE of the mean
s/√n from the spread across seeds. With ``--paper`` (the paper's study, one run per radius and
seed, ``scripts/paper_study.sh paper-report``), every run is a row with its own quoted SEs, the
measured and fitted values come from ``report/sweep.parquet``, and the CPU from ``machines.log``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import polars as pl


def pm(v: float, se: float, digits: int = 2) -> str:
    """``v ± se`` with the error to ``digits`` significant digits and v to the same decimal."""
    if not math.isfinite(v):
        return "n/a"
    if not (math.isfinite(se) and se > 0):
        return f"{v:.4g}"
    dec = max(0, digits - 1 - math.floor(math.log10(se)))
    return f"{v:.{dec}f} ± {se:.{dec}f}"


def mean_se(g: pl.DataFrame, column: str) -> tuple[float, float]:
    """The mean of a column over a group of runs and its SE from their spread, s/√n."""
    x = g[column].to_numpy().astype(float)
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(x.size))


def run_json(root: Path, scene: str, seed: int) -> dict:
    return json.loads((root / "runs" / f"{scene.removeprefix('reduced_')}_seed{seed}" / "run.json").read_text())


def transient_words(doc: dict) -> str:
    why = doc["phases"]["transient_ended_by"] or ""
    t = doc["sampling_window_s"][0] - doc["t_open_s"]
    if why.startswith("steady flow"):
        return f"test passed at {t:.1f} s"
    if why.startswith("upper bound"):
        return f"bound {t:.1f} s"
    return f"fixed {t:.1f} s"


def per_run(root: Path, runs: pl.DataFrame) -> list[str]:
    out = [
        "| R / r_p | seed | W (kg/s) | v(0) measured (m/s) | v(0)/√(2gR) | pooled mean / √(2gR) | transient | sampled (s) "
        "| steadiness flags |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs.sort(["R", "seed"]).iter_rows(named=True):
        doc = run_json(root, r["scene"], r["seed"])
        w0, w1 = doc["sampling_window_s"]
        ratio = r["v0_over_sqrt_2gR"]
        mark = " (outside 10 %)" if abs(ratio - 1) > 0.10 else ""
        flags = r["flags"] or "none"
        out.append(
            f"| {r['R_over_d'] * 2:.0f} | {r['seed']} | {pm(r['W'], r['W_se'])} | {pm(r['v0'], r['v0_se'])} | "
            f"{ratio:.3f}{mark} | {r['v0_pooled'] / r['sqrt_2gR']:.3f} | {transient_words(doc)} | {w1 - w0:.1f} | {flags} |"
        )
    return out


def per_radius(runs: pl.DataFrame) -> list[str]:
    out = [
        "| R / r_p | W, mean of seeds (kg/s) | W from profiles (kg/s) | v(0) measured (m/s) | √(2gR) (m/s) | v(0)/√(2gR) "
        "| φ(0), innermost bin | runs flagged |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for _, g in runs.sort("R").group_by(["R"], maintain_order=True):
        w, wp, v, phi = (mean_se(g, c) for c in ("W", "W_prof", "v0", "phi0"))
        s2 = float(g["sqrt_2gR"][0])
        flagged = flagged_runs(g)
        out.append(
            f"| {float(g['R_over_d'][0]) * 2:.0f} | {pm(*w)} | {pm(*wp)} | {pm(*v)} | {s2:.3f} | {pm(v[0] / s2, v[1] / s2)} | "
            f"{pm(*phi)} | {flagged} |"
        )
    return out


FIT_ROWS = [
    ("velocity_collapse", "nu", "ν_v", "2"),
    ("packing_collapse", "nu", "ν_φ", "4"),
    ("v0_vs_sqrt_2gR", "c", "c in v(0) = c √(2gR) (joint-fit amplitudes)", "1 (within 10 %)"),
    ("phi0_of_R", "phi_inf", "φ∞", ""),
    ("phi0_of_R", "alpha", "α", ""),
    ("phi0_of_R", "beta", "β (m)", ""),
    ("w_eq3", "C", "Eq. 3 C (with the φ(0)(R) fit)", ""),
    ("w_eq3_measured_phi0", "C", "Eq. 3 C (with the measured φ(0))", ""),
    ("beverloo", "C", "Beverloo C (φ_b = 0.64)", ""),
    ("beverloo", "k", "Beverloo k", ""),
    ("v0_power_law", "m", "exponent m of v(0) = A (R/R_ref)^m", "1/2"),
    ("w_over_phi0_power_law", "m", "exponent m of W/φ(0) = A (R/R_ref)^m", "5/2"),
]


def _fit_value(doc: dict | None, key: str, par: str) -> str:
    """A fit's parameter ± quoted error in another report (``""`` where it has none)."""
    if doc is None:
        return ""
    if key not in (doc.get("fits") or {}):
        return "n/a (its report predates this fit)"
    f = doc["fits"][key]
    if f is None:
        return "skipped"
    return pm(f["params"][par], f["errors"][par])


def fits(doc: dict, beside: dict | None = None, beside_name: str = "") -> list[str]:
    """The fits of a report; with ``beside``, another report's values (the reduced sweep's for the
    paper's study) in a last column."""
    extra = f" {beside_name} |" if beside is not None else ""
    out = [
        "| fit | value ± quoted error | unscaled error | χ²/dof (dof) | error scale √(χ²/dof) | p | paper |" + extra,
        "|---|---|---|---|---|---|---|" + ("---|" if beside is not None else ""),
    ]
    for key, par, label, paper in FIT_ROWS:
        if key not in doc["fits"]:  # a report from before this fit existed
            continue
        f = doc["fits"].get(key)
        other = f" {_fit_value(beside, key, par)} |" if beside is not None else ""
        if f is None:
            out.append(f"| {label} | skipped | | | | | {paper} |" + other)
            continue
        v, e, eu = f["params"][par], f["errors"][par], f["errors_unscaled"][par]
        p = f["p_value"]
        ptxt = "n/a" if p is None else (f"{p:.1e}" if p < 0.01 else f"{p:.2f}")
        if f.get("model_rejected"):
            ptxt += " (model rejected)"
        chi = "n/a" if f["chi2_dof"] is None else f"{f['chi2_dof']:.2f} ({f['dof']})"
        out.append(f"| {label} | {pm(v, e)} | {eu:.2g} | {chi} | {f['error_scale']:.2f} | {ptxt} | {paper} |" + other)
    c = doc["fits"].get("eq3_constant_from_profiles")
    if c is not None:
        oc = None if beside is None else (beside.get("fits") or {}).get("eq3_constant_from_profiles")
        other = "" if beside is None else (f" {pm(oc['value'], oc['error'])} |" if oc else " |")
        out.append(
            f"| C predicted by the profiles, π√2 c/(1 + 1/ν_v + 1/ν_φ) | {pm(c['value'], c['error'])} | | | | "
            f"| {doc['paper']['eq3_constant']:.3f} (the paper's shapes, c = 1) |" + other
        )
    return out


def verdicts(doc: dict) -> list[str]:
    """The paper's claims against ours (the report's verdicts; empty for a report that predates
    them)."""
    if "verdicts" not in doc:
        return []
    out = ["| claim | paper | ours | holds | by how much | test |", "|---|---|---|---|---|---|"]
    for v in doc["verdicts"]:
        word = "not decided" if v["holds"] is None else ("yes" if v["holds"] else "**no**")
        note = f" ({v['note']})" if v["note"] else ""
        out.append(f"| {v['claim']} | {v['paper']} | {v['ours']} | {word} | {v['deviation']}{note} | {v['test']} |")
    return out


SE_LABELS = {
    "W": "W",
    "v0": "v(0)",
    "phi0": "φ(0), the scene's prism",
    "phi0_paper": "φ(0), paper's prism",
    "phi0_centred": "φ(0), ours (centred)",
    "v(r)": "v(r), every bin",
    "phi(r)": "φ(r), every bin",
    "phi_paper(r)": "φ(r), paper's prism, every bin",
    "phi_centred(r)": "φ(r), ours, every bin",
}


def se_calibration(doc: dict) -> list[str]:
    """The report's test of the quoted SEs against the scatter across seeds (fits.json
    ``se_calibration``; empty for a report without seed ensembles)."""
    rows = doc.get("se_calibration") or []
    if not rows:
        return []
    out = [
        "| quantity | SE scale √(χ²/dof) | 95 % interval | χ²/dof (dof) | p | values (scenes) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        p = r["p_value"]
        out.append(
            f"| {SE_LABELS.get(r['quantity'], r['quantity'])} | {r['se_scale']:.2f} | {r['se_scale_lo']:.2f} to {r['se_scale_hi']:.2f} | "
            f"{r['chi2_dof']:.2f} ({r['dof']}) | {p:.2g} | {r['values']} ({r['groups']}) |"
        )
    return out


def flagged_runs(g: pl.DataFrame) -> str:
    """The runs of a group that carry steadiness flags, as "seeds 3, 4 of 4" (or "none of 4")."""
    seeds = [str(r["seed"]) for r in g.sort("seed").iter_rows(named=True) if r["flagged"]]
    return f"{'seed' if len(seeds) == 1 else 'seeds'} {', '.join(seeds)} of {g.height}" if seeds else f"none of {g.height}"


def ensemble(root: Path, runs: pl.DataFrame) -> list[str]:
    e = pl.read_parquet(root / "report" / "ensemble.parquet").sort("R")
    out = [
        "| R / r_p | W, mean of seeds (kg/s) | one run's SE from the spread (kg/s) | mean blocking SE (kg/s) | ratio | runs with flags |",
        "|---|---|---|---|---|---|",
    ]
    for r in e.iter_rows(named=True):
        g = runs.filter(pl.col("scene") == r["scene"])
        out.append(
            f"| {r['R'] * 64:.0f} | {pm(r['W_mean'], r['W_mean_se'])} | {r['W_seed_sd']:.3g} | {r['W_blocking_se']:.3g} | "
            f"{r['seed_sd_over_blocking_se']:.2f} | {flagged_runs(g)} |"
        )
    return out


TERMS = ("position", "weighting", "correlation", "residual")


def decomposition(runs: pl.DataFrame) -> list[str]:
    out = [
        "| R / r_p | W counted (kg/s) | W_paper, the paper's prism z ∈ [0, 2r_p] | W_centred | position | weighting | correlation "
        "| residual | sum of terms | W_paper − W counted | runs with flags |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, g in runs.sort("R").group_by(["R"], maintain_order=True):
        wc, wp, wcen = (mean_se(g, c) for c in ("dec_w_counted", "dec_w_paper", "dec_w_centred"))
        terms = [mean_se(g, f"dec_{t}") for t in TERMS]
        total = float(np.mean(sum(g[f"dec_{t}"].to_numpy() for t in TERMS)))
        diff = float(np.mean(g["dec_w_paper"].to_numpy() - g["dec_w_counted"].to_numpy()))
        rel = f" (+{(wp[0] / wc[0] - 1) * 100:.0f} %)"
        out.append(
            f"| {float(g['R_over_d'][0]) * 2:.0f} | {pm(*wc)} | {pm(*wp)}{rel} | {pm(*wcen)} | "
            + " | ".join(f"{v:+.2f} ± {se:.2f}" for v, se in terms)
            + f" | {total:+.2f} | {diff:+.2f} | {flagged_runs(g)} |"
        )
    return out


def converge(root: Path) -> list[str]:
    """The README's table of a convergence study (``results/converge_R06``): one row per variant
    from ``convergence.parquet``, with the steadiness flags of its run (``runs/<variant>/run.json``;
    the window variants are the reference's tables cut short)."""
    c = pl.read_parquet(root / "convergence.parquet")
    out = [
        "| knob | level | wall (s) | W (kg/s) | error of W | statistical | systematic | largest overlap / r_p | steadiness flags |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in c.iter_rows(named=True):
        if not r["status"].startswith("finished"):
            out.append(f"| {r['knob']} | {r['level']:g} | {r['status'].split(':')[0]} | | | | | | |")
            continue
        run = root / "runs" / r["name"] / "run.json"
        flags = ", ".join(json.loads(run.read_text())["steadiness"]["flags"]) or "none" if run.is_file() else "(the reference's)"
        wall = f"{r['wall_time_s']:.0f}" + (" (prorated)" if r["wall_prorated"] else "")
        ovl = "" if r["wall_prorated"] and r["knob"] == "window" else f"{r['max_overlap_ratio']:.3f}"
        pct = lambda x: f"{100 * x:.1f} %"  # noqa: E731
        out.append(
            f"| {r['knob']} | {r['level']:g} | {wall} | {pm(r['w'], r['w_se'])} | {pct(r['w_err'])} | {pct(r['w_err_stat'])} | "
            f"{pct(r['w_err_sys'])} | {ovl} | {flags} |"
        )
    return out


def _run_key(path: str) -> tuple[str, int]:
    """(scene, seed) of a sweep run directory ``.../scene=<stem>/seed=<seed>``."""
    p = Path(path)
    return p.parent.name.removeprefix("scene="), int(p.name.removeprefix("seed="))


def paper_runs(root: Path) -> pl.DataFrame:
    """The report's per-run table (``report/sweep.parquet``: measured and fitted v(0), φ(0) with
    both prisms, the decomposition) with each run's scene and seed, sorted by R and seed."""
    sw = pl.read_parquet(root / "report" / "sweep.parquet")
    keys = [_run_key(p) for p in sw["path"].to_list()]
    return sw.with_columns(
        pl.Series("scene", [k[0] for k in keys]), pl.Series("seed", [k[1] for k in keys], dtype=pl.Int64)
    ).sort(["R", "seed"])


def cpus(root: Path, command: str = "paper") -> str:
    """The distinct CPUs that ``machines.log`` records for the commands starting with ``command``
    (every session that simulated a part of these runs), in the order first seen."""
    log = root / "machines.log"
    seen: list[str] = []
    if log.is_file():
        for line in log.read_text().splitlines():
            parts = line.split("\t")
            if len(parts) == 3 and parts[1].startswith(command):
                cpu = parts[2].replace('cpu="', "").replace('"', "")
                cpu = cpu.split(", ")[0] + ", " + ", ".join(x for x in cpu.split(", ")[1:] if not x.endswith("MHz"))
                if cpu not in seen:
                    seen.append(cpu)
    return "; ".join(seen) or "not recorded"


def paper_per_run(root: Path, runs: pl.DataFrame) -> list[str]:
    """The issue's table per radius: one row per run (W and its SE as the run quotes it, v(0)/√(2gR)
    measured at the centre and fitted by the joint collapse, φ(0) in the innermost bin with the
    paper's prism and with ours, the transient and how it ended, the sampled time, the flags, the
    discharge's wall time and particle-steps per second, and the CPU)."""
    cpu = cpus(root)
    out = [
        "| R / r_p | seed | W (kg/s) | v(0)/√(2gR) measured | v(0)/√(2gR) fitted | φ(0), paper's prism | φ(0), ours "
        "| transient | sampled (s) | flags | wall (h) | particle-steps/s | threads | CPU |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs.iter_rows(named=True):
        doc = run_json_at(root, r["scene"], r["seed"])
        w0, w1 = doc["sampling_window_s"]
        s2 = r["sqrt_2gR"]
        walls = doc["phases"]["wall_time_s"]
        wall = (walls.get("transient") or 0.0) + (walls.get("sampling") or 0.0)
        out.append(
            f"| {r['R_over_d'] * 2:.0f} | {r['seed']} | {pm(r['W'], r['W_se'])} | {pm(r['v0'] / s2, r['v0_se'] / s2)} | "
            f"{pm(r['v0_fit'] / s2, r['v0_fit_se'] / s2)} | {pm(r['phi0_paper'], r['phi0_paper_se'])} | "
            f"{pm(r['phi0_centred'], r['phi0_centred_se'])} | {transient_words(doc)} | {w1 - w0:.1f} | {r['flags'] or 'none'} | "
            f"{wall / 3600:.1f} | {doc['phases']['discharge_particle_steps_per_s']:.3g} | {doc['threads']} | {cpu} |"
        )
    return out


def paper_decomposition(runs: pl.DataFrame) -> list[str]:
    """The flux decomposition per run with the run's own SEs (W_paper − W counted = position +
    weighting + correlation + residual, exactly; the correlation is the term the paper neglects)."""
    out = [
        "| R / r_p | seed | W counted (kg/s) | W_paper (kg/s) | W_centred (kg/s) | position | weighting | correlation | residual "
        "| W_paper − W counted | flags |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs.iter_rows(named=True):
        terms = " | ".join(f"{r[f'dec_{t}']:+.2f} ± {r[f'dec_{t}_se']:.2f}" for t in TERMS)
        out.append(
            f"| {r['R_over_d'] * 2:.0f} | {r['seed']} | {pm(r['dec_w_counted'], r['dec_w_counted_se'])} | "
            f"{pm(r['dec_w_paper'], r['dec_w_paper_se'])} | {pm(r['dec_w_centred'], r['dec_w_centred_se'])} | {terms} | "
            f"{r['dec_w_paper'] - r['dec_w_counted']:+.2f} | {r['flags'] or 'none'} |"
        )
    return out


def flagged_note(runs: pl.DataFrame) -> list[str]:
    """The line under the fits and the verdicts: which of the runs they use carry steadiness
    flags (docs/physics.md §9), so that no table uses a flagged run without saying so."""
    flagged = [f"{r['scene']} seed {r['seed']} ({r['flags']})" for r in runs.iter_rows(named=True) if r["flagged"]]
    if not flagged:
        return ["", f"None of the {runs.height} runs these use carries a steadiness flag."]
    return ["", f"Runs these use that carry steadiness flags ({len(flagged)} of {runs.height}): " + "; ".join(flagged) + "."]


SEED_QUANTITIES = (("W", "W (kg/s)"), ("v0", "v(0) (m/s)"), ("phi0_paper", "φ(0), paper's prism"), ("phi0_centred", "φ(0), ours"))


def seed_agreement(runs: pl.DataFrame) -> list[str]:
    """For every scene (one radius) with two or more seeds: whether the runs agree within their quoted SEs,
    χ² = Σ (x_i − x̄)²/SE_i² about the weighted mean x̄, with n − 1 degrees of freedom (for two
    runs, χ² = z², z = (x_2 − x_1)/√(SE_1² + SE_2²)). χ²/dof well above 1 says the quoted SEs
    are too small for the run-to-run scatter."""
    out = [
        "| scene | R / r_p | quantity | seeds | values | difference (last − first) | z | χ²/dof (dof) | seeds with flags |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for _, g in runs.group_by(["scene"], maintain_order=True):
        if g.height < 2:
            continue
        g = g.sort("seed")
        for col, label in SEED_QUANTITIES:
            x, se = g[col].to_numpy().astype(float), g[f"{col}_se"].to_numpy().astype(float)
            w = 1.0 / se**2
            mean = float((w * x).sum() / w.sum())
            chi2 = float((w * (x - mean) ** 2).sum())
            d, sd = x[-1] - x[0], math.hypot(se[-1], se[0])
            vals = ", ".join(pm(a, b) for a, b in zip(x, se))
            out.append(
                f"| {g['scene'][0]} | {float(g['R_over_d'][0]) * 2:.0f} | {label} | {', '.join(str(s) for s in g['seed'])} | {vals} | "
                f"{pm(d, sd)} | {d / sd:+.2f} | {chi2 / (g.height - 1):.2f} ({g.height - 1}) | {flagged_runs(g)} |"
            )
    return out if len(out) > 2 else []


#: The paper's outlet radii, R / r_p from 7 to 13.
PAPER_RADII = (7.0, 13.0)


SATURATION_CLAIM = "phi(0) saturates with R"


def saturation(runs: pl.DataFrame, doc: dict | None = None) -> list[str]:
    """How well φ(0)(R) = φ∞ (1 − α e^(−R/β)) is constrained with the paper's radii alone and with
    every radius (item 4's R = 5 and 15 r_p), with the φ(0)-saturation verdict of each. The
    paper's radii: the report's analysis (``siloflow.analysis.analyze``, the joint collapse
    included) redone on those runs alone. Every radius: the report's own fit and verdict, read
    from ``doc`` (its ``fits.json``, made from the same runs) where given, else redone likewise.
    Empty when every run is at one of the paper's radii. ``runs`` needs ``R_over_d``, ``R``,
    ``path`` (the run directories) and ``scene``."""
    r = runs["R_over_d"] * 2
    inside = runs.filter((r >= PAPER_RADII[0] - 1e-9) & (r <= PAPER_RADII[1] + 1e-9))
    if inside.height == runs.height or inside.height == 0:
        return []
    out = [
        "| radii | runs | φ∞ | α | β / r_p | χ²/dof (dof) | φ∞ known to | R_max / β | saturation verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    lo, hi = float(r.min()), float(r.max())
    sets = ((f"R = {PAPER_RADII[0]:.0f}–{PAPER_RADII[1]:.0f} r_p (the paper's)", inside), (f"R = {lo:.0f}–{hi:.0f} r_p (all)", runs))
    for label, sub in sets:
        if sub is runs and doc is not None and "verdicts" in doc:
            v = next(x for x in doc["verdicts"] if x["claim"] == SATURATION_CLAIM)
            fit, d = doc["fits"].get("phi0_of_R"), doc["constants"]["d"]
        else:
            fit, v, d = _saturation_fit(sub)
        out.append(_saturation_row(label, sub.height, fit, v["holds"], v["deviation"], d / 2, float(sub["R"].max())))
    return out


def _saturation_fit(sub: pl.DataFrame) -> tuple[dict | None, dict, float]:
    """The report's φ(0)(R) fit (``FitResult.to_dict`` form, None where not fitted), saturation
    verdict (``Verdict.to_dict`` form) and grain diameter (m) for the runs ``sub``."""
    from siloflow import analysis as an

    a = an.analyze([an.Run(p) for p in sub["path"].to_list()], groups=sub["scene"].to_list())
    v = next(x for x in an.verdicts(a) if x.claim == SATURATION_CLAIM)
    return (None if a.phi0_fit is None else a.phi0_fit.to_dict()), v.to_dict(), a.d


def _saturation_row(label: str, n: int, fit: dict | None, holds: bool | None, deviation: str, r_p: float, r_max: float) -> str:
    """One row of :func:`saturation`; ``r_p`` the grain radius and ``r_max`` the largest outlet
    radius (m)."""
    word = "not decided" if holds is None else ("holds" if holds else "fails")
    if fit is None:
        return f"| {label} | {n} | not fitted | | | | | | {word}: {deviation} |"
    p, e, dof = fit["params"], {k: math.nan if x is None else x for k, x in fit["errors"].items()}, int(fit["dof"])
    chi = f"{fit['chi2_dof']:.2f} ({dof})" if dof > 0 else "n/a (0 dof)"
    rel = e["phi_inf"] / p["phi_inf"] if p["phi_inf"] > 0 else math.inf
    return (
        f"| {label} | {n} | {pm(p['phi_inf'], e['phi_inf'])} | {pm(p['alpha'], e['alpha'])} | "
        f"{pm(p['beta'] / r_p, e['beta'] / r_p)} | {chi} | {rel:.0%} | {r_max / p['beta']:.2g} | {word} |"
    )


def run_json_at(root: Path, scene: str, seed: int) -> dict:
    """A sweep run's run.json, ``runs/scene=<stem>/seed=<seed>/run.json``."""
    return json.loads((root / "runs" / f"scene={scene}" / f"seed={seed}" / "run.json").read_text())


#: The reduced sweep, whose fits the paper's study puts beside its own.
REDUCED = Path(__file__).resolve().parents[1] / "results" / "reduced_sweep_seeds"


def paper(root: Path) -> list[tuple[str, list[str]]]:
    runs = paper_runs(root)
    doc = json.loads((root / "report" / "fits.json").read_text())
    reduced_fits = REDUCED / "report" / "fits.json"
    beside = json.loads(reduced_fits.read_text()) if reduced_fits.is_file() else None
    return [
        ("Per radius (each run with its own quoted SEs)", paper_per_run(root, runs)),
        ("Flux decomposition (kg/s, each run's own SEs)", paper_decomposition(runs)),
        ("Seeds at the same radius", seed_agreement(runs)),
        ("The φ(0) saturation with and without the radii outside the paper's", saturation(runs, doc)),
        ("Quoted SEs against the scatter across seeds", se_calibration(doc)),
        ("Fits (the last column: the reduced sweep, results/reduced_sweep_seeds)", fits(doc, beside, "reduced sweep") + flagged_note(runs)),
        ("The paper's claims", verdicts(doc) + flagged_note(runs)),
    ]


def seeds_tables(root: Path) -> list[tuple[str, list[str]]]:
    """The tables of a sweep with several seeds per radius (means over seeds)."""
    runs = pl.read_parquet(root / "runs.parquet").filter(pl.col("status") == "finished")
    doc = json.loads((root / "report" / "fits.json").read_text())
    return [
        ("Per run", per_run(root, runs)),
        ("Per radius (means over seeds, SE of the mean from their spread)", per_radius(runs)),
        ("Fits", fits(doc)),
        ("W's SE against the spread across seeds", ensemble(root, runs)),
        ("Quoted SEs against the scatter across seeds", se_calibration(doc)),
        ("Flux decomposition (means over seeds ± SE of the mean)", decomposition(runs)),
        ("The paper's claims", verdicts(doc)),
    ]


def main(root_arg: str, mode: str = "") -> None:
    root = Path(root_arg)
    if mode not in ("", "--paper"):
        sys.exit(f"error: unknown option {mode!r}: allowed --paper")
    if (root / "convergence.parquet").is_file():
        print("\n".join(converge(root)))
        return
    for title, lines in paper(root) if mode == "--paper" else seeds_tables(root):
        if lines:
            print(f"### {title}\n")
            print("\n".join(lines))
            print()


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/reduced_sweep_seeds", *sys.argv[2:3])
