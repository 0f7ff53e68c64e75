//! Particle storage: a struct of arrays, one array per quantity, indexed by *storage index*.
//!
//! Storage order changes (spatial sorting for cache locality), so every particle also carries a
//! stable `id` assigned when it was added; [`Particles::index_of`] maps ids back to indices.
//! Units: positions m, velocities m/s, angular velocities rad/s, forces N, torques N·m,
//! radii m, masses kg.

use nalgebra::{UnitQuaternion, Vector3};

/// 3-vector of f64 used throughout the engine.
pub type Vec3 = Vector3<f64>;

/// Spheres as a struct of arrays.
#[derive(Debug, Clone, Default)]
pub struct Particles {
    /// Stable id of each particle (never reused).
    pub id: Vec<u32>,
    /// Centre position, m.
    pub pos: Vec<Vec3>,
    /// Translational velocity (at full steps), m/s.
    pub vel: Vec<Vec3>,
    /// Angular velocity (at half steps, Fincham leap-frog), rad/s.
    pub omega: Vec<Vec3>,
    /// Total force of the last force evaluation, including gravity, N.
    pub force: Vec<Vec3>,
    /// Total torque of the last force evaluation, N·m.
    pub torque: Vec<Vec3>,
    /// Radius, m.
    pub radius: Vec<f64>,
    /// Mass, kg.
    pub mass: Vec<f64>,
    /// 1/mass, 1/kg.
    pub inv_mass: Vec<f64>,
    /// 1/moment of inertia (solid sphere I = 2/5 m r²), 1/(kg m²).
    pub inv_inertia: Vec<f64>,
    /// Orientation; empty unless the scene tracks orientations.
    pub orientation: Vec<UnitQuaternion<f64>>,
    /// index_of[id] = storage index (u32::MAX for ids not present).
    index_of: Vec<u32>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Storage index of the particle with stable id `id`.
    pub fn index_of(&self, id: u32) -> Option<usize> {
        match self.index_of.get(id as usize) {
            Some(&i) if i != u32::MAX => Some(i as usize),
            _ => None,
        }
    }

    /// The next id that [`Particles::push`] would assign.
    pub fn next_id(&self) -> u32 {
        self.index_of.len() as u32
    }

    /// Appends one sphere with a given id (restoring a state); ids below `next_id` that are not
    /// present stay unmapped.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn push_with_id(
        &mut self,
        id: u32,
        pos: Vec3,
        vel: Vec3,
        omega: Vec3,
        radius: f64,
        mass: f64,
        orient: bool,
    ) {
        if self.index_of.len() <= id as usize {
            self.index_of.resize(id as usize + 1, u32::MAX);
        }
        let k = self.len();
        self.push(pos, vel, omega, radius, mass, orient);
        self.index_of.pop();
        self.id[k] = id;
        self.index_of[id as usize] = k as u32;
    }

    /// Reserves ids up to `next_id` (exclusive).
    pub(crate) fn reserve_ids(&mut self, next_id: u32) {
        if self.index_of.len() < next_id as usize {
            self.index_of.resize(next_id as usize, u32::MAX);
        }
    }

    /// Appends one sphere and returns its id. Inputs are validated by the caller.
    pub(crate) fn push(
        &mut self,
        pos: Vec3,
        vel: Vec3,
        omega: Vec3,
        radius: f64,
        mass: f64,
        orient: bool,
    ) -> u32 {
        let id = self.next_id();
        self.index_of.push(self.pos.len() as u32);
        self.id.push(id);
        self.pos.push(pos);
        self.vel.push(vel);
        self.omega.push(omega);
        self.force.push(Vec3::zeros());
        self.torque.push(Vec3::zeros());
        self.radius.push(radius);
        self.mass.push(mass);
        self.inv_mass.push(1.0 / mass);
        self.inv_inertia.push(1.0 / (0.4 * mass * radius * radius));
        if orient {
            self.orientation.push(UnitQuaternion::identity());
        }
        id
    }

    /// Reorders storage so that new index k holds the particle previously at `perm[k]`.
    pub(crate) fn permute(&mut self, perm: &[u32]) {
        fn apply<T: Copy>(v: &mut Vec<T>, perm: &[u32]) {
            if v.is_empty() {
                return;
            }
            let old = std::mem::take(v);
            v.extend(perm.iter().map(|&p| old[p as usize]));
        }
        apply(&mut self.id, perm);
        apply(&mut self.pos, perm);
        apply(&mut self.vel, perm);
        apply(&mut self.omega, perm);
        apply(&mut self.force, perm);
        apply(&mut self.torque, perm);
        apply(&mut self.radius, perm);
        apply(&mut self.mass, perm);
        apply(&mut self.inv_mass, perm);
        apply(&mut self.inv_inertia, perm);
        apply(&mut self.orientation, perm);
        for (k, &id) in self.id.iter().enumerate() {
            self.index_of[id as usize] = k as u32;
        }
    }

    /// Largest radius, m (0 when empty).
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }
}
