//! Tangential contact: Cundall–Strack spring with history, dashpot and Coulomb cap
//! (Cundall & Strack 1979; Maza et al. 2013, Eq. 6).
//!
//! While a contact lasts the elastic elongation obeys dξ/dt = v_t (explicit Euler update). Each
//! step ξ is first rotated onto the current tangent plane, keeping its length, then
//! ξ ← ξ + v_t Δt, and the trial force is F_t = −k_t ξ − γ_t v_t. If |F_t| > μ max(F_n, 0) the force
//! is scaled down to the Coulomb limit and the spring is reset consistently,
//! ξ = −(F_t + γ_t v_t)/k_t, so that the stored elongation matches the force actually applied.
//! The history is dropped (set to zero) when the contact opens.

use super::lanes::{Real, V3};
use crate::material::ContactLaw;
use crate::particles::Vec3;

/// Tangential force on i (N), updating `hist` (m). `vt`: tangential relative velocity (m/s),
/// `gamma_t`: tangential damping (kg/s), `fn_mag`: normal force (N), `dt`: time step (s).
#[inline(always)]
pub fn force<T: Real>(
    law: &ContactLaw,
    n: &V3<T>,
    vt: &V3<T>,
    gamma_t: T,
    fn_mag: T,
    hist: &mut V3<T>,
    dt: f64,
) -> V3<T> {
    let zero = T::splat(0.0);
    let mut h = *hist;
    // Rotate the old elongation onto the current tangent plane, keeping its length. The length
    // correction √(h²/h_p²) = 1 + (h·n)²/(2 h_p²) + … rounds to exactly 1 when (h·n)² ≤ ε h², which
    // is the common case (the normal turns by ~|v_t|Δt/d per step), so the square root and the
    // division are only paid when they change the result.
    let h2 = h.norm2();
    let hn = h.dot(n);
    h = h - n.scale(hn);
    let rescale = (hn * hn).gt(T::splat(f64::EPSILON) * h2);
    if T::any(rescale) {
        let hp2 = h.norm2();
        let ok = hp2.gt(zero);
        let safe = T::select(ok, hp2, T::splat(1.0));
        let factor = T::select(ok, (h2 / safe).sqrt(), T::splat(1.0));
        h = V3::select(rescale, &h.scale(factor), &h);
    }
    h = h + vt.scale(T::splat(dt));
    let gt = gamma_t;
    let mut ft = -(h.scale(T::splat(law.kt)) + vt.scale(gt));
    let cap = T::splat(law.mu) * fn_mag.positive_part();
    let ft2 = ft.norm2();
    let slide = ft2.gt(cap * cap);
    if T::any(slide) {
        let safe = T::select(slide, ft2, T::splat(1.0));
        let scaled = ft.scale(cap / safe.sqrt());
        ft = V3::select(slide, &scaled, &ft);
        let reset = -(ft + vt.scale(gt)).scale(T::splat(law.inv_kt));
        h = V3::select(slide, &reset, &h);
    }
    *hist = h;
    ft
}

/// Elastic energy stored in the tangential spring, J.
#[inline]
pub fn energy(law: &ContactLaw, hist: &Vec3) -> f64 {
    0.5 * law.kt * hist.norm_squared()
}
