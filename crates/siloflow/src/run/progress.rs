//! The progress bar on a terminal, and the log lines (above the bar, or on stderr).

use super::driver::Driver;
use std::io::IsTerminal;
use std::time::Instant;

/// Progress bar and log lines.
pub(super) struct Progress {
    bar: Option<indicatif::ProgressBar>,
    last: Instant,
}

impl Progress {
    /// A bar when `show` and stderr is a terminal; log lines either way.
    pub fn new(show: bool) -> Self {
        let bar = (show && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {bar:30} {msg} (ETA {eta})",
                )
                .unwrap(),
            );
            b
        });
        Progress {
            bar,
            last: Instant::now(),
        }
    }

    /// One log line.
    pub fn log(&self, msg: String) {
        match &self.bar {
            Some(b) => b.println(msg),
            None => eprintln!("{msg}"),
        }
    }

    /// Clears the bar at the end of the run.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl Driver<'_> {
    /// Moves the bar (at most every 0.2 s): the fraction of the run's longest span done, the
    /// phase, the particle-steps per second and the running W.
    pub(super) fn show_progress(&mut self, until: f64) {
        let Some(b) = &self.progress.bar else { return };
        if self.progress.last.elapsed().as_secs_f64() < 0.2 {
            return;
        }
        self.progress.last = Instant::now();
        let scene = self.scene;
        let now = self.sim.time();
        let d = &scene.discharge;
        let opened = self.phase.window().opened;
        let total = match opened {
            Some(t) => t + d.transient + d.duration,
            None if self.study.fill_only => scene.fill.max_time,
            None => scene.fill.max_time + d.transient + d.duration,
        };
        b.set_position((1000.0 * now / total.min(until)).min(1000.0) as u64);
        let rate = self.segment_steps() as f64 * scene.particles.count as f64
            / self.t_wall.elapsed().as_secs_f64().max(1e-9);
        let mass = scene.sphere_mass();
        let w = match opened {
            Some(t) if now > t => {
                let net: i64 = self
                    .study
                    .crossings
                    .iter()
                    .map(|c| c.direction as i64)
                    .sum();
                net as f64 * mass / (now - t)
            }
            _ => 0.0,
        };
        b.set_message(format!(
            "{} t = {now:.3} s, {rate:.2e} particle-steps/s, W ≈ {w:.2} kg/s",
            self.phase.name()
        ));
    }
}
