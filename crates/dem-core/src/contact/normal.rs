//! Normal contact: linear spring–dashpot (Maza et al. 2013, Eq. 5; Cundall & Strack 1979).
//!
//! F_n = k_n δ + γ_n δ̇ along n, with δ the overlap and δ̇ = −v_rel·n (> 0 while approaching).
//! Unclipped, the law is exactly linear, so the restitution of an isolated contact is
//! e = exp(−π ζ / √(1 − ζ²)). With `clip_attraction` the force is max(F_n, 0): the contact then
//! releases when k_n δ + γ_n δ̇ first reaches zero, slightly before δ = 0, and the restitution is
//! higher than the target (see the restitution tests for the exact value).

use super::lanes::Real;
use crate::material::ContactLaw;

/// Normal force magnitude (positive pushes the bodies apart), N.
/// `delta`: overlap (m); `vn`: normal relative velocity v_rel·n (m/s); `gamma_n`: damping (kg/s).
#[inline(always)]
pub fn force<T: Real>(law: &ContactLaw, delta: T, vn: T, gamma_n: T) -> T {
    let f = T::splat(law.kn) * delta - gamma_n * vn;
    if law.clip {
        f.positive_part()
    } else {
        f
    }
}

/// Elastic energy stored in the normal spring, J.
#[inline]
pub fn energy(law: &ContactLaw, delta: f64) -> f64 {
    0.5 * law.kn * delta * delta
}
