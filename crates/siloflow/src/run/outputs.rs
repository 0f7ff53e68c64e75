//! What a run writes while it runs: particle snapshots (`particles_NNNNN.parquet`, every
//! `output.particle_snapshot_interval`) and checkpoints (every `output.checkpoint_interval` of
//! simulated time and every `output.checkpoint_wall_interval` of wall time).

use super::driver::Driver;
use super::record::CheckpointRecord;
use super::{arrow_err, checkpoint, RunError, CHECKPOINT};
use crate::files;
use crate::tables::{self, ParticleColumns};
use dem_core::Simulation;
use std::path::Path;
use std::time::Instant;

impl Driver<'_> {
    /// The next time at which a particle snapshot or a checkpoint is due, s (None: neither).
    pub(super) fn next_output_time(&self) -> Option<f64> {
        let snapshot = self.study.next_particle_snapshot;
        let checkpoint =
            (self.scene.output.checkpoint_interval > 0.0).then_some(self.study.next_checkpoint);
        match (snapshot, checkpoint) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Particle snapshots and checkpoints that are due (timed as output).
    pub(super) fn outputs(&mut self) -> Result<(), RunError> {
        let t0 = Instant::now();
        let r = self.due_outputs();
        self.study.timing.output_s += t0.elapsed().as_secs_f64();
        r
    }

    fn due_outputs(&mut self) -> Result<(), RunError> {
        let scene = self.scene;
        let dt = self.sim.config().dt;
        let now = self.sim.time();
        if let Some(next) = self.study.next_particle_snapshot {
            if now >= next - 0.5 * dt {
                let path = self.opts.out.join(format!(
                    "particles_{:05}.parquet",
                    self.study.particle_snapshots
                ));
                write_particles(&path, &self.sim)?;
                self.study.particle_snapshots += 1;
                let mut t = next;
                while t <= now + 0.5 * dt {
                    t += scene.output.particle_snapshot_interval;
                }
                self.study.next_particle_snapshot = Some(t);
            }
        }
        let by_time =
            scene.output.checkpoint_interval > 0.0 && now >= self.study.next_checkpoint - 0.5 * dt;
        let by_wall = self
            .checkpoint_timer
            .due(scene.output.checkpoint_wall_interval);
        if by_time {
            while self.study.next_checkpoint <= now + 0.5 * dt {
                self.study.next_checkpoint += scene.output.checkpoint_interval;
            }
        }
        if (by_time || by_wall) && !self.phase.is_done() {
            self.write_checkpoint()?;
        }
        Ok(())
    }

    /// A checkpoint of this moment; its totals include this segment so far.
    pub(super) fn write_checkpoint(&mut self) -> Result<(), RunError> {
        self.study.last_checkpoint = Some(self.sim.time());
        let mut record = CheckpointRecord::of(&self.phase, &self.study);
        record.add_segment(
            &self.sim.timings(),
            &self.engine_mark,
            self.t_wall.elapsed().as_secs_f64(),
            self.segment_steps() as f64 * self.scene.particles.count as f64,
        );
        checkpoint::write(&self.opts.out.join(CHECKPOINT), &record, &self.sim.state())?;
        self.checkpoint_timer.reset();
        Ok(())
    }
}

/// Writes the particles with the simulated time of the snapshot.
pub(super) fn write_particles(path: &Path, sim: &Simulation) -> Result<(), RunError> {
    let p = sim.particles();
    let a3 = |v: &[dem_core::Vec3]| v.iter().map(|x| [x.x, x.y, x.z]).collect::<Vec<_>>();
    let (pos, vel, omega) = (a3(&p.pos), a3(&p.vel), a3(&p.omega));
    let batch = tables::particle_snapshot_batch(
        &ParticleColumns {
            id: &p.id,
            pos: &pos,
            vel: &vel,
            omega: &omega,
            radius: &p.radius,
            orientation: None,
        },
        sim.time(),
    )
    .map_err(arrow_err)?;
    files::write_parquet(path, &batch)?;
    Ok(())
}
