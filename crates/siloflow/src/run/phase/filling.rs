//! A fill stage's chunk: step with the outlet closed, ramping the stiffness up from the previous
//! stage's; the stage ends when the column's kinetic energy and its layers' speed fall below the
//! stage's thresholds ([`crate::run::fill`]).

use super::{Advance, Filling, Halt, Transition};
use crate::run::fill::{self, StageLog};
use crate::run::observer;
use crate::run::RunError;
use crate::scene::FillStage;

/// Pieces of a fill stage's stiffness ramp (see [`Filling::ramp`]).
const RAMP_PIECES: u32 = 16;

impl Filling {
    /// One chunk of the stage (0.01 s, or less up to the guard's interval, `--until`, the next
    /// output and the end of the ramp's piece); ends the stage when its rule is met.
    pub fn advance(&mut self, a: &mut Advance<'_>) -> Result<Transition, Halt> {
        let scene = a.scene;
        let stages = scene.fill_stages();
        let stage = self.stage;
        let piece_end = self.ramp(a, &stages)?;
        let dt = a.sim.config().dt;
        let chunk = ((0.01 / dt).round() as u64).max(1);
        let mut steps = chunk
            .min(scene.guard.interval_steps)
            .min(a.steps_to(a.until));
        if let Some(t) = a.next_output {
            steps = steps.min(a.steps_to(t));
        }
        if let Some(t) = piece_end {
            steps = steps.min(a.steps_to(t));
        }
        a.sim
            .step_observed(steps, &mut observer::Interruptible(a.interrupt))
            .map_err(|e| Halt::Engine(e.to_string()))?;
        let now = a.sim.time();
        let ke = fill::settling_energy(a.sim, scene.fill.settle_below_top);
        let first = stage == 0;
        let last = stage as usize + 1 == stages.len();
        let threshold = if last {
            scene.fill.ke_threshold
        } else {
            scene
                .fill
                .soft_ke_threshold
                .unwrap_or(scene.fill.ke_threshold)
        };
        let sink = fill::layer_speed(
            a.sim,
            scene.fill.settle_below_top,
            20.0 * scene.particles.radius,
        );
        let at_rest =
            !last || scene.fill.max_layer_speed <= 0.0 || sink < scene.fill.max_layer_speed;
        let settled = ke < threshold
            && at_rest
            && if first {
                now > 0.05
            } else {
                now - self.start >= scene.fill.stage_time - 0.5 * dt
            };
        if !settled {
            if now >= scene.fill.max_time {
                return Err(Halt::Error(RunError::Failed(format!(
                    "the column did not settle: kinetic energy {ke:.3e} J per particle, fastest layer {sink:.2e} m/s, after fill.max_time = {} s (thresholds fill.ke_threshold = {:e} J, fill.max_layer_speed = {} m/s)",
                    scene.fill.max_time, scene.fill.ke_threshold, scene.fill.max_layer_speed
                ))));
            }
            return Ok(Transition::Stay);
        }
        let overlap = a.sim.max_overlap_ratio();
        let st = &mut *a.study;
        st.max_overlap_ratio = st.max_overlap_ratio.max(overlap);
        let s = stages[stage as usize];
        st.log.fill.push(StageLog {
            stage,
            kn: s.kn,
            dt: s.dt,
            t_start: self.start,
            t_end: now,
            ke_per_particle: ke,
            layer_speed_m_s: sink,
            max_overlap_over_radius: overlap,
            wall_time_s: st.log.wall_fill_s
                - st.log.fill.iter().map(|l| l.wall_time_s).sum::<f64>(),
        });
        if last {
            return Ok(Transition::Settled { ke });
        }
        let next = stages[stage as usize + 1];
        a.progress.log(format!(
            "fill stage {stage} settled at t = {now:.3} s (kinetic energy {ke:.2e} J per particle, layers moving at most {sink:.1e} m/s); ramping to k_n = {:.3e} N/m, dt = {:.3e} s over {} s",
            next.kn, next.dt, scene.fill.stage_time
        ));
        // The next stage ramps the stiffness up from this one's (see `ramp`).
        Ok(Transition::NextStage(Filling {
            stage: stage + 1,
            start: now,
            ramp_now: Some(s),
        }))
    }

    /// The stiffness ramp of stiffening stage `stage` (≥ 1): over `fill.stage_time` from its
    /// start, k_n grows from the previous stage's k_a to this stage's k_b as
    /// k_a (k_b/k_a)^((j+1)/P) in piece j of P = [`RAMP_PIECES`] (Δt likewise, so the steps per
    /// contact stay the same), each switch made by [`fill::stiffen`] with its energy booked for
    /// the guard. A sudden switch by k_b/k_a = r leaves the packing ½ k_b δ² (1 − 1/r)² per
    /// contact to dissipate, about 8 times its elastic energy for r = 10; a ramp of P pieces
    /// leaves about (ln r / P)² of it per piece. Returns the end of the current piece (None once
    /// the ramp is done).
    fn ramp(&mut self, a: &mut Advance<'_>, stages: &[FillStage]) -> Result<Option<f64>, RunError> {
        if self.stage == 0 {
            return Ok(None);
        }
        let (lo, hi) = (stages[self.stage as usize - 1], stages[self.stage as usize]);
        let current = self.ramp_now.unwrap_or(hi);
        if current.kn >= hi.kn {
            return Ok(None);
        }
        let ramp = a.scene.fill.stage_time;
        let dt = a.sim.config().dt;
        let elapsed = a.sim.time() - self.start;
        let pieces = RAMP_PIECES as f64;
        let j = if ramp > 0.0 {
            (((elapsed + 0.5 * dt) / ramp) * pieces)
                .floor()
                .clamp(0.0, pieces - 1.0)
        } else {
            pieces - 1.0
        };
        let p = (j + 1.0) / pieces;
        let target = if j + 1.0 >= pieces {
            hi
        } else {
            FillStage {
                kn: lo.kn * (hi.kn / lo.kn).powf(p),
                dt: lo.dt * (hi.dt / lo.dt).powf(p),
            }
        };
        if target.kn > current.kn {
            let de = fill::stiffen(a.sim, a.scene, current, target)?;
            a.study.guard.book_input(de);
        }
        self.ramp_now = if target == hi { None } else { Some(target) };
        Ok((ramp > 0.0).then_some(self.start + p * ramp))
    }
}
