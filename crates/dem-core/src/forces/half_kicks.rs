//! The half kicks of the previous evaluation, which extrapolate the drift's half-step velocities
//! to the evaluation time for the dashpots ([`crate::contact::normal`]).

use super::CHUNK;
use crate::particles::Vec3;
use rayon::prelude::*;

/// Per-particle half kicks of the previous evaluation, F Δt/(2m) and T Δt/(2I) (m/s, rad/s):
/// v̂ = v_{n−½} + dv and ω̂ = ω_{n−½} + dw extrapolate the velocities of the drift to the
/// evaluation time (zero when the evaluation does not follow a drift).
#[derive(Debug, Default, Clone)]
pub(crate) struct HalfKicks {
    pub dv: Vec<Vec3>,
    pub dw: Vec<Vec3>,
    /// Set when the integrator's kick–drift has just stored them (the same products F·(Δt/2m)
    /// and T·(Δt/2I) it applies), so that the pair pass need not compute them again in a
    /// parallel loop of its own; cleared by every pass and by every storage permutation.
    pub fresh: bool,
}

impl HalfKicks {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn update<const FRICTION: bool>(
        &mut self,
        force: &[Vec3],
        torque: &[Vec3],
        inv_mass: &[f64],
        inv_inertia: &[f64],
        dt: f64,
        resolve: bool,
        parallel: bool,
    ) {
        let n = force.len();
        if resolve && self.fresh && self.dv.len() == n && (!FRICTION || self.dw.len() == n) {
            self.fresh = false;
            return;
        }
        self.fresh = false;
        self.dv.resize(n, Vec3::zeros());
        if FRICTION {
            self.dw.resize(n, Vec3::zeros());
        }
        if !resolve {
            self.dv.fill(Vec3::zeros());
            self.dw.fill(Vec3::zeros());
            return;
        }
        let half = 0.5 * dt;
        let kick = |out: &mut [Vec3], f: &[Vec3], inv: &[f64]| {
            for ((o, f), im) in out.iter_mut().zip(f).zip(inv) {
                *o = f * (im * half);
            }
        };
        if parallel {
            self.dv
                .par_chunks_mut(CHUNK)
                .zip(force.par_chunks(CHUNK).zip(inv_mass.par_chunks(CHUNK)))
                .for_each(|(o, (f, im))| kick(o, f, im));
        } else {
            kick(&mut self.dv, force, inv_mass);
        }
        if FRICTION {
            if parallel {
                self.dw
                    .par_chunks_mut(CHUNK)
                    .zip(torque.par_chunks(CHUNK).zip(inv_inertia.par_chunks(CHUNK)))
                    .for_each(|(o, (t, ii))| kick(o, t, ii));
            } else {
                kick(&mut self.dw, torque, inv_inertia);
            }
        }
    }
}
