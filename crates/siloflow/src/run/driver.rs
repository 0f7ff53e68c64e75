//! The driver: one simulation, the phase it is in, the study it carries, and the loop that
//! advances the phase chunk by chunk and makes its transitions ([`Driver::drive`]).

use super::checkpoint::{self, CheckpointTimer};
use super::finish::{self, Sampler};
use super::phase::{Advance, Halt, Phase, Sampling, Transition};
use super::progress::Progress;
use super::record::CheckpointRecord;
use super::study::Study;
use super::{RunError, RunOptions, CHECKPOINT};
use crate::guard::Verdict;
use crate::scene::Silo;
use crate::summary::SummaryFile;
use crate::summary::{Outcome, RunStatus, Summary};
use dem_core::{Simulation, StepTimings};
use std::sync::atomic::Ordering;
use std::time::Instant;

/// The phases' driver.
pub(super) struct Driver<'a> {
    pub scene: &'a Silo,
    pub opts: &'a RunOptions,
    pub threads: usize,
    pub phase: Phase,
    pub study: Study,
    pub sim: Simulation,
    pub sampler: Sampler,
    pub progress: Progress,
    /// Wall clock of this segment.
    pub t_wall: Instant,
    /// Wall time since the last checkpoint.
    pub checkpoint_timer: CheckpointTimer,
    /// The engine's step count when this segment (or its current simulation) began.
    pub steps_at_sim: u64,
    /// The engine's stage timings when they were last added to the study's.
    pub engine_mark: StepTimings,
}

impl<'a> Driver<'a> {
    pub fn new(
        scene: &'a Silo,
        opts: &'a RunOptions,
        threads: usize,
        (phase, study): (Phase, Study),
        sim: Simulation,
    ) -> Result<Self, RunError> {
        Ok(Driver {
            scene,
            opts,
            threads,
            phase,
            study,
            steps_at_sim: sim.steps(),
            engine_mark: sim.timings(),
            sim,
            sampler: Sampler::new(scene)?,
            progress: Progress::new(opts.progress),
            t_wall: Instant::now(),
            checkpoint_timer: CheckpointTimer::new(opts.wall_clock),
        })
    }

    /// Runs the phases from where they stand to the end, `--until` or an interrupt: each pass
    /// advances the phase by a chunk, makes its transition, then checks the guard and writes
    /// what output is due. Returns the summary.
    pub fn drive(mut self) -> Result<Summary, RunError> {
        let until = self.opts.until.unwrap_or(f64::INFINITY);
        let energy_scale = self.energy_scale();
        // A particle snapshot due now (t = 0 of a new run) is taken before the first step.
        self.outputs()?;
        let mut interrupted = false;
        while !self.phase.is_done() && self.sim.time() < until - 0.5 * self.sim.config().dt {
            if self.interrupted() {
                interrupted = true;
                break;
            }
            let wall0 = Instant::now();
            let running = self.phase;
            let transition = match self.advance(until) {
                Ok(t) => t,
                Err(Halt::Engine(reason)) => return Err(self.guard_stop(reason)),
                Err(Halt::Error(e)) => return Err(e),
            };
            match transition {
                Transition::Stay => {}
                Transition::NextStage(next) => self.phase = Phase::Fill(next),
                Transition::Settled { ke } => {
                    let (settled, engine) = self.settle(ke)?;
                    if self.study.fill_only {
                        self.write_settled(&settled, &engine)?;
                    } else {
                        self.open_outlet(&settled, &engine)?;
                    }
                }
                Transition::StartSampling { why, sampling } => {
                    self.start_sampling(why, sampling)?
                }
                Transition::EndSampling {
                    why,
                    ended,
                    clogged,
                } => {
                    self.log_now(format!("sampling ends ({why})"));
                    self.study.log.sampling = Some(why);
                    if let Some(message) = clogged {
                        self.clogged(message);
                    }
                    self.phase = Phase::Done(ended);
                }
                Transition::Clogged { message, ended } => {
                    self.clogged(message);
                    self.phase = Phase::Done(ended);
                }
            }
            self.bank_wall(&running, wall0.elapsed().as_secs_f64());
            self.check_guard(energy_scale)?;
            self.outputs()?;
            self.show_progress(until);
        }
        self.finish(interrupted)
    }

    /// Advances the running phase by one chunk.
    fn advance(&mut self, until: f64) -> Result<Transition, Halt> {
        let next_output = self.next_output_time();
        let mut a = Advance {
            scene: self.scene,
            sim: &mut self.sim,
            study: &mut self.study,
            sampler: &self.sampler,
            progress: &self.progress,
            interrupt: self.opts.interrupt.as_deref(),
            until,
            next_output,
        };
        match &mut self.phase {
            Phase::Fill(f) => f.advance(&mut a),
            Phase::Transient(t) => t.advance(&mut a),
            Phase::Sampling(s) => s.advance(&mut a),
            Phase::Done(_) => Ok(Transition::Stay),
        }
    }

    /// The sampling window opens now: its first packing snapshot is taken at once.
    fn start_sampling(&mut self, why: String, sampling: Sampling) -> Result<(), RunError> {
        self.log_now(format!("sampling starts ({why})"));
        self.study.log.transient = Some(why);
        let t0 = Instant::now();
        if let Some(s) = self.sampler.packing(&self.sim)? {
            self.study.snapshots.push(s);
        }
        self.study.timing.packing_s += t0.elapsed().as_secs_f64();
        self.phase = Phase::Sampling(sampling);
        Ok(())
    }

    /// The outlet clogged: the run ends with that status.
    fn clogged(&mut self, message: String) {
        self.progress
            .log(format!("warning: outlet clogged: {message}"));
        self.study.status = Some(Outcome::new(RunStatus::Clogged, Some(message)));
    }

    fn log_now(&self, what: String) {
        self.progress
            .log(format!("t = {:.3} s: {what}", self.sim.time()));
    }

    /// Energy scale of the guard: lifting every sphere by one diameter, J.
    fn energy_scale(&self) -> f64 {
        let s = self.scene;
        s.particles.count as f64
            * s.sphere_mass()
            * s.gravity().norm().max(1e-300)
            * 2.0
            * s.particles.radius
    }

    /// The run-time guard's check after a chunk: warnings are logged, a stop ends the run.
    fn check_guard(&mut self, energy_scale: f64) -> Result<(), RunError> {
        let t_guard = Instant::now();
        let verdict = self
            .study
            .guard
            .check(&self.scene.guard, &self.sim, energy_scale);
        self.study.timing.guard_s += t_guard.elapsed().as_secs_f64();
        match verdict {
            Verdict::Go(warnings) => {
                for w in warnings {
                    self.progress.log(format!("warning: {w}"));
                }
                Ok(())
            }
            Verdict::Stop(reason) => Err(self.guard_stop(reason)),
        }
    }

    /// Books a chunk's wall time `dw` s to the phase it ran in.
    fn bank_wall(&mut self, ran: &Phase, dw: f64) {
        let log = &mut self.study.log;
        match ran {
            Phase::Fill(_) => log.wall_fill_s += dw,
            Phase::Transient(_) => log.wall_transient_s += dw,
            Phase::Sampling(_) => log.wall_sampling_s += dw,
            Phase::Done(_) => {}
        }
    }

    /// The end of this segment: a checkpoint unless the run is done, then the summary.
    fn finish(mut self, interrupted: bool) -> Result<Summary, RunError> {
        self.progress.finish();
        self.close_segment();
        let complete = self.phase.is_done();
        if !complete {
            // Stopped by --until or an interrupt: keep a checkpoint of exactly this moment.
            self.study.last_checkpoint = Some(self.sim.time());
            let record = CheckpointRecord::of(&self.phase, &self.study);
            checkpoint::write(&self.opts.out.join(CHECKPOINT), &record, &self.sim.state())?;
        }
        if interrupted && self.study.status.is_none() {
            self.study.status = Some(Outcome::new(RunStatus::Interrupted, None));
        }
        self.write_summary(complete)
    }

    /// `fill.json` of a fill, `run.json` of a run. A fill's summary that cannot be written is
    /// a warning: the settled state is what the fill leaves.
    fn write_summary(&self, complete: bool) -> Result<Summary, RunError> {
        if self.study.fill_only {
            let s =
                finish::fill_summary(self.scene, &self.study, &self.sim, self.threads, complete)?;
            if let Err(e) = crate::files::write_json(&self.opts.out.join("fill.json"), &s.to_json())
            {
                self.progress.log(format!("warning: {e}"));
            }
            return Ok(Summary::Fill(s));
        }
        finish::finish(
            self.scene,
            &finish::Finished {
                study: &self.study,
                window: self.phase.window(),
                sim: &self.sim,
                threads: self.threads,
                complete,
            },
            &self.opts.out,
        )
        .map(Summary::Run)
    }

    fn interrupted(&self) -> bool {
        self.opts
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// Steps of this segment so far.
    pub(super) fn segment_steps(&self) -> u64 {
        self.sim.steps() - self.steps_at_sim
    }

    /// Starts the counts of a new simulation (after a restore).
    pub(super) fn restart_counts(&mut self) {
        self.steps_at_sim = self.sim.steps();
        self.engine_mark = self.sim.timings();
    }

    /// Adds this segment's wall time, particle-steps and stage timings to the totals.
    pub(super) fn close_segment(&mut self) {
        let now = self.sim.timings();
        self.study.timing.add_engine(&now, &self.engine_mark);
        self.engine_mark = now;
        self.study.wall_time += self.t_wall.elapsed().as_secs_f64();
        self.study.particle_steps +=
            self.segment_steps() as f64 * self.scene.particles.count as f64;
        self.t_wall = Instant::now();
        self.steps_at_sim = self.sim.steps();
    }

    /// Stops a run on a guard event or an engine failure: the event goes into `run.json`
    /// (written with what was measured so far, `complete = false`), the state of this moment is
    /// not checkpointed (it is the failing one), and the error names the last good checkpoint.
    fn guard_stop(&mut self, reason: String) -> RunError {
        let t = self.sim.time();
        let st = &mut self.study;
        if !st.guard.events.iter().any(|e| reason.contains(&e.message)) {
            st.guard.events.push(crate::guard::GuardEvent {
                kind: if reason.contains("non-finite") {
                    "non_finite"
                } else {
                    "engine_error"
                }
                .into(),
                action: crate::guard::Action::Stop,
                first_time_s: t,
                first_step: self.sim.steps(),
                count: 1,
                worst_value: f64::NAN,
                threshold: f64::NAN,
                message: reason.clone(),
            });
        }
        let out = &self.opts.out;
        let resume = match st.last_checkpoint {
            Some(tc) => format!(
                "the last checkpoint (t = {tc:.4} s) is in {}; continue with --resume after changing the scene",
                out.join(CHECKPOINT).display()
            ),
            None => "no checkpoint was written before it".into(),
        };
        st.status = Some(Outcome::new(RunStatus::Stopped, Some(reason.to_string())));
        let st_fill_only = st.fill_only;
        self.close_segment();
        let written = self
            .write_summary(false)
            .map(|_| {
                let file = if st_fill_only {
                    "fill.json"
                } else {
                    "run.json"
                };
                format!("{file} in {} has the event", out.display())
            })
            .unwrap_or_else(|e| format!("run.json could not be written: {e}"));
        RunError::Failed(format!(
            "run stopped at t = {t:.6} s (step {}): {reason}; {resume}; {written}",
            self.sim.steps()
        ))
    }
}
