//! # dem-sampling — outlet measurements for silo discharge
//!
//! The outlet measurements (docs/physics.md, sampling), reproducing Maza et al. 2013 ("Velocity and density scaling
//! at the outlet of a silo…", AIP Conf. Proc. 1542, 674, 2013). The crate
//! is pure: it works on plain slices (`[f64; 3]` positions, velocities and accelerations, `f64`
//! radii, masses and times) and does not depend on the engine. SI units throughout (m, s, kg);
//! every fallible function returns [`Result`] with a [`SamplingError`] naming the field, the value
//! and the allowed range.
//!
//! | module | measurement | equation |
//! |---|---|---|
//! | [`crossing`] | crossings of z = z0, downward (+1) and upward (−1), time/position/velocity at the crossing instant | roots of z + v_z s + ½ a_z s² = z0 in the step, direction −sign(v_z(s)), x(s) = x + v s + ½ a s², v(s) = v + a s |
//! | [`prism`] | solid volume per column of a prism over the outlet, column fractions | ΔV = dx² · chord of the sphere through the column centre clipped to [z_lo, z_hi]; φ_col = V / (dx² (z_hi − z_lo)) |
//! | [`radial`] | φ(r) from columns, v(r) from crossings, v(0), snapshot averages | φ_k = mean of column fractions with centre in bin k; v_k = Σ v_z / Σ d over the crossings in bin k (direction d = ±1: the direction-weighted mean of −\|v_z\|), ratio-estimator SE (= s/√n when all are downward) |
//! | [`centre`] | v(0): the pooled innermost bins divided by the fitted shape's flux-weighted mean over that disc | v̂(0) = v̄_pool / F, F = ∫₀^X (1 − s)^q ds / ∫₀^X (1 − s)^p ds, p = 1/ν_v + 1/ν_φ, q = p + 1/ν_v |
//! | [`batch`] | batch-means SEs of v(r) (and a pool of bins, v(0)) and of φ(r) | SE² = B/(B − 1) Σ_b (S_b − v N_b)² / N²; SE = s(φ̄_b)/√B |
//! | [`decomposition`] | the paper's ρ∫⟨φ⟩⟨v⟩ dA against the counted W: position, weighting and correlation terms, batch-means SEs | u^V = Σ d / Σ 1/\|v_z\| per interval; correlation = −ρ Σ A cov(φ, u^V) |
//! | [`stats`] | the statistics the others share: mean/SD, Welford, batch means, the ratio estimator, blocking, MSER | SE = s/√n; SE² = n/(n − 1) Σ e²/N²; se_{l'} ≤ se_l + 2√(δ_l² + δ_{l'}²); MSER(d) = Σ_{i≥d} (x_i − x̄_d)²/(n − d)² |
//! | [`mod@flow_rate`] | net W from crossings with block / blocking SE, flow series, steady-state detection, W from profiles | W = Σ d_i m_i / (t1 − t0) (down − up); SE = s(W_b)/√n_b; W = −ρ Σ φ_k v_k π (r_{k+1}² − r_k²) |
//!
//! Typical use inside a run: every few steps call [`detect_crossings`] with the start-of-step
//! state (no allocation unless something crosses); every 0.1 s call [`solid_volume_per_column`]
//! on a [`PrismGrid::around_outlet`] grid and [`column_fractions`], then [`phi_profile`] and a
//! [`ProfileAccumulator`]; at the end, [`flow_series`] → [`steady_state`] gives the steady window,
//! on which [`blocking_analysis`], [`velocity_profile`] and [`w_from_profiles`] are evaluated.

pub mod batch;
pub mod centre;
pub mod crossing;
pub mod decomposition;
pub mod error;
pub mod flow_rate;
pub mod prism;
pub mod radial;
pub mod stats;

pub use batch::{snapshot_batch_se, BatchedVelocity};
pub use centre::{centre_velocity, fit_nu_v, flux_weighted_shape, CentreVelocity, NuFit, NuSource};
pub use crossing::{
    crossings_in_step, detect_crossings, Crossing, OutletPlane, Step, StepCrossings, DOWN, UP,
};
pub use decomposition::{flux_decomposition, FluxDecomposition, PrismPair, Term};
pub use error::{Result, SamplingError};
pub use flow_rate::{
    block_average, blocking_analysis, flow_rate, flow_series, steady_state, w_from_profiles,
    window_steadiness, BlockEstimate, BlockingAnalysis, BlockingLevel, FlowInterval, FlowRate,
    Masses, ProfileFlowRate, SteadyCriteria, SteadyState, WindowSteadiness,
};
pub use prism::{column_fractions, solid_volume_per_column, PrismGrid};
pub use radial::{
    phi_profile, velocity_profile, BinSpacing, CentralEstimate, ColumnProfile, ProfileAccumulator,
    RadialBins, VelocityProfile,
};
pub use stats::{BLOCKING_BASE_BLOCKS, BLOCKING_MIN_BLOCKS};

/// A small seeded PRNG for the statistical tests (SplitMix64, Steele, Lea & Flood 2014).
#[cfg(test)]
pub(crate) mod test_rng {
    pub struct SplitMix64(u64);

    impl SplitMix64 {
        pub fn new(seed: u64) -> Self {
            Self(seed)
        }
        pub fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        }
        /// Uniform in [0, 1), 53 bits.
        pub fn next_f64(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
        }
        /// Exponential with mean 1.
        pub fn exp(&mut self) -> f64 {
            -(1.0 - self.next_f64()).ln()
        }
        /// Standard normal (Box–Muller).
        pub fn normal(&mut self) -> f64 {
            let u = 1.0 - self.next_f64();
            let v = self.next_f64();
            (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
        }
    }
}
