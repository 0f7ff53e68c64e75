//! The arithmetic of the pair kernel: full double precision, or a mixed-precision path that
//! evaluates the contact law in single precision on quantities relative to the pair.
//!
//! # `F64` (the default)
//!
//! Every operation in f64. Results are bit-identical for any thread count and CPU.
//!
//! # `Mixed`
//!
//! The pair kernel of [`crate::forces`] splits each contact in two:
//!
//! 1. **Relative quantities, in f64.** Positions, velocities and the tangential history stay f64
//!    in storage. Per contact the kernel forms, in f64, the separation d = x_i − x_j, its length
//!    |d|, the overlap δ = r_i + r_j − |d|, and the translational relative velocities v_i − v_j and
//!    (v_i + Δv_i) − (v_j + Δv_j) (the drift's and the extrapolated one). Then it rounds them to
//!    f32. The overlap must be formed before rounding: at k_n = 1e8 a settled packing overlaps by
//!    about 1e-4 r_p, and |d| ≈ 2 r_p rounded to f32 carries an absolute error of ε₃₂ r_p ≈ 1.2e-7 r_p,
//!    0.1 % of δ, where the rounded δ carries ε₃₂/2 of itself.
//! 2. **The law, in f32**, eight contacts at a time (`wide::f32x8`, the same source as the f64
//!    kernel, [`crate::contact::lanes::Real`]): the unit normal d/|d|, the rotational part of the
//!    relative velocity, the normal and tangential forces, the Coulomb cap and the history
//!    update. The parameters k_n, k_t, γ, μ and Δt enter rounded to f32 (relative error ≤ ε₃₂/2).
//! 3. **Per-slot buffers** (the force on i and n × F_t) are f32: half the bytes that the kernel
//!    writes and the gather reads.
//! 4. **The tangential history accumulates in f64.** The law reads ξ rounded to f32 and returns
//!    the step's change Δξ (the rotation onto the tangent plane, its length correction and
//!    v_t Δt, each formed directly; [`crate::contact::tangential::HistoryChange`]), and the
//!    stored ξ becomes ξ + Δξ in f64 (or the law's value where the Coulomb cap reset it). Kept in
//!    f32, ξ would lose every increment below half an ulp of itself: a contact that lasts, as in
//!    a packing at rest or a silo's stagnant zone, would then let slow creep (|v_t| Δt < u|ξ|)
//!    go unresisted, and the rounding of ξ would accumulate over the contact's life.
//! 5. **The gather sums in f64**, in the same fixed order as the f64 path. The walls, the
//!    closing steps (rare, and their overlap δ_{n−1} is a difference of two f64 quantities), the
//!    integrator and the diagnostics stay f64.
//!
//! One decision of the law reads f32 values: whether the step is the one in which the overlap
//! opened, δ_n ≤ −v_n Δt. A touch that falls exactly at a step's end (δ_n = −v_n Δt to rounding)
//! may be taken as the opening step by one kernel and not by the other; the results then differ
//! by the scheme's own phase error, O((ω₀Δt)²), not by the f32 bound below. That set of touch
//! phases has measure zero: it is met by constructed starts, not by a packing.
//!
//! Within the mode results are deterministic: bit-identical for any thread count (each contact is
//! evaluated alone, and the sums keep their order). They differ from the f64 path at the rounding
//! level of f32.
//!
//! ## Error model
//!
//! u = 2⁻²⁴ ≈ 6e-8 is f32's unit roundoff. One evaluation of the law rounds fewer than K = 32
//! times on any path (the inputs, the parameters, the normal, the dot products, the spring and
//! dashpot terms, the Coulomb cap), each by at most u of the largest term it touches, so its
//! force is off by at most K u F_s, F_s the sum of the magnitudes of the law's terms. Positions,
//! velocities and the history stay f64, so these errors enter the motion only as force errors,
//! and a contact (a stable linear oscillator) does not amplify them: the velocities after a
//! contact are off by at most K u Σ F_s Δt / m_eff. Hence (derived in
//! `crates/dem-core/tests/mixed_precision.rs`, which tests each):
//!
//! * restitution of a head-on impact, and e² for a frictionless elastic one: K u (2 + 6ζ);
//! * tangential impulse of a sliding contact: μ times the normal impulse to 2 K u;
//! * a sticking contact: K u (2 + 6ζ) plus the history's 2u per step over its N_c = t_c/Δt steps.
//!
//! These bounds are 4e-6 to 3e-5 at the paper's material; the differences measured are 1e-9 to
//! 2e-7 (the roundings are nearly independent and unbiased). The scheme's own time-step error is
//! O((ω₀Δt)²), about 1e-3 at t_c/77 and 2.5e-2 at t_c/20: mixed precision is far below it. In a
//! packing the difference grows chaotically, like any perturbation; its effect on a study's
//! quantities is measured, not bounded (docs/physics.md §6).

use crate::error::{DemError, Result};

/// The arithmetic of the pair kernel (see the module documentation). In scene files `"f64"` or
/// `"mixed"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Every operation in f64 (the default).
    #[default]
    F64,
    /// The law in f32 on pair-relative quantities formed in f64; sums in f64.
    Mixed,
}

impl Precision {
    /// The name used in scene files: `"f64"` or `"mixed"`.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::Mixed => "mixed",
        }
    }

    /// Parses a scene file's name; `field` names the setting in the error.
    pub fn parse(field: &str, value: &str) -> Result<Self> {
        match value {
            "f64" => Ok(Precision::F64),
            "mixed" => Ok(Precision::Mixed),
            _ => Err(DemError::invalid(
                field,
                format!("{value:?}"),
                "\"f64\" or \"mixed\"",
            )),
        }
    }
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
