#!/usr/bin/env python3
"""siloflow against LAMMPS on the same settled state (run through compare.sh, which installs
LAMMPS into target/lammps-env and builds siloflow; see README.md beside this file).

Steps:
1. fill: `siloflow fill` of benches/lammps/scene.toml (N spheres, --count changes N), cached
   under target/lammps-bench/fill-<hash>/ (the hash covers the scene text and N);
2. for each case (closed: plate without hole; open: plate with the scene's hole, spheres that
   would touch the hole's rim removed), write the state for both codes: positions.csv for the
   siloflow bench (benches/lammps_state.rs) and data.lmp + in.lmp for LAMMPS;
3. run both, interleaved (LAMMPS, then siloflow in each of --precisions, then LAMMPS again,
   ...), at each core count, for --reps repetitions; time the timed loop only (LAMMPS: the
   "Loop time" of the second `run`; siloflow: `sim.step(steps)` after the warm-up);
4. print Markdown tables: particle-steps/s of every run, medians, the ratios siloflow/LAMMPS of
   each side-by-side pair and their median; and a check that both codes end in the same state
   (contact counts, overlaps, energies and the positions' difference, from both final states).
"""

import argparse
import hashlib
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent

# ---------------------------------------------------------------------------------------------
# The scene (only what the comparison needs is read from the TOML file).


def read_scene(path):
    try:
        import tomllib  # Python >= 3.11
    except ImportError:  # pragma: no cover
        import tomli as tomllib
    with open(path, "rb") as f:
        return tomllib.load(f)


def damping_ratio(e):
    """zeta(e) = -ln e / sqrt(pi^2 + ln^2 e), exactly as dem-core's material::damping_ratio."""
    if e <= 0.0:
        return 1.0
    if e >= 1.0:
        return 0.0
    l = -math.log(e)
    return l / math.sqrt(math.pi * math.pi + l * l)


def physics(scene):
    """The contact parameters of both codes, from the scene's material.

    siloflow (crates/dem-core/src/material.rs): gamma_n = 2 sqrt(m_eff k_n) zeta(e) in kg/s, with
    m_eff = m/2 for two equal spheres and m_eff = m for a wall; gamma_t = (gamma_t/gamma_n) gamma_n.
    LAMMPS gran/hooke/history and fix wall/gran hooke/history: the damping force is
    -m_eff gamma_n^L v_n, so gamma_n^L = gamma_n / m_eff = 2 zeta sqrt(k_n / m_eff) in 1/s: one value
    for particle pairs and another (1/sqrt 2 of it) for walls, both exact for equal spheres.
    """
    mat = scene["material"]
    r = scene["particles"]["radius"]
    rho = mat["density"]
    kn = mat["kn"]
    kt = kn * mat.get("kt_over_kn", 2.0 / 7.0)
    gt_ratio = mat.get("gamma_t_over_gamma_n", 1.0 / 3.0)
    mu = mat["friction"]
    zeta = damping_ratio(mat["restitution"])
    m = rho * 4.0 / 3.0 * math.pi * r**3
    out = {"radius": r, "density": rho, "mass": m, "kn": kn, "kt": kt, "mu": mu, "zeta": zeta}
    for name, meff in (("pair", m / 2.0), ("wall", m)):
        gn = 2.0 * math.sqrt(meff * kn) * zeta  # kg/s, siloflow's gamma_n
        out[name] = {
            "m_eff": meff,
            "gamma_n_kg_s": gn,
            "gamma_t_kg_s": gt_ratio * gn,
            "gamma_n_lammps": gn / meff,  # 1/s
            "gamma_t_lammps": gt_ratio * gn / meff,
        }
    out["container"] = scene["container"]["radius"]
    out["hole"] = scene["outlet"]["radius"]
    out["gravity"] = scene.get("gravity", [0.0, 0.0, -10.0])
    out["dt"] = scene["run"]["dt"]
    out["skin"] = scene["run"].get("skin_fraction", 0.2) * 2.0 * r
    return out


def check_paper_material(scene):
    """The siloflow bench uses Material::paper(); refuse a scene with another material."""
    mat = scene["material"]
    paper = {
        "density": 7520.0,
        "kn": 1e8,
        "kt_over_kn": 2.0 / 7.0,
        "restitution": 0.9,
        "friction": 0.5,
        "gamma_t_over_gamma_n": 1.0 / 3.0,
    }
    for k, v in paper.items():
        got = mat.get(k, v)
        if abs(got - v) > 1e-12 * abs(v):
            sys.exit(f"scene material.{k} = {got}: the siloflow bench uses Material::paper() ({k} = {v})")
    if mat.get("clip_attraction", False):
        sys.exit("scene material.clip_attraction = true: LAMMPS gran/hooke/history does not clip")
    g = scene.get("gravity", [0.0, 0.0, -10.0])
    if list(g) != [0.0, 0.0, -10.0]:
        sys.exit(f"scene gravity = {g}: the siloflow bench uses (0, 0, -10)")


# ---------------------------------------------------------------------------------------------
# The settled state.


def fill(args, scene_text, count, work):
    """settled.parquet of the scene with `count` spheres (cached)."""
    text = re.sub(r"(?m)^count\s*=\s*\d+", f"count = {count}", scene_text, count=1)
    key = hashlib.sha256(text.encode()).hexdigest()[:12]
    d = work / f"fill-{count}-{key}"
    settled = d / "settled.parquet"
    if settled.exists():
        print(f"settled state: {settled} (cached)", flush=True)
        return settled
    d.mkdir(parents=True, exist_ok=True)
    (d / "scene.toml").write_text(text)
    exe = ROOT / "target" / "release" / "siloflow"
    cmd = [str(exe), "fill", str(d / "scene.toml"), "--out", str(d / "out"), "--threads", str(args.fill_threads), "--quiet"]
    print(f"filling {count} spheres (once; cached in {d}): {' '.join(cmd)}", flush=True)
    t0 = time.time()
    subprocess.run(cmd, check=True)
    shutil.copy(d / "out" / "settled.parquet", settled)
    print(f"  filled in {time.time() - t0:.0f} s", flush=True)
    return settled


def read_settled(path, velocities):
    """Rows (id, x, y, z, radius, v) sorted by id; v = (vx, vy, vz, wx, wy, wz) or None (at rest)."""
    import pyarrow.parquet as pq

    cols = ["id", "x", "y", "z", "radius"] + (["vx", "vy", "vz", "wx", "wy", "wz"] if velocities else [])
    t = pq.read_table(path, columns=cols).to_pydict()
    vel = zip(*(t[c] for c in cols[5:])) if velocities else [None] * len(t["id"])
    return sorted(zip(t["id"], t["x"], t["y"], t["z"], t["radius"], vel), key=lambda r: r[0])


def rim_distance(x, y, z, hole):
    """Distance from a centre to the hole's rim circle (z = 0, rho = hole)."""
    rho = math.hypot(x, y)
    return math.hypot(rho - hole, z)


def case_state(rows, case, ph, margin):
    """The spheres of a case: all for `closed`; for `open`, without those inside the hole's
    radius whose surface is within `margin` of the rim circle (siloflow's plate has a rim
    contact there, LAMMPS' region wall has none)."""
    if case == "closed":
        return rows, 0
    hole = ph["hole"]
    keep = []
    for row in rows:
        _, x, y, z, r, _ = row
        if math.hypot(x, y) < hole and rim_distance(x, y, z, hole) < r + margin:
            continue
        keep.append(row)
    return keep, len(rows) - len(keep)


def write_positions_csv(path, rows):
    with_v = rows and rows[0][5] is not None
    with open(path, "w") as f:
        f.write("id,x,y,z,radius" + (",vx,vy,vz,wx,wy,wz" if with_v else "") + "\n")
        for k, (_, x, y, z, r, v) in enumerate(rows):
            extra = "".join(f",{c!r}" for c in v) if with_v else ""
            f.write(f"{k + 1},{x!r},{y!r},{z!r},{r!r}{extra}\n")


def write_lammps_data(path, rows, ph, box):
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = box
    with open(path, "w") as f:
        f.write(f"siloflow settled state, {len(rows)} spheres (benches/lammps/compare.py)\n\n")
        f.write(f"{len(rows)} atoms\n1 atom types\n\n")
        f.write(f"{xlo!r} {xhi!r} xlo xhi\n{ylo!r} {yhi!r} ylo yhi\n{zlo!r} {zhi!r} zlo zhi\n\n")
        f.write("Atoms # sphere\n\n")
        for k, (_, x, y, z, r, _) in enumerate(rows):
            # atom-ID atom-type diameter density x y z
            f.write(f"{k + 1} 1 {2.0 * r!r} {ph['density']!r} {x!r} {y!r} {z!r}\n")
        if rows and rows[0][5] is not None:
            f.write("\nVelocities\n\n")
            for k, row in enumerate(rows):
                # atom-ID vx vy vz wx wy wz
                f.write(f"{k + 1} " + " ".join(repr(c) for c in row[5]) + "\n")


def lammps_input(case, ph, warmup, steps):
    pp, pw = ph["pair"], ph["wall"]
    kn, kt, mu = ph["kn"], ph["kt"], ph["mu"]
    g = ph["gravity"]
    gmag = math.sqrt(sum(c * c for c in g))
    pair = f"{kn!r} {kt!r} {pp['gamma_n_lammps']!r} {pp['gamma_t_lammps']!r} {mu!r} 1"
    # The walls use the `granular` form of the same law (hooke spring, mass_velocity dashpot
    # gamma_n^L m_eff, linear_history tangential spring with gamma_t = (gamma_t/gamma_n) gamma_n and
    # the Coulomb cap), not the classic `hooke/history` keyword: in this LAMMPS (22 Jul 2025) the
    # classic wall model scales k_t by the contact radius sqrt(delta R) (fixed upstream later,
    # lammps/lammps pull request 5007), which leaves the walls almost without a tangential spring.
    wall = (
        f"granular hooke {kn!r} {pw['gamma_n_lammps']!r} damping mass_velocity "
        f"tangential linear_history {kt!r} {pw['gamma_t_lammps'] / pw['gamma_n_lammps']!r} {mu!r}"
    )
    if case == "closed":
        bottom = f"fix bottom all wall/gran {wall} zplane 0.0 NULL"
    else:
        # The plate with a hole as a region wall: the particles live in the union of the
        # half-space above the plate and the hole's cylinder below it; a contact point on one
        # part's surface that lies inside the other is dropped, so the plate's upper face acts
        # for rho >= R only and there is no rim (edge) contact (those spheres are removed).
        bottom = "\n".join(
            [
                "region above block INF INF INF INF 0.0 INF units box",
                f"region hole cylinder z 0.0 0.0 {ph['hole']!r} INF 0.0 units box",
                "region floor union 2 above hole",
                f"fix bottom all wall/gran/region {wall} region floor",
            ]
        )
    return f"""# siloflow's settled state in LAMMPS (benches/lammps/compare.py writes this file)
# pair gamma_n = {pp['gamma_n_kg_s']:.6f} kg/s / m_eff {pp['m_eff']:.6e} kg; wall gamma_n = {pw['gamma_n_kg_s']:.6f} kg/s / m_eff {pw['m_eff']:.6e} kg
units           si
atom_style      sphere
dimension       3
boundary        f f f
comm_modify     vel yes
read_data       data.lmp

pair_style      gran/hooke/history {pair}
pair_coeff      * *

neighbor        {ph['skin']!r} bin
neigh_modify    delay 0 every 1 check yes
timestep        {ph['dt']!r}

fix             integrate all nve/sphere
fix             gravity all gravity {gmag!r} vector {g[0] / gmag!r} {g[1] / gmag!r} {g[2] / gmag!r}
fix             cylinder all wall/gran {wall} zcylinder {ph['container']!r}
{bottom}

compute         ket all ke
compute         ker all erotate/sphere
thermo_style    custom step atoms c_ket c_ker
thermo_modify   norm no
thermo          0

run             {warmup}
run             {steps}
write_dump      all custom final.dump id x y z vx vy vz omegax omegay omegaz modify sort id format float %.17g
"""


# ---------------------------------------------------------------------------------------------
# Running both codes.


def lammps_paths(env):
    py = env / "bin" / "python"
    out = subprocess.run(
        [str(py), "-c", "import lammps, os; print(os.path.dirname(lammps.__file__))"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    return Path(out) / "lmp", env / "lib", env / "bin" / "mpiexec"


def run_lammps(args, case_dir, cores, lmp, libdir, mpiexec, log_name):
    env = dict(os.environ)
    env["LD_LIBRARY_PATH"] = f"{libdir}:{env['LD_LIBRARY_PATH']}" if env.get("LD_LIBRARY_PATH") else str(libdir)
    base = [str(lmp), "-in", "in.lmp", "-log", log_name, "-screen", "none", "-nocite"]
    if cores == 1:
        env["OMP_NUM_THREADS"] = "1"
        cmd = base
    elif args.lammps_parallel == "mpi":
        env["OMP_NUM_THREADS"] = "1"
        cmd = [str(mpiexec), "-n", str(cores)] + base
    else:
        env["OMP_NUM_THREADS"] = str(cores)
        cmd = base + ["-sf", "omp", "-pk", "omp", str(cores)]
    subprocess.run(cmd, check=True, cwd=case_dir, env=env, stdout=subprocess.DEVNULL)
    return parse_loop_time((case_dir / log_name).read_text(), str(case_dir / log_name))


def parse_loop_time(text, where="the log"):
    """The timed run of a LAMMPS log: its last "Loop time of X on P procs for N steps with A
    atoms" line (the warm-up's is the one before); rate = A N / X."""
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
    if len(loops) < 2:
        raise RuntimeError(f"no second 'Loop time' line in {where}")
    wall, procs, steps, atoms = loops[-1]
    wall, steps, atoms = float(wall), int(steps), int(atoms)
    return {"wall_s": wall, "rate": atoms * steps / wall, "procs": int(procs), "atoms": atoms, "steps": steps}


def siloflow_dump_name(precision):
    return "siloflow_final.csv" if precision == "f64" else f"siloflow_{precision}_final.csv"


def run_siloflow(args, case_dir, cores, bench, ph, hole, dump, precision):
    cmd = [
        str(bench),
        "--positions", str(case_dir / "positions.csv"),
        "--container", repr(ph["container"]),
        "--hole", repr(hole),
        "--threads", str(cores),
        "--steps", str(args.steps),
        "--warmup", str(args.warmup),
        "--dt", repr(ph["dt"]),
        "--skin-fraction", repr(ph["skin"] / (2.0 * ph["radius"])),
        "--precision", precision,
    ]
    if dump:
        cmd += ["--dump", str(case_dir / siloflow_dump_name(precision))]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    line = [l for l in out.splitlines() if l.startswith("RESULT ")]
    if not line:
        raise RuntimeError(f"no RESULT line from {' '.join(cmd)}:\n{out}")
    kv = dict(item.split("=", 1) for item in line[-1].split()[1:])
    return {"wall_s": float(kv["wall_s"]), "rate": float(kv["rate"]), "raw": kv}


# ---------------------------------------------------------------------------------------------
# The state check: both final states measured the same way.


def read_lammps_dump(path):
    lines = Path(path).read_text().splitlines()
    k = next(i for i, l in enumerate(lines) if l.startswith("ITEM: ATOMS"))
    cols = lines[k].split()[2:]
    out = {}
    for l in lines[k + 1 :]:
        v = l.split()
        if len(v) != len(cols):
            continue
        d = dict(zip(cols, map(float, v)))
        out[int(d["id"])] = (
            (d["x"], d["y"], d["z"]),
            (d["vx"], d["vy"], d["vz"]),
            (d["omegax"], d["omegay"], d["omegaz"]),
        )
    return out


def read_siloflow_dump(path):
    out = {}
    with open(path) as f:
        next(f)
        for l in f:
            v = l.split(",")
            if len(v) != 10:
                continue
            out[int(v[0])] = (
                tuple(map(float, v[1:4])),
                tuple(map(float, v[4:7])),
                tuple(map(float, v[7:10])),
            )
    return out


def measure(state, ph, hole):
    """Contacts, overlaps and energies of a state {id: (x, v, omega)} (equal spheres)."""
    r = ph["radius"]
    d = 2.0 * r
    m = ph["mass"]
    inertia = 0.4 * m * r * r
    ids = sorted(state)
    pos = [state[i][0] for i in ids]
    cells = {}
    for k, (x, y, z) in enumerate(pos):
        cells.setdefault((math.floor(x / d), math.floor(y / d), math.floor(z / d)), []).append(k)
    pairs, sum_d, max_d, e_n = 0, 0.0, 0.0, 0.0
    for (cx, cy, cz), members in cells.items():
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for dz in (-1, 0, 1):
                    other = cells.get((cx + dx, cy + dy, cz + dz))
                    if not other:
                        continue
                    for a in members:
                        xa = pos[a]
                        for b in other:
                            if b <= a:
                                continue
                            xb = pos[b]
                            dist = math.sqrt((xa[0] - xb[0]) ** 2 + (xa[1] - xb[1]) ** 2 + (xa[2] - xb[2]) ** 2)
                            delta = d - dist
                            if delta > 0.0:
                                pairs += 1
                                sum_d += delta
                                max_d = max(max_d, delta)
                                e_n += 0.5 * ph["kn"] * delta * delta
    walls = 0
    for x, y, z in pos:
        rho = math.hypot(x, y)
        if ph["container"] - rho < r:
            walls += 1
            e_n += 0.5 * ph["kn"] * (r - (ph["container"] - rho)) ** 2
        if rho >= hole and abs(z) < r:
            walls += 1
            e_n += 0.5 * ph["kn"] * (r - abs(z)) ** 2
    ke_t = sum(0.5 * m * (v[0] ** 2 + v[1] ** 2 + v[2] ** 2) for _, v, _ in state.values())
    ke_r = sum(0.5 * inertia * (w[0] ** 2 + w[1] ** 2 + w[2] ** 2) for _, _, w in state.values())
    return {
        "pair_contacts": pairs,
        "wall_contacts": walls,
        "mean_overlap_rp": (sum_d / pairs / r) if pairs else 0.0,
        "max_overlap_rp": max_d / r,
        "elastic_J": e_n,
        "ke_trans_J": ke_t,
        "ke_rot_J": ke_r,
    }


def rms_difference(a, b):
    ids = sorted(set(a) & set(b))
    s = sum(sum((p - q) ** 2 for p, q in zip(a[i][0], b[i][0])) for i in ids)
    return math.sqrt(s / len(ids)) if ids else float("nan")


def start_state(rows):
    zero = (0.0,) * 6
    return {k + 1: ((x, y, z), tuple((v or zero)[:3]), tuple((v or zero)[3:])) for k, (_, x, y, z, _, v) in enumerate(rows)}


# ---------------------------------------------------------------------------------------------


def machine_line():
    """CPU model, cores, load and the siloflow commit, for quoting the tables."""
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip()
        commit = (commit or "?") + (" (uncommitted changes)" if dirty else "")
    except OSError:
        commit = "?"
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return f"machine: {cpu}, {os.cpu_count()} logical CPUs, load average {load}; siloflow commit {commit}; {time.strftime('%Y-%m-%d %H:%M')}"


def fmt(x):
    return f"{x:.3e}"


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", default=str(HERE / "scene.toml"))
    p.add_argument("--count", type=int, default=None, help="spheres (default: the scene's particles.count)")
    p.add_argument("--steps", type=int, default=2000, help="timed steps (default 2000)")
    p.add_argument("--warmup", type=int, default=200, help="untimed steps before (default 200)")
    p.add_argument("--reps", type=int, default=5, help="interleaved repetitions (default 5, at least 3 for a ratio)")
    p.add_argument("--cores", default="1,2", help="core counts (default 1,2)")
    p.add_argument("--cases", default="closed,open", help="closed, open or both (default closed,open)")
    p.add_argument("--lammps-parallel", choices=["mpi", "omp"], default="mpi",
                   help="LAMMPS on more than one core: MPI ranks (default) or OpenMP threads (-sf omp)")
    p.add_argument("--rim-margin", type=float, default=0.4,
                   help="open case: spheres within this many r_p of the rim circle are removed (default 0.4)")
    p.add_argument("--keep-velocities", action="store_true",
                   help="start both codes from the fill's final velocities (default: at rest; no history either way)")
    p.add_argument("--fill-threads", type=int, default=2)
    p.add_argument("--work", default=str(ROOT / "target" / "lammps-bench"))
    p.add_argument("--env", default=str(ROOT / "target" / "lammps-env"))
    p.add_argument("--bench", default=str(ROOT / "target" / "lammps-bench" / "bin" / "lammps_state"))
    p.add_argument("--precisions", default="f64,mixed",
                   help="siloflow's pair-kernel arithmetic, each timed in every repetition (default f64,mixed)")
    p.add_argument("--json", default=None, help="also write all results to this JSON file")
    args = p.parse_args()
    precisions = [x.strip() for x in args.precisions.split(",") if x.strip()]
    for x in precisions:
        if x not in ("f64", "mixed"):
            sys.exit(f"--precisions: unknown precision {x!r}: f64 or mixed")
    if not precisions:
        sys.exit("--precisions: name at least one of f64, mixed")

    scene_path = Path(args.scene)
    scene_text = scene_path.read_text()
    scene = read_scene(scene_path)
    check_paper_material(scene)
    ph = physics(scene)
    count = args.count or scene["particles"]["count"]
    cores = [int(c) for c in args.cores.split(",")]
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    for c in cases:
        if c not in ("closed", "open"):
            sys.exit(f"unknown case {c!r}: closed or open")
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    lmp, libdir, mpiexec = lammps_paths(Path(args.env))
    bench = Path(args.bench)

    settled = fill(args, scene_text, count, work)
    rows = read_settled(settled, args.keep_velocities)
    if any(abs(r[4] - ph["radius"]) > 1e-15 for r in rows):
        sys.exit("the comparison assumes equal spheres (the LAMMPS gamma conversion is per m_eff)")

    print(f"\nLAMMPS: {lmp}\nsiloflow bench: {bench}", flush=True)
    print(machine_line(), flush=True)
    load1 = os.getloadavg()[0]
    if load1 > 0.5:
        print(f"warning: load average {load1:.2f} before the runs: another job shares the cores, the timings are not a benchmark", flush=True)
    print(
        f"k_n = {ph['kn']:.4g} N/m, k_t = {ph['kt']:.6g} N/m, mu = {ph['mu']}, zeta = {ph['zeta']:.6f}; "
        f"gamma_n: pair {ph['pair']['gamma_n_kg_s']:.4f} kg/s = {ph['pair']['gamma_n_lammps']:.4f} 1/s x m_eff, "
        f"wall {ph['wall']['gamma_n_kg_s']:.4f} kg/s = {ph['wall']['gamma_n_lammps']:.4f} 1/s x m_eff; "
        f"skin {ph['skin']:.6g} m, dt {ph['dt']:g} s",
        flush=True,
    )

    zmax = max(r[3] for r in rows)
    rc = ph["container"]
    pad = 2.0 * ph["radius"]
    box = ((-rc - pad, rc + pad), (-rc - pad, rc + pad), (-4.0 * ph["radius"], zmax + 0.25 * rc))

    prepared = {}
    for case in cases:
        cdir = work / f"{case}-{count}"
        cdir.mkdir(parents=True, exist_ok=True)
        state, removed = case_state(rows, case, ph, args.rim_margin * ph["radius"])
        write_positions_csv(cdir / "positions.csv", state)
        write_lammps_data(cdir / "data.lmp", state, ph, box)
        (cdir / "in.lmp").write_text(lammps_input(case, ph, args.warmup, args.steps))
        hole = 0.0 if case == "closed" else ph["hole"]
        prepared[case] = (cdir, state, hole)
        what = "outlet closed" if case == "closed" else f"outlet open, R = {hole:g} m, {removed} spheres at the rim removed"
        print(f"case {case}: {len(state)} spheres, {what}; files in {cdir}", flush=True)

    results = {case: {c: {"lammps": [], **{x: [] for x in precisions}} for c in cores} for case in cases}
    for rep in range(args.reps):
        for case in cases:
            cdir, state, hole = prepared[case]
            for c in cores:
                first = rep == 0 and c == cores[0]
                lm = run_lammps(args, cdir, c, lmp, libdir, mpiexec, f"log.{c}.{rep}.lammps")
                if first:
                    shutil.copy(cdir / "final.dump", cdir / "lammps_final.dump")
                results[case][c]["lammps"].append(lm)
                said = []
                for x in precisions:
                    sf = run_siloflow(args, cdir, c, bench, ph, hole, dump=first, precision=x)
                    results[case][c][x].append(sf)
                    said.append(f"siloflow {x} {fmt(sf['rate'])} (ratio {sf['rate'] / lm['rate']:.2f})")
                print(
                    f"rep {rep + 1}/{args.reps} {case} {c} core(s), particle-steps/s: LAMMPS {fmt(lm['rate'])}, "
                    + ", ".join(said),
                    flush=True,
                )

    par = "MPI ranks" if args.lammps_parallel == "mpi" else "OpenMP threads (-sf omp)"
    print(f"\n## Particle-steps/s, {count} spheres, {args.steps} timed steps after {args.warmup}, {args.reps} interleaved runs\n")
    print("| case | cores (LAMMPS / siloflow) | siloflow precision | LAMMPS `gran/hooke/history` | siloflow | ratio of each pair | median ratio |")
    print("|---|---|---|---|---|---|---|")
    summary = {}
    for case in cases:
        n = len(prepared[case][1])
        for c in cores:
            lm = [x["rate"] for x in results[case][c]["lammps"]]
            who = "serial / 1 thread" if c == 1 else f"{c} {par} / {c} threads"
            summary[f"{case}/{c}"] = {"lammps_median": statistics.median(lm)}
            for x in precisions:
                sf = [r["rate"] for r in results[case][c][x]]
                ratios = [s / l for s, l in zip(sf, lm)]
                med = statistics.median(ratios)
                summary[f"{case}/{c}"][x] = {"median_ratio": med, "siloflow_median": statistics.median(sf)}
                print(
                    f"| {case} ({n}) | {c}: {who} | {x} | {fmt(min(lm))} – {fmt(max(lm))} (median {fmt(statistics.median(lm))}) "
                    f"| {fmt(min(sf))} – {fmt(max(sf))} (median {fmt(statistics.median(sf))}) "
                    f"| {', '.join(f'{r:.2f}×' for r in ratios)} | **{med:.2f}×** |"
                )
            if "f64" in precisions and "mixed" in precisions:
                # mixed against f64, run by run (each pair ran back to back).
                rr = [m["rate"] / f["rate"] for m, f in zip(results[case][c]["mixed"], results[case][c]["f64"])]
                summary[f"{case}/{c}"]["mixed_over_f64_median"] = statistics.median(rr)
                print(f"| {case} ({n}) | {c} | mixed / f64 | | | {', '.join(f'{r:.2f}×' for r in rr)} | **{statistics.median(rr):.2f}×** |")

    print("\n## Same state at the end? (both final states of the first run, measured alike)\n")
    print("| case | code | pair contacts | wall contacts | mean overlap / r_p | max overlap / r_p | elastic energy, J | kinetic (trans.), J | kinetic (rot.), J | rms displacement, m | rms difference, m (siloflow: to LAMMPS; LAMMPS: to siloflow " + precisions[0] + ") |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    checks = {}
    for case in cases:
        cdir, state, hole = prepared[case]
        start = start_state(state)
        m0 = measure(start, ph, hole)
        lmp_state = read_lammps_dump(cdir / "lammps_final.dump")
        sf_states = {x: read_siloflow_dump(cdir / siloflow_dump_name(x)) for x in precisions}
        checks[case] = {"start": m0}
        states = [("start", start), ("LAMMPS", lmp_state)] + [(f"siloflow {x}", st) for x, st in sf_states.items()]
        # LAMMPS against the first siloflow state; each siloflow state against LAMMPS.
        first_sf = sf_states[precisions[0]]
        for name, st in states:
            mm = m0 if name == "start" else measure(st, ph, hole)
            checks[case][name] = mm
            disp = "" if name == "start" else f"{rms_difference(st, start):.3e}"
            other = "" if name == "start" else f"{rms_difference(lmp_state, first_sf if name == 'LAMMPS' else st):.3e}"
            print(
                f"| {case} | {name} | {mm['pair_contacts']} | {mm['wall_contacts']} | {mm['mean_overlap_rp']:.3e} "
                f"| {mm['max_overlap_rp']:.3e} | {mm['elastic_J']:.4e} | {mm['ke_trans_J']:.4e} | {mm['ke_rot_J']:.4e} | {disp} | {other} |"
            )
    if args.json:
        Path(args.json).write_text(json.dumps({"count": count, "steps": args.steps, "warmup": args.warmup,
                                               "reps": args.reps, "lammps_parallel": args.lammps_parallel,
                                               "physics": ph, "results": results, "summary": summary,
                                               "checks": checks}, indent=1))


if __name__ == "__main__":
    main()
