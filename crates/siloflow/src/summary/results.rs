//! `run.json`'s `results`: W, v(0), φ(0) and W from the profiles, each with its SE, the flux
//! decomposition and the steady-state check. The definitions are those of
//! [`crate::run::window::WindowStats`] (docs/physics.md); a value undefined for the window (an
//! SE from too few samples, v(0) without an outlet) is None and is written as null.

use serde::{Deserialize, Serialize};

/// The results that depend on the sampling window alone: what the same window of the run's
/// tables gives again ([`crate::run::window::window_of_run`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindowResults {
    /// Net W (down minus up) over the window, kg/s, and its blocking-analysis SE.
    pub w_kg_s: Option<f64>,
    pub w_se_kg_s: Option<f64>,
    /// W of the downward crossings alone, kg/s.
    pub w_down_only_kg_s: Option<f64>,
    /// Upward crossings in the window.
    #[serde(default)]
    pub upward_crossings: u64,
    /// Block length of W's SE, s.
    pub w_block_length_s: Option<f64>,
    /// W = 2π ρ ∫ φ(r) v(r) r dr from the profiles ± SE, kg/s: the scene's prism, the paper's
    /// (base on the outlet plane) and the one centred on the plane.
    pub w_from_profiles_kg_s: Option<f64>,
    pub w_from_profiles_se_kg_s: Option<f64>,
    pub w_from_profiles_paper_prism_kg_s: Option<f64>,
    pub w_from_profiles_paper_prism_se_kg_s: Option<f64>,
    pub w_from_profiles_centred_prism_kg_s: Option<f64>,
    pub w_from_profiles_centred_prism_se_kg_s: Option<f64>,
    /// W's flux decomposition (None with fewer than 4 fine snapshots in the window).
    pub flux_decomposition: Option<FluxDecomposition>,
    /// How the profiles' SEs were estimated.
    pub profile_se: Option<ProfileSe>,
    /// v(0) ± SE, m/s (negative downwards).
    pub v0_m_s: Option<f64>,
    pub v0_se_m_s: Option<f64>,
    /// How v(0) was measured ("none" without crossings).
    pub v0_source: Option<String>,
    /// The pooled mean of the innermost bins ± SE (m/s) and the radius they reach (m).
    pub v0_pooled_m_s: Option<f64>,
    pub v0_pooled_se_m_s: Option<f64>,
    pub v0_pooled_r_max_m: Option<f64>,
    /// The fitted shape's flux-weighted mean over those bins, over its value at r = 0.
    pub v0_shape_factor: Option<f64>,
    /// The exponent ν_v behind the shape factor, where it came from, and the fit's χ²/dof.
    pub v0_nu_v: Option<f64>,
    pub v0_nu_v_source: Option<String>,
    pub v0_nu_v_fit_chi2_dof: Option<f64>,
    /// φ(0) ± SE (the scene's prism).
    pub phi0: Option<f64>,
    pub phi0_se: Option<f64>,
    /// Packing snapshots in the window.
    #[serde(default)]
    pub packing_snapshots: u64,
}

/// `results`: the window's results and what the run adds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Results {
    #[serde(flatten)]
    pub window: WindowResults,
    /// √(2gR), m/s.
    #[serde(rename = "sqrt_2gR_m_s")]
    pub sqrt_2g_r_m_s: Option<f64>,
    /// |v(0)|/√(2gR), and whether it lies within the paper's 10 % of 1.
    #[serde(rename = "v0_over_sqrt_2gR")]
    pub v0_over_sqrt_2g_r: Option<f64>,
    #[serde(rename = "v0_within_10pct_of_sqrt_2gR")]
    pub v0_within_10pct_of_sqrt_2g_r: Option<bool>,
    /// The Beverloo estimate of W for the scene, kg/s.
    pub beverloo_w_kg_s: Option<f64>,
    /// The steady-state check of the flow series since the opening (None: too short).
    pub steady_state: Option<SteadyState>,
}

/// One term of the flux decomposition ± its batch-means SE, kg/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Term {
    pub kg_s: Option<f64>,
    pub se_kg_s: Option<f64>,
}

/// W counted against W estimated from the profiles, and the terms that part them
/// ([`dem_sampling::FluxDecomposition`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FluxDecomposition {
    pub w_counted: Term,
    pub w_paper_estimate: Term,
    pub w_centred_estimate: Term,
    pub position: Term,
    pub weighting: Term,
    pub correlation: Term,
    pub residual: Term,
    /// cov(φ, v_z) per radial bin (v negative downwards), m/s.
    pub covariance_per_bin: Vec<Option<f64>>,
    /// φ at the plane per radial bin.
    pub phi_plane_per_bin: Vec<Option<f64>>,
    /// Fine intervals and batches behind the SEs.
    pub intervals: u64,
    pub batches: u64,
    /// Interval of the fine snapshots, s.
    pub interval_s: f64,
}

/// How the profiles' SEs were estimated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "method")]
pub enum ProfileSe {
    /// Batch means over batches as long as W's blocking length.
    #[serde(rename = "batch means")]
    BatchMeans {
        batch_length_s: f64,
        v_batches: u64,
        phi_batches: u64,
    },
    /// Each crossing and snapshot taken as an independent sample (W has no blocking length).
    #[serde(rename = "independent samples")]
    IndependentSamples,
}

/// The steady-state check of the flow series since the opening ([`dem_sampling::steady_state`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SteadyState {
    /// Whether the series after its truncation point is steady.
    pub steady: bool,
    /// The truncation point, s.
    pub detected_start_time_s: Option<f64>,
    /// Whether the sampling began after it.
    pub sampling_starts_after_transient: bool,
    /// Mean W after it ± SE, kg/s.
    pub mean_w_kg_s: Option<f64>,
    pub se_w_kg_s: Option<f64>,
    /// Slope of W(t) after it ± SE, kg/s².
    pub slope_kg_s2: Option<f64>,
    pub slope_se_kg_s2: Option<f64>,
}
