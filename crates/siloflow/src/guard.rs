//! The run-time guard: cheap checks every `guard.interval_steps` steps that tell a sane run
//! from a failing one, each crossing of a threshold recorded in `run.json`.
//!
//! * **Overlap**: the largest overlap over pairs and walls as a fraction of the smaller radius.
//!   The linear law models small overlaps; above ~0.1 r_p the contact is too soft for the impact
//!   speeds (k_n too small or the spheres too fast). Default threshold 0.2, action `warn`.
//! * **Energy growth without input**: a granular flow only dissipates, so between two checks
//!   the total energy E = K + U_grav + U_elastic may grow by no more than what re-insertion
//!   booked in (ΔE_in = m g·(x_old − x_new) − ½ m v² − ½ I ω² per re-inserted sphere). Growth
//!   beyond `energy_growth` × N m g d (lifting every sphere by one diameter) means an unstable
//!   integration. Default 0.01, action `stop`.
//! * **Non-finite values** (NaN/inf position, velocity or spin; the engine detects them itself
//!   every `Safeguards::health_interval` steps): always stop, naming the step, the particle and
//!   the last checkpoint.

use dem_core::{Health, Simulation};
use serde::{Deserialize, Serialize};

/// What to do when a threshold is crossed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Action {
    /// Record the event, print a warning once per kind, go on.
    Warn,
    /// Record the event and stop the run (exit code 1, `run.json` written with the event).
    Stop,
}

/// The `[guard]` section of a scene (every key optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GuardSection {
    /// Steps between checks (≥ 1).
    #[serde(default = "default_interval")]
    pub interval_steps: u64,
    /// Largest overlap accepted, as a fraction of the particle radius (> 0).
    #[serde(default = "default_max_overlap")]
    pub max_overlap: f64,
    /// Action when the overlap threshold is crossed.
    #[serde(default = "default_warn")]
    pub on_overlap: Action,
    /// Largest unexplained energy growth between two checks, as a fraction of N m g d (> 0).
    #[serde(default = "default_energy_growth")]
    pub energy_growth: f64,
    /// Action when the energy grows without input.
    #[serde(default = "default_stop")]
    pub on_energy_growth: Action,
}

fn default_interval() -> u64 {
    100
}
fn default_max_overlap() -> f64 {
    0.2
}
fn default_energy_growth() -> f64 {
    0.01
}
fn default_warn() -> Action {
    Action::Warn
}
fn default_stop() -> Action {
    Action::Stop
}

impl Default for GuardSection {
    fn default() -> Self {
        GuardSection {
            interval_steps: default_interval(),
            max_overlap: default_max_overlap(),
            on_overlap: default_warn(),
            energy_growth: default_energy_growth(),
            on_energy_growth: default_stop(),
        }
    }
}

impl GuardSection {
    /// Validates the section: returns (field, value, allowed) of the first bad entry.
    pub fn invalid_entry(&self) -> Option<(&'static str, String, &'static str)> {
        if self.interval_steps == 0 {
            return Some(("guard.interval_steps", "0".into(), "an integer >= 1"));
        }
        if !(self.max_overlap.is_finite() && self.max_overlap > 0.0) {
            return Some((
                "guard.max_overlap",
                self.max_overlap.to_string(),
                "a finite fraction of the radius > 0",
            ));
        }
        if !(self.energy_growth.is_finite() && self.energy_growth > 0.0) {
            return Some((
                "guard.energy_growth",
                self.energy_growth.to_string(),
                "a finite fraction of N m g d > 0",
            ));
        }
        None
    }
}

/// One kind of event, aggregated: when it first happened, how often, and the worst value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GuardEvent {
    /// `overlap`, `energy_growth` or `non_finite`.
    pub kind: String,
    /// What was done the first time (`warn` or `stop`).
    pub action: Action,
    /// Simulated time of the first occurrence, s.
    pub first_time_s: f64,
    /// Step of the first occurrence.
    pub first_step: u64,
    /// Checks at which it happened.
    pub count: u64,
    /// Worst value seen (overlap ratio, or growth as a fraction of N m g d); NaN (null in JSON)
    /// for an engine failure, which has none.
    #[serde(deserialize_with = "crate::summary::null_as_nan")]
    pub worst_value: f64,
    /// The threshold (NaN, null in JSON, for an engine failure).
    #[serde(deserialize_with = "crate::summary::null_as_nan")]
    pub threshold: f64,
    /// A sentence for people.
    pub message: String,
}

/// Guard state carried through a run (checkpointed with the driver).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct GuardState {
    /// Checks done.
    pub checks: u64,
    /// Step of the next check.
    pub next_step: u64,
    /// Total energy at the last check, J (None before the first).
    pub last_energy: Option<f64>,
    /// Energy booked in by re-insertion since the last check, J.
    pub pending_input: f64,
    /// Energy of the first check, J.
    pub initial_energy: Option<f64>,
    /// Energy booked in by re-insertion over the run, J.
    pub injected: f64,
    /// Largest growth beyond the booked input between two checks, J.
    pub max_unexplained_growth: f64,
    /// Events, one per kind.
    pub events: Vec<GuardEvent>,
}

/// The outcome of a check.
pub enum Verdict {
    /// Nothing crossed, or only warnings (returned for printing, first occurrence only).
    Go(Vec<String>),
    /// Stop the run with this reason.
    Stop(String),
}

impl GuardState {
    /// Books energy put in by the driver (re-insertion), J.
    pub fn book_input(&mut self, de: f64) {
        self.pending_input += de;
        self.injected += de;
    }

    /// Records an event; returns the message when it is new or stops the run.
    fn record(
        &mut self,
        kind: &str,
        action: Action,
        h: &Health,
        time: f64,
        (value, threshold): (f64, f64),
        message: String,
    ) -> Option<String> {
        if let Some(e) = self.events.iter_mut().find(|e| e.kind == kind) {
            e.count += 1;
            e.worst_value = e.worst_value.max(value);
            return (action == Action::Stop).then_some(message);
        }
        self.events.push(GuardEvent {
            kind: kind.into(),
            action,
            first_time_s: time,
            first_step: h.step,
            count: 1,
            worst_value: value,
            threshold,
            message: message.clone(),
        });
        Some(message)
    }

    /// Runs the checks if due. `energy_scale` is N m g d, J.
    pub fn check(&mut self, cfg: &GuardSection, sim: &Simulation, energy_scale: f64) -> Verdict {
        if sim.steps() < self.next_step {
            return Verdict::Go(Vec::new());
        }
        self.next_step = sim.steps() + cfg.interval_steps;
        self.checks += 1;
        let h = sim.health();
        let t = sim.time();
        let mut warnings = Vec::new();
        if let Some(nf) = h.non_finite {
            let msg = format!(
                "non-finite {} of particle id {} at step {} (t = {t:.6} s)",
                nf.quantity, nf.id, h.step
            );
            let _ = self.record(
                "non_finite",
                Action::Stop,
                &h,
                t,
                (f64::NAN, 0.0),
                msg.clone(),
            );
            return Verdict::Stop(msg);
        }
        if h.max_overlap_ratio > cfg.max_overlap {
            let msg = format!(
                "overlap of {:.3} r_p at t = {t:.4} s exceeds guard.max_overlap = {} (stiffen k_n or lower the impact speeds)",
                h.max_overlap_ratio, cfg.max_overlap
            );
            if let Some(m) = self.record(
                "overlap",
                cfg.on_overlap,
                &h,
                t,
                (h.max_overlap_ratio, cfg.max_overlap),
                msg,
            ) {
                match cfg.on_overlap {
                    Action::Stop => return Verdict::Stop(m),
                    Action::Warn => warnings.push(m),
                }
            }
        }
        let e = h.energy.total();
        self.initial_energy.get_or_insert(e);
        if let Some(prev) = self.last_energy {
            let growth = e - prev - self.pending_input;
            self.max_unexplained_growth = self.max_unexplained_growth.max(growth);
            let rel = growth / energy_scale;
            if rel > cfg.energy_growth {
                let msg = format!(
                    "energy grew by {growth:.4e} J ({rel:.3e} of N m g d) without input between t = {:.4} s and {t:.4} s, more than guard.energy_growth = {} (the integration is unstable: lower run.dt)",
                    t - cfg.interval_steps as f64 * sim.config().dt,
                    cfg.energy_growth
                );
                if let Some(m) = self.record(
                    "energy_growth",
                    cfg.on_energy_growth,
                    &h,
                    t,
                    (rel, cfg.energy_growth),
                    msg,
                ) {
                    match cfg.on_energy_growth {
                        Action::Stop => return Verdict::Stop(m),
                        Action::Warn => warnings.push(m),
                    }
                }
            }
        }
        self.last_energy = Some(e);
        self.pending_input = 0.0;
        Verdict::Go(warnings)
    }

    /// The `guard` entry of `run.json`.
    pub fn to_json(&self, cfg: &GuardSection) -> serde_json::Value {
        serde_json::json!({
            "interval_steps": cfg.interval_steps,
            "max_overlap": cfg.max_overlap,
            "on_overlap": cfg.on_overlap,
            "energy_growth": cfg.energy_growth,
            "on_energy_growth": cfg.on_energy_growth,
            "checks": self.checks,
            "events": self.events,
        })
    }
}
