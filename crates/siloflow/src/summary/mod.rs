//! The run summary as types: `run.json` ([`RunSummary`], a discharge) and `fill.json`
//! ([`FillSummary`], a fill), how each ended ([`RunStatus`]), and the reader that also reads the
//! files earlier siloflows wrote.
//!
//! Both files carry `format` ([`FORMAT`]). Format 1, the files without the key, wrote the
//! status as one sentence and lacked keys added since; [`RunSummary::from_json`] reads them
//! as format 2 (the sentence split into `status` and `status_detail`, an absent section as
//! None). A file of a later format is refused.

mod results;
mod sections;
mod status;

pub use results::{FluxDecomposition, ProfileSe, Results, SteadyState, Term, WindowResults};
pub use sections::{
    Build, EnergyAtEnd, EnergyBudget, ErrorBudget, GuardRecord, PhaseWallTimes, Phases, Steadiness,
    SteadinessFlag, TimingRecord, WindowSteadiness,
};
pub use status::{Outcome, RunStatus};

use crate::run::fill::FillReport;
use crate::run::fill::StageLog;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The format of the `run.json` and `fill.json` this siloflow writes.
pub const FORMAT: u32 = 2;

/// What both files begin with: the format, the program that wrote it, and how the run ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// The file's format ([`FORMAT`]).
    pub format: u32,
    /// The siloflow that wrote it.
    pub siloflow_version: String,
    #[serde(default)]
    pub build: Build,
    /// Whether the run reached its end (a discharge finished or clogged, a fill settled).
    pub complete: bool,
    /// How it ended, and the particulars (the clog's times, the guard's reason, …).
    pub status: RunStatus,
    pub status_detail: Option<String>,
}

impl Header {
    /// The header this siloflow writes for a run that ended so.
    pub fn now(complete: bool, outcome: Outcome) -> Self {
        Header {
            format: FORMAT,
            siloflow_version: env!("CARGO_PKG_VERSION").into(),
            build: crate::provenance::build(),
            complete,
            status: outcome.status,
            status_detail: outcome.detail,
        }
    }
}

/// `run.json`: what a discharge run measured and what it cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    #[serde(flatten)]
    pub header: Header,
    /// The scene as run, in the scene file's schema.
    pub scene: serde_json::Value,
    pub seed: u64,
    /// Threads of the last segment.
    pub threads: usize,
    /// Wall time and particle-steps over all segments, fill included.
    pub wall_time_s: f64,
    pub particle_steps: f64,
    pub particle_steps_per_s: f64,
    #[serde(default)]
    pub timing: TimingRecord,
    /// Simulated time at the end, s.
    pub simulated_time_s: f64,
    /// When the outlet opened, s (None: it has not).
    pub t_open_s: Option<f64>,
    /// The sampling window [t0, t1], s (None where not reached).
    pub sampling_window_s: [Option<f64>; 2],
    #[serde(default)]
    pub phases: Phases,
    /// The settled packing's report (None: the fill has not settled).
    pub fill: Option<FillReport>,
    /// The settled state this run was opened from (`--from`).
    pub opened_from: Option<String>,
    /// The fill's own cost.
    #[serde(default)]
    pub fill_wall_time_s: f64,
    #[serde(default)]
    pub fill_particle_steps: f64,
    /// Crossings in the window, either direction, of them upward, and down minus up.
    pub crossings_in_window: u64,
    #[serde(default)]
    pub upward_crossings_in_window: u64,
    #[serde(default)]
    pub net_crossings_in_window: i64,
    /// Spheres re-inserted at the top.
    pub reinsertions: u64,
    /// Spheres and distinct ids at the end (equal: no id is lost or doubled).
    pub particles_at_end: u64,
    pub distinct_ids_at_end: u64,
    pub results: Results,
    pub steadiness: Option<Steadiness>,
    pub error_budget: Option<ErrorBudget>,
    pub guard: Option<GuardRecord>,
    pub energy_at_end: Option<EnergyAtEnd>,
}

/// `fill.json`: what a fill left and what it cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FillSummary {
    #[serde(flatten)]
    pub header: Header,
    pub seed: u64,
    pub threads: usize,
    pub simulated_time_s: f64,
    pub wall_time_s: f64,
    pub particle_steps: f64,
    pub particle_steps_per_s: f64,
    /// The fill's stages, in order.
    pub stages: Vec<StageLog>,
    #[serde(default)]
    pub timing: TimingRecord,
    /// The settled packing's report (None: not settled).
    pub report: Option<FillReport>,
    pub guard: Option<GuardRecord>,
}

/// The error of reading a summary: the file and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SummaryError(pub String);

impl std::fmt::Display for SummaryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SummaryError {}

/// A format-1 or format-2 summary as format 2, or why not.
fn upgrade(mut v: serde_json::Value, what: &str) -> Result<serde_json::Value, SummaryError> {
    let err = |m: String| SummaryError(format!("{what}: {m}"));
    let obj = v
        .as_object_mut()
        .ok_or_else(|| err("not a JSON object".into()))?;
    let format = match obj.get("format") {
        None => 1,
        Some(f) => f
            .as_u64()
            .and_then(|f| u32::try_from(f).ok())
            .ok_or_else(|| err(format!("format = {f}: allowed 1 to {FORMAT}")))?,
    };
    if format == 0 || format > FORMAT {
        return Err(err(format!(
            "format = {format}: allowed 1 to {FORMAT} (a later siloflow wrote it)"
        )));
    }
    if format == 1 {
        let sentence = obj
            .get("status")
            .and_then(|s| s.as_str())
            .ok_or_else(|| err("status: missing or not a string".into()))?;
        let (status, detail) = RunStatus::from_sentence(sentence).ok_or_else(|| {
            err(format!(
                "status = {sentence:?}: not a status any siloflow wrote (finished, settled, stopped early, interrupted, clogged, stopped by the guard)"
            ))
        })?;
        obj.insert("status".into(), serde_json::to_value(status).unwrap());
        obj.insert(
            "status_detail".into(),
            serde_json::to_value(detail).unwrap(),
        );
        obj.insert("format".into(), FORMAT.into());
    }
    Ok(v)
}

fn parse<T: DeserializeOwned>(v: serde_json::Value, what: &str) -> Result<T, SummaryError> {
    let v = upgrade(v, what)?;
    serde_json::from_value(v).map_err(|e| SummaryError(format!("{what}: {e}")))
}

fn read_file(path: &Path) -> Result<serde_json::Value, SummaryError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| SummaryError(format!("reading {}: {e}", path.display())))?;
    serde_json::from_str(&text)
        .map_err(|e| SummaryError(format!("{}: invalid JSON ({e})", path.display())))
}

/// What `run.json` and `fill.json` share: the reader of any format, the writer, the status
/// sentence.
pub trait SummaryFile: Serialize + DeserializeOwned {
    /// The file's name, for the errors of [`Self::from_json`].
    const FILE: &'static str;

    /// The format, the program, how the run ended.
    fn header(&self) -> &Header;

    /// How the run ended, and the particulars.
    fn outcome(&self) -> Outcome {
        let h = self.header();
        Outcome::new(h.status, h.status_detail.clone())
    }

    /// A summary of any format as this type.
    fn from_json(v: serde_json::Value) -> Result<Self, SummaryError> {
        parse(v, Self::FILE)
    }

    /// Reads the summary at `path`.
    fn read(path: &Path) -> Result<Self, SummaryError> {
        parse(read_file(path)?, &path.display().to_string())
    }

    /// The summary as JSON.
    fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("a summary is JSON")
    }

    /// The status as one sentence ("clogged: no sphere left …").
    fn status_sentence(&self) -> String {
        self.outcome().sentence()
    }
}

impl SummaryFile for RunSummary {
    const FILE: &'static str = "run.json";

    fn header(&self) -> &Header {
        &self.header
    }
}

impl SummaryFile for FillSummary {
    const FILE: &'static str = "fill.json";

    fn header(&self) -> &Header {
        &self.header
    }
}

/// `x` where finite, None otherwise: how a summary writes a value that may be undefined.
pub fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// What a run returns: the summary of a discharge or of a fill.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)] // one per run, returned once: not worth a box
pub enum Summary {
    /// `run.json`.
    Run(RunSummary),
    /// `fill.json`.
    Fill(FillSummary),
}

/// Reads a number, or null as NaN: for an f64 that serde_json writes as null when it is not
/// finite.
pub fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    /// The summaries under `results/`, written by earlier siloflows (format 1).
    fn committed(name: &str) -> Vec<PathBuf> {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../results");
        let mut found = Vec::new();
        let mut dirs = vec![root];
        while let Some(d) = dirs.pop() {
            for e in std::fs::read_dir(&d).unwrap().flatten() {
                let p = e.path();
                if p.is_dir() {
                    dirs.push(p);
                } else if p.file_name().is_some_and(|f| f == name) {
                    found.push(p);
                }
            }
        }
        found.sort();
        found
    }

    /// Every committed `run.json` and `fill.json` reads, and writes back as a file that reads
    /// as the same summary.
    #[test]
    fn the_committed_summaries_of_earlier_formats_read() {
        let runs = committed("run.json");
        assert!(runs.len() >= 10, "{} run.json under results/", runs.len());
        for p in runs {
            let s = RunSummary::read(&p).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(s.header.format, FORMAT);
            assert_eq!(
                RunSummary::from_json(s.to_json()).unwrap(),
                s,
                "{}",
                p.display()
            );
        }
        let fills = committed("fill.json");
        assert!(!fills.is_empty());
        for p in fills {
            let s = FillSummary::read(&p).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(
                FillSummary::from_json(s.to_json()).unwrap(),
                s,
                "{}",
                p.display()
            );
        }
    }
}
