//! LAMMPS data files (`read_data` / `write_data`, `atom_style sphere`), so that a state can come
//! from LAMMPS and go back to it (LAMMPS manual, "read_data command": the header, then the
//! `Atoms` and `Velocities` sections).
//!
//! Units are SI (LAMMPS `units si`): an `Atoms` line of the sphere style is
//! `id type diameter density x y z [ix iy iz]` (m, kg/m³, m; the image flags ix iy iz shift a
//! sphere by whole box lengths), a `Velocities` line is `id vx vy vz wx wy wz` (m/s, rad/s). Other
//! sections (`Masses`, …) are skipped; a sphere absent from `Velocities` starts at rest.

use crate::files::{self, FileError};
use dem_core::Vec3;
use std::fmt::Write as _;
use std::path::Path;

/// One sphere of a data file, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct DataSphere {
    /// Atom id (positive).
    pub id: u64,
    /// Atom type.
    pub kind: u32,
    /// Diameter, m.
    pub diameter: f64,
    /// Density, kg/m³.
    pub density: f64,
    /// Position (image flags applied), m.
    pub position: Vec3,
    /// Velocity, m/s.
    pub velocity: Vec3,
    /// Angular velocity, rad/s.
    pub angular_velocity: Vec3,
}

/// The section keywords of a data file (a line that is one of these starts a section).
const SECTIONS: &[&str] = &[
    "Atoms",
    "Velocities",
    "Masses",
    "Ellipsoids",
    "Lines",
    "Triangles",
    "Bodies",
    "Bonds",
    "Angles",
    "Dihedrals",
    "Impropers",
    "Pair Coeffs",
    "PairIJ Coeffs",
    "Bond Coeffs",
    "Angle Coeffs",
    "Dihedral Coeffs",
    "Improper Coeffs",
];

/// Reads the spheres of a LAMMPS data file of atom style sphere. Errors name the file, the line
/// and what is wrong.
pub fn read_data(path: &Path) -> Result<Vec<DataSphere>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read LAMMPS data file {}: {e}", path.display()))?;
    parse_data(&text).map_err(|e| format!("LAMMPS data file {}: {e}", path.display()))
}

/// Parses the text of a data file (see [`read_data`]).
pub fn parse_data(text: &str) -> Result<Vec<DataSphere>, String> {
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .skip(1) // the title
        .map(|(k, l)| (k + 1, l.split('#').next().unwrap_or("").trim()))
        .collect();
    let mut natoms: Option<usize> = None;
    let mut bounds = [[0.0f64; 2]; 3];
    let mut k = 0;
    // Header: up to the first section keyword.
    while k < lines.len() {
        let (no, l) = lines[k];
        if l.is_empty() {
            k += 1;
            continue;
        }
        if SECTIONS.contains(&l) {
            break;
        }
        let t: Vec<&str> = l.split_whitespace().collect();
        let num = |s: &str| -> Result<f64, String> {
            s.parse::<f64>()
                .map_err(|_| format!("line {no}: {s:?} is not a number"))
        };
        match t.as_slice() {
            [n, "atoms"] => {
                natoms = Some(
                    n.parse()
                        .map_err(|_| format!("line {no}: {n:?} atoms is not a count"))?,
                )
            }
            [lo, hi, axis @ ("xlo" | "ylo" | "zlo"), _] => {
                let a = match *axis {
                    "xlo" => 0,
                    "ylo" => 1,
                    _ => 2,
                };
                bounds[a] = [num(lo)?, num(hi)?];
            }
            [_, _, _, "xy", "xz", "yz"] => {
                return Err(format!(
                    "line {no}: a triclinic box is not supported (allowed: an orthogonal box)"
                ))
            }
            _ => {} // other counts (atom types, bonds, …) do not matter here
        }
        k += 1;
    }
    let n = natoms.ok_or("no \"N atoms\" line in the header")?;
    let box_len = [
        bounds[0][1] - bounds[0][0],
        bounds[1][1] - bounds[1][0],
        bounds[2][1] - bounds[2][0],
    ];
    let mut atoms: Vec<DataSphere> = Vec::new();
    let mut velocities: Vec<(usize, u64, [f64; 6])> = Vec::new();
    let mut seen_atoms = false;
    while k < lines.len() {
        let (no, l) = lines[k];
        k += 1;
        if l.is_empty() {
            continue;
        }
        // The keyword line, with its comment (the atom style hint) still on it.
        let raw = text.lines().nth(no - 1).unwrap_or("");
        let section = l;
        if !SECTIONS.contains(&section) {
            return Err(format!("line {no}: {l:?} is not a section keyword"));
        }
        if section == "Atoms" {
            if let Some(style) = raw.split('#').nth(1).map(str::trim) {
                if !style.is_empty() && style != "sphere" {
                    return Err(format!(
                        "line {no}: Atoms # {style}: allowed atom style sphere (id type diameter density x y z)"
                    ));
                }
            }
        }
        // The section's entries: every non-empty line up to the next keyword.
        let mut entries = Vec::new();
        while k < lines.len() && !SECTIONS.contains(&lines[k].1) {
            if !lines[k].1.is_empty() {
                entries.push(lines[k]);
            }
            k += 1;
        }
        match section {
            "Atoms" => {
                seen_atoms = true;
                if entries.len() != n {
                    return Err(format!(
                        "section Atoms (line {no}) has {} entries, the header says {n} atoms",
                        entries.len()
                    ));
                }
                for (no, l) in entries {
                    atoms.push(atom_line(no, l, &box_len)?);
                }
            }
            "Velocities" => {
                for (no, l) in entries {
                    let t: Vec<&str> = l.split_whitespace().collect();
                    if t.len() != 7 {
                        return Err(format!(
                            "line {no}: a Velocities line of atom style sphere has 7 values (id vx vy vz wx wy wz), this one {}",
                            t.len()
                        ));
                    }
                    let id = t[0]
                        .parse::<u64>()
                        .map_err(|_| format!("line {no}: {:?} is not an atom id", t[0]))?;
                    let mut v = [0.0; 6];
                    for (c, s) in v.iter_mut().zip(&t[1..]) {
                        *c = finite(no, s)?;
                    }
                    velocities.push((no, id, v));
                }
            }
            _ => {}
        }
    }
    if !seen_atoms {
        return Err("no Atoms section".into());
    }
    let mut order: Vec<usize> = (0..atoms.len()).collect();
    order.sort_unstable_by_key(|&a| atoms[a].id);
    for w in order.windows(2) {
        if atoms[w[0]].id == atoms[w[1]].id {
            return Err(format!("atom id {} appears twice in Atoms", atoms[w[0]].id));
        }
    }
    for (no, id, v) in velocities {
        let a = order
            .binary_search_by_key(&id, |&a| atoms[a].id)
            .map_err(|_| format!("line {no}: Velocities of atom id {id}, which is not in Atoms"))?;
        let s = &mut atoms[order[a]];
        s.velocity = Vec3::new(v[0], v[1], v[2]);
        s.angular_velocity = Vec3::new(v[3], v[4], v[5]);
    }
    Ok(atoms)
}

fn finite(no: usize, s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("line {no}: {s:?} is not a finite number")),
    }
}

fn atom_line(no: usize, l: &str, box_len: &[f64; 3]) -> Result<DataSphere, String> {
    let t: Vec<&str> = l.split_whitespace().collect();
    if t.len() != 7 && t.len() != 10 {
        return Err(format!(
            "line {no}: an Atoms line of atom style sphere has 7 values (id type diameter density x y z) or 10 (with image flags), this one {}",
            t.len()
        ));
    }
    let id = t[0].parse::<u64>().ok().filter(|&i| i > 0).ok_or_else(|| {
        format!(
            "line {no}: {:?} is not an atom id (allowed: an integer >= 1)",
            t[0]
        )
    })?;
    let kind = t[1]
        .parse::<u32>()
        .map_err(|_| format!("line {no}: {:?} is not an atom type", t[1]))?;
    let diameter = finite(no, t[2])?;
    let density = finite(no, t[3])?;
    if diameter <= 0.0 || density <= 0.0 {
        return Err(format!(
            "line {no}: diameter = {diameter}, density = {density}: allowed > 0 (a point particle has no size here)"
        ));
    }
    let mut x = [finite(no, t[4])?, finite(no, t[5])?, finite(no, t[6])?];
    if t.len() == 10 {
        for a in 0..3 {
            let image = t[7 + a]
                .parse::<i64>()
                .map_err(|_| format!("line {no}: {:?} is not an image flag", t[7 + a]))?;
            x[a] += image as f64 * box_len[a];
        }
    }
    Ok(DataSphere {
        id,
        kind,
        diameter,
        density,
        position: Vec3::new(x[0], x[1], x[2]),
        velocity: Vec3::zeros(),
        angular_velocity: Vec3::zeros(),
    })
}

/// Writes `spheres` as a LAMMPS data file of atom style sphere (`units si`), atomically. The box
/// is the spheres' bounding box, widened by a diameter, and at least `lo`–`hi` (m); the title line
/// is `title`. The numbers are written with 17 significant digits, so they read back exactly.
pub fn write_data(
    path: &Path,
    spheres: &[DataSphere],
    lo: Vec3,
    hi: Vec3,
    title: &str,
) -> Result<(), FileError> {
    let (mut lo, mut hi) = (lo, hi);
    for s in spheres {
        let pad = Vec3::repeat(s.diameter);
        lo = lo.inf(&(s.position - pad));
        hi = hi.sup(&(s.position + pad));
    }
    let types = spheres.iter().map(|s| s.kind).max().unwrap_or(1).max(1);
    let mut out = String::with_capacity(120 * spheres.len() + 256);
    let e = |x: f64| format!("{x:.16e}");
    let _ = writeln!(out, "{}\n", title.replace('\n', " "));
    let _ = writeln!(out, "{} atoms\n{types} atom types\n", spheres.len());
    for (a, name) in ["x", "y", "z"].iter().enumerate() {
        let _ = writeln!(out, "{} {} {name}lo {name}hi", e(lo[a]), e(hi[a]));
    }
    let _ = writeln!(out, "\nAtoms # sphere\n");
    for s in spheres {
        let p = s.position;
        let _ = writeln!(
            out,
            "{} {} {} {} {} {} {} 0 0 0",
            s.id,
            s.kind,
            e(s.diameter),
            e(s.density),
            e(p.x),
            e(p.y),
            e(p.z)
        );
    }
    let _ = writeln!(out, "\nVelocities\n");
    for s in spheres {
        let (v, w) = (s.velocity, s.angular_velocity);
        let _ = writeln!(
            out,
            "{} {} {} {} {} {} {}",
            s.id,
            e(v.x),
            e(v.y),
            e(v.z),
            e(w.x),
            e(w.y),
            e(w.z)
        );
    }
    files::write_bytes_atomic(path, out.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str =
        "LAMMPS data file via write_data, version 22 Jul 2025, timestep = 0, units = si

3 atoms
1 atom types

-0.5 0.5 xlo xhi
-0.5 0.5 ylo yhi
0.0 2.0 zlo zhi

Masses

1 1.0

Atoms # sphere

2 1 0.03125 2500 0.1 0.2 0.3 0 0 0
1 1 0.03125 2500 -0.1 0 0.05 0 0 1
3 1 0.03125 2500 0 0 1.0

Velocities

1 0.5 0 -1 0 0 10
3 0 0 0 0 0 0
";

    #[test]
    fn reads_atoms_images_and_velocities() {
        let s = parse_data(SAMPLE).unwrap();
        assert_eq!(s.len(), 3);
        let one = s.iter().find(|a| a.id == 1).unwrap();
        assert_eq!(one.diameter, 0.03125);
        assert_eq!(one.density, 2500.0);
        // z image flag 1 in a box 2 m high.
        assert_eq!(one.position, Vec3::new(-0.1, 0.0, 2.05));
        assert_eq!(one.velocity, Vec3::new(0.5, 0.0, -1.0));
        assert_eq!(one.angular_velocity, Vec3::new(0.0, 0.0, 10.0));
        let two = s.iter().find(|a| a.id == 2).unwrap();
        assert_eq!(two.velocity, Vec3::zeros());
    }

    #[test]
    fn write_then_read_gives_the_same_bits() {
        let spheres: Vec<DataSphere> = (1..=50u64)
            .map(|i| {
                let f = i as f64;
                DataSphere {
                    id: i,
                    kind: 1,
                    diameter: 1.0 / 32.0,
                    density: 2500.0,
                    position: Vec3::new((f * 0.37).sin() / 3.0, (f * 0.11).cos() / 7.0, f / 9.0),
                    velocity: Vec3::new(f.sqrt(), -1.0 / f, 0.1 * f),
                    angular_velocity: Vec3::new(0.0, f * 1e-3, -std::f64::consts::PI),
                }
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.data");
        write_data(&path, &spheres, Vec3::repeat(-1.0), Vec3::repeat(1.0), "t").unwrap();
        assert_eq!(read_data(&path).unwrap(), spheres);
    }

    #[test]
    fn errors_name_the_line_and_the_rule() {
        let cases = [
            (
                SAMPLE.replace("3 atoms", "4 atoms"),
                "has 3 entries, the header says 4 atoms",
            ),
            (
                SAMPLE.replace("Atoms # sphere", "Atoms # atomic"),
                "allowed atom style sphere",
            ),
            (
                SAMPLE.replace("2500 0.1 0.2 0.3 0 0 0", "2500 0.1 0.2"),
                "line 16: an Atoms line",
            ),
            (
                SAMPLE.replace("0.1 0.2 0.3", "0.1 nan 0.3"),
                "line 16: \"nan\" is not a finite number",
            ),
            (
                SAMPLE.replace("3 0 0 0 0 0 0", "7 0 0 0 0 0 0"),
                "atom id 7, which is not in Atoms",
            ),
            (
                SAMPLE.replace("3 1 0.03125", "2 1 0.03125"),
                "atom id 2 appears twice",
            ),
            (SAMPLE.replace("3 atoms\n", ""), "no \"N atoms\" line"),
            (
                SAMPLE.replace("0.03125 2500 0 0 1.0", "0 2500 0 0 1.0"),
                "allowed > 0",
            ),
        ];
        for (text, want) in cases {
            let e = parse_data(&text).unwrap_err();
            assert!(e.contains(want), "{e} (wanted {want:?})");
        }
    }
}
