//! Where a run's wall time goes (`timing` in `run.json` and `fill.json`): the engine's pipeline
//! stages ([`dem_core::StepTimings`]) and the driver's own work between the engine's chunks.
//!
//! The totals are summed over every segment of a resumed run (they are checkpointed with the
//! driver's state). `other_s` is the wall time no stage accounts for: the opening, restores,
//! the final tables, and the loop itself.

use dem_core::StepTimings;
use serde::{Deserialize, Serialize};

/// Accumulated wall time per stage of a run, s (the relocation counts are numbers).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Timing {
    /// Particle–particle contacts: detection, force kernel, fixed-order gather.
    pub pairs_s: f64,
    /// Neighbour-list and wall-list builds (with the spatial sort).
    pub neighbor_s: f64,
    /// Wall contacts.
    pub walls_s: f64,
    /// Velocity Verlet and the rotation update.
    pub integrate_s: f64,
    /// Outlet crossings, found before every step.
    pub crossings_s: f64,
    /// Re-insertion of fallen spheres onto the free surface, after every step.
    pub reinsertion_s: f64,
    /// Packing snapshots of the sampling prism (volume fraction).
    pub packing_s: f64,
    /// The run-time guard's checks (energy, overlap, health).
    pub guard_s: f64,
    /// Particle snapshots and checkpoints written during the run.
    pub output_s: f64,
    /// Re-insertions that kept the neighbour list, and those that forced a rebuild.
    pub relocations_in_place: u64,
    /// See [`Timing::relocations_in_place`].
    pub relocations_rebuilt: u64,
}

impl Timing {
    /// Adds the engine's time since `mark` (both from the same simulation).
    pub fn add_engine(&mut self, now: &StepTimings, mark: &StepTimings) {
        self.pairs_s += now.pairs_s - mark.pairs_s;
        self.neighbor_s += now.neighbor_s - mark.neighbor_s;
        self.walls_s += now.walls_s - mark.walls_s;
        self.integrate_s += now.integrate_s - mark.integrate_s;
        self.crossings_s += now.observe_before_s - mark.observe_before_s;
        self.reinsertion_s += now.observe_after_s - mark.observe_after_s;
        self.relocations_in_place += now.relocations_in_place - mark.relocations_in_place;
        self.relocations_rebuilt += now.relocations_rebuilt - mark.relocations_rebuilt;
    }

    /// The timed stages' total, s.
    pub fn timed_s(&self) -> f64 {
        self.pairs_s
            + self.neighbor_s
            + self.walls_s
            + self.integrate_s
            + self.crossings_s
            + self.reinsertion_s
            + self.packing_s
            + self.guard_s
            + self.output_s
    }

    /// The breakdown for `run.json`: each stage in seconds and as a fraction of `wall_time_s`,
    /// and `other_s` for the rest.
    pub fn record(&self, wall_time_s: f64) -> crate::summary::TimingRecord {
        let w = wall_time_s.max(1e-300);
        let other = (wall_time_s - self.timed_s()).max(0.0);
        let stages = [
            ("pairs", self.pairs_s),
            ("neighbor", self.neighbor_s),
            ("walls", self.walls_s),
            ("integrate", self.integrate_s),
            ("crossings", self.crossings_s),
            ("reinsertion", self.reinsertion_s),
            ("packing", self.packing_s),
            ("guard", self.guard_s),
            ("output", self.output_s),
            ("other", other),
        ];
        crate::summary::TimingRecord {
            seconds: stages.iter().map(|&(k, v)| (format!("{k}_s"), v)).collect(),
            fraction_of_wall: stages
                .iter()
                .map(|&(k, v)| (k.to_string(), v / w))
                .collect(),
            relocations_in_place: self.relocations_in_place,
            relocations_rebuilt: self.relocations_rebuilt,
        }
    }
}
