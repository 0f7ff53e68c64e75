//! The window statistics of a run: W ± SE (blocking analysis), v(r) and φ(r) with batch-means
//! SEs, v(0), φ(0), W from the profiles and the flux decomposition, for any window of a run's
//! crossings and packing snapshots. The end of a run ([`super::summary`]) calls [`window_stats`]
//! on its own sampling window, so `run.json`'s `results` are by construction what this module
//! gives for that window; [`window_of_run`] evaluates it on the tables of a finished run.
//!
//! Conventions (README, "Conventions"):
//! * A crossing belongs to the window [t0, t1) when t0 ≤ t < t1. A packing snapshot is an
//!   instant, taken every `sampling.packing_interval` from t0, and belongs to the window when
//!   t0 − 1e-9 s ≤ t ≤ t1 + 1e-9 s (the snapshot at t1 is the packing at the window's end). The
//!   fine snapshots of the decomposition are taken inside the window: t0 ≤ t < t1.
//! * Velocities are negative downwards (v_z < 0 for a sphere leaving the silo); W > 0.
//! * Counts and W are net: each crossing weighted by its direction d (+1 down, −1 up),
//!   W = m Σ d / (t1 − t0).

use super::{nan_as_json as nan_to_null, RunError};
use crate::files;
use crate::scene::Silo;
use crate::summary::{finite, FluxDecomposition, ProfileSe, Term, WindowResults};
use crate::tables::{self, Profiles};
use arrow::record_batch::RecordBatch;
use dem_sampling as ds;
use serde_json::json;
use std::path::Path;

/// Base and smallest block counts of W's blocking analysis (dem-sampling's statistics); it is
/// run when the window holds at least [`BASE_BLOCKS`] crossings.
pub const BASE_BLOCKS: usize = ds::BLOCKING_BASE_BLOCKS;
/// See [`BASE_BLOCKS`].
pub const MIN_BLOCKS: usize = ds::BLOCKING_MIN_BLOCKS;

/// What the window statistics need of the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowScene {
    /// Sphere mass m = ρ 4/3 π r³, kg.
    pub mass: f64,
    /// Material density ρ, kg/m³.
    pub density: f64,
    /// Outlet radius R, m (0: no outlet, no profiles).
    pub outlet_radius: f64,
    /// Number of equal-width radial bins over [0, R].
    pub radial_bins: usize,
    /// Interval of the fine φ snapshots of the decomposition, s (reported only).
    pub correlation_interval: f64,
}

impl WindowScene {
    /// The scene's values.
    pub fn of(scene: &Silo) -> Self {
        WindowScene {
            mass: scene.sphere_mass(),
            density: scene.material.density,
            outlet_radius: scene.outlet.radius,
            radial_bins: scene.sampling.radial_bins,
            correlation_interval: scene.sampling.correlation_interval,
        }
    }

    /// From the `scene` object of a `run.json`: `particles.radius`, `material.density`,
    /// `outlet.radius` and `sampling.radial_bins` are required, `sampling.correlation_interval`
    /// is optional. The mass is [`dem_core::Material::sphere_mass`]'s arithmetic.
    pub fn from_json(scene: &serde_json::Value) -> Result<Self, RunError> {
        let num = |a: &str, b: &str| -> Result<f64, RunError> {
            scene[a][b].as_f64().ok_or_else(|| {
                RunError::Input(format!(
                    "run.json: scene.{a}.{b} = {}: allowed a number",
                    scene[a][b]
                ))
            })
        };
        let radius = num("particles", "radius")?;
        let density = num("material", "density")?;
        let outlet_radius = num("outlet", "radius")?;
        for (field, v) in [("particles.radius", radius), ("material.density", density)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(RunError::Input(format!(
                    "run.json: scene.{field} = {v}: allowed finite and > 0"
                )));
            }
        }
        if !(outlet_radius.is_finite() && outlet_radius >= 0.0) {
            return Err(RunError::Input(format!(
                "run.json: scene.outlet.radius = {outlet_radius}: allowed finite and >= 0"
            )));
        }
        let bins = &scene["sampling"]["radial_bins"];
        let radial_bins = bins
            .as_u64()
            .filter(|&n| n >= 1)
            .and_then(|n| usize::try_from(n).ok())
            .ok_or_else(|| {
                RunError::Input(format!(
                    "run.json: scene.sampling.radial_bins = {bins}: allowed an integer >= 1"
                ))
            })?;
        Ok(WindowScene {
            mass: density * 4.0 / 3.0 * std::f64::consts::PI * radius * radius * radius,
            density,
            outlet_radius,
            radial_bins,
            correlation_interval: scene["sampling"]["correlation_interval"]
                .as_f64()
                .unwrap_or(f64::NAN),
        })
    }

    /// The radial bins, `None` without an outlet.
    fn bins(&self) -> Result<Option<ds::RadialBins>, RunError> {
        Ok(if self.outlet_radius > 0.0 {
            Some(ds::RadialBins::equal_width(
                self.outlet_radius,
                self.radial_bins,
            )?)
        } else {
            None
        })
    }
}

/// One φ(r) snapshot: its time (s), φ per radial bin in the scene's prism, and, where measured,
/// in the paper's prism (z ∈ [0, h]) and the centred one (z ∈ [−h/2, h/2]) (empty otherwise).
#[derive(Debug, Clone, Copy)]
pub struct PhiSnapshot<'a> {
    pub time: f64,
    pub phi: &'a [f64],
    pub phi_paper: &'a [f64],
    pub phi_centred: &'a [f64],
}

/// Which prism's φ.
#[derive(Debug, Clone, Copy)]
enum Prism {
    Scene,
    Paper,
    Centred,
}

impl<'a> PhiSnapshot<'a> {
    fn of(&self, prism: Prism) -> &'a [f64] {
        match prism {
            Prism::Scene => self.phi,
            Prism::Paper => self.phi_paper,
            Prism::Centred => self.phi_centred,
        }
    }
}

/// The tables a window is evaluated on.
#[derive(Debug, Clone, Copy)]
pub struct WindowInput<'a> {
    /// Every crossing of the run, in time order.
    pub crossings: &'a [ds::Crossing],
    /// The packing snapshots (every `sampling.packing_interval`).
    pub snapshots: &'a [PhiSnapshot<'a>],
    /// The fine snapshots of the decomposition (every `sampling.correlation_interval`); empty
    /// where not kept (a run's tables do not carry them).
    pub fine: &'a [PhiSnapshot<'a>],
}

/// How the profiles' SEs were batched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileBatching {
    /// Batch length (t1 − t0)/B, s.
    pub batch_len: f64,
    /// Batches B of v(r) and v(0).
    pub v_batches: usize,
    /// Batches of φ(r) (B, at most one per snapshot).
    pub phi_batches: usize,
}

/// The results of one window (the definitions of `run.json`'s `results`); NaN where undefined.
#[derive(Debug, Clone)]
pub struct WindowStats {
    /// The window [t0, t1), s.
    pub t0: f64,
    pub t1: f64,
    /// Crossings in the window, either direction, and of them upward.
    pub crossings: usize,
    pub upward: usize,
    /// Net W = m Σ d/(t1 − t0), kg/s; the blocking estimate where there is one.
    pub w: f64,
    /// W's blocking-analysis SE (kg/s) and block length (s): with at least [`BASE_BLOCKS`]
    /// crossings in the window, NaN otherwise.
    pub w_se: f64,
    pub block_len: f64,
    /// The blocking analysis behind `w_se`.
    pub blocking: Option<ds::BlockingAnalysis>,
    /// With [`MIN_BLOCKS`] ≤ n < [`BASE_BLOCKS`] crossings (no `w_se`): the blocking analysis
    /// from the largest power of two ≤ n base blocks, a rougher SE than run.json gives.
    pub few_crossings_blocking: Option<ds::BlockingAnalysis>,
    /// W of the downward crossings alone, kg/s.
    pub w_down: f64,
    /// v(0) ± SE, m/s (negative downwards): the pooled innermost bins divided by the fitted
    /// shape's flux-weighted mean over them ([`ds::centre_velocity`]), and the number of bins
    /// pooled.
    pub v0: (f64, f64),
    pub v0_bins: usize,
    /// The estimator behind `v0`: the pooled mean, the shape factor and the ν_v it used.
    pub centre: Option<ds::CentreVelocity>,
    /// φ(0) ± SE (scene's prism).
    pub phi0: (f64, f64),
    /// W from the profiles ± SE, kg/s: φ of the scene's prism, the paper's, the centred one.
    pub w_prof: (f64, f64),
    pub w_prof_paper: (f64, f64),
    pub w_prof_centred: (f64, f64),
    /// The flux decomposition, with at least 4 fine snapshots in the window.
    pub decomposition: Option<ds::FluxDecomposition>,
    /// Batch means of the profiles' SEs, where W has a blocking length.
    pub batching: Option<ProfileBatching>,
    /// Packing snapshots in the window.
    pub packing_snapshots: usize,
    /// v(r) and φ(r) (the `profiles` table); empty without an outlet.
    pub profiles: Profiles,
    /// Interval of the fine snapshots, s (reported with the decomposition).
    correlation_interval: f64,
}

impl WindowStats {
    /// Net crossings in the window: down minus up.
    pub fn net_crossings(&self) -> i64 {
        self.crossings as i64 - 2 * self.upward as i64
    }

    /// `run.json`'s `results` for this window: the keys that depend on the window (the run adds
    /// `sqrt_2gR_m_s`, `steady_state` and `beverloo_w_kg_s`).
    pub fn results(&self) -> WindowResults {
        let profile_se = Some(match self.batching {
            Some(b) => ProfileSe::BatchMeans {
                batch_length_s: b.batch_len,
                v_batches: b.v_batches as u64,
                phi_batches: b.phi_batches as u64,
            },
            None => ProfileSe::IndependentSamples,
        });
        let centre =
            |f: fn(&ds::CentreVelocity) -> f64| self.centre.as_ref().and_then(|c| finite(f(c)));
        WindowResults {
            w_kg_s: finite(self.w),
            w_se_kg_s: finite(self.w_se),
            w_down_only_kg_s: finite(self.w_down),
            upward_crossings: self.upward as u64,
            w_block_length_s: finite(self.block_len),
            w_from_profiles_kg_s: finite(self.w_prof.0),
            w_from_profiles_se_kg_s: finite(self.w_prof.1),
            w_from_profiles_paper_prism_kg_s: finite(self.w_prof_paper.0),
            w_from_profiles_paper_prism_se_kg_s: finite(self.w_prof_paper.1),
            w_from_profiles_centred_prism_kg_s: finite(self.w_prof_centred.0),
            w_from_profiles_centred_prism_se_kg_s: finite(self.w_prof_centred.1),
            flux_decomposition: self.decomposition(),
            profile_se,
            v0_m_s: finite(self.v0.0),
            v0_se_m_s: finite(self.v0.1),
            v0_source: Some(if self.centre.is_some() { "measured: the net crossings of the innermost bins (flux-weighted), divided by the fitted shape's flux-weighted mean over them" } else { "none" }.into()),
            v0_pooled_m_s: centre(|c| c.pooled),
            v0_pooled_se_m_s: centre(|c| c.pooled_se),
            v0_pooled_r_max_m: centre(|c| c.r_max),
            v0_shape_factor: centre(|c| c.shape_factor),
            v0_nu_v: centre(|c| c.nu_v),
            v0_nu_v_source: self.centre.as_ref().map(|c| c.nu_source.as_str().to_string()),
            v0_nu_v_fit_chi2_dof: self.centre.and_then(|c| c.fit).and_then(|f| finite(if f.dof > 0 { f.chi2 / f.dof as f64 } else { f64::NAN })),
            phi0: finite(self.phi0.0),
            phi0_se: finite(self.phi0.1),
            packing_snapshots: self.packing_snapshots as u64,
        }
    }

    /// `run.json`'s `flux_decomposition`: every term with its batch-means SE, in kg/s; None
    /// without one.
    fn decomposition(&self) -> Option<FluxDecomposition> {
        let d = self.decomposition.as_ref()?;
        let term = |t: ds::Term| Term {
            kg_s: finite(t.value),
            se_kg_s: finite(t.se),
        };
        Some(FluxDecomposition {
            w_counted: term(d.w_counted),
            w_paper_estimate: term(d.w_paper),
            w_centred_estimate: term(d.w_centred),
            position: term(d.position),
            weighting: term(d.weighting),
            correlation: term(d.correlation),
            residual: term(d.residual),
            // Public sign convention: v negative downwards, so cov(φ, v_z) = −cov(φ, u).
            covariance_per_bin: d.covariance.iter().map(|c| finite(-c)).collect(),
            phi_plane_per_bin: d.phi_plane.iter().map(|&p| finite(p)).collect(),
            intervals: d.intervals as u64,
            batches: d.batches as u64,
            interval_s: self.correlation_interval,
        })
    }

    /// Everything of this window for the Python side: [`Self::results`] plus the window,
    /// the crossing counts, `v0_bins`, the small-window blocking (`w_se_few_crossings_kg_s`,
    /// `w_block_length_few_crossings_s`, `w_base_blocks_few_crossings`, null unless the window
    /// holds 4 to 63 crossings) and the `profiles` columns.
    pub fn to_json(&self) -> serde_json::Value {
        let few = self.few_crossings_blocking.as_ref();
        let p = &self.profiles;
        let arr = |v: &[f64]| v.iter().map(|&x| nan_to_null(x)).collect::<Vec<_>>();
        json!({
            "t0_s": self.t0,
            "t1_s": self.t1,
            "crossings_in_window": self.crossings,
            "upward_crossings_in_window": self.upward,
            "net_crossings_in_window": self.net_crossings(),
            "v0_bins": self.v0_bins,
            "w_se_few_crossings_kg_s": few.map(|b| nan_to_null(b.se)),
            "w_block_length_few_crossings_s": few.map(|b| nan_to_null(b.block_len)),
            "w_base_blocks_few_crossings": few.map(|b| b.levels.first().map_or(0, |l| l.n_blocks)),
            "results": self.results(),
            "profiles": {
                "edges": arr(&p.edges),
                "v_mean": arr(&p.v_mean),
                "v_se": arr(&p.v_se),
                "v_count": p.v_count,
                "phi_mean": arr(&p.phi_mean),
                "phi_se": arr(&p.phi_se),
                "phi_snapshots": p.phi_snapshots,
                "phi_paper_mean": arr(&p.phi_paper_mean),
                "phi_paper_se": arr(&p.phi_paper_se),
                "phi_centred_mean": arr(&p.phi_centred_mean),
                "phi_centred_se": arr(&p.phi_centred_se),
                "phi_v_cov": arr(&p.phi_v_cov),
            },
        })
    }
}

/// How the profiles' SEs are batched: B batches of the window, as long as W's blocking length
/// (the flow's correlation time), B = ⌊(t1 − t0)/τ_block⌋ clamped to 2 ≤ B ≤ 32
/// ([`ds::stats::batch_count`]); without a
/// blocking length (fewer than [`BASE_BLOCKS`] crossings), none, and the SEs treat the samples
/// as independent.
fn profile_batches(t0: f64, t1: f64, block_len: f64) -> Option<usize> {
    // A window with an infinite or NaN end has no finite span, and batch_count says None.
    ds::stats::batch_count(t1 - t0, block_len, ds::stats::PROFILE_MAX_BATCHES)
}

/// Whether a snapshot at `time` belongs to the window: t0 − 1e-9 ≤ time ≤ t1 + 1e-9.
fn snapshot_in(time: f64, t0: f64, t1: f64) -> bool {
    time >= t0 - 1e-9 && time <= t1 + 1e-9
}

/// The statistics of the window [t0, t1) of `input` (module docs). `opened` says whether the
/// outlet was opened (no W without it). A non-finite or empty window gives NaN results.
///
/// * W = m Σ_{t0 ≤ t_i < t1} d_i / (t1 − t0); with n ≥ 64 crossings, its SE and block length
///   from [`ds::blocking_analysis`] (64 base blocks halved down to 4).
/// * v(r): [`ds::velocity_profile`] of the window's crossings, its SE from
///   [`ds::BatchedVelocity`] with B = [`profile_batches`] batches where W has a blocking length;
///   v(0) the pooled mean of the innermost k bins, k the smallest holding ≥ 50 net crossings, at
///   most max(1, nbins/4), divided by the shape factor of [`ds::centre_velocity`].
/// * φ(r): the mean over the window's snapshots, SE from [`ds::snapshot_batch_se`] with
///   min(B, snapshots) batches (s/√n without batches); φ(0) its first bin.
/// * W from the profiles: [`ds::w_from_profiles`], W = −ρ Σ_k φ_k v_k π (r_{k+1}² − r_k²), for
///   each prism (empty bins count as zero).
/// * The decomposition: [`ds::flux_decomposition`] of the fine snapshots with t0 ≤ t < t1, with
///   ⌊(t1 − t0)/τ_block⌋ (8 without a blocking length) batches clamped to [2, 16] and at most
///   half the snapshots; none with fewer than 4 snapshots.
pub fn window_stats(
    scene: &WindowScene,
    input: &WindowInput<'_>,
    t0: f64,
    t1: f64,
    opened: bool,
) -> Result<WindowStats, RunError> {
    let mass = scene.mass;
    let window: Vec<ds::Crossing> = input
        .crossings
        .iter()
        .filter(|c| c.time >= t0 && c.time < t1)
        .copied()
        .collect();
    let times: Vec<f64> = window.iter().map(|c| c.time).collect();
    let direction: Vec<i8> = window.iter().map(|c| c.direction).collect();
    let net = ds::Masses::Directed {
        mass,
        direction: &direction,
    };
    let upward = window.iter().filter(|c| c.direction == ds::UP).count();
    // Net flow rate over the window, with a blocking-analysis standard error; and the rate the
    // downward crossings alone would give.
    let (mut w, mut w_se, mut block_len) = (f64::NAN, f64::NAN, f64::NAN);
    let mut w_down = f64::NAN;
    let mut blocking = None;
    let mut few_crossings_blocking = None;
    if opened && t0.is_finite() && t1 > t0 {
        w = ds::flow_rate(&times, net, t0, t1)?.w;
        let down: Vec<f64> = window
            .iter()
            .filter(|c| c.direction == ds::DOWN)
            .map(|c| c.time)
            .collect();
        w_down = ds::flow_rate(&down, ds::Masses::Uniform(mass), t0, t1)?.w;
        if times.len() >= BASE_BLOCKS {
            if let Ok(b) = ds::blocking_analysis(&times, net, t0, t1, BASE_BLOCKS, MIN_BLOCKS) {
                w = b.w;
                w_se = b.se;
                block_len = b.block_len;
                blocking = Some(b);
            }
        } else if times.len() >= MIN_BLOCKS {
            let base = 1usize << times.len().ilog2();
            few_crossings_blocking =
                ds::blocking_analysis(&times, net, t0, t1, base, MIN_BLOCKS).ok();
        }
    }
    let mut stats = WindowStats {
        t0,
        t1,
        crossings: window.len(),
        upward,
        w,
        w_se,
        block_len,
        blocking,
        few_crossings_blocking,
        w_down,
        v0: (f64::NAN, f64::NAN),
        v0_bins: 0,
        centre: None,
        phi0: (f64::NAN, f64::NAN),
        w_prof: (f64::NAN, f64::NAN),
        w_prof_paper: (f64::NAN, f64::NAN),
        w_prof_centred: (f64::NAN, f64::NAN),
        decomposition: None,
        batching: None,
        packing_snapshots: input
            .snapshots
            .iter()
            .filter(|s| snapshot_in(s.time, t0, t1))
            .count(),
        profiles: Profiles::default(),
        correlation_interval: scene.correlation_interval,
    };
    let Some(bins) = scene.bins()? else {
        return Ok(stats);
    };
    let nb = bins.nbins();
    let mut vp = ds::velocity_profile(&window, &bins)?;
    // Batch means as long as W's blocking length (docs/physics.md, statistics).
    let batches = profile_batches(t0, t1, block_len);
    let batched = batches.and_then(|b| ds::BatchedVelocity::new(&window, &bins, (t0, t1), b).ok());
    if let Some(bv) = &batched {
        vp.se = bv.se_per_bin();
    }
    // v(0): the innermost bins holding at least 50 net crossings (at most a quarter of R), their
    // pooled mean divided by the fitted shape's flux-weighted mean over them (F ≥ 0.98 there).
    let kmax = (nb / 4).max(1);
    let mut k = 1;
    while k < kmax && vp.count[..k].iter().sum::<i64>() < 50 {
        k += 1;
    }
    stats.v0_bins = k;
    if let Ok(c) = ds::centre_velocity(&vp, k, batched.as_ref().map(|bv| bv.se(0..k))) {
        if c.pooled.is_finite() {
            stats.v0 = (c.v0, c.se);
            stats.centre = Some(c);
        }
    }
    let in_window: Vec<&PhiSnapshot<'_>> = input
        .snapshots
        .iter()
        .filter(|s| snapshot_in(s.time, t0, t1))
        .collect();
    let mut acc = ds::ProfileAccumulator::new(nb)?;
    let mut acc_paper = ds::ProfileAccumulator::new(nb)?;
    let mut acc_centred = ds::ProfileAccumulator::new(nb)?;
    for s in &in_window {
        acc.add(s.phi)?;
        if s.phi_paper.len() == nb && s.phi_centred.len() == nb {
            acc_paper.add(s.phi_paper)?;
            acc_centred.add(s.phi_centred)?;
        }
    }
    let (pm, mut pse, pc) = (acc.mean(), acc.standard_error(), acc.counts());
    let mut paper = (acc_paper.mean(), acc_paper.standard_error());
    let mut centred = (acc_centred.mean(), acc_centred.standard_error());
    if let Some(b) = batches {
        let phi_batches = b.min(in_window.len());
        let series = |prism: Prism| -> Option<Vec<f64>> {
            let v: Vec<&[f64]> = in_window
                .iter()
                .map(|s| s.of(prism))
                .filter(|v| v.len() == nb)
                .collect();
            (v.len() == in_window.len())
                .then(|| ds::snapshot_batch_se(&v, phi_batches).ok())
                .flatten()
        };
        if let Some(se) = series(Prism::Scene) {
            pse = se;
        }
        if let Some(se) = series(Prism::Paper) {
            paper.1 = se;
        }
        if let Some(se) = series(Prism::Centred) {
            centred.1 = se;
        }
        stats.batching = Some(ProfileBatching {
            batch_len: (t1 - t0) / b as f64,
            v_batches: b,
            phi_batches,
        });
    }
    stats.phi0 = (pm[0], pse[0]);
    let clean = |v: &[f64]| {
        v.iter()
            .map(|x| if x.is_finite() { *x } else { 0.0 })
            .collect::<Vec<_>>()
    };
    let w_of = |phi: &[f64], se: &[f64]| -> (f64, f64) {
        if window.is_empty() || in_window.is_empty() {
            return (f64::NAN, f64::NAN);
        }
        ds::w_from_profiles(
            bins.edges(),
            &clean(phi),
            &clean(se),
            &clean(&vp.mean),
            &clean(&vp.se),
            scene.density,
        )
        .map_or((f64::NAN, f64::NAN), |f| (f.w, f.se))
    };
    stats.w_prof = w_of(&pm, &pse);
    stats.w_prof_paper = w_of(&paper.0, &paper.1);
    stats.w_prof_centred = w_of(&centred.0, &centred.1);
    stats.decomposition = decomposition(scene, input.fine, &window, &bins, (t0, t1), block_len)?;
    let phi_v_cov: Vec<f64> = match &stats.decomposition {
        // Public sign convention: v negative downwards, so cov(φ, v_z) = −cov(φ, u).
        Some(d) if d.covariance.len() == nb => d
            .covariance
            .iter()
            .map(|&c| if c.is_finite() { -c } else { f64::NAN })
            .collect(),
        _ => vec![f64::NAN; nb],
    };
    stats.profiles = Profiles {
        edges: bins.edges().to_vec(),
        v_mean: vp.mean,
        v_se: vp.se,
        v_count: vp.count,
        phi_mean: pm,
        phi_se: pse,
        phi_snapshots: pc.iter().map(|&c| c as u64).collect(),
        phi_paper_mean: paper.0,
        phi_paper_se: paper.1,
        phi_centred_mean: centred.0,
        phi_centred_se: centred.1,
        phi_v_cov,
    };
    Ok(stats)
}

/// [`ds::flux_decomposition`] of the fine snapshots with t0 ≤ t < t1 that carry both prisms;
/// `None` with fewer than 4 of them or a non-finite window. The batches are as long as W's
/// blocking length (at least 2, at most 16 of them, and at least 2 snapshots each); without a
/// blocking length, 8.
fn decomposition(
    scene: &WindowScene,
    fine: &[PhiSnapshot<'_>],
    window: &[ds::Crossing],
    bins: &ds::RadialBins,
    (t0, t1): (f64, f64),
    block_len: f64,
) -> Result<Option<ds::FluxDecomposition>, RunError> {
    let nb = bins.nbins();
    let snaps: Vec<ds::PrismPair<'_>> = fine
        .iter()
        .filter(|s| s.time >= t0 && s.time < t1)
        .filter(|s| s.phi_paper.len() == nb && s.phi_centred.len() == nb)
        .map(|s| ds::PrismPair {
            time: s.time,
            phi_paper: s.phi_paper,
            phi_centred: s.phi_centred,
        })
        .collect();
    if snaps.len() < 4 || t1 <= t0 || !t1.is_finite() || !t0.is_finite() {
        return Ok(None);
    }
    // Without W's blocking length, 8 batches.
    let batches = ds::stats::batch_count(t1 - t0, block_len, ds::stats::DECOMPOSITION_MAX_BATCHES)
        .unwrap_or(8)
        .min(snaps.len() / 2);
    Ok(Some(ds::flux_decomposition(
        window,
        &snaps,
        bins,
        (t0, t1),
        scene.mass,
        scene.density,
        batches,
    )?))
}

/// The packing snapshots of a `packing` table: (time, φ per bin) per snapshot index, in the
/// order of the index; bins without a row are NaN.
struct PackingRows {
    snapshots: Vec<(f64, Vec<f64>)>,
}

/// The window statistics of the finished run in `dir` over [t0, t1) (default: the run's own
/// `sampling_window_s` from `run.json`): [`window_of_tables`] of its `run.json`,
/// `crossings.parquet` and `packing.parquet`.
pub fn window_of_run(
    dir: &Path,
    t0: Option<f64>,
    t1: Option<f64>,
) -> Result<WindowStats, RunError> {
    let path = dir.join("run.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| RunError::Input(format!("reading {}: {e}", path.display())))?;
    let summary: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| RunError::Input(format!("{}: not JSON: {e}", path.display())))?;
    let crossings = files::read_parquet(&dir.join("crossings.parquet"))?;
    let packing = files::read_parquet(&dir.join("packing.parquet"))?;
    window_of_tables(&summary, &crossings, &packing, t0, t1)
}

/// The window statistics of a finished run over [t0, t1) (default: the run's own
/// `sampling_window_s`), from its `run.json` (`summary`: the scene and the window) and its
/// `crossings` and `packing` tables. Those carry the scene's prism only: the paper's and the
/// centred prism's φ and the fine snapshots are not in the tables, so their W from the profiles
/// is NaN and the decomposition is none. On the run's own window every other result equals
/// `run.json`'s, bit for bit.
pub fn window_of_tables(
    summary: &serde_json::Value,
    crossings: &[RecordBatch],
    packing: &[RecordBatch],
    t0: Option<f64>,
    t1: Option<f64>,
) -> Result<WindowStats, RunError> {
    let scene = WindowScene::from_json(&summary["scene"])?;
    let own = &summary["sampling_window_s"];
    let bound = |given: Option<f64>, k: usize| given.unwrap_or(own[k].as_f64().unwrap_or(f64::NAN));
    let (t0, t1) = (bound(t0, 0), bound(t1, 1));
    if !(t0.is_finite() && t1.is_finite() && t1 > t0) {
        return Err(RunError::Input(format!(
            "window [{t0}, {t1}): allowed finite t0 < t1 (a run without a sampling window needs both given)"
        )));
    }
    let crossings =
        tables::crossings_from_batches(crossings).map_err(|e| RunError::Input(e.to_string()))?;
    let packing = packing_rows(packing, scene.radial_bins)?;
    let snapshots: Vec<PhiSnapshot<'_>> = packing
        .snapshots
        .iter()
        .map(|(time, phi)| PhiSnapshot {
            time: *time,
            phi,
            phi_paper: &[],
            phi_centred: &[],
        })
        .collect();
    let mut stats = window_stats(
        &scene,
        &WindowInput {
            crossings: &crossings,
            snapshots: &snapshots,
            fine: &[],
        },
        t0,
        t1,
        true,
    )?;
    // Not in the tables (window_stats would integrate an empty φ as zero).
    stats.w_prof_paper = (f64::NAN, f64::NAN);
    stats.w_prof_centred = (f64::NAN, f64::NAN);
    Ok(stats)
}

/// The snapshots of a `packing` table, `nb` bins each.
fn packing_rows(batches: &[RecordBatch], nb: usize) -> Result<PackingRows, RunError> {
    let rows = tables::packing_from_batches(batches).map_err(|e| RunError::Input(e.to_string()))?;
    let mut by_index: std::collections::BTreeMap<u32, (f64, Vec<(u32, f64)>)> =
        std::collections::BTreeMap::new();
    for (snapshot, time, bin, phi) in rows {
        if bin as usize >= nb {
            return Err(RunError::Input(format!(
                "packing: column `bin` value {bin} (snapshot {snapshot}): allowed 0 to {} (scene.sampling.radial_bins = {nb})",
                nb - 1
            )));
        }
        by_index
            .entry(snapshot)
            .or_insert_with(|| (time, Vec::new()))
            .1
            .push((bin, phi));
    }
    let snapshots = by_index
        .into_values()
        .map(|(time, bins)| {
            let mut phi = vec![f64::NAN; nb];
            for (b, p) in bins {
                phi[b as usize] = p;
            }
            (time, phi)
        })
        .collect();
    Ok(PackingRows { snapshots })
}
