//! What a driver or a test reads off the state without changing it: the health scan for
//! non-finite values, energies and momenta, the contacts with the forces applied, the largest
//! overlap and the memory held.

use super::*;

/// One contact of the current state, for output and diagnostics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactRecord {
    /// Id of the particle.
    pub i: u32,
    /// Id of the partner particle, or the wall's kind code (−1 plane, −2 cylinder, −3 plate).
    pub j: i64,
    /// Index of the wall in the scene (for wall contacts).
    pub wall: Option<usize>,
    /// Overlap δ, m.
    pub overlap: f64,
    /// Normal force on i (positive = repulsive), N.
    pub fn_mag: f64,
    /// Magnitude of the tangential force, N.
    pub ft_mag: f64,
}

/// A non-finite quantity of one particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NonFiniteValue {
    /// Stable id of the particle (the smallest id among the particles with a non-finite value).
    pub id: u32,
    /// `position`, `velocity` or `angular_velocity` (the first of these that is non-finite).
    pub quantity: &'static str,
}

/// What a driver watches to tell a sane run from a failing one ([`Simulation::health`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Health {
    /// Steps taken.
    pub step: u64,
    /// Number of particles.
    pub particles: usize,
    /// Largest overlap over particle pairs and walls, divided by the smaller radius of the pair
    /// (the sphere's radius for a wall); 0 without contacts. Above ~0.1 the contact is far from
    /// the small-overlap regime the linear law models (too soft a k_n for the impact speeds).
    pub max_overlap_ratio: f64,
    /// The first particle (smallest id) with a non-finite position, velocity or angular velocity.
    pub non_finite: Option<NonFiniteValue>,
    /// Energy of the state, as [`Simulation::energy`] (but with the normal elastic energy measured
    /// from the current positions even when the neighbour list is not current).
    pub energy: Energy,
}

impl Health {
    /// Whether every particle quantity is finite.
    pub fn is_finite(&self) -> bool {
        self.non_finite.is_none()
    }
}

/// Energy of the state, J.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Energy {
    /// Σ ½ m v².
    pub kinetic_translational: f64,
    /// Σ ½ I ω² (ω at the half step).
    pub kinetic_rotational: f64,
    /// Σ −m g·x.
    pub gravitational: f64,
    /// Σ ½ k_n δ² over contacts.
    pub elastic_normal: f64,
    /// Σ ½ k_t |ξ|² over contacts.
    pub elastic_tangential: f64,
}

impl Energy {
    /// Sum of all terms, J.
    pub fn total(&self) -> f64 {
        self.kinetic_translational
            + self.kinetic_rotational
            + self.gravitational
            + self.elastic_normal
            + self.elastic_tangential
    }
}

impl Simulation {
    /// The first particle (smallest id) with a non-finite position, velocity or angular velocity.
    pub(super) fn first_non_finite(&self) -> Option<NonFiniteValue> {
        let p = &self.particles;
        let finite = |v: &Vec3| v.x.is_finite() & v.y.is_finite() & v.z.is_finite();
        // Fast pass without early exit (vectorises); the slow pass only runs on failure.
        let mut all = true;
        for k in 0..p.len() {
            all &= finite(&p.pos[k]) & finite(&p.vel[k]) & finite(&p.omega[k]);
        }
        if all {
            return None;
        }
        let mut best: Option<NonFiniteValue> = None;
        for k in 0..p.len() {
            let quantity = if !finite(&p.pos[k]) {
                "position"
            } else if !finite(&p.vel[k]) {
                "velocity"
            } else if !finite(&p.omega[k]) {
                "angular_velocity"
            } else {
                continue;
            };
            if best.is_none_or(|b| p.id[k] < b.id) {
                best = Some(NonFiniteValue {
                    id: p.id[k],
                    quantity,
                });
            }
        }
        best
    }

    pub(super) fn non_finite_error(&self, bad: NonFiniteValue) -> DemError {
        DemError::NonFinite {
            step: self.steps,
            id: bad.id,
            quantity: bad.quantity.to_string(),
        }
    }

    /// The numbers a driver watches, in one O(N) pass without allocation when the neighbour list
    /// is current (after a step): the largest overlap ratio over pairs and walls, the first
    /// non-finite particle and the energy. It costs about 40 % of a step of a dense packing
    /// (≈ 12 ns per particle), so a guard should call it every few tens of steps, not every step.
    pub fn health(&self) -> Health {
        let p = &self.particles;
        let (kinetic_translational, kinetic_rotational) = self.kinetic_energy();
        let mut energy = Energy {
            kinetic_translational,
            kinetic_rotational,
            ..Energy::default()
        };
        for k in 0..p.len() {
            energy.gravitational -= p.mass[k] * self.cfg.gravity.dot(&p.pos[k]);
        }
        let mut worst = 0.0f64;
        let mut elastic = 0.0;
        let mut visit = |delta: f64, r: f64| {
            elastic += contact::normal::energy(&self.law, delta);
            worst = worst.max(delta / r);
        };
        if self.lists.valid {
            for (i, slots) in self.lists.pairs.rows() {
                for s in slots {
                    let j = self.lists.pairs.j[s] as usize;
                    let rs = p.radius[i] + p.radius[j];
                    let d2 = (p.pos[i] - p.pos[j]).norm_squared();
                    if d2 < rs * rs {
                        visit(rs - d2.sqrt(), p.radius[i].min(p.radius[j]));
                    }
                }
            }
            for (wall, wl) in self.cfg.walls.iter().zip(&self.lists.walls) {
                for (e, &pi) in wl.particle.iter().enumerate() {
                    let i = pi as usize;
                    let side = wl.side.get(e).copied().unwrap_or(0);
                    let (dist, _, _) = wall.contact(&p.pos[i], side);
                    if dist < p.radius[i] {
                        visit(p.radius[i] - dist, p.radius[i]);
                    }
                }
            }
        } else {
            overlap::pairs(&p.pos, &p.radius, 0, |i, j, d| {
                visit(d, p.radius[i].min(p.radius[j]))
            });
            overlap::walls(&p.pos, &p.radius, &self.cfg.walls, 0, |i, _, d| {
                visit(d, p.radius[i])
            });
        }
        energy.elastic_normal = elastic;
        if self.friction {
            energy.elastic_tangential = self
                .lists
                .history
                .iter()
                .chain(self.lists.walls.iter().flat_map(|wl| wl.hist.iter()))
                .map(|h| contact::tangential::energy(&self.law, h))
                .sum();
        }
        Health {
            step: self.steps,
            particles: p.len(),
            max_overlap_ratio: worst,
            non_finite: self.first_non_finite(),
            energy,
        }
    }

    /// The contacts of the current state, with the forces the last evaluation applied (those of
    /// the current positions: the normal part along n, opening-step weight included, and the
    /// magnitude of the rest). Empty while the forces are stale (before the first step, or after
    /// the state was changed from outside, until the next `step`, which may be `step(0)`).
    pub fn contacts(&self) -> Vec<ContactRecord> {
        let p = &self.particles;
        let mut out = Vec::new();
        if !(self.lists.valid && self.forces_valid) {
            return out;
        }
        let split = |f: &Vec3, n: &Vec3| {
            let fn_mag = f.dot(n);
            (fn_mag, (f - n * fn_mag).norm())
        };
        for (i, slots) in self.lists.pairs.rows() {
            for s in slots {
                let j = self.lists.pairs.j[s] as usize;
                let d = p.pos[i] - p.pos[j];
                let rs = p.radius[i] + p.radius[j];
                let dist = d.norm();
                if dist >= rs {
                    continue;
                }
                let n = if dist > 0.0 { d / dist } else { Vec3::z() };
                let (fn_mag, ft_mag) = split(&self.scratch.slot_force(s), &n);
                out.push(ContactRecord {
                    i: p.id[i],
                    j: p.id[j] as i64,
                    wall: None,
                    overlap: rs - dist,
                    fn_mag,
                    ft_mag,
                });
            }
        }
        for (w, (wall, wl)) in self.cfg.walls.iter().zip(&self.lists.walls).enumerate() {
            for (e, &pi) in wl.particle.iter().enumerate() {
                let i = pi as usize;
                let side = wl.side.get(e).copied().unwrap_or(0);
                let (dist, n, _) = wall.contact(&p.pos[i], side);
                if dist >= p.radius[i] {
                    continue;
                }
                let (fn_mag, ft_mag) = split(&wl.applied.get(e).copied().unwrap_or_default(), &n);
                out.push(ContactRecord {
                    i: p.id[i],
                    j: wall.kind_code(),
                    wall: Some(w),
                    overlap: p.radius[i] - dist,
                    fn_mag,
                    ft_mag,
                });
            }
        }
        out
    }

    /// Translational Σ ½ m v² and rotational Σ ½ I ω² kinetic energy, J (no contact work, unlike
    /// [`Simulation::energy`]).
    pub fn kinetic_energy(&self) -> (f64, f64) {
        let p = &self.particles;
        let (mut kt, mut kr) = (0.0, 0.0);
        for k in 0..p.len() {
            kt += 0.5 * p.mass[k] * p.vel[k].norm_squared();
            kr += 0.5 / p.inv_inertia[k] * p.omega[k].norm_squared();
        }
        (kt, kr)
    }

    /// Energy bookkeeping of the current state, J: the one [`Simulation::health`] computes, so
    /// the two agree, and the elastic energy is counted from the positions alone when the
    /// neighbour list is not valid (after a relocation, a change of material or walls).
    pub fn energy(&self) -> Energy {
        self.health().energy
    }

    /// Total linear momentum Σ m v, kg m/s.
    pub fn linear_momentum(&self) -> Vec3 {
        let p = &self.particles;
        (0..p.len()).fold(Vec3::zeros(), |acc, k| acc + p.vel[k] * p.mass[k])
    }

    /// Total angular momentum about the origin, Σ (m x × v + I ω), kg m²/s.
    pub fn angular_momentum(&self) -> Vec3 {
        let p = &self.particles;
        (0..p.len()).fold(Vec3::zeros(), |acc, k| {
            acc + p.pos[k].cross(&p.vel[k]) * p.mass[k] + p.omega[k] / p.inv_inertia[k]
        })
    }

    /// Largest overlap over all contacts divided by the smaller radius of the pair (0 if none).
    pub fn max_overlap_ratio(&self) -> f64 {
        let p = &self.particles;
        self.contacts()
            .iter()
            .map(|c| {
                let ri = p.radius[p.index_of(c.i).unwrap()];
                let r = if c.j >= 0 {
                    ri.min(p.radius[p.index_of(c.j as u32).unwrap()])
                } else {
                    ri
                };
                c.overlap / r
            })
            .fold(0.0, f64::max)
    }

    /// Bytes held by the particle arrays, the neighbour lists, the history and the force scratch
    /// buffers (capacities, so what is really allocated).
    pub fn memory_bytes(&self) -> usize {
        fn b<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        let p = &self.particles;
        let particles = b(&p.id)
            + b(&p.pos)
            + b(&p.vel)
            + b(&p.omega)
            + b(&p.force)
            + b(&p.torque)
            + b(&p.radius)
            + b(&p.mass)
            + b(&p.inv_mass)
            + b(&p.inv_inertia)
            + b(&p.orientation)
            + p.len() * 4;
        let l = &self.lists.pairs;
        let list = b(&l.start)
            + b(&l.j)
            + b(&l.row)
            + b(&l.t_start)
            + b(&l.t_slot)
            + b(&l.t_col)
            + self.lists.gamma.bytes()
            + b(&self.lists.history)
            + b(&self.lists.reference);
        let walls: usize = self
            .lists
            .walls
            .iter()
            .map(|w| {
                b(&w.particle)
                    + b(&w.gamma)
                    + b(&w.hist)
                    + b(&w.side)
                    + b(&w.applied)
                    + b(&w.applied_torque)
            })
            .sum();
        let s = &self.scratch;
        particles + list + walls + s.bytes()
    }
}
