//! The engine state out and back in: [`Simulation::state`] for a checkpoint, and
//! [`Simulation::from_state`] to continue from one (validated first, so that a corrupt file is
//! refused with a reason).

use super::*;

impl Simulation {
    /// The dynamic state, for a checkpoint: a simulation restored by [`Simulation::from_state`]
    /// continues bit for bit like this one, and taking it changes nothing.
    pub fn state(&self) -> crate::state::EngineState {
        let p = &self.particles;
        let a3 = |v: &Vec<Vec3>| v.iter().map(|x| [x.x, x.y, x.z]).collect::<Vec<_>>();
        let pairs = if self.friction && !self.lists.history.is_empty() {
            history::save_pairs(&self.lists.pairs, &self.lists.history, &p.id).to_pairs()
        } else {
            Vec::new()
        };
        let mut walls = Vec::new();
        if self.friction {
            for (w, wl) in self.lists.walls.iter().enumerate() {
                for (&pi, h) in wl.particle.iter().zip(&wl.hist) {
                    if *h != Vec3::zeros() {
                        walls.push((w as u32, p.id[pi as usize], [h.x, h.y, h.z]));
                    }
                }
            }
        }
        crate::state::EngineState {
            steps: self.steps,
            time_base: self.time_base,
            steps_base: self.steps_base,
            last_sort_step: self.last_sort_step,
            rebuilds: self.stats.rebuilds,
            sorts: self.stats.sorts,
            next_id: p.next_id(),
            id: p.id.clone(),
            pos: a3(&p.pos),
            vel: a3(&p.vel),
            omega: a3(&p.omega),
            force: a3(&p.force),
            torque: a3(&p.torque),
            radius: p.radius.clone(),
            orientation: p.orientation.iter().map(|q| [q.w, q.i, q.j, q.k]).collect(),
            pair_history: pairs,
            wall_history: walls,
            ref_pos: if self.stats.rebuilds > 0 {
                a3(&self.lists.reference)
            } else {
                Vec::new()
            },
            list_valid: self.lists.valid,
            forces_valid: self.forces_valid,
        }
    }

    /// Restores a simulation of scene `cfg` from a state taken by [`Simulation::state`].
    pub fn from_state(
        cfg: SceneConfig,
        threads: usize,
        state: &crate::state::EngineState,
    ) -> Result<Self> {
        let mut sim = Simulation::new(cfg, threads)?;
        let orient = sim.cfg.track_orientation;
        if orient && state.orientation.len() != state.id.len() {
            return Err(DemError::invalid(
                "checkpoint.orientation",
                state.orientation.len(),
                "one orientation per particle when the scene tracks orientations",
            ));
        }
        validate_state(state)?;
        let v = |a: &[f64; 3]| Vec3::new(a[0], a[1], a[2]);
        let mut min_mass = f64::INFINITY;
        for k in 0..state.id.len() {
            let r = state.radius[k];
            let mass = sim
                .cfg
                .material
                .checked_sphere_mass(&format!("checkpoint.radius[{k}]"), r)?;
            min_mass = min_mass.min(mass);
            sim.particles.push_with_id(
                state.id[k],
                v(&state.pos[k]),
                v(&state.vel[k]),
                v(&state.omega[k]),
                r,
                mass,
                orient,
            );
            sim.particles.force[k] = v(&state.force[k]);
            sim.particles.torque[k] = v(&state.torque[k]);
            if orient {
                let q = state.orientation[k];
                // Stored unit quaternions are taken as they are (renormalising would change bits).
                sim.particles.orientation[k] = UnitQuaternion::new_unchecked(
                    nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]),
                );
            }
        }
        sim.particles.reserve_ids(state.next_id);
        sim.min_mass = min_mass;
        sim.time_step_verdict()?;
        sim.steps = state.steps;
        sim.time_base = state.time_base;
        sim.steps_base = state.steps_base;
        sim.last_sort_step = state.last_sort_step;
        sim.stats = BroadPhaseStats {
            rebuilds: state.rebuilds,
            sorts: state.sorts,
            pairs: 0,
        };
        let nw = sim.cfg.walls.len();
        let walls = (0..nw)
            .map(|w| {
                history::SavedHistory::from_pairs(
                    state
                        .wall_history
                        .iter()
                        .filter(|h| h.0 as usize == w)
                        .map(|h| (0, h.1, h.2)),
                )
            })
            .collect();
        sim.lists.pending_history = Some((
            history::SavedHistory::from_pairs(state.pair_history.iter().copied()),
            walls,
        ));
        if !state.ref_pos.is_empty() {
            // Rebuild the original's lists: from the positions it was built at, in the same order.
            let mut at_build: Vec<Vec3> = state.ref_pos.iter().map(v).collect();
            std::mem::swap(&mut sim.particles.pos, &mut at_build);
            sim.rebuild(false);
            std::mem::swap(&mut sim.particles.pos, &mut at_build);
            // The counters describe the run that was checkpointed, not this restore's rebuild.
            sim.stats.rebuilds = state.rebuilds;
            sim.lists.valid = state.list_valid;
        }
        sim.forces_valid = state.forces_valid;
        Ok(sim)
    }
}

/// Checks a state before it is restored: consistent array lengths, unique ids below `next_id`,
/// finite numbers everywhere (a NaN would otherwise only surface, much later, as a failed step).
fn validate_state(st: &crate::state::EngineState) -> Result<()> {
    let n = st.id.len();
    for (name, len) in [
        ("checkpoint.pos", st.pos.len()),
        ("checkpoint.vel", st.vel.len()),
        ("checkpoint.omega", st.omega.len()),
        ("checkpoint.force", st.force.len()),
        ("checkpoint.torque", st.torque.len()),
        ("checkpoint.radius", st.radius.len()),
    ] {
        if len != n {
            return Err(DemError::invalid(
                name,
                format!("{len} entries"),
                format!("one per particle ({n})"),
            ));
        }
    }
    if !(st.ref_pos.is_empty() || st.ref_pos.len() == n) {
        return Err(DemError::invalid(
            "checkpoint.ref_pos",
            format!("{} entries", st.ref_pos.len()),
            format!("none or one per particle ({n})"),
        ));
    }
    if !(st.orientation.is_empty() || st.orientation.len() == n) {
        return Err(DemError::invalid(
            "checkpoint.orientation",
            format!("{} entries", st.orientation.len()),
            format!("none or one per particle ({n})"),
        ));
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_unstable_by_key(|&k| st.id[k]);
    for (a, &k) in order.iter().enumerate() {
        let id = st.id[k];
        if id >= st.next_id || (a > 0 && st.id[order[a - 1]] == id) {
            return Err(DemError::invalid(
                format!("checkpoint.id[{k}]"),
                id,
                format!("unique ids below next_id = {}", st.next_id),
            ));
        }
    }
    let finite = |name: &str, a: &[[f64; 3]]| -> Result<()> {
        match a.iter().position(|v| !v.iter().all(|c| c.is_finite())) {
            None => Ok(()),
            Some(k) => Err(DemError::invalid(
                format!("{name}[{k}]"),
                format!("{:?}", a[k]),
                "finite components",
            )),
        }
    };
    finite("checkpoint.pos", &st.pos)?;
    finite("checkpoint.vel", &st.vel)?;
    finite("checkpoint.omega", &st.omega)?;
    finite("checkpoint.force", &st.force)?;
    finite("checkpoint.torque", &st.torque)?;
    finite("checkpoint.ref_pos", &st.ref_pos)?;
    if let Some(k) = st
        .orientation
        .iter()
        .position(|q| !q.iter().all(|c| c.is_finite()))
    {
        return Err(DemError::invalid(
            format!("checkpoint.orientation[{k}]"),
            format!("{:?}", st.orientation[k]),
            "finite components",
        ));
    }
    for (name, h) in [
        ("checkpoint.pair_history", &st.pair_history),
        ("checkpoint.wall_history", &st.wall_history),
    ] {
        if let Some(k) = h.iter().position(|e| !e.2.iter().all(|c| c.is_finite())) {
            return Err(DemError::invalid(
                format!("{name}[{k}]"),
                format!("{:?}", h[k].2),
                "finite components",
            ));
        }
    }
    Ok(())
}
