//! Overlaps of added spheres: the check that refuses a dense start ([`crate::OverlapPolicy`]),
//! and [`Simulation::relax_overlaps`], which pushes a packing apart from positions alone.

use super::*;

impl Simulation {
    /// Refuses `init` if one of its spheres overlaps another sphere or a wall by more than the
    /// allowed fraction of the smaller radius (reports the largest such overlap).
    pub(super) fn check_initial_overlaps(&self, init: &[ParticleInit]) -> Result<()> {
        if init.is_empty() {
            return Ok(());
        }
        let limit = self.guards.max_initial_overlap;
        // Only the spheres present near the batch can overlap it: those within r_new + r_old of
        // its bounding box (so adding a few spheres to a large scene stays cheap).
        let p = &self.particles;
        let margin = init.iter().map(|q| q.radius).fold(0.0, f64::max) + p.max_radius();
        let (mut lo, mut hi) = (init[0].position, init[0].position);
        for q in init {
            lo = lo.inf(&q.position);
            hi = hi.sup(&q.position);
        }
        lo -= Vec3::repeat(margin);
        hi += Vec3::repeat(margin);
        let near: Vec<usize> = (0..p.len())
            .filter(|&k| {
                let x = &p.pos[k];
                (0..3).all(|c| x[c] >= lo[c] && x[c] <= hi[c])
            })
            .collect();
        let first = near.len();
        let mut pos: Vec<Vec3> = near.iter().map(|&k| p.pos[k]).collect();
        let mut radius: Vec<f64> = near.iter().map(|&k| p.radius[k]).collect();
        pos.extend(init.iter().map(|q| q.position));
        radius.extend(init.iter().map(|q| q.radius));
        // (ratio, new index, partner: Ok(particle index) or Err(wall index))
        let mut worst: Option<(f64, usize, std::result::Result<usize, usize>)> = None;
        let mut over = 0usize;
        let mut note = |ratio: f64, i: usize, partner| {
            if ratio > limit {
                over += 1;
                if worst.is_none_or(|w| ratio > w.0) {
                    worst = Some((ratio, i, partner));
                }
            }
        };
        overlap::pairs(&pos, &radius, first, |i, j, d| {
            note(d / radius[i].min(radius[j]), i, Ok(j))
        });
        overlap::walls(&pos, &radius, &self.cfg.walls, first, |i, w, d| {
            note(d / radius[i], i, Err(w))
        });
        let Some((ratio, i, partner)) = worst else {
            return Ok(());
        };
        let name = |k: usize| {
            if k >= first {
                format!("particles[{}]", k - first)
            } else {
                format!("particle id {} (already in the scene)", p.id[near[k]])
            }
        };
        let second = match partner {
            Ok(j) => name(j),
            Err(w) => format!(
                "wall {w} ({})",
                match self.cfg.walls[w] {
                    Wall::Plane { .. } => "plane",
                    Wall::Cylinder { .. } => "cylinder",
                    Wall::OrificePlate { .. } => "orifice plate",
                }
            ),
        };
        Err(DemError::InitialOverlap {
            first: name(i),
            second,
            ratio,
            max_ratio: limit,
            more: over - 1,
        })
    }

    /// Pushes overlapping spheres apart geometrically until no overlap exceeds `max_overlap` of
    /// the smaller radius (of the sphere for a wall): iterative pairwise projection along the
    /// line of centres, shared in inverse proportion to the masses (half each way for equal
    /// spheres), with wall overlaps projected out entirely (see [`crate::overlap`]). Velocities
    /// and contact history are kept; the forces are re-evaluated at the next step.
    ///
    /// Returns the sweeps used, the largest overlap left and the largest displacement. Fails with
    /// [`DemError::RelaxNotConverged`] after `max_iterations` sweeps, leaving the positions as
    /// they were (the packing may be too dense to fit without overlap), and with
    /// [`DemError::NonFinite`] when a position is not finite.
    pub fn relax_overlaps(
        &mut self,
        max_overlap: f64,
        max_iterations: usize,
    ) -> Result<RelaxReport> {
        check_range(
            "relax_overlaps.max_overlap",
            max_overlap,
            0.0,
            f64::INFINITY,
            "a finite number >= 0 (fraction of the smaller radius)",
        )?;
        if let Some(bad) = self.first_non_finite() {
            return Err(self.non_finite_error(bad));
        }
        let p = &mut self.particles;
        let before = p.pos.clone();
        let (iterations, ratio, converged) = overlap::relax(
            &mut p.pos,
            &p.radius,
            &p.inv_mass,
            &self.cfg.walls,
            max_overlap,
            max_iterations,
        );
        if !converged {
            p.pos = before;
            return Err(DemError::RelaxNotConverged {
                iterations,
                max_overlap_ratio: ratio,
                target: max_overlap,
            });
        }
        let max_displacement = p
            .pos
            .iter()
            .zip(&before)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        if iterations > 0 {
            self.lists.valid = false;
            self.forces_valid = false;
        }
        Ok(RelaxReport {
            iterations,
            max_overlap_ratio: ratio,
            max_displacement,
        })
    }
}
