//! Azimuthally averaged radial profiles about the outlet axis (docs/physics.md, sampling; Maza et al. 2013,
//! Figs. 2 and 3: v(r) and φ(r), "taken into account the cylindrical symmetry").
//!
//! Bins cover r ∈ [0, R] with edges r_0 = 0 < r_1 < … < r_n = R, either of equal width
//! (r_k = R k/n) or of equal area (r_k = R √(k/n)), or given edges r_0 ≥ 0 ([`RadialBins::from_edges`]). Bin k is [r_k, r_{k+1}); the last bin also
//! holds r = R.
//!
//! - φ(r) from prism columns: φ_k = (1/N_k) Σ_{columns with centre in bin k} φ_col, the plain mean
//!   of the column fractions (columns have equal area, so this is the area-weighted mean over the
//!   part of the annulus the columns sample), reported with N_k.
//! - v(r) from crossings, each weighted by its direction d_i (+1 down, −1 up): with
//!   u_i = −|v_z,i| the crossing's speed as a downward velocity (= v_z for a downward crossing),
//!
//!   ```text
//!       v_k = Σ d_i u_i / Σ d_i = Σ v_z,i / N_k,    N_k = Σ d_i (net count: down − up),
//!   ```
//!
//!   over the crossings with r in bin k (d_i u_i = v_z,i since sign(v_z,i) = −d_i). An upward
//!   crossing cancels the downward one that brought the sphere below the plane: a sphere down at
//!   speed a, back up at b and down again at c contributes −(a − b + c) once to the net count 1,
//!   and when it flies ballistically above the plane in between (c = b) exactly −a, its first
//!   passage. With every crossing downward this is the plain mean of v_z, the number-flux-weighted
//!   mean, which is what "mean vertical velocity of the particles that cross the plane" means. Its
//!   standard error is that of a ratio estimator (delta method), with e_i = v_z,i − v_k d_i,
//!
//!   ```text
//!       SE_k² = n_k / (n_k − 1) · Σ e_i² / N_k²    (n_k crossings of either direction),
//!   ```
//!
//!   which is s_k²/n_k (s_k the sample standard deviation, n − 1 denominator) when all are
//!   downward. The sums are kept about a shift c (the first crossing's u), Σ e² =
//!   Σ w² − 2 (v_k − c) Σ d w + (v_k − c)² n with w = v_z − c d, to avoid cancellation. A bin with
//!   N_k ≤ 0 (no net downward flux) has no mean (NaN).
//! - v(0): the pooled mean over the innermost `k` bins (r < r_k), [`VelocityProfile::central`];
//!   for the paper's profile v0 √(1 − (r/R)²) sampled uniformly over the disk r < ρR, the pooled
//!   mean is v0 · (2/3)(1 − (1 − ρ²)^{3/2})/ρ² ≈ v0 (1 − ρ²/4), a relative bias of about ρ²/4;
//!   [`crate::centre`] divides it by the shape's flux-weighted mean over the pooled disc.
//! - Averaging profiles over snapshots: [`ProfileAccumulator`] (mean and SE = s/√N_snapshots per
//!   bin).
//!
//! Empty bins have mean NaN (and count 0); bins with fewer than two samples have SE NaN.
//!
//! Units: SI throughout (m, m/s; φ is dimensionless).

use crate::crossing::Crossing;
use crate::error::{check_finite, check_len, check_positive, Result, SamplingError};
use crate::prism::PrismGrid;
use crate::stats::{RatioSums, Welford};

/// How the bin edges are spaced in r.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinSpacing {
    /// r_k = R k / n.
    EqualWidth,
    /// r_k = R √(k/n): every bin has the same area π R²/n.
    EqualArea,
    /// Given edges r_0 ≥ 0 < r_1 < … < r_n = R ([`RadialBins::from_edges`]).
    Explicit,
}

/// Radial bins over [0, R].
#[derive(Debug, Clone, PartialEq)]
pub struct RadialBins {
    /// Outer radius R (m).
    radius: f64,
    /// Edges r_0 = 0 … r_n = R (m).
    edges: Vec<f64>,
    spacing: BinSpacing,
}

impl RadialBins {
    /// `nbins` ≥ 1 bins over [0, `radius`] (m, finite and > 0).
    pub fn new(radius: f64, nbins: usize, spacing: BinSpacing) -> Result<Self> {
        check_positive("radius", radius, "m")?;
        if nbins == 0 || nbins > 1 << 24 {
            return Err(SamplingError::CountOutOfRange {
                field: "nbins",
                value: nbins,
                allowed: "1 ..= 16777216".into(),
            });
        }
        if spacing == BinSpacing::Explicit {
            return Err(SamplingError::OutOfRange {
                field: "spacing",
                value: f64::NAN,
                allowed: "EqualWidth or EqualArea (explicit edges: RadialBins::from_edges)".into(),
            });
        }
        let n = nbins as f64;
        let mut edges: Vec<f64> = (0..=nbins)
            .map(|k| match spacing {
                BinSpacing::EqualArea => radius * (k as f64 / n).sqrt(),
                _ => radius * (k as f64 / n),
            })
            .collect();
        edges[nbins] = radius;
        Ok(Self {
            radius,
            edges,
            spacing,
        })
    }
    /// Bins with the given edges r_0 < r_1 < … < r_n (m): at least two, finite, r_0 ≥ 0,
    /// strictly increasing; R = r_n. Radii below r_0 are outside, like those above R.
    pub fn from_edges(edges: &[f64]) -> Result<Self> {
        if edges.len() < 2 || edges.len() > (1 << 24) + 1 {
            return Err(SamplingError::CountOutOfRange {
                field: "edges",
                value: edges.len(),
                allowed: "2 ..= 16777217 edges".into(),
            });
        }
        let bad = (0..edges.len()).find(|&i| {
            let e = edges[i];
            !(e.is_finite() && if i == 0 { e >= 0.0 } else { e > edges[i - 1] })
        });
        if let Some(i) = bad {
            return Err(SamplingError::ElementOutOfRange {
                field: "edges",
                index: i,
                component: None,
                value: edges[i],
                allowed: "finite, the first >= 0, each > the one before (m)".into(),
            });
        }
        Ok(Self {
            radius: edges[edges.len() - 1],
            edges: edges.to_vec(),
            spacing: BinSpacing::Explicit,
        })
    }
    /// Equal-width bins.
    pub fn equal_width(radius: f64, nbins: usize) -> Result<Self> {
        Self::new(radius, nbins, BinSpacing::EqualWidth)
    }
    /// Equal-area bins.
    pub fn equal_area(radius: f64, nbins: usize) -> Result<Self> {
        Self::new(radius, nbins, BinSpacing::EqualArea)
    }
    /// Outer radius R (m).
    pub fn radius(&self) -> f64 {
        self.radius
    }
    /// Number of bins.
    pub fn nbins(&self) -> usize {
        self.edges.len() - 1
    }
    /// Edges (m), `nbins + 1` values from 0 to R.
    pub fn edges(&self) -> &[f64] {
        &self.edges
    }
    /// The spacing rule.
    pub fn spacing(&self) -> BinSpacing {
        self.spacing
    }
    /// Mid-point (r_k + r_{k+1})/2 of bin k (m); errors unless k < nbins.
    pub fn mid(&self, k: usize) -> Result<f64> {
        if k >= self.nbins() {
            return Err(SamplingError::CountOutOfRange {
                field: "k",
                value: k,
                allowed: format!("< nbins = {}", self.nbins()),
            });
        }
        Ok(0.5 * (self.edges[k] + self.edges[k + 1]))
    }
    /// Bin holding radius `r` (m): k with r_k ≤ r < r_{k+1}, the last bin also holding R;
    /// `None` for r < 0, r > R or NaN.
    #[inline]
    pub fn bin_of(&self, r: f64) -> Option<usize> {
        if !(r >= self.edges[0] && r <= self.radius) {
            return None;
        }
        let n = self.nbins();
        let u = r / self.radius;
        let guess = match self.spacing {
            BinSpacing::EqualWidth => u * n as f64,
            BinSpacing::EqualArea => u * u * n as f64,
            BinSpacing::Explicit => (self.edges.partition_point(|&e| e <= r) - 1) as f64,
        };
        let mut k = (guess.floor() as usize).min(n - 1);
        // Make the closed-form guess agree exactly with the stored edges.
        while k > 0 && r < self.edges[k] {
            k -= 1;
        }
        while k + 1 < n && r >= self.edges[k + 1] {
            k += 1;
        }
        Some(k)
    }
}

/// φ(r) from prism columns.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnProfile {
    /// Bin edges (m).
    pub edges: Vec<f64>,
    /// Mean column volume fraction per bin (dimensionless; NaN for a bin with no column).
    pub phi: Vec<f64>,
    /// Number of columns whose centre falls in each bin.
    pub columns: Vec<usize>,
}

/// φ(r): mean of the column fractions `fractions` (one per column of `grid`, dimensionless)
/// whose column centre lies at distance r from the axis (`cx`, `cy`) (m) in each bin of `bins`.
/// Columns with r > R are ignored.
pub fn phi_profile(
    grid: &PrismGrid,
    fractions: &[f64],
    cx: f64,
    cy: f64,
    bins: &RadialBins,
) -> Result<ColumnProfile> {
    check_len(
        "fractions",
        fractions.len(),
        grid.n_columns(),
        "the grid's columns (nx·ny)",
    )?;
    crate::error::check_all_finite("fractions", fractions, "1 (dimensionless)")?;
    check_finite("cx", cx, "m")?;
    check_finite("cy", cy, "m")?;
    let n = bins.nbins();
    let mut sum = vec![0.0; n];
    let mut count = vec![0usize; n];
    let (nx, ny, dx) = (grid.nx(), grid.ny(), grid.dx());
    for j in 0..ny {
        let y = grid.y_min() + (j as f64 + 0.5) * dx - cy;
        for i in 0..nx {
            let x = grid.x_min() + (i as f64 + 0.5) * dx - cx;
            if let Some(k) = bins.bin_of(x.hypot(y)) {
                sum[k] += fractions[j * nx + i];
                count[k] += 1;
            }
        }
    }
    let phi = sum
        .iter()
        .zip(&count)
        .map(|(s, &c)| if c == 0 { f64::NAN } else { s / c as f64 })
        .collect();
    Ok(ColumnProfile {
        edges: bins.edges().to_vec(),
        phi,
        columns: count,
    })
}

/// v(r) from crossings.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityProfile {
    /// Bin edges (m).
    pub edges: Vec<f64>,
    /// Direction-weighted mean vertical velocity per bin (m/s, negative downwards; NaN for a bin
    /// without a net downward crossing), module doc.
    pub mean: Vec<f64>,
    /// Standard error of the mean per bin (m/s; NaN with fewer than two crossings or no mean).
    pub se: Vec<f64>,
    /// Net crossings per bin: down minus up.
    pub count: Vec<i64>,
    /// Crossings per bin, of either direction.
    pub crossings: Vec<usize>,
    /// Crossings with r > R (of either direction), not binned.
    pub outside: usize,
    /// Direction-weighted mean radius per bin, Σ d r / N (m; NaN unless N > 0).
    pub r_mean: Vec<f64>,
    /// Per-bin sums, kept for [`VelocityProfile::central`], and their shift (m/s).
    stats: Vec<RatioSums>,
    shift: f64,
}

/// A pooled estimate over the innermost bins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentralEstimate {
    /// Pooled direction-weighted mean (m/s).
    pub mean: f64,
    /// Its standard error (m/s).
    pub se: f64,
    /// Net crossings pooled: down minus up.
    pub count: i64,
    /// Crossings pooled, of either direction.
    pub crossings: usize,
    /// Outer radius of the pooled region, r_k (m).
    pub r_max: f64,
}

/// v(r): the direction-weighted mean of `vz` of `crossings` (module doc) binned by their `r`
/// (distance from the axis of the [`crate::crossing::OutletPlane`] that recorded them). Errors
/// on a non-finite vz or r, or a direction other than ±1.
pub fn velocity_profile(crossings: &[Crossing], bins: &RadialBins) -> Result<VelocityProfile> {
    let n = bins.nbins();
    let mut stats = vec![RatioSums::default(); n];
    let mut outside = 0;
    let mut dr = vec![0.0; n];
    // The shift: the first crossing's speed as a downward velocity, u = d v_z.
    let shift = crossings.first().map_or(0.0, |c| c.direction as f64 * c.vz);
    for (i, c) in crossings.iter().enumerate() {
        crate::error::check_fields_finite(i, [("crossings.vz", c.vz), ("crossings.r", c.r)])?;
        if c.direction != 1 && c.direction != -1 {
            return Err(SamplingError::ElementOutOfRange {
                field: "crossings.direction",
                index: i,
                component: None,
                value: c.direction as f64,
                allowed: "+1 (down) or -1 (up)".into(),
            });
        }
        match bins.bin_of(c.r) {
            Some(k) => {
                stats[k].push(c.vz, c.direction, shift);
                dr[k] += c.direction as f64 * c.r;
            }
            None => outside += 1,
        }
    }
    Ok(VelocityProfile {
        r_mean: stats
            .iter()
            .zip(&dr)
            .map(|(s, &dr)| {
                if s.net > 0 {
                    dr / s.net as f64
                } else {
                    f64::NAN
                }
            })
            .collect(),
        edges: bins.edges().to_vec(),
        mean: stats.iter().map(|s| s.mean(shift)).collect(),
        se: stats.iter().map(RatioSums::se).collect(),
        count: stats.iter().map(|s| s.net).collect(),
        crossings: stats.iter().map(|s| s.n).collect(),
        outside,
        shift,
        stats,
    })
}

impl VelocityProfile {
    /// v(0) estimated as the pooled direction-weighted mean of all crossings in the innermost `k`
    /// bins (r < r_k), with its standard error; `k = 1` uses the central bin only. The relative
    /// bias for the paper's profile is ≈ (r_k/R)²/4 (module doc). Errors unless 1 ≤ k ≤ nbins.
    pub fn central(&self, k: usize) -> Result<CentralEstimate> {
        let n = self.stats.len();
        if k == 0 || k > n {
            return Err(SamplingError::CountOutOfRange {
                field: "k",
                value: k,
                allowed: format!("1 ..= nbins = {n}"),
            });
        }
        // The sums about one shift pool by addition.
        let mut acc = RatioSums::default();
        for s in &self.stats[..k] {
            acc.add(s);
        }
        Ok(CentralEstimate {
            mean: acc.mean(self.shift),
            se: acc.se(),
            count: acc.net,
            crossings: acc.n,
            r_max: self.edges[k],
        })
    }
}

/// Averages per-bin profiles over snapshots (e.g. φ(r) from ≥ 20 prism snapshots): mean and
/// standard error s/√N per bin, N the number of snapshots with a value in that bin.
#[derive(Debug, Clone)]
pub struct ProfileAccumulator {
    stats: Vec<Welford>,
}

impl ProfileAccumulator {
    /// An accumulator for profiles of `nbins` ≥ 1 bins.
    pub fn new(nbins: usize) -> Result<Self> {
        if nbins == 0 {
            return Err(SamplingError::CountOutOfRange {
                field: "nbins",
                value: 0,
                allowed: ">= 1".into(),
            });
        }
        Ok(Self {
            stats: vec![Welford::default(); nbins],
        })
    }
    /// Adds one snapshot's profile. NaN marks an empty bin and is skipped; ±∞ is an error, as is
    /// a length other than `nbins`.
    pub fn add(&mut self, profile: &[f64]) -> Result<()> {
        check_len(
            "profile",
            profile.len(),
            self.stats.len(),
            "the accumulator's nbins",
        )?;
        if let Some(i) = profile.iter().position(|v| v.is_infinite()) {
            return Err(SamplingError::ElementOutOfRange {
                field: "profile",
                index: i,
                component: None,
                value: profile[i],
                allowed: "finite, or NaN for an empty bin".into(),
            });
        }
        for (s, &v) in self.stats.iter_mut().zip(profile) {
            if !v.is_nan() {
                s.push(v);
            }
        }
        Ok(())
    }
    /// Mean per bin (NaN where no snapshot had a value).
    pub fn mean(&self) -> Vec<f64> {
        self.stats.iter().map(Welford::mean).collect()
    }
    /// Standard error of the mean per bin (NaN with fewer than two values).
    pub fn standard_error(&self) -> Vec<f64> {
        self.stats.iter().map(Welford::se).collect()
    }
    /// Number of values per bin.
    pub fn counts(&self) -> Vec<usize> {
        self.stats.iter().map(|s| s.n).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::SplitMix64;

    const RP: f64 = 1.0 / 64.0;

    #[test]
    fn bins_and_lookup() {
        let b = RadialBins::equal_width(1.0, 4).unwrap();
        assert_eq!(b.edges(), &[0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(b.bin_of(0.0), Some(0));
        assert_eq!(b.bin_of(0.25), Some(1));
        assert_eq!(b.bin_of(1.0), Some(3));
        assert_eq!(b.bin_of(1.0 + 1e-15), None);
        assert_eq!(b.bin_of(-1e-300), None);
        assert_eq!(b.bin_of(f64::NAN), None);
        let a = RadialBins::equal_area(2.0, 4).unwrap();
        assert_eq!(a.edges()[2], 2.0 * 0.5f64.sqrt());
        for k in 0..4 {
            let area = a.edges()[k + 1].powi(2) - a.edges()[k].powi(2);
            assert!((area - 1.0).abs() < 1e-15);
            assert_eq!(a.bin_of(a.edges()[k]), Some(k));
            assert_eq!(a.bin_of(a.mid(k).unwrap()), Some(k));
        }
        let e = RadialBins::equal_width(1.0, 0).unwrap_err();
        assert!(e.to_string().starts_with("nbins = 0 is out of range"));
        assert!(RadialBins::equal_width(-1.0, 3).is_err());
        assert!(b.mid(4).is_err());
        assert!(RadialBins::equal_width(f64::NAN, 3).is_err());
    }

    /// φ(r) = φ0 (1 − (r/R)²)^{1/4} written into the columns of the paper's grid (dx = r_p/26)
    /// is recovered bin by bin.
    ///
    /// Bound: φ is monotone in r, so the mean over any set of points of bin k — the column
    /// centres — and the area average φ̄_k both lie in [φ(r_{k+1}), φ(r_k)]; hence
    /// |φ_k − φ̄_k| ≤ φ(r_k) − φ(r_{k+1}). With F(x) = −(1 − x²)^{5/4}/(5/4) the antiderivative of
    /// (1 − x²)^{1/4}·2x, φ̄_k = φ0 (F(x_{k+1}) − F(x_k)) / (x_{k+1}² − x_k²).
    /// Column counts: a column whose square does not straddle a bin edge circle is in the bin iff
    /// it lies inside the annulus, so |N_k dx² − A_k| ≤ dx² · #(columns with |ρ_c − r_edge| < a),
    /// a = dx/√2 the half-diagonal.
    #[test]
    fn phi_profile_recovers_known_field() {
        let big_r = 7.0 * RP;
        let dx = RP / 26.0;
        let grid = PrismGrid::around_outlet(0.0, 0.0, big_r, 0.0, 2.0 * RP, dx).unwrap();
        let phi0 = 0.58;
        let phi = |r: f64| phi0 * (1.0 - (r / big_r).powi(2)).max(0.0).powf(0.25);
        let mut f = grid.zeroed_columns();
        for (k, v) in f.iter_mut().enumerate() {
            let [x, y] = grid.column_centre(k).unwrap();
            *v = phi(x.hypot(y));
        }
        let a = dx / 2f64.sqrt();
        for spacing in [BinSpacing::EqualWidth, BinSpacing::EqualArea] {
            let bins = RadialBins::new(big_r, 10, spacing).unwrap();
            let p = phi_profile(&grid, &f, 0.0, 0.0, &bins).unwrap();
            let e = bins.edges();
            for k in 0..10 {
                let (x0, x1) = (e[k] / big_r, e[k + 1] / big_r);
                let anti = |x: f64| -(1.0 - x * x).max(0.0).powf(1.25) / 1.25;
                let avg = phi0 * (anti(x1) - anti(x0)) / (x1 * x1 - x0 * x0);
                let bound = phi(e[k]) - phi(e[k + 1]);
                assert!(
                    (p.phi[k] - avg).abs() <= bound,
                    "{spacing:?} bin {k}: {} vs {avg} ± {bound}",
                    p.phi[k]
                );
                assert!(p.phi[k] <= phi(e[k]) && p.phi[k] >= phi(e[k + 1]));
                let straddle = (0..grid.n_columns())
                    .filter(|&c| {
                        let [x, y] = grid.column_centre(c).unwrap();
                        let rho = x.hypot(y);
                        (rho - e[k]).abs() < a || (rho - e[k + 1]).abs() < a
                    })
                    .count();
                let area = std::f64::consts::PI * (e[k + 1].powi(2) - e[k].powi(2));
                assert!((p.columns[k] as f64 * dx * dx - area).abs() <= straddle as f64 * dx * dx);
            }
        }
    }

    /// v(r) = −√(2gR) √(1 − (r/R)²) plus Gaussian noise (σ = 0.05 v0), crossings uniform over the
    /// disk (r = R√u). Each bin mean must be within 4 SE of the area-average of v over the bin
    /// (its expectation under uniform sampling: with G(x) = −(2/3)(1 − x²)^{3/2},
    /// v̄_k = v0 (G(x_{k+1}) − G(x_k)) / (x_{k+1}² − x_k²)), and within 4 SE plus the bin-averaging
    /// bias bound |v(r_k) − v(r_{k+1})| of the profile at the bin mid-point. The reported SE must
    /// match the analytic σ_k/√n_k (σ_k² = σ² + E[v²] − v̄_k², E[v²] = v0²(1 − (x_k² + x_{k+1}²)/2))
    /// within 5 % (the relative sampling error of a sd from n samples is √((κ − 1)/(4n)), κ the
    /// kurtosis; with n ≥ 2000 per bin and κ < 3 that is < 1.6 %, so 5 % is > 3σ).
    #[test]
    fn velocity_profile_recovers_known_field() {
        let g = 10.0;
        let big_r = 9.0 * RP;
        let v0 = (2.0 * g * big_r).sqrt();
        let sigma = 0.05 * v0;
        let v = |r: f64| -v0 * (1.0 - (r / big_r).powi(2)).max(0.0).sqrt();
        let mut rng = SplitMix64::new(0x5eed_0001);
        let n = 200_000;
        let crossings: Vec<Crossing> = (0..n)
            .map(|i| {
                let r = big_r * rng.next_f64().sqrt();
                let th = 2.0 * std::f64::consts::PI * rng.next_f64();
                Crossing {
                    time: i as f64,
                    id: i as u64,
                    x: r * th.cos(),
                    y: r * th.sin(),
                    r,
                    vx: 0.0,
                    vy: 0.0,
                    vz: v(r) + sigma * rng.normal(),
                    direction: 1,
                }
            })
            .collect();
        for spacing in [BinSpacing::EqualWidth, BinSpacing::EqualArea] {
            let bins = RadialBins::new(big_r, 10, spacing).unwrap();
            let p = velocity_profile(&crossings, &bins).unwrap();
            assert_eq!(p.count.iter().sum::<i64>(), n as i64);
            assert_eq!(p.crossings.iter().sum::<usize>(), n);
            assert_eq!(p.outside, 0);
            let e = bins.edges();
            for k in 0..10 {
                let (x0, x1) = (e[k] / big_r, e[k + 1] / big_r);
                let anti = |x: f64| -(2.0 / 3.0) * (1.0 - x * x).max(0.0).powf(1.5);
                let avg = -v0 * (anti(x1) - anti(x0)) / (x1 * x1 - x0 * x0);
                let se = p.se[k];
                assert!(
                    (p.mean[k] - avg).abs() <= 4.0 * se,
                    "{spacing:?} bin {k}: {} vs {avg} ({se})",
                    p.mean[k]
                );
                let bias = (v(e[k]) - v(e[k + 1])).abs();
                assert!((p.mean[k] - v(bins.mid(k).unwrap())).abs() <= 4.0 * se + bias);
                let ev2 = v0 * v0 * (1.0 - (x0 * x0 + x1 * x1) / 2.0);
                let sd = (sigma * sigma + ev2 - avg * avg).sqrt();
                let se_true = sd / (p.count[k] as f64).sqrt();
                assert!(
                    (se / se_true - 1.0).abs() < 0.05,
                    "bin {k}: se {se} vs {se_true}"
                );
            }
            // v(0) from the central bin: bias ≤ v0 − |v(r_1)|, plus 4 SE.
            let c = p.central(1).unwrap();
            assert!((c.mean + v0).abs() <= 4.0 * c.se + (v0 + v(e[1])), "{c:?}");
            let c2 = p.central(2).unwrap();
            assert_eq!(c2.count, p.count[0] + p.count[1]);
            assert!((c2.mean + v0).abs() <= 4.0 * c2.se + (v0 + v(e[2])));
            assert!(p.central(11).is_err() && p.central(0).is_err());
        }
    }

    /// A crossing at radius r on the x axis with vertical speed v_z, its direction from the
    /// sign of v_z (down: +1).
    fn crossing_at(r: f64, vz: f64) -> Crossing {
        Crossing::on_x_axis(0.0, r, vz, -vz.signum() as i8)
    }

    #[test]
    fn empty_bins_and_outside() {
        let bins = RadialBins::equal_width(1.0, 3).unwrap();
        let mk = crossing_at;
        let p = velocity_profile(
            &[mk(0.1, -1.0), mk(0.2, -3.0), mk(0.9, -2.0), mk(1.5, -1.0)],
            &bins,
        )
        .unwrap();
        assert_eq!(p.count, vec![2, 0, 1]);
        assert_eq!(p.outside, 1);
        assert_eq!(p.mean[0], -2.0);
        assert!((p.se[0] - 1.0).abs() < 1e-15); // sd = √2, SE = √2/√2
        assert!(p.mean[1].is_nan() && p.se[2].is_nan());
        let c = p.central(3).unwrap();
        assert_eq!(c.count, 3);
        assert!((c.mean + 2.0).abs() < 1e-15);
        assert!((c.se - (1.0f64 / 3.0).sqrt()).abs() < 1e-15); // sd = 1
        let e = velocity_profile(&[mk(f64::NAN, -1.0)], &bins).unwrap_err();
        assert!(e.to_string().starts_with("crossings.r[0] = NaN"));
    }

    /// A sphere down at 1 m/s, back up at 0.4 m/s and down again at 0.4 m/s (ballistic above the
    /// plane) in the same bin counts once, at its first speed: the re-crossing pair cancels in the
    /// net count and in the velocity sum (exact: small binary fractions). A bin holding only an
    /// upward crossing has no mean.
    #[test]
    fn recrossing_cancels_in_the_profile() {
        let bins = RadialBins::equal_width(1.0, 2).unwrap();
        let mk = crossing_at;
        let p = velocity_profile(
            &[
                mk(0.1, -1.0),
                mk(0.2, -2.0),
                mk(0.1, 0.375),
                mk(0.1, -0.375),
                mk(0.7, 0.5),
            ],
            &bins,
        )
        .unwrap();
        assert_eq!(p.count, vec![2, -1]);
        assert_eq!(p.crossings, vec![4, 1]);
        assert_eq!(p.mean[0], -1.5); // (−1 − 2 + 0.375 − 0.375) / 2
        assert!(p.mean[1].is_nan() && p.se[1].is_nan());
        // Σ e² = Σ (v_z − v d)² = 0.25 + 0.25 + (0.375 − 1.5)² + (−0.375 + 1.5)² = 3.03125,
        // SE² = 4/3 · 3.03125 / 2².
        assert!((p.se[0] - (4.0 / 3.0 * 3.03125 / 4.0f64).sqrt()).abs() < 1e-15);
        // Without the re-crossing pair the bin is the plain mean −1.5 of −1 and −2.
        let q = velocity_profile(&[mk(0.1, -1.0), mk(0.2, -2.0)], &bins).unwrap();
        assert_eq!((q.mean[0], q.count[0]), (p.mean[0], p.count[0]));
        let c = p.central(2).unwrap();
        assert_eq!((c.count, c.crossings), (1, 5));
        assert_eq!(c.mean, -2.5); // (−3 + 0.375 − 0.375 + 0.5) / 1
        let mut bad = mk(0.1, -1.0);
        bad.direction = 0;
        let e = velocity_profile(&[bad], &bins).unwrap_err();
        assert!(
            e.to_string().starts_with("crossings.direction[0] = 0"),
            "{e}"
        );
    }

    /// The ratio-estimator SE is the sampling scatter of the direction-weighted mean: 400
    /// independent bins of 500 crossings, 10 % of them upward (v_z = 0.3 ± 0.1 m/s) and the rest
    /// downward (v_z = −1 ± 0.2 m/s). The standard deviation of the 400 means must match the
    /// root-mean-square of their SEs within 15 %: an SD estimated from M = 400 values has a
    /// relative error of 1/√(2M) = 3.5 %, so 15 % is over 4σ (the delta method's O(1/n) bias is
    /// far below that at n = 500).
    #[test]
    fn directed_se_matches_the_scatter() {
        let bins = RadialBins::equal_width(1.0, 1).unwrap();
        let mut rng = SplitMix64::new(0x5eed_0002);
        let (mut means, mut se2) = (Vec::new(), 0.0);
        for _ in 0..400 {
            let c: Vec<Crossing> = (0..500)
                .map(|i| {
                    let up = rng.next_f64() < 0.1;
                    let vz = if up {
                        0.3 + 0.1 * rng.normal()
                    } else {
                        -1.0 + 0.2 * rng.normal()
                    };
                    Crossing {
                        time: i as f64,
                        id: 0,
                        x: 0.5,
                        y: 0.0,
                        r: 0.5,
                        vx: 0.0,
                        vy: 0.0,
                        vz,
                        direction: if up { -1 } else { 1 },
                    }
                })
                .collect();
            let p = velocity_profile(&c, &bins).unwrap();
            means.push(p.mean[0]);
            se2 += p.se[0] * p.se[0];
        }
        let m = means.iter().sum::<f64>() / 400.0;
        let sd = (means.iter().map(|v| (v - m).powi(2)).sum::<f64>() / 399.0).sqrt();
        let rms = (se2 / 400.0).sqrt();
        assert!((sd / rms - 1.0).abs() < 0.15, "scatter {sd} vs SE {rms}");
        // The expectation: (0.9·(−1) + 0.1·0.3) / (0.9 − 0.1) = −1.0875, within 4 SE of the mean.
        assert!((m + 1.0875).abs() < 4.0 * rms / 20.0, "{m}");
    }

    #[test]
    fn accumulator_over_snapshots() {
        let mut acc = ProfileAccumulator::new(2).unwrap();
        acc.add(&[0.5, f64::NAN]).unwrap();
        acc.add(&[0.7, 0.2]).unwrap();
        assert_eq!(acc.counts(), vec![2, 1]);
        assert!((acc.mean()[0] - 0.6).abs() < 1e-15);
        assert!((acc.standard_error()[0] - 0.1).abs() < 1e-15);
        assert!(acc.standard_error()[1].is_nan());
        assert!(acc.add(&[0.1]).is_err());
        assert!(acc.add(&[f64::INFINITY, 0.0]).is_err());
        assert!(ProfileAccumulator::new(0).is_err());
    }

    #[test]
    fn explicit_edges_bin_and_refuse() {
        let b = RadialBins::from_edges(&[0.01, 0.02, 0.05]).unwrap();
        assert_eq!(b.nbins(), 2);
        assert_eq!(b.radius(), 0.05);
        assert_eq!(b.bin_of(0.005), None);
        assert_eq!(b.bin_of(0.01), Some(0));
        assert_eq!(b.bin_of(0.02), Some(1));
        assert_eq!(b.bin_of(0.05), Some(1));
        assert_eq!(b.bin_of(0.0500001), None);
        for (edges, index) in [
            (vec![0.0, 0.02, 0.02], 2),
            (vec![-0.1, 0.1], 0),
            (vec![0.0, f64::NAN], 1),
        ] {
            match RadialBins::from_edges(&edges) {
                Err(SamplingError::ElementOutOfRange {
                    field: "edges",
                    index: i,
                    ..
                }) => {
                    assert_eq!(i, index, "{edges:?}")
                }
                other => panic!("{edges:?}: {other:?}"),
            }
        }
        assert!(RadialBins::from_edges(&[0.1]).is_err());
        assert!(RadialBins::new(1.0, 2, BinSpacing::Explicit).is_err());
    }

    #[test]
    fn r_mean_is_direction_weighted() {
        let bins = RadialBins::equal_width(0.1, 2).unwrap();
        let c = |r: f64, vz: f64, direction: i8| Crossing::on_x_axis(0.0, r, vz, direction);
        // Down at 0.01 and 0.03, up and down again at 0.02: r_mean = (0.01 + 0.03 − 0.02 + 0.02)/2.
        let v = velocity_profile(
            &[
                c(0.01, -1.0, 1),
                c(0.03, -1.0, 1),
                c(0.02, 0.5, -1),
                c(0.02, -0.5, 1),
            ],
            &bins,
        )
        .unwrap();
        assert!((v.r_mean[0] - 0.02).abs() < 1e-15, "{:?}", v.r_mean);
        assert!(v.r_mean[1].is_nan());
    }
}
