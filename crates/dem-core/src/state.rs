//! The complete dynamic state of a simulation, for checkpoints: enough to continue a run bit for
//! bit. Besides the particles it holds the positions at the last neighbour-list build, so that the
//! restored simulation rebuilds exactly the lists the original was using (same storage order, same
//! positions), and taking a state does not perturb the run it is taken from.
//!
//! Not stored: the face of an orifice plate a sphere is touching (see
//! [`crate::walls::orifice_plate`]); a restored run takes it from the side of the plate the centre
//! is on, which is the same unless a sphere was pressed past the plate's mid-plane (an overlap
//! above its radius) when the state was taken.
//!
//! Bytes ([`EngineState::to_bytes`]): the magic `SILOFLOW-STATE`, the format version (u32, little
//! endian), then the state as MessagePack (`rmp-serde`, fields by name), the serde format of every
//! siloflow checkpoint; every f64 is stored as its 8 bytes, so a state reads back bit for bit.

use crate::error::{DemError, Result};
use crate::neighbor::BroadPhaseStats;

const MAGIC: &[u8; 14] = b"SILOFLOW-STATE";
const VERSION: u32 = 4;

/// Everything that evolves during a run (SI units as in [`crate::Particles`]).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct EngineState {
    /// Steps taken.
    pub steps: u64,
    /// Simulated time at step `steps_base`, s (the time step may change during a run, so the
    /// time is `time_base + (steps − steps_base) Δt`).
    pub time_base: f64,
    /// Step count at which the current time step took effect.
    pub steps_base: u64,
    /// Step of the last spatial sort.
    pub last_sort_step: u64,
    /// Broad-phase counters.
    pub rebuilds: u64,
    /// Spatial sorts so far.
    pub sorts: u64,
    /// Next id to assign.
    pub next_id: u32,
    /// Stable ids, in storage order.
    pub id: Vec<u32>,
    /// Positions, m.
    pub pos: Vec<[f64; 3]>,
    /// Velocities, m/s.
    pub vel: Vec<[f64; 3]>,
    /// Angular velocities (half step), rad/s.
    pub omega: Vec<[f64; 3]>,
    /// Forces of the last evaluation, N.
    pub force: Vec<[f64; 3]>,
    /// Torques of the last evaluation, N m.
    pub torque: Vec<[f64; 3]>,
    /// Radii, m.
    pub radius: Vec<f64>,
    /// Orientations (w, x, y, z); empty when not tracked.
    pub orientation: Vec<[f64; 4]>,
    /// Non-zero pair histories: (smaller id, larger id, ξ oriented from the smaller id), m.
    pub pair_history: Vec<(u32, u32, [f64; 3])>,
    /// Non-zero wall histories: (wall index, particle id, ξ), m.
    pub wall_history: Vec<(u32, u32, [f64; 3])>,
    /// Positions at the last neighbour-list build (empty if none was built), m.
    pub ref_pos: Vec<[f64; 3]>,
    /// Whether that list is still valid (false: the next step rebuilds).
    pub list_valid: bool,
    /// Whether `force`/`torque` hold the forces of the current state.
    pub forces_valid: bool,
}

impl EngineState {
    /// Broad-phase counters as stored.
    pub fn stats(&self) -> BroadPhaseStats {
        BroadPhaseStats {
            rebuilds: self.rebuilds,
            sorts: self.sorts,
            pairs: 0,
        }
    }

    /// The state as bytes: magic, version, MessagePack (see the module documentation).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(MAGIC.len() + 4 + 200 * self.id.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        // A struct of plain numbers and vectors always encodes.
        rmp_serde::encode::write_named(&mut out, self).expect("MessagePack encoding of the state");
        out
    }

    /// Parses bytes written by [`EngineState::to_bytes`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let bad = |what: &str| {
            DemError::invalid(
                "checkpoint",
                what,
                "a state written by this version of siloflow",
            )
        };
        if bytes.len() < MAGIC.len() + 4 || &bytes[..MAGIC.len()] != MAGIC {
            return Err(bad("not a siloflow state (bad magic)"));
        }
        let at = MAGIC.len();
        let version = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
        if version != VERSION {
            return Err(bad(&format!(
                "format version {version} (this version reads format {VERSION} only; finish the run with the version that wrote it, or start it anew)"
            )));
        }
        let mut body = &bytes[at + 4..];
        let s: EngineState = rmp_serde::from_read(&mut body).map_err(|e| {
            DemError::invalid(
                "checkpoint",
                format!("truncated or corrupt ({e})"),
                "a complete state file",
            )
        })?;
        if !body.is_empty() {
            return Err(bad("trailing bytes"));
        }
        s.check_lengths()
            .map_err(|()| bad("arrays of different lengths"))?;
        Ok(s)
    }

    /// Whether the per-particle arrays have one entry per particle.
    fn check_lengths(&self) -> std::result::Result<(), ()> {
        let n = self.id.len();
        let same = [
            self.pos.len(),
            self.vel.len(),
            self.omega.len(),
            self.force.len(),
            self.torque.len(),
            self.radius.len(),
        ]
        .iter()
        .all(|&l| l == n)
            && (self.orientation.is_empty() || self.orientation.len() == n)
            && (self.ref_pos.is_empty() || self.ref_pos.len() == n);
        if same {
            Ok(())
        } else {
            Err(())
        }
    }
}
