//! Tangential contact: Cundall–Strack spring with history, dashpot and Coulomb cap
//! (Cundall & Strack 1979; Maza et al. 2013, Eq. 6).
//!
//! While a contact lasts the elastic elongation obeys dξ/dt = v_t. Each step ξ is first rotated
//! onto the current tangent plane, keeping its length, then advanced with the velocity of the
//! drift, ξ ← ξ + v_{t,n−½} Δt (the midpoint rule for ξ(t_n), second order), and the trial force is
//! F_t = −k_t ξ − γ_t v̂_t, with the extrapolated velocity v̂_t of the normal dashpot (second order;
//! see [`super::normal`]). If |F_t| > μ max(F_n, 0) the force is scaled down to the Coulomb limit
//! and the spring is reset consistently, ξ = −(F_t + γ_t v̂_t)/k_t, so that the stored elongation
//! matches the force of the law. The history is dropped (set to zero) when the contact opens.
//!
//! The step in which the overlap opens is resolved as in the normal law: the contact began a
//! fraction f of the step before t_n, so ξ grows by v_t f Δt (not v_t Δt, which would leave an
//! O(Δt) elongation for the whole contact), and the jump of the dashpot at touch is weighted by
//! w = ½ + f: the force applied is −k_t ξ − w γ_t v̂_t capped at μ max(F_n, 0) with the weighted
//! normal force of that step, so a sliding contact still transmits exactly μ times the normal
//! impulse. The elongation stored for the next step is that of the law (w = 1). At release the
//! tangential force is continuous (it is capped by μ max(F_n, 0), and F_n ≤ 0 at δ = 0 on the way
//! out), so the closing step needs no tangential part.

use super::lanes::{Real, V3};
use super::normal::Opening;
use crate::material::ContactLaw;
use crate::particles::Vec3;

/// What a step did to the history, for a caller that keeps the history in a wider type than the
/// law's lanes (the mixed-precision kernel, [`crate::precision`]): `delta` is the step's change
/// of ξ (the rotation onto the tangent plane, its length correction and v_t Δt, each formed
/// directly, not as a difference of rounded elongations), valid where `reset` is clear; where it
/// is set, ξ was reset to the Coulomb limit and the law's new `hist` is the value itself.
#[derive(Debug, Clone, Copy)]
pub struct HistoryChange<T: Real> {
    /// The step's change of ξ, m.
    pub delta: V3<T>,
    /// Lanes whose ξ was reset to the Coulomb limit.
    pub reset: T::Mask,
}

/// Tangential force on i (N), updating `hist` (m). `vt`: tangential relative velocity of the
/// drift (m/s), `vt_hat`: its extrapolation to t_n (m/s), `gamma_t`: tangential damping (kg/s),
/// `fn_mag`: normal force of the law (N), `opening` and `fn_applied`: the opening step and the
/// weighted normal force applied (N), `dt`: time step (s). With `change`, the step's change of
/// the history is reported too ([`HistoryChange`]).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn force<T: Real>(
    law: &ContactLaw,
    n: &V3<T>,
    vt: &V3<T>,
    vt_hat: &V3<T>,
    gamma_t: T,
    fn_mag: T,
    opening: &Opening<T>,
    fn_applied: T,
    hist: &mut V3<T>,
    dt: f64,
    change: Option<&mut HistoryChange<T>>,
) -> V3<T> {
    let zero = T::splat(0.0);
    let mut h = *hist;
    let track = change.is_some();
    let mut delta = V3::zero();
    // Rotate the old elongation onto the current tangent plane, keeping its length. The length
    // correction √(h²/h_p²) = 1 + (h·n)²/(2 h_p²) + … rounds to exactly 1 when (h·n)² ≤ ε h² (ε of the lanes' type), which
    // is the common case (the normal turns by ~|v_t|Δt/d per step), so the square root and the
    // division are only paid when they change the result.
    let h2 = h.norm2();
    let hn = h.dot(n);
    h = h - n.scale(hn);
    if track {
        delta = -n.scale(hn);
    }
    let rescale = (hn * hn).gt(T::epsilon() * h2);
    if T::any(rescale) {
        let hp2 = h.norm2();
        let ok = hp2.gt(zero);
        let safe = T::select(ok, hp2, T::splat(1.0));
        let factor = T::select(ok, (h2 / safe).sqrt(), T::splat(1.0));
        if track {
            let grow = h.scale(factor - T::splat(1.0));
            delta = V3::select(rescale, &(delta + grow), &delta);
        }
        h = V3::select(rescale, &h.scale(factor), &h);
    }
    let step = if opening.any {
        opening.fraction * T::splat(dt)
    } else {
        T::splat(dt)
    };
    h = h + vt.scale(step);
    if track {
        delta = delta + vt.scale(step);
    }
    let gt = gamma_t;
    let elastic = h.scale(T::splat(law.kt));
    let mut ft = -(elastic + vt_hat.scale(gt));
    let cap = T::splat(law.mu) * fn_mag.positive_part();
    let ft2 = ft.norm2();
    let slide = ft2.gt(cap * cap);
    if T::any(slide) {
        let safe = T::select(slide, ft2, T::splat(1.0));
        let scaled = ft.scale(cap / safe.sqrt());
        ft = V3::select(slide, &scaled, &ft);
        let reset = -(ft + vt_hat.scale(gt)).scale(T::splat(law.inv_kt));
        *hist = V3::select(slide, &reset, &h);
    } else {
        *hist = h;
    }
    if let Some(c) = change {
        *c = HistoryChange {
            delta,
            reset: slide,
        };
    }
    if opening.any {
        // The opening step: the dashpot's jump weighted by w, capped by the weighted F_n.
        let trial = -(elastic + vt_hat.scale(gt * opening.weight));
        let cap = T::splat(law.mu) * fn_applied.positive_part();
        let t2 = trial.norm2();
        let slide = t2.gt(cap * cap);
        let safe = T::select(slide, t2, T::splat(1.0));
        let capped = V3::select(slide, &trial.scale(cap / safe.sqrt()), &trial);
        ft = V3::select(opening.mask, &capped, &ft);
    }
    ft
}

/// Elastic energy stored in the tangential spring, J.
#[inline]
pub fn energy(law: &ContactLaw, hist: &Vec3) -> f64 {
    0.5 * law.kt * hist.norm_squared()
}
