//! The discharge's two running phases. Both step the engine with the crossings and the
//! re-insertion inside its loop ([`crate::run::observer::Discharge`]) and check the rules every
//! `sampling.flow_interval`: the one clog rule first, then the phase's own stop rule
//! ([`crate::run::stop`]). The sampling also takes the packing snapshots.

use super::{Advance, Halt, Sampling, Transient, Transition, Window};
use crate::rng::Rng;
use crate::run::{observer, stop};
use std::time::Instant;

/// Steps the discharge to `next` s (at most `guard.interval_steps` steps). Returns the time
/// reached, s.
fn step_to(a: &mut Advance<'_>, next: f64) -> Result<f64, Halt> {
    let scene = a.scene;
    let steps = a.steps_to(next).min(scene.guard.interval_steps);
    let radius = scene.particles.radius;
    let mass = a.mass();
    let st = &mut *a.study;
    let mut rng = Rng::from_state(st.rng);
    let mut obs = observer::Discharge {
        plane: (scene.outlet.radius > 0.0).then_some(a.sampler.plane),
        inv_mass: 1.0 / mass,
        mass,
        gravity: scene.gravity(),
        reinsert_below: scene.discharge.reinsert_below,
        container: scene.container.radius,
        radius,
        attempts: scene.discharge.max_insert_attempts,
        rng: &mut rng,
        crossings: &mut st.crossings,
        reinsertions: &mut st.reinsertions,
        injected: 0.0,
        error: None,
        interrupt: a.interrupt,
        lowest: f64::NEG_INFINITY,
    };
    let stepped = a.sim.step_observed(steps, &mut obs);
    let (injected, error) = (obs.injected, obs.error.take());
    st.rng = rng.state();
    st.guard.book_input(injected);
    stepped.map_err(|e| Halt::Engine(e.to_string()))?;
    if let Some(e) = error {
        return Err(Halt::Error(e));
    }
    Ok(a.sim.time())
}

/// Whether the check every `sampling.flow_interval` is due at `now` (and moves it on if so).
fn check_due(next_check: &mut f64, now: f64, a: &Advance<'_>) -> bool {
    let due = now >= *next_check - 0.5 * a.sim.config().dt;
    if due {
        *next_check += a.scene.sampling.flow_interval;
    }
    due
}

impl Transient {
    /// The window's bound: `discharge.transient` after the opening, s.
    fn bound(&self, a: &Advance<'_>) -> f64 {
        self.opened + a.scene.discharge.transient
    }

    /// One chunk (up to the next check, the bound, `--until` or the next output); at a check,
    /// the clog rule, then the steadiness test that ends the transient.
    pub fn advance(&mut self, a: &mut Advance<'_>) -> Result<Transition, Halt> {
        let bound = self.bound(a);
        let mut next = self.next_check.min(bound).min(a.until);
        if let Some(t) = a.next_output {
            next = next.min(t);
        }
        let now = step_to(a, next)?;
        let dt = a.sim.config().dt;
        if !(check_due(&mut self.next_check, now, a) || now >= bound - 0.5 * dt) {
            return Ok(Transition::Stay);
        }
        let ended = Window {
            opened: Some(self.opened),
            sampled_from: None,
            stopped: Some(now),
        };
        if let Some(message) = stop::clogged(a.scene, &a.study.crossings, self.opened, now, None) {
            return Ok(Transition::Clogged { message, ended });
        }
        let why = stop::transient_end(a.scene, &a.study.crossings, a.mass(), self.opened, now, dt)?;
        Ok(match why {
            Some(why) => {
                let fine = a.scene.sampling.correlation_interval;
                Transition::StartSampling {
                    why,
                    sampling: Sampling {
                        opened: self.opened,
                        start: now,
                        next_check: self.next_check,
                        // The first snapshot at once (taken at the transition), then one
                        // every snapshot_interval.
                        next_snapshot: now + a.scene.sampling.snapshot_interval,
                        next_fine: (fine > 0.0 && a.scene.outlet.radius > 0.0)
                            .then_some(now + 0.5 * fine),
                    },
                }
            }
            None => Transition::Stay,
        })
    }
}

impl Sampling {
    /// The window's bound: `discharge.duration` after its start, s.
    fn bound(&self, a: &Advance<'_>) -> f64 {
        self.start + a.scene.discharge.duration
    }

    /// One chunk (up to the next check, snapshot, φ snapshot, the bound, `--until` or the next
    /// output); the snapshots that are due; at a check, the clog rule, then the rule that ends
    /// the window.
    pub fn advance(&mut self, a: &mut Advance<'_>) -> Result<Transition, Halt> {
        let scene = a.scene;
        let bound = self.bound(a);
        let mut next = self.next_check.min(bound).min(a.until);
        if let Some(t) = a.next_output {
            next = next.min(t);
        }
        next = next.min(self.next_snapshot);
        if let Some(t) = self.next_fine {
            next = next.min(t);
        }
        let now = step_to(a, next)?;
        let dt = a.sim.config().dt;
        if now >= self.next_snapshot - 0.5 * dt {
            let t0 = Instant::now();
            if let Some(s) = a.sampler.packing(a.sim)? {
                a.study.snapshots.push(s);
            }
            a.study.timing.packing_s += t0.elapsed().as_secs_f64();
            a.study.max_overlap_ratio = a.study.max_overlap_ratio.max(a.sim.max_overlap_ratio());
            self.next_snapshot += scene.sampling.snapshot_interval;
        }
        if let Some(next_fine) = self.next_fine.as_mut() {
            if now >= *next_fine - 0.5 * dt {
                let t0 = Instant::now();
                if let Some(s) = a.sampler.packing(a.sim)? {
                    a.study.fine.push(s);
                }
                a.study.timing.packing_s += t0.elapsed().as_secs_f64();
                while *next_fine <= now + 0.5 * dt {
                    *next_fine += scene.sampling.correlation_interval;
                }
            }
        }
        if !(check_due(&mut self.next_check, now, a) || now >= bound - 0.5 * dt) {
            return Ok(Transition::Stay);
        }
        let ended = Window {
            opened: Some(self.opened),
            sampled_from: Some(self.start),
            stopped: Some(now),
        };
        let crossings = &a.study.crossings;
        if let Some(message) = stop::clogged(scene, crossings, self.opened, now, None) {
            return Ok(Transition::Clogged { message, ended });
        }
        let snaps = a.study.snapshots_since(self.start);
        let why = stop::sampling_end(scene, crossings, a.mass(), self.start, now, dt, snaps)?;
        Ok(match why {
            Some(why) => Transition::EndSampling {
                why,
                ended,
                clogged: stop::clogged(scene, crossings, self.opened, now, Some(self.start)),
            },
            None => Transition::Stay,
        })
    }
}
