"""benches/lammps/compare.py without LAMMPS: the contact parameters it derives, the files it writes
for both codes, and the state check it prints (LAMMPS itself runs only in the benchmark)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load():
    spec = importlib.util.spec_from_file_location("lammps_compare", ROOT / "benches" / "lammps" / "compare.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


C = load()
SCENE = C.read_scene(ROOT / "benches" / "lammps" / "scene.toml")
PH = C.physics(SCENE)


def test_damping_matches_siloflow_and_lammps_convention():
    # docs/physics.md (the paper scene) / material.rs tests: gamma_n = 164.3 kg/s (pair), 232.4 kg/s (wall).
    assert abs(PH["pair"]["gamma_n_kg_s"] - 164.3169) < 1e-3
    assert abs(PH["wall"]["gamma_n_kg_s"] - 232.3792) < 1e-3
    m = PH["mass"]
    assert abs(m - 0.120162) < 1e-6
    # LAMMPS: damping force = m_eff gamma^L v_n, so gamma^L = gamma / m_eff (1/s).
    assert abs(PH["pair"]["gamma_n_lammps"] * m / 2 - PH["pair"]["gamma_n_kg_s"]) < 1e-9
    assert abs(PH["wall"]["gamma_n_lammps"] * m - PH["wall"]["gamma_n_kg_s"]) < 1e-9
    assert abs(PH["pair"]["gamma_n_lammps"] / PH["wall"]["gamma_n_lammps"] - math.sqrt(2)) < 1e-12
    assert abs(PH["pair"]["gamma_t_lammps"] * 3 - PH["pair"]["gamma_n_lammps"]) < 1e-9
    # The damped oscillator with gamma^L = 2 zeta sqrt(k/m_eff) has the scene's restitution.
    zeta = PH["zeta"]
    assert abs(math.exp(-math.pi * zeta / math.sqrt(1 - zeta * zeta)) - 0.9) < 1e-12
    assert abs(PH["skin"] - 0.2 * 2 / 64) < 1e-15
    C.check_paper_material(SCENE)  # the bench's Material::paper()


def test_lammps_input_has_the_same_law():
    closed = C.lammps_input("closed", PH, 200, 2000)
    assert f"pair_style      gran/hooke/history 100000000.0 {PH['kt']!r} {PH['pair']['gamma_n_lammps']!r}" in closed
    assert "neigh_modify    delay 0 every 1 check yes" in closed
    assert f"neighbor        {PH['skin']!r} bin" in closed
    assert "timestep        1e-06" in closed
    wall = f"granular hooke 100000000.0 {PH['wall']['gamma_n_lammps']!r} damping mass_velocity tangential linear_history"
    assert f"wall/gran {wall}" in closed and "zplane 0.0 NULL" in closed and "zcylinder 0.5" in closed
    assert "hooke/history" not in closed.replace("gran/hooke/history", "")
    assert closed.index("run             200") < closed.index("run             2000")
    opened = C.lammps_input("open", PH, 200, 2000)
    assert "region floor union 2 above hole" in opened
    assert f"region hole cylinder z 0.0 0.0 {PH['hole']!r} INF 0.0 units box" in opened
    assert f"wall/gran/region {wall}" in opened


def rows():
    r = PH["radius"]
    hole = PH["hole"]
    return [
        (7, 0.3, 0.0, r, r, None),  # on the plate, far from the hole
        (3, hole - 0.5 * r, 0.0, r, r, None),  # over the hole, touching the rim
        (5, 0.0, 0.0, r, r, None),  # over the hole's centre
        (9, 0.3 + 2 * r - 1e-7, 0.0, r, r, None),  # touches the first
    ]


def test_open_case_removes_the_rim_spheres_only(tmp_path):
    state, removed = C.case_state(rows(), "open", PH, 0.4 * PH["radius"])
    assert removed == 1 and [s[0] for s in state] == [7, 5, 9]
    same, none = C.case_state(rows(), "closed", PH, 0.4 * PH["radius"])
    assert none == 0 and len(same) == 4


def test_files_for_both_codes_hold_the_same_state(tmp_path):
    state = rows()
    C.write_positions_csv(tmp_path / "positions.csv", state)
    C.write_lammps_data(tmp_path / "data.lmp", state, PH, ((-1, 1), (-1, 1), (-0.1, 1)))
    csv = (tmp_path / "positions.csv").read_text().splitlines()
    assert csv[0] == "id,x,y,z,radius" and len(csv) == 5
    data = (tmp_path / "data.lmp").read_text()
    assert "4 atoms" in data and "Atoms # sphere" in data and "Velocities" not in data
    atoms = [l.split() for l in data.split("Atoms # sphere")[1].strip().splitlines()]
    for line, a in zip(csv[1:], atoms):
        k, x, y, z, r = line.split(",")
        assert a[0] == k and a[1] == "1"
        assert float(a[2]) == 2 * float(r) and float(a[3]) == 7520.0
        assert (float(a[4]), float(a[5]), float(a[6])) == (float(x), float(y), float(z))
    moving = [(1, 0.0, 0.0, 0.5, PH["radius"], (0.1, 0.0, 0.0, 0.0, 2.0, 0.0))]
    C.write_positions_csv(tmp_path / "v.csv", moving)
    C.write_lammps_data(tmp_path / "v.lmp", moving, PH, ((-1, 1), (-1, 1), (-0.1, 1)))
    assert (tmp_path / "v.csv").read_text().splitlines()[0].endswith(",vx,vy,vz,wx,wy,wz")
    assert "Velocities\n\n1 0.1 0.0 0.0 0.0 2.0 0.0" in (tmp_path / "v.lmp").read_text()


def test_state_check_counts_contacts_and_energies():
    start = C.start_state(rows())
    m = C.measure(start, PH, 0.0)
    assert m["pair_contacts"] == 1  # ids 1 and 4 (file order), overlap 1e-7 m
    assert abs(m["max_overlap_rp"] * PH["radius"] - 1e-7) < 1e-12
    assert m["wall_contacts"] == 0  # z = r exactly: no overlap with the plate
    assert abs(m["elastic_J"] - 0.5 * 1e8 * 1e-14) < 1e-12
    assert m["ke_trans_J"] == 0.0
    assert C.rms_difference(start, start) == 0.0


def test_loop_time_is_the_timed_run():
    log = (
        "Loop time of 0.5 on 2 procs for 200 steps with 20000 atoms\n"
        "Loop time of 4.0 on 2 procs for 2000 steps with 20000 atoms\n"
    )
    got = C.parse_loop_time(log)
    assert got["rate"] == 1e7 and got["steps"] == 2000 and got["procs"] == 2
    try:
        C.parse_loop_time(log.splitlines()[0])
    except RuntimeError:
        pass
    else:
        raise AssertionError("a log without the timed run must be refused")
