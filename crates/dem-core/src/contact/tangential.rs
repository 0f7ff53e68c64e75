//! Tangential contact: Cundall–Strack spring with history, dashpot and Coulomb cap
//! (Cundall & Strack 1979; Maza et al. 2013, Eq. 6).
//!
//! While a contact lasts the elastic elongation obeys dξ/dt = v_t (explicit Euler update). Each
//! step ξ is first rotated onto the current tangent plane, keeping its length, then
//! ξ ← ξ + v_t Δt, and the trial force is F_t = −k_t ξ − γ_t v_t. If |F_t| > μ max(F_n, 0) the force
//! is scaled down to the Coulomb limit and the spring is reset consistently,
//! ξ = −(F_t + γ_t v_t)/k_t, so that the stored elongation matches the force actually applied.
//! The history is dropped (set to zero) when the contact opens.

use crate::material::ContactLaw;
use crate::particles::Vec3;

/// Tangential force on i (N), updating `hist` (m). `vt`: tangential relative velocity (m/s),
/// `gamma_t`: tangential damping (kg/s), `fn_mag`: normal force (N), `dt`: time step (s).
#[inline(always)]
pub fn force(
    law: &ContactLaw,
    n: &Vec3,
    vt: &Vec3,
    gamma_t: f64,
    fn_mag: f64,
    hist: &mut Vec3,
    dt: f64,
) -> Vec3 {
    let mut h = *hist;
    // Rotate the old elongation onto the current tangent plane, keeping its length. The length
    // correction √(h²/h_p²) = 1 + (h·n)²/(2 h_p²) + … rounds to exactly 1 when (h·n)² ≤ ε h², which
    // is the common case (the normal turns by ~|v_t|Δt/d per step), so the square root and the
    // division are only paid when they change the result.
    let h2 = h.norm_squared();
    if h2 > 0.0 {
        let hn = h.dot(n);
        h -= n * hn;
        if hn * hn > f64::EPSILON * h2 {
            let hp2 = h.norm_squared();
            if hp2 > 0.0 {
                h *= (h2 / hp2).sqrt();
            }
        }
    }
    h += vt * dt;
    let mut ft = -(h * law.kt) - vt * gamma_t;
    let cap = law.mu * fn_mag.max(0.0);
    let ft2 = ft.norm_squared();
    if ft2 > cap * cap {
        ft *= if ft2 > 0.0 { cap / ft2.sqrt() } else { 0.0 };
        h = -(ft + vt * gamma_t) * law.inv_kt;
    }
    *hist = h;
    ft
}

/// Elastic energy stored in the tangential spring, J.
#[inline]
pub fn energy(law: &ContactLaw, hist: &Vec3) -> f64 {
    0.5 * law.kt * hist.norm_squared()
}
