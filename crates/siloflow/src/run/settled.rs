//! The two instantaneous phases between the fill and the discharge.
//!
//! * **Settle**: the fill's last stage has met its rule; the settled state is taken (the
//!   particles and their contact history, the fill report, the fill's log and costs), and
//!   `siloflow fill` writes it (`settled.bin`, `settled.parquet`).
//! * **Open**: the hole opens on a settled state, freshly taken or read back (`siloflow run
//!   --from`); both go through the same restore ([`open`]), so they give the same bits.

use super::driver::Driver;
use super::phase::{Phase, Transient, Window};
use super::study::{PhaseLog, Study};
use super::{
    checkpoint, engine_config, fill, write_particles, RunError, REINSERT_STREAM, SETTLED_STATE,
    SETTLED_TABLE,
};
use crate::guard::GuardState;
use crate::rng::Rng;
use crate::scene::Silo;
use dem_core::{EngineState, Simulation};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What a settled state carries besides the engine state (`settled.bin`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct Settled {
    /// The scene that was filled (its fill-relevant sections must match the run's).
    pub scene: Silo,
    /// The fill report.
    pub report: serde_json::Value,
    /// Which rule ended each stage.
    pub log: PhaseLog,
    /// The guard's state at the end of the fill.
    pub guard: GuardState,
    /// Largest overlap ratio seen during the fill.
    pub max_overlap_ratio: f64,
    /// Wall time and particle-steps of the fill.
    pub wall_time: f64,
    pub particle_steps: f64,
}

/// The settled state in `settled`, refused with the differing field named unless it was filled
/// for `scene` (the same particles, material, container, gravity and fill).
pub(super) fn read_settled(
    scene: &Silo,
    settled: &Path,
) -> Result<(Settled, EngineState), RunError> {
    let (s, engine): (Settled, EngineState) =
        checkpoint::read(&settled.join(SETTLED_STATE), "open the settled state")?;
    if let Some(why) = fill_mismatch(&s.scene, scene) {
        return Err(RunError::Input(format!(
            "cannot open the settled state in {}: {why} (a settled state opens only scenes with the same particles, material, container, gravity and fill)",
            settled.display()
        )));
    }
    Ok((s, engine))
}

/// The first field that differs between the fill-relevant parts of two scenes, as
/// "field = a here, b there".
fn fill_mismatch(filled: &Silo, scene: &Silo) -> Option<String> {
    let part = |s: &Silo| {
        serde_json::json!({
            "gravity": s.gravity,
            "particles": s.particles,
            "material": s.material,
            "container": s.container,
            "fill": s.fill,
        })
    };
    fn diff(path: &str, a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
        match (a, b) {
            (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                x.keys().chain(y.keys()).find_map(|k| {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    let null = serde_json::Value::Null;
                    diff(&p, x.get(k).unwrap_or(&null), y.get(k).unwrap_or(&null))
                })
            }
            _ if a != b => Some(format!(
                "{path} = {b} in the scene, {a} in the settled state"
            )),
            _ => None,
        }
    }
    diff("", &part(filled), &part(scene))
}

/// The discharge's start from a settled state: the simulation restored with the scene's open
/// outlet, material and Δt; the transient's clock; `study` given the fill's report, log, guard
/// and costs and the re-insertions' random stream.
pub(super) fn open(
    scene: &Silo,
    s: &Settled,
    engine: &EngineState,
    threads: usize,
    mut study: Study,
) -> Result<(Transient, Study, Simulation), RunError> {
    let sim = Simulation::from_state(engine_config(scene, None), threads, engine)?;
    let now = sim.time();
    let transient = Transient {
        opened: now,
        next_check: now + scene.sampling.flow_interval,
    };
    study.rng = Rng::new(scene.run.seed ^ REINSERT_STREAM).state();
    study.fill.report = s.report.clone();
    study.log.fill = s.log.fill.clone();
    study.log.wall_fill_s = s.log.wall_fill_s;
    study.guard = s.guard.clone();
    study.max_overlap_ratio = s.max_overlap_ratio;
    study.fill.wall_time = s.wall_time;
    study.fill.particle_steps = s.particle_steps;
    Ok((transient, study, sim))
}

impl Driver<'_> {
    /// Settle: the settled state of this moment (the fill's last stage has met its rule at
    /// kinetic energy `ke` J per particle), its report logged, this segment's costs closed.
    pub(super) fn settle(&mut self, ke: f64) -> Result<(Settled, EngineState), RunError> {
        let scene = self.scene;
        let now = self.sim.time();
        // Count the time from here at the scene's Δt (the restore may use another Δt).
        self.sim.set_time_step(self.sim.config().dt)?;
        let report = fill::report(&self.sim, scene);
        for w in &report.warnings {
            self.progress.log(format!("warning: {w}"));
        }
        self.progress.log(format!(
            "settled at t = {now:.3} s (kinetic energy {ke:.2e} J per particle): top z = {:.4} m, bulk phi = {:.4}, largest overlap {:.2e} r_p",
            report.column_top_m,
            report.bulk_phi.unwrap_or(f64::NAN),
            report.max_overlap_over_radius,
        ));
        self.close_segment();
        let s = Settled {
            scene: scene.clone(),
            report: serde_json::to_value(&report).map_err(|e| RunError::Failed(e.to_string()))?,
            log: self.study.log.clone(),
            guard: self.study.guard.clone(),
            max_overlap_ratio: self.study.max_overlap_ratio,
            wall_time: self.study.wall_time,
            particle_steps: self.study.particle_steps,
        };
        self.study.fill.report = s.report.clone();
        Ok((s, self.sim.state()))
    }

    /// `siloflow fill` ends here: the settled state and its table are written.
    pub(super) fn write_settled(
        &mut self,
        s: &Settled,
        engine: &EngineState,
    ) -> Result<(), RunError> {
        let out = &self.opts.out;
        checkpoint::write(&out.join(SETTLED_STATE), s, engine)?;
        write_particles(&out.join(SETTLED_TABLE), &self.sim)?;
        self.phase = Phase::Done(Window::default());
        Ok(())
    }

    /// Open: the outlet opens on the state just settled, through the restore `run --from` uses.
    pub(super) fn open_outlet(
        &mut self,
        s: &Settled,
        engine: &EngineState,
    ) -> Result<(), RunError> {
        let now = self.sim.time();
        let fresh = self.study.after_fill(self.scene);
        let (transient, study, sim) = open(self.scene, s, engine, self.threads, fresh)?;
        self.phase = Phase::Transient(transient);
        self.study = study;
        self.sim = sim;
        self.restart_counts();
        self.progress.log(format!("outlet open at t = {now:.3} s"));
        Ok(())
    }
}
