//! v(0), the vertical speed at the centre of the outlet, from the pooled innermost bins of v(r)
//! corrected by the profile's shape (docs/physics.md §8).
//!
//! v(r) is the flux-weighted mean of the net crossings (each sphere that crosses counts once,
//! [`crate::radial`]). Pooling the crossings of the innermost bins, r < a, gives their
//! flux-weighted mean over that disc, which lies below v(0) wherever v falls off with r. With
//! s = (r/R)², the profile shapes of the paper (Eqs. 1–2 with fitted exponents)
//!
//! ```text
//!     v(r) = v(0) (1 − s)^(1/ν_v),     n(r) ∝ (1 − s)^(1/ν_φ)   (number density of centres),
//! ```
//!
//! and the crossing rate per unit area ∝ n v, the flux-weighted mean of v/v(0) over the annulus
//! s ∈ [s₀, s₁] is (the area element 2πr dr = πR² ds makes the integrals in s exact)
//!
//! ```text
//!     F(s₀, s₁) = ∫ (1 − s)^q ds / ∫ (1 − s)^p ds,   p = 1/ν_v + 1/ν_φ,   q = p + 1/ν_v,
//!     ∫_{s₀}^{s₁} (1 − s)^p ds = [(1 − s₀)^(p+1) − (1 − s₁)^(p+1)] / (p + 1).
//! ```
//!
//! The pooled mean over r < a has expectation v(0) F(0, X), X = (a/R)², so
//! v̂(0) = v̄_pool / F(0, X) is unbiased for the model's shape (to first order in the noise, as
//! any ratio estimator); F ≈ 1 − X/(2ν_v), 0.984 at X = 1/16 and ν_v = 2, the bias of the
//! uncorrected pooled mean. ν_v is fitted to the run's own v(r) ([`fit_nu_v`]: the bin means
//! against A F(s_b, s_{b+1}; ν), A linear, ν by a grid then golden-section search); ν_φ enters
//! only the weight n and is the paper's 4 ([`NU_PHI_WEIGHT`]): from 4 to ∞ it moves F(0, 1/16) by
//! 4.3e-5 relative (unit test `the_weight_exponent_barely_matters`), and ν_v = 2 ± 0.2 moves it
//! by 0.14 %.

use crate::error::{out_of_range, Result};
use crate::radial::VelocityProfile;

/// The paper's exponent of the velocity profile, v/v(0) = (1 − (r/R)²)^(1/2) (Eq. 1): used when
/// a run has too few bins to fit its own.
pub const NU_V_PAPER: f64 = 2.0;

/// The exponent of the number density's shape in the flux weight, the paper's ν_φ = 4 (its
/// φ(r)/φ(0) = (1 − (r/R)²)^(1/4)).
pub const NU_PHI_WEIGHT: f64 = 4.0;

/// The range searched for ν_v.
const NU_RANGE: (f64, f64) = (0.5, 20.0);

/// ∫_{s0}^{s1} (1 − s)^p ds for 0 ≤ s0 < s1 ≤ 1, p > −1, without cancellation for small s1 − s0.
fn shape_integral(p: f64, s0: f64, s1: f64) -> f64 {
    let a = 1.0 - s0;
    // ln((1 − s1)/(1 − s0)), −∞ at s1 = 1.
    let l = (-(s1 - s0) / a).ln_1p();
    a.powf(p + 1.0) * -((p + 1.0) * l).exp_m1() / (p + 1.0)
}

/// F(s₀, s₁; ν_v, ν_φ): the flux-weighted mean of (1 − s)^(1/ν_v) over s ∈ [s₀, s₁] (module
/// doc). Errors unless 0 ≤ s₀ < s₁ ≤ 1 and both exponents are finite and > 0.
pub fn flux_weighted_shape(s0: f64, s1: f64, nu_v: f64, nu_phi: f64) -> Result<f64> {
    if !(0.0..1.0).contains(&s0) {
        return Err(out_of_range("s0", s0, "0 <= s0 < 1"));
    }
    if !(s1 > s0 && s1 <= 1.0) {
        return Err(out_of_range("s1", s1, "s0 < s1 <= 1"));
    }
    for (field, v) in [("nu_v", nu_v), ("nu_phi", nu_phi)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(out_of_range(field, v, "finite and > 0"));
        }
    }
    let p = 1.0 / nu_v + 1.0 / nu_phi;
    let q = p + 1.0 / nu_v;
    Ok(shape_integral(q, s0, s1) / shape_integral(p, s0, s1))
}

/// Where the ν_v of the correction came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NuSource {
    /// Fitted to the run's own v(r).
    Fitted,
    /// The paper's ν_v = 2: fewer than 3 bins had a mean and an SE.
    Paper,
}

impl NuSource {
    /// The name `run.json` gives it.
    pub fn as_str(self) -> &'static str {
        match self {
            NuSource::Fitted => "fitted to this run's v(r)",
            NuSource::Paper => "the paper's 2 (fewer than 3 bins to fit)",
        }
    }
}

/// A weighted least-squares fit of v(r) = A F(s_b, s_{b+1}; ν) over the bins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NuFit {
    /// The fitted exponent ν_v.
    pub nu: f64,
    /// The amplitude A, v(0) of the fit (m/s, the sign of the bins' means).
    pub amplitude: f64,
    /// χ² at the minimum and its degrees of freedom (bins − 2).
    pub chi2: f64,
    pub dof: usize,
}

/// The bins a fit can use: (s₀, s₁, mean, se) with a finite mean, a finite SE > 0 and a net
/// downward count.
fn usable_bins(p: &VelocityProfile) -> Vec<(f64, f64, f64, f64)> {
    let r = *p.edges.last().unwrap_or(&0.0);
    if r.is_nan() || r <= 0.0 {
        return Vec::new();
    }
    (0..p.mean.len())
        .filter(|&b| {
            p.count[b] > 0 && p.mean[b].is_finite() && p.se[b].is_finite() && p.se[b] > 0.0
        })
        .map(|b| {
            let s0 = (p.edges[b] / r).powi(2);
            let s1 = (p.edges[b + 1] / r).powi(2).min(1.0);
            (s0, s1, p.mean[b], p.se[b])
        })
        .collect()
}

/// χ²(ν) with A at its linear optimum, and A.
fn chi2_at(bins: &[(f64, f64, f64, f64)], nu: f64) -> (f64, f64) {
    let f: Vec<f64> = bins
        .iter()
        .map(|&(s0, s1, _, _)| flux_weighted_shape(s0, s1, nu, NU_PHI_WEIGHT).unwrap_or(f64::NAN))
        .collect();
    let (mut syf, mut sff) = (0.0, 0.0);
    for (&(_, _, y, se), &fb) in bins.iter().zip(&f) {
        let w = 1.0 / (se * se);
        syf += w * y * fb;
        sff += w * fb * fb;
    }
    let a = syf / sff;
    let chi2 = bins
        .iter()
        .zip(&f)
        .map(|(&(_, _, y, se), &fb)| ((y - a * fb) / se).powi(2))
        .sum();
    (chi2, a)
}

/// Fits ν_v to the bins of `profile` (module doc): None with fewer than 3 usable bins (a finite
/// mean and SE). ν is searched in [0.5, 20]: 48 log-spaced points, then a golden-section search
/// between the neighbours of the best (to 1e-6 relative); deterministic.
pub fn fit_nu_v(profile: &VelocityProfile) -> Option<NuFit> {
    let bins = usable_bins(profile);
    if bins.len() < 3 {
        return None;
    }
    let (lo, hi) = (NU_RANGE.0.ln(), NU_RANGE.1.ln());
    let n = 48;
    let grid: Vec<f64> = (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect();
    let chi = |x: f64| chi2_at(&bins, x.exp()).0;
    let best = (0..n)
        .min_by(|&i, &j| chi(grid[i]).total_cmp(&chi(grid[j])))
        .unwrap_or(0);
    let (mut a, mut b) = (grid[best.saturating_sub(1)], grid[(best + 1).min(n - 1)]);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (chi(c), chi(d));
    while (b - a).abs() > 1e-6 {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = chi(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = chi(d);
        }
    }
    let nu = (0.5 * (a + b)).exp();
    let (chi2, amplitude) = chi2_at(&bins, nu);
    Some(NuFit {
        nu,
        amplitude,
        chi2,
        dof: bins.len() - 2,
    })
}

/// v(0) from the innermost bins of a profile, corrected by the shape (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentreVelocity {
    /// v̂(0) = v̄_pool / F (m/s, negative downwards).
    pub v0: f64,
    /// Its standard error, SE(v̄_pool)/F (m/s; the model's own uncertainty is not in it).
    pub se: f64,
    /// The pooled flux-weighted mean v̄_pool (m/s) and its SE.
    pub pooled: f64,
    pub pooled_se: f64,
    /// F(0, (a/R)²), the shape's flux-weighted mean over the pooled disc r < a.
    pub shape_factor: f64,
    /// The ν_v of F and where it came from.
    pub nu_v: f64,
    pub nu_source: NuSource,
    /// The fit behind ν_v, if any.
    pub fit: Option<NuFit>,
    /// Innermost bins pooled and the pooled disc's radius a (m).
    pub bins: usize,
    pub r_max: f64,
}

/// v(0) from the `k` innermost bins of `profile` (their pooled mean, whose SE is `pooled_se`:
/// the caller's batch-means SE where it has one, else the pooled ratio-estimator SE), divided by
/// F(0, (r_k/R)²) with ν_v fitted to the profile ([`fit_nu_v`]; the paper's 2 if it cannot be).
/// Errors unless 1 ≤ k ≤ nbins.
pub fn centre_velocity(
    profile: &VelocityProfile,
    k: usize,
    pooled_se: Option<f64>,
) -> Result<CentreVelocity> {
    let c = profile.central(k)?;
    let radius = *profile.edges.last().unwrap_or(&0.0);
    let fit = fit_nu_v(profile);
    let (nu_v, nu_source) = match fit {
        Some(f) => (f.nu, NuSource::Fitted),
        None => (NU_V_PAPER, NuSource::Paper),
    };
    let x = (c.r_max / radius).powi(2).min(1.0);
    let factor = flux_weighted_shape(0.0, x, nu_v, NU_PHI_WEIGHT)?;
    let se = pooled_se.unwrap_or(c.se);
    Ok(CentreVelocity {
        v0: c.mean / factor,
        se: se / factor,
        pooled: c.mean,
        pooled_se: se,
        shape_factor: factor,
        nu_v,
        nu_source,
        fit,
        bins: k,
        r_max: c.r_max,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::radial::{velocity_profile, RadialBins};
    use crate::Crossing;

    /// Crossings drawn from the model itself, stratified: the crossing rate per ds is ∝ (1 − s)^p,
    /// so s_i = 1 − (1 − u_i)^(1/(p+1)) with u_i = (i + ½)/N, and each crosses at exactly
    /// v(r) = v0 (1 − s)^(1/ν_v). A bin's mean is then its flux-weighted mean up to the
    /// stratification's discreteness, O(1/N) of the bin's velocity spread.
    fn model_crossings(
        n: usize,
        radius: f64,
        v0: f64,
        nu_v: f64,
        nu_phi: f64,
    ) -> Vec<crate::Crossing> {
        let p = 1.0 / nu_v + 1.0 / nu_phi;
        (0..n)
            .map(|i| {
                let u = (i as f64 + 0.5) / n as f64;
                let s = 1.0 - (1.0 - u).powf(1.0 / (p + 1.0));
                let v = -v0 * (1.0 - s).powf(1.0 / nu_v);
                Crossing::on_x_axis(i as f64 * 1e-5, radius * s.sqrt(), v, crate::DOWN)
            })
            .collect()
    }

    #[test]
    fn the_shape_integral_matches_its_closed_form() {
        // ∫₀^X (1 − s)^p ds = (1 − (1 − X)^(p+1))/(p + 1), evaluated plainly where it does not
        // cancel.
        for &(p, x) in &[(0.75, 0.5), (1.25, 0.25), (0.5, 1.0)] {
            let plain = (1.0 - (1.0f64 - x).powf(p + 1.0)) / (p + 1.0);
            assert!(
                (shape_integral(p, 0.0, x) - plain).abs() < 1e-15,
                "p = {p}, X = {x}"
            );
        }
        // A thin annulus: the integral tends to (1 − s)^p ds.
        // (ds is the representable width s1 − s0, so that only the O(ds) curvature remains.)
        let s0 = 0.3f64;
        let s1 = s0 + 1e-9;
        let ds = s1 - s0;
        let thin = shape_integral(0.75, s0, s1) / ds;
        assert!((thin / (1.0 - s0).powf(0.75) - 1.0).abs() < 1e-8);
        // F over a thin annulus is the shape at that s.
        let f = flux_weighted_shape(s0, s1, 2.0, 4.0).unwrap();
        assert!((f / (1.0 - s0).sqrt() - 1.0).abs() < 1e-8);
    }

    #[test]
    fn the_pooled_bias_is_the_first_order_one() {
        // F(0, X) = 1 − X/(2ν_v) + O(X²): at X = 1/16, ν_v = 2 the bias is 1.6 % (to 0.05 %).
        let f = flux_weighted_shape(0.0, 1.0 / 16.0, 2.0, 4.0).unwrap();
        assert!((1.0 - f - 1.0 / 64.0).abs() < 5e-4, "1 − F = {}", 1.0 - f);
    }

    #[test]
    fn the_weight_exponent_barely_matters() {
        // ν_φ from 4 to ∞ (no density gradient): F(0, 1/16) moves by less than 1e-4 relative
        // (it enters at second order in X).
        let f4 = flux_weighted_shape(0.0, 1.0 / 16.0, 2.0, 4.0).unwrap();
        let finf = flux_weighted_shape(0.0, 1.0 / 16.0, 2.0, 1e12).unwrap();
        assert!((f4 / finf - 1.0).abs() < 1e-4, "{}", f4 / finf - 1.0);
    }

    #[test]
    fn the_corrected_estimator_is_unbiased_on_the_model_and_the_pooled_mean_is_not() {
        let (radius, v0) = (0.09375, 1.3);
        let bins = RadialBins::equal_width(radius, 12).unwrap();
        for &nu_v in &[2.0, 1.6, 3.0] {
            let c = model_crossings(400_000, radius, v0, nu_v, NU_PHI_WEIGHT);
            let p = velocity_profile(&c, &bins).unwrap();
            // The fit recovers ν_v: noise-free bins, so only the stratification's O(1/N) error.
            let fit = fit_nu_v(&p).expect("12 bins");
            assert!(
                (fit.nu / nu_v - 1.0).abs() < 1e-3,
                "ν_v = {nu_v}: fitted {}",
                fit.nu
            );
            for k in 1..=3 {
                let est = centre_velocity(&p, k, None).unwrap();
                assert_eq!(est.nu_source, NuSource::Fitted);
                // Unbiased to the stratification's error (relative 1e-4 at N = 4e5).
                assert!(
                    (est.v0 / -v0 - 1.0).abs() < 1e-4,
                    "ν_v = {nu_v}, k = {k}: {}",
                    est.v0
                );
                // The pooled mean is low by 1 − F, about X/(2ν_v) with X = (k/12)².
                let x = (k as f64 / 12.0).powi(2);
                let bias = 1.0 - est.pooled / -v0;
                let f = flux_weighted_shape(0.0, x, nu_v, NU_PHI_WEIGHT).unwrap();
                assert!(
                    (bias - (1.0 - f)).abs() < 1e-4,
                    "k = {k}: bias {bias}, 1 − F = {}",
                    1.0 - f
                );
                assert!(
                    bias > 0.4 * x / (2.0 * nu_v),
                    "k = {k}: the pooled mean is biased"
                );
            }
        }
    }

    #[test]
    fn too_few_bins_fall_back_on_the_paper_exponent() {
        let radius = 0.09375;
        let bins = RadialBins::equal_width(radius, 12).unwrap();
        // Crossings only in the two innermost bins.
        let c: Vec<_> = (0..200)
            .map(|i| {
                Crossing::on_x_axis(
                    i as f64 * 1e-3,
                    radius * (i % 2) as f64 / 12.0 + 1e-4,
                    -1.0 - 1e-3 * (i % 7) as f64,
                    crate::DOWN,
                )
            })
            .collect();
        let p = velocity_profile(&c, &bins).unwrap();
        assert!(fit_nu_v(&p).is_none());
        let est = centre_velocity(&p, 1, None).unwrap();
        assert_eq!(est.nu_source, NuSource::Paper);
        assert_eq!(est.nu_v, NU_V_PAPER);
        assert!(est.v0 < est.pooled, "corrected upward in speed");
    }
}
