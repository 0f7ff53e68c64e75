//! The driver's part of a checkpoint: the phase and the study ([`Phase`], [`Study`]) flattened
//! into the record every checkpoint of container format 3 holds ([`super::checkpoint`]), so a
//! checkpoint written by any siloflow of that format resumes.
//!
//! The record keeps its layout as it was written: fields by name, each phase's clock in the
//! fields `stage_start`, `fill_now`, `t_open`, `t_sample`, `t_stop`, `next_check`,
//! `next_snapshot` and `next_fine` (the ones a phase does not use hold a filler: null for a
//! time not yet reached, `f64::MAX` for an event never due), and each crossing as a 9-element
//! array. Conversion to the typed phase refuses a record whose phase lacks its own times.

use super::phase::{Filling, Phase, Sampling, Transient, Window};
use super::study::{FillRecord, PhaseLog, SnapshotRec, Study};
use super::timing::Timing;
use super::RunError;
use crate::guard::GuardState;
use crate::scene::FillStage;
use crate::summary::Outcome;
use dem_sampling as ds;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The phase as the record names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
enum PhaseTag {
    /// Pouring and settling with the outlet closed, in stage `stage` of the fill.
    Fill {
        /// Index into [`crate::scene::Silo::fill_stages`].
        stage: u32,
    },
    /// Outlet open, flow not yet sampled.
    Transient,
    /// Outlet open, sampling.
    Sampling,
    /// Finished.
    Done,
}

/// One crossing on the wire: time (s), id, x, y, r (m), vx, vy, vz (m/s), direction (+1 down,
/// −1 up).
///
/// A checkpoint of an older siloflow has 8-element arrays (downward crossings only) and reads as
/// direction +1, which is what those crossings were; a discharge checkpointed that way is still
/// refused on resume ([`Study::net_crossings`]), since its upward crossings before the
/// checkpoint were never recorded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "CrossingWire")]
struct CrossingRec(f64, u32, f64, f64, f64, f64, f64, f64, i8);

/// The layouts a [`CrossingRec`] is read from.
#[derive(Deserialize)]
#[serde(untagged)]
enum CrossingWire {
    Directed(f64, u32, f64, f64, f64, f64, f64, f64, i8),
    DownOnly(f64, u32, f64, f64, f64, f64, f64, f64),
}

impl From<CrossingWire> for CrossingRec {
    fn from(w: CrossingWire) -> Self {
        match w {
            CrossingWire::Directed(t, id, x, y, r, vx, vy, vz, d) => {
                CrossingRec(t, id, x, y, r, vx, vy, vz, d)
            }
            CrossingWire::DownOnly(t, id, x, y, r, vx, vy, vz) => {
                CrossingRec(t, id, x, y, r, vx, vy, vz, ds::DOWN)
            }
        }
    }
}

impl From<&ds::Crossing> for CrossingRec {
    fn from(c: &ds::Crossing) -> Self {
        CrossingRec(
            c.time,
            c.id as u32,
            c.x,
            c.y,
            c.r,
            c.vx,
            c.vy,
            c.vz,
            c.direction,
        )
    }
}

impl From<&CrossingRec> for ds::Crossing {
    fn from(c: &CrossingRec) -> Self {
        ds::Crossing {
            time: c.0,
            id: c.1 as u64,
            x: c.2,
            y: c.3,
            r: c.4,
            vx: c.5,
            vy: c.6,
            vz: c.7,
            direction: c.8,
        }
    }
}

fn never() -> f64 {
    f64::MAX
}

/// `f64::MAX` (never due) as None.
fn due(t: f64) -> Option<f64> {
    (t < f64::MAX).then_some(t)
}

/// The driver's record in a checkpoint (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct CheckpointRecord {
    phase: PhaseTag,
    fill_only: bool,
    stage_start: f64,
    #[serde(default)]
    fill_now: Option<FillStage>,
    t_open: Option<f64>,
    t_sample: Option<f64>,
    t_stop: Option<f64>,
    rng: [u64; 4],
    crossings: Vec<CrossingRec>,
    snapshots: Vec<SnapshotRec>,
    next_snapshot: f64,
    #[serde(default)]
    fine: Vec<SnapshotRec>,
    #[serde(default = "never")]
    next_fine: f64,
    next_check: f64,
    next_checkpoint: f64,
    next_particle_snapshot: f64,
    particle_snapshots: u32,
    reinsertions: u64,
    max_overlap_ratio: f64,
    wall_time: f64,
    particle_steps: f64,
    status: Option<String>,
    guard: GuardState,
    last_checkpoint: Option<f64>,
    log: PhaseLog,
    fill_report: serde_json::Value,
    fill_wall_time: f64,
    fill_particle_steps: f64,
    #[serde(default)]
    timing: Timing,
    from: Option<PathBuf>,
    #[serde(default)]
    net_crossings: bool,
}

/// A phase's clock in the record's fields.
struct Clock {
    tag: PhaseTag,
    stage_start: f64,
    fill_now: Option<FillStage>,
    t_open: Option<f64>,
    t_sample: Option<f64>,
    t_stop: Option<f64>,
    next_check: f64,
    next_snapshot: f64,
    next_fine: f64,
}

impl Clock {
    /// Every field a filler: 0 s, null for a time not reached, `f64::MAX` for an event never due.
    fn filler(tag: PhaseTag) -> Self {
        Clock {
            tag,
            stage_start: 0.0,
            fill_now: None,
            t_open: None,
            t_sample: None,
            t_stop: None,
            next_check: f64::MAX,
            next_snapshot: f64::MAX,
            next_fine: f64::MAX,
        }
    }
}

impl CheckpointRecord {
    /// The record of `phase` and `study`.
    pub fn of(phase: &Phase, study: &Study) -> Self {
        let max = f64::MAX;
        // Each phase's clock; the fields a phase does not use hold their fillers.
        let c = match phase {
            Phase::Fill(f) => Clock {
                tag: PhaseTag::Fill { stage: f.stage },
                stage_start: f.start,
                fill_now: f.ramp_now,
                ..Clock::filler(PhaseTag::Fill { stage: f.stage })
            },
            Phase::Transient(t) => Clock {
                t_open: Some(t.opened),
                next_check: t.next_check,
                ..Clock::filler(PhaseTag::Transient)
            },
            Phase::Sampling(s) => Clock {
                t_open: Some(s.opened),
                t_sample: Some(s.start),
                next_check: s.next_check,
                next_snapshot: s.next_snapshot,
                next_fine: s.next_fine.unwrap_or(max),
                ..Clock::filler(PhaseTag::Sampling)
            },
            Phase::Done(e) => Clock {
                t_open: e.opened,
                t_sample: e.sampled_from,
                t_stop: e.stopped,
                ..Clock::filler(PhaseTag::Done)
            },
        };
        let Clock {
            tag,
            stage_start,
            fill_now,
            t_open,
            t_sample,
            t_stop,
            next_check,
            next_snapshot,
            next_fine,
        } = c;
        let s = study;
        CheckpointRecord {
            phase: tag,
            fill_only: s.fill_only,
            stage_start,
            fill_now,
            t_open,
            t_sample,
            t_stop,
            rng: s.rng,
            crossings: s.crossings.iter().map(Into::into).collect(),
            snapshots: s.snapshots.clone(),
            next_snapshot,
            fine: s.fine.clone(),
            next_fine,
            next_check,
            next_checkpoint: s.next_checkpoint,
            next_particle_snapshot: s.next_particle_snapshot.unwrap_or(max),
            particle_snapshots: s.particle_snapshots,
            reinsertions: s.reinsertions,
            max_overlap_ratio: s.max_overlap_ratio,
            wall_time: s.wall_time,
            particle_steps: s.particle_steps,
            status: s.status.as_ref().map(Outcome::sentence),
            guard: s.guard.clone(),
            last_checkpoint: s.last_checkpoint,
            log: s.log.clone(),
            fill_report: s.fill.report.clone(),
            fill_wall_time: s.fill.wall_time,
            fill_particle_steps: s.fill.particle_steps,
            timing: s.timing,
            from: s.from.clone(),
            net_crossings: s.net_crossings,
        }
    }

    /// Adds the part of the running segment that the study's totals do not hold yet: the
    /// engine's stage times since `mark`, `wall_s` of wall time and `particle_steps`.
    pub fn add_segment(
        &mut self,
        engine: &dem_core::StepTimings,
        mark: &dem_core::StepTimings,
        wall_s: f64,
        particle_steps: f64,
    ) {
        self.timing.add_engine(engine, mark);
        self.wall_time += wall_s;
        self.particle_steps += particle_steps;
    }

    /// The phase and the study this record holds; refused (naming the missing field) when its
    /// phase lacks one of its own times.
    pub fn into_parts(self) -> Result<(Phase, Study), RunError> {
        let r = self;
        let need = |t: Option<f64>, field: &str| {
            t.ok_or_else(|| {
                RunError::Input(format!(
                    "unreadable checkpoint: its phase {:?} has no {field}",
                    r.phase
                ))
            })
        };
        let phase = match r.phase {
            PhaseTag::Fill { stage } => Phase::Fill(Filling {
                stage,
                start: r.stage_start,
                ramp_now: r.fill_now,
            }),
            PhaseTag::Transient => Phase::Transient(Transient {
                opened: need(r.t_open, "t_open")?,
                next_check: r.next_check,
            }),
            PhaseTag::Sampling => Phase::Sampling(Sampling {
                opened: need(r.t_open, "t_open")?,
                start: need(r.t_sample, "t_sample")?,
                next_check: r.next_check,
                next_snapshot: r.next_snapshot,
                next_fine: due(r.next_fine),
            }),
            PhaseTag::Done => Phase::Done(Window {
                opened: r.t_open,
                sampled_from: r.t_sample,
                stopped: r.t_stop,
            }),
        };
        // The status as a sentence (a format-1 run.json's), read back.
        let status = match &r.status {
            None => None,
            Some(s) => Some(Outcome::from_sentence(s).ok_or_else(|| {
                RunError::Input(format!(
                    "unreadable checkpoint: status = {s:?} is not a status any siloflow wrote"
                ))
            })?),
        };
        let study = Study {
            fill_only: r.fill_only,
            rng: r.rng,
            crossings: r.crossings.iter().map(Into::into).collect(),
            snapshots: r.snapshots,
            fine: r.fine,
            reinsertions: r.reinsertions,
            max_overlap_ratio: r.max_overlap_ratio,
            next_checkpoint: r.next_checkpoint,
            next_particle_snapshot: due(r.next_particle_snapshot),
            particle_snapshots: r.particle_snapshots,
            last_checkpoint: r.last_checkpoint,
            wall_time: r.wall_time,
            particle_steps: r.particle_steps,
            timing: r.timing,
            fill: FillRecord {
                report: r.fill_report,
                wall_time: r.fill_wall_time,
                particle_steps: r.fill_particle_steps,
            },
            status,
            guard: r.guard,
            log: r.log,
            from: r.from,
            net_crossings: r.net_crossings,
        };
        Ok((phase, study))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Silo;

    /// A crossing is stored as a 9-element array; the 8-element one of an older checkpoint
    /// (downward crossings only) reads as a downward crossing; anything else is refused. The
    /// values round-trip bit for bit (the JSON keeps every f64).
    #[test]
    fn crossing_records_read_both_layouts() {
        let c = CrossingRec(1.25, 7, 0.1, -0.2, 0.3, 0.4, -0.5, 0.6, ds::UP);
        let text = serde_json::to_string(&c).unwrap();
        assert_eq!(text, "[1.25,7,0.1,-0.2,0.3,0.4,-0.5,0.6,-1]");
        assert_eq!(serde_json::from_str::<CrossingRec>(&text).unwrap(), c);
        let old: CrossingRec = serde_json::from_str("[1.25,7,0.1,-0.2,0.3,0.4,-0.5,-0.6]").unwrap();
        assert_eq!(
            old,
            CrossingRec(1.25, 7, 0.1, -0.2, 0.3, 0.4, -0.5, -0.6, ds::DOWN)
        );
        assert!(serde_json::from_str::<CrossingRec>("[1.25,7,0.1]").is_err());
        let d: ds::Crossing = (&c).into();
        assert_eq!((d.direction, d.vz), (ds::UP, 0.6));
        assert_eq!(CrossingRec::from(&d), c);
    }

    fn scene() -> Silo {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/tiny_R04.toml");
        Silo::from_toml(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    /// Every phase goes through the record and back unchanged, its unused clock fields holding
    /// the fillers the module doc names.
    #[test]
    fn every_phase_round_trips_through_the_record() {
        let s = scene();
        let mut study = Study::new(&s, false);
        study.crossings.push(ds::Crossing {
            time: 2.5,
            id: 3,
            x: 0.01,
            y: -0.02,
            r: 0.0223606797749979,
            vx: 0.1,
            vy: 0.2,
            vz: -1.3,
            direction: ds::DOWN,
        });
        let phases = [
            Phase::Fill(Filling {
                stage: 1,
                start: 0.4,
                ramp_now: Some(FillStage { kn: 1e5, dt: 2e-5 }),
            }),
            Phase::Transient(Transient {
                opened: 1.5,
                next_check: 1.6,
            }),
            Phase::Sampling(Sampling {
                opened: 1.5,
                start: 2.5,
                next_check: 2.6,
                next_snapshot: 2.6,
                next_fine: None,
            }),
            Phase::Sampling(Sampling {
                opened: 1.5,
                start: 2.5,
                next_check: 2.6,
                next_snapshot: 2.6,
                next_fine: Some(2.525),
            }),
            Phase::Done(Window {
                opened: Some(1.5),
                sampled_from: Some(2.5),
                stopped: Some(4.5),
            }),
        ];
        for phase in phases {
            let r = CheckpointRecord::of(&phase, &study);
            let bytes = rmp_serde::to_vec_named(&r).unwrap();
            let back: CheckpointRecord = rmp_serde::from_slice(&bytes).unwrap();
            assert_eq!(back, r);
            let (p, st) = back.into_parts().unwrap();
            assert_eq!((p, st), (phase, study.clone()));
        }
        let fill = CheckpointRecord::of(&Phase::Fill(Filling::first()), &study);
        assert_eq!((fill.t_open, fill.next_check), (None, f64::MAX));
    }

    /// A discharge record without its opening time is refused, naming the field.
    #[test]
    fn a_discharge_record_without_its_opening_is_refused() {
        let s = scene();
        let mut r = CheckpointRecord::of(
            &Phase::Transient(Transient {
                opened: 1.0,
                next_check: 1.1,
            }),
            &Study::new(&s, false),
        );
        r.t_open = None;
        let e = r.into_parts().unwrap_err().to_string();
        assert!(e.contains("Transient") && e.contains("t_open"), "{e}");
    }
}
