//! The memory a scene needs, against the memory of the machine that is to run it.
//!
//! The peak resident memory of a run is estimated as
//!
//! ```text
//!     M = M_0 + b_p · N + b_c · C
//! ```
//!
//! with N the particle count and C the crossings the discharge may record (at the Beverloo rate
//! W_B for both windows at their upper bounds, C = W_B (transient + duration) / m; none without
//! an outlet or for `siloflow fill`):
//!
//! * **b_p = [`BYTES_PER_PARTICLE`] = 2100 B on one thread, [`BYTES_PER_PARTICLE_THREADED`] =
//!   3300 B on more.** The engine's own arrays are 581–586 B per
//!   particle in a settled packing with friction and without orientations, as the driver runs it
//!   ([`dem_core::Simulation::memory_bytes`]; `benches/settled_packing.rs`, 20 000 and 131 072
//!   spheres). Writing a checkpoint or a settled state adds, for that moment, the engine state's
//!   copy (about 230 B: 156 B of particle arrays and 32 B per contact history entry), its
//!   serialisation (up to twice that in capacity) and the container's bytes; restoring one holds
//!   the file and the parsed state beside the new simulation, and a whole `run` opens the outlet
//!   on a copy of the settled state while the fill's simulation still exists. The peak resident
//!   set of runs of the tiny scene (friction 0.5, dense packing; `/usr/bin/time -v`) grows, on
//!   one thread (1500 against 6000 spheres), by 1558 B per particle over a `fill`, 1612 B over a
//!   `run --from` and 2012 B over a whole `run`; on two threads by 3174 B over a `run --from`
//!   (1500 against 6000) and by 3141 B over a `fill` and 2877 B over a `run --from` (6000 against
//!   20 000): the worker threads allocate from arenas of their own, which the others do not
//!   reuse. b_p is the largest of each with 5 % to spare. More than two threads were not
//!   measured (this machine has two cores).
//! * **b_c = [`BYTES_PER_CROSSING`] = 600 B.** A recorded crossing is 64 B in the driver's list
//!   (up to twice that in capacity), about 190 B in a checkpoint's JSON (serialised and copied into
//!   the container), and 72 B twice plus its table row in the summary.
//! * **M_0 = [`BASE_BYTES`] = 10 MB.** The program, its libraries and the thread pool (the
//!   measurements above extrapolate to 8 MB at N = 0).
//!
//! A scene whose estimate exceeds the machine's physical memory (`MemTotal` in `/proc/meminfo`
//! on Linux) cannot run there: `siloflow check`, `run` and `fill` say so with both figures and
//! exit 2. `--memory` checks against another machine's memory instead (sweeps run elsewhere).
//! Where the machine's memory cannot be read the check is skipped, and `check` says so.

use crate::run::RunError;
use crate::scene::{SceneError, Silo};

/// Peak bytes per particle of a run on one thread (engine, checkpoint and restore copies), B.
pub const BYTES_PER_PARTICLE: f64 = 2100.0;
/// Peak bytes per particle of a run on two or more threads, B.
pub const BYTES_PER_PARTICLE_THREADED: f64 = 3300.0;
/// Peak bytes per recorded crossing (driver list, checkpoint JSON, summary copies), B.
pub const BYTES_PER_CROSSING: f64 = 600.0;
/// Bytes of a run without particles (program, libraries, threads), B.
pub const BASE_BYTES: f64 = 10e6;

/// What a scene needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Need {
    /// Estimated peak resident memory, B.
    pub bytes: f64,
    /// Particles.
    pub particles: usize,
    /// Bytes per particle at the run's thread count, B.
    pub per_particle: f64,
    /// Crossings the discharge may record (0 for a fill or without an outlet).
    pub crossings: f64,
}

impl Need {
    /// The estimate for `scene`, run whole (`fill_only` false) or filled only, on `threads`.
    pub fn of(scene: &Silo, fill_only: bool, threads: usize) -> Result<Need, SceneError> {
        let d = scene.derived()?;
        let dis = &scene.discharge;
        let crossings = if fill_only || scene.outlet.radius <= 0.0 {
            0.0
        } else {
            (d.beverloo_w / d.mass * (dis.transient + dis.duration)).ceil()
        };
        let n = scene.particles.count;
        let per_particle = if threads > 1 {
            BYTES_PER_PARTICLE_THREADED
        } else {
            BYTES_PER_PARTICLE
        };
        Ok(Need {
            bytes: BASE_BYTES + per_particle * n as f64 + BYTES_PER_CROSSING * crossings,
            particles: n,
            per_particle,
            crossings,
        })
    }

    /// "about X (…)": the estimate with its terms.
    pub fn describe(&self) -> String {
        let mut s = format!(
            "about {} ({} B per particle x {} particles",
            format_bytes(self.bytes),
            self.per_particle,
            self.particles
        );
        if self.crossings > 0.0 {
            s += &format!(
                ", {BYTES_PER_CROSSING} B per crossing x {} expected crossings",
                self.crossings
            );
        }
        s += &format!(", {} fixed)", format_bytes(BASE_BYTES));
        s
    }
}

/// The memory checked against.
#[derive(Debug, Clone, PartialEq)]
pub enum Available {
    /// Given with `--memory`, B.
    Given(u64),
    /// This machine's physical memory, B.
    Machine(u64),
    /// This machine's memory could not be read (why).
    Unknown(String),
}

impl Available {
    /// `given` (B) when set, else this machine's physical memory.
    pub fn find(given: Option<u64>) -> Available {
        match given {
            Some(b) => Available::Given(b),
            None => match machine_memory() {
                Ok(b) => Available::Machine(b),
                Err(why) => Available::Unknown(why),
            },
        }
    }

    fn bytes(&self) -> Option<u64> {
        match self {
            Available::Given(b) | Available::Machine(b) => Some(*b),
            Available::Unknown(_) => None,
        }
    }

    fn describe(&self) -> String {
        match self {
            Available::Given(b) => format!("--memory = {}", format_bytes(*b as f64)),
            Available::Machine(b) => format!(
                "this machine's {} (MemTotal in /proc/meminfo)",
                format_bytes(*b as f64)
            ),
            Available::Unknown(why) => format!("this machine's memory, unknown ({why})"),
        }
    }
}

/// Physical memory of this machine, B: `MemTotal` of `/proc/meminfo` (Linux; its kB are KiB).
pub fn machine_memory() -> Result<u64, String> {
    let text = std::fs::read_to_string("/proc/meminfo")
        .map_err(|e| format!("cannot read /proc/meminfo: {e}"))?;
    mem_total(&text).ok_or_else(|| "no MemTotal line in /proc/meminfo".into())
}

/// The `MemTotal:  N kB` line of a `/proc/meminfo` text, in B.
fn mem_total(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemTotal:"))?;
    let mut words = line["MemTotal:".len()..].split_whitespace();
    let value: u64 = words.next()?.parse().ok()?;
    let unit = match words.next() {
        None => 1,
        Some(u) if u.eq_ignore_ascii_case("kb") => 1024,
        Some(_) => return None,
    };
    value.checked_mul(unit)
}

/// A memory size: a number of bytes, or a number with a unit, decimal (B, kB, MB, GB, TB, PB;
/// also k, M, G, T) or binary (KiB, MiB, GiB, TiB, PiB); case-insensitive, e.g. `64GB`,
/// `24 GiB`, `5e10`. Must be at least 1 B.
pub fn parse_size(text: &str) -> Result<u64, String> {
    let bad = || {
        format!(
            "invalid --memory = {text:?}: allowed a size of at least 1 B, in bytes or with a unit (B, kB, MB, GB, TB, PB, KiB, MiB, GiB, TiB, PiB), e.g. 64GB"
        )
    };
    let t = text.trim();
    let split = t
        .find(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E')
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let value: f64 = num.trim().parse().map_err(|_| bad())?;
    let scale = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kb" => 1e3,
        "m" | "mb" => 1e6,
        "g" | "gb" => 1e9,
        "t" | "tb" => 1e12,
        "p" | "pb" => 1e15,
        "kib" => 1024.0,
        "mib" => 1024f64.powi(2),
        "gib" => 1024f64.powi(3),
        "tib" => 1024f64.powi(4),
        "pib" => 1024f64.powi(5),
        _ => return Err(bad()),
    };
    let bytes = (value * scale).round();
    if !(bytes.is_finite() && bytes >= 1.0 && bytes <= u64::MAX as f64) {
        return Err(bad());
    }
    Ok(bytes as u64)
}

/// `bytes` in decimal units with three significant digits ("2.10 TB", "25.3 GB", "512 MB").
pub fn format_bytes(bytes: f64) -> String {
    const UNITS: [&str; 7] = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let (mut x, mut k) = (bytes, 0);
    while x >= 999.5 && k + 1 < UNITS.len() {
        x /= 1000.0;
        k += 1;
    }
    let digits = if k == 0 || x >= 99.95 {
        0
    } else if x >= 9.995 {
        1
    } else {
        2
    };
    format!("{x:.digits$} {}", UNITS[k])
}

/// Checks `scene` (run whole, or `fill_only`, on `threads`) against `given` bytes or this
/// machine's memory. Ok: the line `check` prints ("memory: about X (…); …"). Err
/// ([`RunError::Input`], exit 2) when the estimate exceeds the memory, naming both figures.
pub fn check(
    scene: &Silo,
    fill_only: bool,
    threads: usize,
    given: Option<u64>,
) -> Result<String, RunError> {
    let need = Need::of(scene, fill_only, threads)?;
    let avail = Available::find(given);
    match avail.bytes() {
        Some(b) if need.bytes > b as f64 => Err(RunError::Input(format!(
            "the scene needs {} of memory on {threads} thread(s), more than {}: it cannot run there; run it on a machine with more memory, or check it against that machine's with --memory",
            need.describe(),
            avail.describe()
        ))),
        Some(_) => Ok(format!(
            "memory: {} needed on {threads} thread(s); {}: fits",
            need.describe(),
            avail.describe()
        )),
        None => Ok(format!(
            "memory: {} needed on {threads} thread(s); {}: not checked",
            need.describe(),
            avail.describe()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_and_without_units() {
        assert_eq!(parse_size("64GB"), Ok(64_000_000_000));
        assert_eq!(parse_size("64 gb"), Ok(64_000_000_000));
        assert_eq!(parse_size("24GiB"), Ok(24 << 30));
        assert_eq!(parse_size("1.5k"), Ok(1500));
        assert_eq!(parse_size("5e10"), Ok(50_000_000_000));
        assert_eq!(parse_size("2e3 MB"), Ok(2_000_000_000));
        assert_eq!(parse_size("1"), Ok(1));
        for bad in ["", "GB", "-1GB", "0", "0.4", "12 parsecs", "nan", "1e400"] {
            let e = parse_size(bad).unwrap_err();
            assert!(
                e.starts_with("invalid --memory = ") && e.contains("e.g. 64GB"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn meminfo_total_and_formatting() {
        let text = "MemTotal:       24683540 kB\nMemFree:         1000 kB\n";
        assert_eq!(mem_total(text), Some(24_683_540 * 1024));
        assert_eq!(mem_total("MemFree: 1 kB\n"), None);
        assert_eq!(mem_total("MemTotal: x kB\n"), None);
        assert_eq!(format_bytes(24_683_540.0 * 1024.0), "25.3 GB");
        assert_eq!(format_bytes(1.7e12 + 1e7), "1.70 TB");
        assert_eq!(format_bytes(512e6), "512 MB");
        assert_eq!(format_bytes(999.0), "999 B");
        assert_eq!(format_bytes(999.7), "1.00 kB");
        assert_eq!(format_bytes(9.996e6), "10.0 MB");
    }
}
