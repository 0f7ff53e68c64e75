//! Changes to a simulation from outside the step loop: adding particles (with the overlap
//! policy), relocating one (in place in the contact lists when it can be), and replacing the
//! material or the walls.

use super::*;

impl Simulation {
    /// Adds spheres (all validated first: on error nothing is added). Returns their ids.
    ///
    /// A sphere that overlaps another sphere (of the batch or already present) or a wall by more
    /// than [`Safeguards::max_initial_overlap`] of the smaller radius is refused with
    /// [`DemError::InitialOverlap`], naming both and the overlap; see
    /// [`Simulation::add_particles_with`] to add overlapping spheres and relax them.
    pub fn add_particles(&mut self, init: &[ParticleInit]) -> Result<Vec<u32>> {
        self.add_particles_with(init, OverlapPolicy::Refuse)
    }

    /// Adds spheres with the given overlap policy (all validated first: on error nothing is
    /// added). Returns their ids. With [`OverlapPolicy::Allow`] the positions are taken as they
    /// are; call [`Simulation::relax_overlaps`] before stepping when they overlap much, since an
    /// overlap δ releases ½ k_n δ² of elastic energy within one contact time.
    pub fn add_particles_with(
        &mut self,
        init: &[ParticleInit],
        overlaps: OverlapPolicy,
    ) -> Result<Vec<u32>> {
        let mut min_mass = self.min_mass;
        for (k, p) in init.iter().enumerate() {
            let field = |q: &str| format!("particles[{k}].{q}");
            for (q, v) in [
                ("position", &p.position),
                ("velocity", &p.velocity),
                ("angular_velocity", &p.angular_velocity),
            ] {
                if !v.iter().all(|c| c.is_finite()) {
                    return Err(DemError::invalid(
                        field(q),
                        format!("{:?}", v.as_slice()),
                        "finite components",
                    ));
                }
            }
            let mass = self
                .cfg
                .material
                .checked_sphere_mass(&field("radius"), p.radius)?;
            min_mass = min_mass.min(mass);
        }
        let old = self.min_mass;
        self.min_mass = min_mass;
        if let Err(e) = self.time_step_verdict() {
            self.min_mass = old;
            return Err(e);
        }
        if overlaps == OverlapPolicy::Refuse {
            if let Err(e) = self.check_initial_overlaps(init) {
                self.min_mass = old;
                return Err(e);
            }
        }
        let orient = self.cfg.track_orientation;
        let mut ids = Vec::with_capacity(init.len());
        for p in init {
            let mass = self.cfg.material.sphere_mass(p.radius);
            let id = self.particles.push(
                p.position,
                p.velocity,
                p.angular_velocity,
                p.radius,
                mass,
                orient,
            );
            // A particle added mid-run feels gravity until its first force evaluation.
            let k = self.particles.len() - 1;
            self.particles.force[k] = self.cfg.gravity * mass;
            ids.push(id);
        }
        self.lists.valid = false;
        Ok(ids)
    }

    /// Moves particle `id` to `position` with velocity `velocity` and zero spin, clearing its
    /// contact history (re-insertion). Its force until the next evaluation is gravity alone.
    ///
    /// The lists are edited, not rebuilt: the sphere's reference position becomes its new one,
    /// its pairs become those of that position against the others' reference positions, and its
    /// wall entries those of its new distance to each wall. That is the list a build at the
    /// reference positions gives, slot for slot, so the Verlet argument holds for the new
    /// position as for a build (until some particle has moved s/2 from its reference, which
    /// triggers the next rebuild, no gap closes by more than s), and a checkpoint, whose restore
    /// rebuilds from the reference positions, resumes bit for bit. A sphere put within a skin of
    /// a two-sided wall (the orifice plate, whose entries remember a face) falls back to a
    /// rebuild at the next step, as does any relocation while the lists are stale.
    pub fn relocate(&mut self, id: u32, position: Vec3, velocity: Vec3) -> Result<()> {
        let k = self
            .particles
            .index_of(id)
            .ok_or_else(|| DemError::invalid("id", id, "the id of a particle in the scene"))?;
        for (q, v) in [("position", &position), ("velocity", &velocity)] {
            if !v.iter().all(|c| c.is_finite()) {
                return Err(DemError::invalid(
                    q,
                    format!("{:?}", v.as_slice()),
                    "finite components",
                ));
            }
        }
        let in_place = self
            .lists
            .can_edit(&self.particles, &self.cfg.walls, k, &position);
        let p = &mut self.particles;
        p.pos[k] = position;
        p.vel[k] = velocity;
        p.omega[k] = Vec3::zeros();
        p.force[k] = self.cfg.gravity * p.mass[k];
        p.torque[k] = Vec3::zeros();
        if in_place {
            let p = &self.particles;
            self.lists.reinsert(
                p,
                &self.cfg.walls,
                &self.law,
                self.friction,
                &mut self.scratch,
                k,
                position,
            );
            self.timings.relocations_in_place += 1;
        } else {
            // The rebuild carries history by id: the sphere's must not come along.
            self.lists.forget(k, self.friction);
            self.timings.relocations_rebuilt += 1;
        }
        Ok(())
    }

    /// Replaces the contact material (e.g. the discharge material after a damped fill). Friction
    /// must stay on (or off), since that decides what the scene stores, and the density must stay
    /// the same; the time step is checked against the new contact times. Pair history is kept.
    pub fn set_material(&mut self, material: Material) -> Result<()> {
        material.validate()?;
        if material.has_friction() != self.friction {
            return Err(DemError::invalid(
                "material.friction",
                material.friction,
                if self.friction {
                    "> 0 (the scene was built with friction)"
                } else {
                    "0 (the scene was built frictionless)"
                },
            ));
        }
        if material.density != self.cfg.material.density {
            return Err(DemError::invalid(
                "material.density",
                material.density,
                format!(
                    "{} (particle masses are fixed when particles are added)",
                    self.cfg.material.density
                ),
            ));
        }
        let old = self.cfg.material;
        self.cfg.material = material;
        if let Err(e) = self.time_step_verdict() {
            self.cfg.material = old;
            return Err(e);
        }
        self.law = ContactLaw::from_material(&material);
        self.lists.valid = false;
        Ok(())
    }

    /// Replaces the walls (e.g. opening the outlet); wall contact history starts afresh.
    pub fn set_walls(&mut self, walls: Vec<Wall>) -> Result<()> {
        for w in &walls {
            w.validate()?;
        }
        self.lists.reset_walls(walls.len());
        self.cfg.walls = walls;
        Ok(())
    }
}
