//! Checkpoint and settled-state files: one versioned container for the driver's state and the
//! engine's state ([`dem_core::EngineState`]), in one serde format.
//!
//! Layout: the magic `SILOFLOW-CHECKPOINT`, the container format (u32, little endian), then one
//! MessagePack document (`rmp-serde`, fields by name) `{driver, engine}`. Every f64 is stored as
//! its 8 bytes, so a resumed run continues bit for bit. A file of another format (an older
//! siloflow's) is refused with a message saying so, never misread. Files are written to a
//! temporary name and renamed, so a crash never leaves a half-written checkpoint.

use super::RunError;
use crate::files;
use dem_core::EngineState;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::Path;

const MAGIC: &[u8; 19] = b"SILOFLOW-CHECKPOINT";
/// The container format this version writes and reads.
pub const FORMAT: u32 = 3;

/// The document of a checkpoint file.
#[derive(Serialize)]
struct Document<'a, T> {
    driver: &'a T,
    engine: &'a EngineState,
}

/// The same, read back.
#[derive(Deserialize)]
struct Owned<T> {
    driver: T,
    engine: EngineState,
}

/// Writes `driver` and `engine` to `path` atomically.
pub fn write<T: Serialize>(path: &Path, driver: &T, engine: &EngineState) -> Result<(), RunError> {
    let mut bytes = Vec::with_capacity(MAGIC.len() + 4 + 200 * engine.id.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&FORMAT.to_le_bytes());
    rmp_serde::encode::write_named(&mut bytes, &Document { driver, engine })
        .map_err(|e| RunError::Failed(format!("serialising the checkpoint: {e}")))?;
    files::write_bytes_atomic(path, &bytes)?;
    Ok(())
}

/// Reads a file written by [`write`]; `what` names it in errors ("resume from", "open").
pub fn read<T: DeserializeOwned>(path: &Path, what: &str) -> Result<(T, EngineState), RunError> {
    let bytes = std::fs::read(path)
        .map_err(|e| RunError::Input(format!("cannot {what} {}: {e}", path.display())))?;
    let refuse = |why: String| RunError::Input(format!("cannot {what} {}: {why}", path.display()));
    if bytes.len() < MAGIC.len() + 4 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(refuse(format!(
            "not a siloflow checkpoint of format {FORMAT} (an older siloflow's checkpoint, or another file); finish that run with the version that wrote it, or start it anew"
        )));
    }
    let at = MAGIC.len();
    let format = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    if format != FORMAT {
        return Err(refuse(format!(
            "checkpoint format {format}, this version reads format {FORMAT} only; finish that run with the version that wrote it, or start it anew"
        )));
    }
    let mut body = &bytes[at + 4..];
    let doc: Owned<T> = rmp_serde::from_read(&mut body)
        .map_err(|e| refuse(format!("truncated or unreadable ({e})")))?;
    if !body.is_empty() {
        return Err(refuse("trailing bytes after the checkpoint".into()));
    }
    Ok((doc.driver, doc.engine))
}

/// The wall clock behind `output.checkpoint_wall_interval`: the system's, or a stepping clock
/// that advances a fixed number of seconds at every reading (tests: checkpoints by wall time
/// without depending on how fast the machine is).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum WallClock {
    /// The monotonic system clock.
    #[default]
    System,
    /// Each reading is this many seconds (finite, > 0) after the previous one.
    Stepping(f64),
}

/// Wall time since the last checkpoint, on a [`WallClock`].
#[derive(Debug, Clone)]
pub struct CheckpointTimer {
    clock: WallClock,
    since: std::time::Instant,
    readings: u64,
}

impl CheckpointTimer {
    /// A timer started now.
    pub fn new(clock: WallClock) -> Self {
        CheckpointTimer {
            clock,
            since: std::time::Instant::now(),
            readings: 0,
        }
    }

    /// Whether at least `interval` seconds (> 0; 0 turns the rule off) have passed since the
    /// last [`CheckpointTimer::reset`]. Each call is one reading of the clock.
    pub fn due(&mut self, interval: f64) -> bool {
        if interval <= 0.0 {
            return false;
        }
        let elapsed = match self.clock {
            WallClock::System => self.since.elapsed().as_secs_f64(),
            WallClock::Stepping(step) => {
                self.readings += 1;
                self.readings as f64 * step
            }
        };
        elapsed >= interval
    }

    /// Restarts the count: a checkpoint was written now.
    pub fn reset(&mut self) {
        self.since = std::time::Instant::now();
        self.readings = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stepping_clock_is_due_every_interval_over_step_readings() {
        let mut t = CheckpointTimer::new(WallClock::Stepping(2.0));
        let due: Vec<bool> = (0..6).map(|_| t.due(5.0)).collect();
        assert_eq!(due, [false, false, true, true, true, true]);
        t.reset();
        assert!(!t.due(5.0) && !t.due(5.0) && t.due(5.0));
        assert!(!t.due(0.0), "an interval of 0 turns the rule off");
    }

    #[test]
    fn the_system_clock_is_not_due_before_its_interval() {
        let mut t = CheckpointTimer::new(WallClock::System);
        assert!(!t.due(3600.0));
    }
}
