//! The step loop: the pipeline of one step (half kick and drift, the observer, the broad phase
//! when due, the narrow phase, the second half kick), the health scans, and the rebuild of the
//! contact lists with the periodic spatial sort.

use super::*;

impl Simulation {
    /// Advances `n` steps.
    ///
    /// Fails with [`DemError::NonFinite`] when a position, velocity or angular velocity is found
    /// to be NaN or infinite: scans run every [`Safeguards::health_interval`] steps (counted from
    /// step 0) and before every neighbour-list rebuild, so the error comes at most
    /// `health_interval` steps after the value appeared, and in the same step for an infinite
    /// position. The state is left as it is at detection (for [`Simulation::health`] or
    /// [`Simulation::state`]); the error reports the step counter then, and stepping again fails
    /// again.
    pub fn step(&mut self, n: u64) -> Result<()> {
        self.step_observed(n, &mut NoObserver).map(|_| ())
    }

    /// Advances up to `n` steps like [`Simulation::step`], calling `observer` before and after
    /// every step from inside the engine loop (on the thread that runs the loop, with no thread
    /// pool wake-up per step). The observer may relocate particles after a step (re-insertion)
    /// and may stop the loop early; returns the number of steps taken.
    pub fn step_observed<Obs: StepObserver>(&mut self, n: u64, observer: &mut Obs) -> Result<u64> {
        match (self.friction, self.cfg.track_orientation) {
            (true, true) => self.run::<true, true, Obs>(n, observer),
            (true, false) => self.run::<true, false, Obs>(n, observer),
            (false, true) => self.run::<false, true, Obs>(n, observer),
            (false, false) => self.run::<false, false, Obs>(n, observer),
        }
    }

    fn run<const F: bool, const O: bool, Obs: StepObserver>(
        &mut self,
        n: u64,
        observer: &mut Obs,
    ) -> Result<u64> {
        let pool = self.pool.take();
        let r = match &pool {
            Some(p) => p.install(|| self.run_steps::<F, O, Obs>(n, observer)),
            None => self.run_steps::<F, O, Obs>(n, observer),
        };
        self.pool = pool;
        r
    }

    /// Rebuilds the lists after checking that every position is finite (a rebuild with an
    /// infinite position would give a meaningless grid); on failure the step in progress is
    /// counted and the forces are marked stale.
    fn guarded_rebuild(&mut self, in_step: bool) -> Result<()> {
        if let Some(bad) = self.first_non_finite() {
            if in_step {
                self.steps += 1;
            }
            self.forces_valid = false;
            self.lists.valid = false;
            return Err(self.non_finite_error(bad));
        }
        self.rebuild(self.sort_due());
        Ok(())
    }

    fn run_steps<const F: bool, const O: bool, Obs: StepObserver>(
        &mut self,
        n: u64,
        observer: &mut Obs,
    ) -> Result<u64> {
        if !self.forces_valid {
            let mut clock = Instant::now();
            self.guarded_rebuild(false)?;
            timing::lap(&mut clock, &mut self.timings.neighbor_s);
            self.compute_forces::<F>(false, &mut clock);
            self.forces_valid = true;
        }
        let interval = self.guards.health_interval;
        let mut moves: Vec<Relocation> = Vec::new();
        let watched = observer.watched_plane();
        let mut clock = Instant::now();
        for taken in 0..n {
            let start = self.time();
            observer.before_step(&self.particles, start, self.cfg.dt);
            timing::lap(&mut clock, &mut self.timings.observe_before_s);
            let half_skin = 0.5 * self.lists.pairs.skin;
            let half_skin2 = half_skin * half_skin;
            let max_d2 = match watched {
                Some(z0) => self.kick_drift::<F, O, true>(z0),
                None => self.kick_drift::<F, O, false>(0.0),
            };
            timing::lap(&mut clock, &mut self.timings.integrate_s);
            if watched.is_some() {
                observer.drifted(&self.particles, &self.watch, start, self.cfg.dt);
                timing::lap(&mut clock, &mut self.timings.observe_before_s);
            }
            if !self.lists.valid || max_d2 > half_skin2 {
                self.guarded_rebuild(true)?;
                timing::lap(&mut clock, &mut self.timings.neighbor_s);
            }
            self.compute_forces::<F>(true, &mut clock);
            self.kick();
            timing::lap(&mut clock, &mut self.timings.integrate_s);
            self.steps += 1;
            if self.steps % interval == 0 {
                if let Some(bad) = self.first_non_finite() {
                    // Stale forces make the next call scan (and fail) before anything else.
                    self.forces_valid = false;
                    self.lists.valid = false;
                    return Err(self.non_finite_error(bad));
                }
            }
            let go = observer.after_step(&self.particles, self.time(), &mut moves);
            for m in moves.drain(..) {
                self.relocate(m.id, m.position, m.velocity)?;
            }
            timing::lap(&mut clock, &mut self.timings.observe_after_s);
            if !go {
                return Ok(taken + 1);
            }
        }
        Ok(n)
    }

    /// The first half kick and the drift; with `W`, also the particles whose path may reach the
    /// plane z = `z0` within the step, into `self.watch` ([`StepObserver::watched_plane`]).
    /// Returns the largest squared displacement since the last build, m².
    fn kick_drift<const F: bool, const O: bool, const W: bool>(&mut self, z0: f64) -> f64 {
        let dt = self.cfg.dt;
        let ref_pos: &[Vec3] = if self.lists.valid {
            &self.lists.reference
        } else {
            &[]
        };
        let p = &mut self.particles;
        let (dv, dw) = self.scratch.half_kicks_for_drift(p.len(), F);
        let watch = &mut self.watch;
        watch.candidates.clear();
        if self.threads == 1 {
            let (d2, lowest) = integrator::kick_drift::<F, O, W>(
                integrator::KickDrift {
                    pos: &mut p.pos,
                    vel: &mut p.vel,
                    omega: &mut p.omega,
                    orientation: &mut p.orientation,
                    force: &p.force,
                    torque: &p.torque,
                    inv_mass: &p.inv_mass,
                    inv_inertia: &p.inv_inertia,
                    ref_pos,
                    dv,
                    dw,
                },
                dt,
                z0,
                0,
                &mut watch.candidates,
            );
            watch.lowest = lowest;
            return d2;
        }
        let n = p.len();
        let b: Vec<usize> = (0..n).step_by(CHUNK).chain(std::iter::once(n)).collect();
        let bo: &[usize] = if O { &b } else { &[0, 0] };
        let mut pos = forces::split_at_bounds(&mut p.pos[..], &b).into_iter();
        let mut vel = forces::split_at_bounds(&mut p.vel[..], &b).into_iter();
        let mut omega = forces::split_at_bounds(&mut p.omega[..], &b).into_iter();
        let mut orient = forces::split_at_bounds(&mut p.orientation[..], bo).into_iter();
        let mut dvs = forces::split_at_bounds(dv, &b).into_iter();
        let bw: &[usize] = if F { &b } else { &[0, 0] };
        let mut dws = forces::split_at_bounds(dw, bw).into_iter();
        let tasks: Vec<integrator::KickDrift<'_>> = (0..b.len() - 1)
            .map(|c| {
                let r = b[c]..b[c + 1];
                integrator::KickDrift {
                    pos: pos.next().unwrap(),
                    vel: vel.next().unwrap(),
                    omega: omega.next().unwrap(),
                    orientation: if O { orient.next().unwrap() } else { &mut [] },
                    force: &p.force[r.clone()],
                    torque: &p.torque[r.clone()],
                    inv_mass: &p.inv_mass[r.clone()],
                    inv_inertia: &p.inv_inertia[r.clone()],
                    ref_pos: if ref_pos.is_empty() { &[] } else { &ref_pos[r] },
                    dv: dvs.next().unwrap(),
                    dw: if F { dws.next().unwrap() } else { &mut [] },
                }
            })
            .collect();
        if !W {
            return tasks
                .into_par_iter()
                .map(|t| integrator::kick_drift::<F, O, false>(t, dt, z0, 0, &mut Vec::new()).0)
                .reduce(|| 0.0, f64::max);
        }
        let pieces: Vec<(f64, f64, Vec<PlaneCandidate>)> = tasks
            .into_par_iter()
            .enumerate()
            .map(|(c, t)| {
                let mut found = Vec::new();
                let (d2, lowest) =
                    integrator::kick_drift::<F, O, true>(t, dt, z0, b[c], &mut found);
                (d2, lowest, found)
            })
            .collect();
        let mut max_d2 = 0.0f64;
        watch.lowest = f64::INFINITY;
        for (d2, lowest, found) in pieces {
            max_d2 = max_d2.max(d2);
            watch.lowest = watch.lowest.min(lowest);
            watch.candidates.extend(found);
        }
        max_d2
    }

    fn kick(&mut self) {
        let dt = self.cfg.dt;
        let p = &mut self.particles;
        if self.threads == 1 {
            integrator::kick(&mut p.vel, &p.force, &p.inv_mass, dt);
        } else {
            p.vel
                .par_chunks_mut(CHUNK)
                .zip(p.force.par_chunks(CHUNK))
                .zip(p.inv_mass.par_chunks(CHUNK))
                .for_each(|((v, f), im)| integrator::kick(v, f, im, dt));
        }
    }

    /// Evaluates the forces of the current positions; `after_drift`: the velocities are those of
    /// the drift just made (half-step), not of the current time (see [`PairInputs::resolve`]).
    /// `clock` is lapped into the pair and the wall timings.
    fn compute_forces<const F: bool>(&mut self, after_drift: bool, clock: &mut Instant) {
        let p = &mut self.particles;
        let inp = PairInputs {
            pos: &p.pos,
            vel: &p.vel,
            omega: &p.omega,
            radius: &p.radius,
            list: &self.lists.pairs,
            gamma: &self.lists.gamma,
            law: &self.law,
            dt: self.cfg.dt,
            inv_mass: &p.inv_mass,
            inv_inertia: &p.inv_inertia,
            resolve: after_drift,
        };
        let out = PairOutputs {
            force: &mut p.force,
            torque: &mut p.torque,
            hist: &mut self.lists.history,
            mass: &p.mass,
            gravity: self.cfg.gravity,
        };
        forces::pairs::<F>(
            &inp,
            out,
            &mut self.scratch,
            &self.lists.bounds,
            self.threads > 1,
        );
        timing::lap(clock, &mut self.timings.pairs_s);
        let winp = WallInputs {
            pos: &p.pos,
            vel: &p.vel,
            omega: &p.omega,
            radius: &p.radius,
            law: &self.law,
            dt: self.cfg.dt,
            kicks: self.scratch.half_kicks(),
            resolve: after_drift,
        };
        for (wall, wl) in self.cfg.walls.iter().zip(self.lists.walls.iter_mut()) {
            forces::wall_pass::<F>(
                wall,
                wl,
                &winp,
                &mut p.force,
                &mut p.torque,
                self.threads > 1,
            );
        }
        timing::lap(clock, &mut self.timings.walls_s);
    }

    /// The current Verlet list (valid after the first step).
    pub fn neighbor_list(&self) -> &NeighborList {
        &self.lists.pairs
    }

    /// Rebuilds the neighbour lists now, re-sorting storage by cell when `sort` is set (checkpoints
    /// use this so that a resumed run continues from exactly the same lists).
    pub fn rebuild_neighbors(&mut self, sort: bool) {
        self.rebuild(sort);
    }

    /// Whether the periodic spatial sort is due at this rebuild.
    fn sort_due(&self) -> bool {
        self.cfg.sort_interval > 0
            && (self.stats.sorts == 0 || self.steps >= self.last_sort_step + self.cfg.sort_interval)
    }

    /// Rebuilds the Verlet list and the wall lists (and re-sorts storage when due), carrying the
    /// tangential history by particle id.
    pub(super) fn rebuild(&mut self, sort: bool) {
        let friction = self.friction;
        let r_max = self.particles.max_radius();
        let skin = self.cfg.skin_fraction * 2.0 * r_max;
        let carried = self.lists.carry(&self.particles.id, friction);
        let cell = (2.0 * r_max + skin).max(f64::MIN_POSITIVE);
        let mut grid = CellGrid::build(&self.particles.pos, cell);
        if sort {
            let perm = grid.items.clone();
            self.particles.permute(&perm);
            self.scratch.stale_half_kicks();
            grid = CellGrid::build(&self.particles.pos, cell);
            self.last_sort_step = self.steps;
            self.stats.sorts += 1;
        }
        self.lists.build(
            &self.particles,
            &self.cfg.walls,
            &self.law,
            skin,
            &grid,
            carried,
            friction,
        );
        self.scratch.reset(self.lists.pairs.len(), friction);
        self.stats.rebuilds += 1;
    }
}
