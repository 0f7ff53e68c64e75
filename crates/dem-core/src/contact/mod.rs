//! The contact law, composed of small parts (in the spirit of LAMMPS' `GranularModel`):
//!
//! * [`normal`]: linear spring–dashpot F_n = k_n δ + γ_n δ̇, optionally clipped at zero;
//! * [`tangential`]: Cundall–Strack spring with history ξ, dashpot and Coulomb cap.
//!
//! Both are integrated to second order in Δt: the dashpots use the velocity extrapolated to the
//! evaluation time, and the steps in which an overlap opens or closes are weighted by their
//! fraction in contact ([`normal`] derives both).
//!
//! The tangential part is compiled in or out of the force kernels by a const generic
//! (`FRICTION`), chosen once per call to `step`: a frictionless scene stores no history and does
//! no torque work. The law is written once over [`lanes::Real`], so the same source evaluates one
//! wall contact (`f64`) or four pair contacts at a time (`f64x4`), bit for bit alike.
//!
//! Conventions for a pair (i, j): n = (x_i − x_j)/|x_i − x_j| points from j to i, the overlap is
//! δ = r_i + r_j − |x_i − x_j|, and the relative velocity of i's surface with respect to j's at the
//! contact point is v_rel = v_i − v_j − (r_i ω_i + r_j ω_j) × n. A wall is a body with r_j = 0,
//! v_j = ω_j = 0 and n pointing from the wall into the particle. The torques are
//! T_i = −r_i n × F_t and T_j = −r_j n × F_t (contact point on each sphere's surface).

pub mod lanes;
pub mod normal;
pub mod tangential;

use crate::material::ContactLaw;
use lanes::{Real, V3};

/// Force and torque arm of one contact (or of one lane of contacts).
#[derive(Debug, Clone, Copy)]
pub struct ContactOutput<T> {
    /// Force on particle i (the partner receives the negative), N.
    pub force: V3<T>,
    /// n × F_t, N (torque on i is −r_i n × F_t, on j is −r_j n × F_t).
    pub n_cross_ft: V3<T>,
    /// Normal force magnitude (positive = repulsive), N.
    pub fn_mag: T,
}

/// Evaluates a contact with unit normal `n` and overlap `delta` > 0, updating the tangential
/// history `hist`. `vrel` is the relative velocity of the last drift (the half-step velocities),
/// `vrel_hat` its extrapolation to the evaluation time (the dashpots' velocity, see
/// [`normal`]); `gamma_n` is the damping for this pair's reduced mass. With `resolve`, a contact
/// whose overlap opened during the drift gets the opening step's weight (off for an evaluation
/// that does not follow a drift, e.g. the first one). With `change`, the step's change of the
/// history is reported ([`tangential::HistoryChange`]; untouched without friction).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn evaluate<T: Real, const FRICTION: bool>(
    law: &ContactLaw,
    n: &V3<T>,
    delta: T,
    vrel: &V3<T>,
    vrel_hat: &V3<T>,
    gamma_n: T,
    hist: &mut V3<T>,
    dt: f64,
    resolve: bool,
    change: Option<&mut tangential::HistoryChange<T>>,
) -> ContactOutput<T> {
    let vn = vrel.dot(n);
    let vn_hat = vrel_hat.dot(n);
    let opening = if resolve {
        normal::opening(delta, vn, dt)
    } else {
        normal::Opening::none()
    };
    let fn_law = normal::force(law, delta, vn_hat, gamma_n);
    let fn_mag = if opening.any {
        normal::resolved(law, delta, vn_hat, gamma_n, opening.weight)
    } else {
        fn_law
    };
    let mut force = n.scale(fn_mag);
    let mut n_cross_ft = V3::zero();
    if FRICTION {
        let vt = *vrel - n.scale(vn);
        let vt_hat = *vrel_hat - n.scale(vn_hat);
        let ft = tangential::force(
            law,
            n,
            &vt,
            &vt_hat,
            gamma_n * T::splat(law.gamma_t_ratio),
            fn_law,
            &opening,
            fn_mag,
            hist,
            dt,
            change,
        );
        force = force + ft;
        n_cross_ft = n.cross(&ft);
    }
    ContactOutput {
        force,
        n_cross_ft,
        fn_mag,
    }
}
