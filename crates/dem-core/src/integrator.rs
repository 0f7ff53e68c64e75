//! Time integration.
//!
//! Translation, velocity Verlet (Verlet 1967; Swope et al. 1982):
//! ```text
//! v(t+Δt/2) = v(t) + F(t)/m · Δt/2
//! x(t+Δt)   = x(t) + v(t+Δt/2) Δt
//! F(t+Δt)   = forces(x(t+Δt), v(t+Δt/2), ω(t+Δt/2))
//! v(t+Δt)   = v(t+Δt/2) + F(t+Δt)/m · Δt/2
//! ```
//! Rotation, Fincham's leap-frog (Fincham 1992): the angular velocity lives at half steps,
//! ω(t+Δt/2) = ω(t−Δt/2) + T(t)/I · Δt, and the orientation is advanced with it,
//! q(t+Δt) = exp(½ Δt ω(t+Δt/2)) ⊗ q(t), then renormalised. For a sphere the inertia tensor is
//! isotropic, so the space-frame form is exact and the orientation never feeds back into the
//! forces: it is integrated only when a scene asks for orientations (`ORIENT`), and ω is only
//! updated when torques exist (`FRICTION`).

use crate::observer::PlaneCandidate;
use crate::particles::Vec3;
use nalgebra::UnitQuaternion;

/// Slices of the particle arrays for one chunk of particles.
pub(crate) struct KickDrift<'a> {
    pub pos: &'a mut [Vec3],
    pub vel: &'a mut [Vec3],
    pub omega: &'a mut [Vec3],
    pub orientation: &'a mut [UnitQuaternion<f64>],
    pub force: &'a [Vec3],
    pub torque: &'a [Vec3],
    pub inv_mass: &'a [f64],
    pub inv_inertia: &'a [f64],
    pub ref_pos: &'a [Vec3],
    /// Where to store the half kicks F·Δt/(2m) and T·Δt/(2I) (`dw` empty without friction),
    /// which the dashpots' velocity extrapolation of the coming force pass reads.
    pub dv: &'a mut [Vec3],
    pub dw: &'a mut [Vec3],
}

/// How much wider than the bare bounds the drift's test of a watched plane is, m: the observer
/// repeats the exact test with its own acceleration (F times its own 1/m), which may differ from
/// the engine's in the last place; 1e-9 m is far beyond that rounding.
pub(crate) const WATCH_MARGIN: f64 = 1e-9;

/// First half kick, drift and rotation for one chunk; returns the largest squared displacement
/// since the last neighbour-list build (m²) and, with `WATCH`, the lowest height any particle of
/// the chunk can reach within the step, m.
///
/// With `WATCH`, the same pass tests each particle against the plane z = `z0`: with h = z − z0
/// at the start of the step, the drift moves the centre along z(s) − z0 = h + v s + ½ a s², which
/// for s ∈ [0, Δt] lies within [h + Δt·min(v, 0) + ½Δt²·min(a, 0), h + Δt·max(v, 0) + ½Δt²·max(a, 0)].
/// Every particle whose range reaches the plane (widened by [`WATCH_MARGIN`]) is pushed on
/// `watched` with its start-of-step state, in storage order (`first` is the chunk's first index).
#[inline]
pub(crate) fn kick_drift<const FRICTION: bool, const ORIENT: bool, const WATCH: bool>(
    c: KickDrift<'_>,
    dt: f64,
    z0: f64,
    first: usize,
    watched: &mut Vec<PlaneCandidate>,
) -> (f64, f64) {
    let half = 0.5 * dt;
    let mut max_d2 = 0.0f64;
    let mut lowest = f64::INFINITY;
    for k in 0..c.pos.len() {
        if WATCH {
            let (x, v, f) = (c.pos[k], c.vel[k], c.force[k]);
            let a = f.z * c.inv_mass[k];
            let down = dt * v.z.min(0.0) + half * dt * a.min(0.0);
            let up = dt * v.z.max(0.0) + half * dt * a.max(0.0);
            lowest = lowest.min(x.z + down);
            let h = x.z - z0;
            if h + down <= WATCH_MARGIN && h + up >= -WATCH_MARGIN {
                watched.push(PlaneCandidate {
                    index: first + k,
                    position: x,
                    velocity: v,
                    force: f,
                });
            }
        }
        let dv = c.force[k] * (c.inv_mass[k] * half);
        c.dv[k] = dv;
        let v = c.vel[k] + dv;
        c.vel[k] = v;
        let x = c.pos[k] + v * dt;
        c.pos[k] = x;
        if let Some(r) = c.ref_pos.get(k) {
            max_d2 = max_d2.max((x - r).norm_squared());
        }
        if FRICTION {
            c.dw[k] = c.torque[k] * (c.inv_inertia[k] * half);
            c.omega[k] += c.torque[k] * (c.inv_inertia[k] * dt);
        }
        if ORIENT {
            let q = UnitQuaternion::from_scaled_axis(c.omega[k] * dt) * c.orientation[k];
            c.orientation[k] = UnitQuaternion::new_normalize(q.into_inner());
        }
    }
    (max_d2, lowest)
}

/// Second half kick, v(t+Δt) = v(t+Δt/2) + F(t+Δt)/m · Δt/2.
#[inline]
pub(crate) fn kick(vel: &mut [Vec3], force: &[Vec3], inv_mass: &[f64], dt: f64) {
    let half = 0.5 * dt;
    for ((v, f), im) in vel.iter_mut().zip(force).zip(inv_mass) {
        *v += f * (im * half);
    }
}
