//! The statistics every estimate of the crate is built from, in one place (docs/physics.md §9):
//! means and standard deviations, running moments, batch means, the ratio estimator of a
//! direction-weighted mean, the Flyvbjerg–Petersen blocking analysis and the MSER truncation
//! point. The measurement modules ([`crate::flow_rate`], [`crate::batch`], [`crate::radial`],
//! [`crate::decomposition`]) collect their samples and call these; the driver, the Python
//! bindings and through them the Python package use the same functions and constants.
//!
//! * [`mean_sd`]: mean and sample SD (n − 1) about the first value, so that a constant sequence
//!   gives exactly zero spread.
//! * [`Welford`]: running mean and sum of squared deviations (Welford 1962, Technometrics 4,
//!   419): M₂ ← M₂ + (x − x̄_old)(x − x̄_new); SE = √(M₂/(n − 1)/n).
//! * [`batch_means_se`]: the SE of a mean from B batch estimates x_b, s(x_b)/√B.
//! * [`RatioSums`]: a direction-weighted mean v = Σ v_z / Σ d with its delta-method SE,
//!   SE² = n/(n − 1) Σ e_i²/N², e_i = v_z,i − v d_i; [`ratio_batch_se`] the same over batches,
//!   SE² = B/(B − 1) Σ_b (S_b − v N_b)²/N².
//! * [`blocking_levels`] and [`blocking_plateau`]: block sums merged pairwise, the SE at each
//!   level and the first level whose SE no later level exceeds by 2σ (Flyvbjerg & Petersen,
//!   J. Chem. Phys. 91, 461 (1989)); [`BLOCKING_BASE_BLOCKS`] and [`BLOCKING_MIN_BLOCKS`] are
//!   the levels every W in siloflow uses.
//! * [`mser_truncation`]: the Marginal Standard Error Rule (White 1997, Simulation 69, 323).
//! * [`batch_count`]: how many batches a batch-means SE takes (one correlation time each).
//!
//! Every function keeps the order of its floating-point operations fixed: results are
//! bit-identical across runs, thread counts and the callers that share them.

/// The blocking analysis of W: this many equal blocks at its finest level (a power of two), and
/// W gets a blocking SE only from a window with at least this many crossings.
pub const BLOCKING_BASE_BLOCKS: usize = 64;

/// The coarsest level of the blocking analysis: blocks are merged down to this many (a power of
/// two, at least 4, so that the coarsest SE has 3 degrees of freedom).
pub const BLOCKING_MIN_BLOCKS: usize = 4;

/// The batch-means policy of every SE that is not W's: B = ⌊span/τ⌋ batches, each at least one
/// correlation time τ long (W's blocking length), and at least 2, at most `most`; None without a
/// finite, positive span and τ (the caller then treats its samples as independent, or picks its
/// own count). The profiles take at most [`PROFILE_MAX_BATCHES`], the flux decomposition at most
/// [`DECOMPOSITION_MAX_BATCHES`] (each of its batches must also hold two snapshots).
pub fn batch_count(span: f64, block_len: f64, most: usize) -> Option<usize> {
    if !(span.is_finite() && span > 0.0 && block_len.is_finite() && block_len > 0.0) {
        return None;
    }
    Some(((span / block_len).floor() as usize).clamp(2, most.max(2)))
}

/// The most batches of the profiles' SEs (v(r), v(0), φ(r)).
pub const PROFILE_MAX_BATCHES: usize = 32;

/// The most batches of the flux decomposition's SEs.
pub const DECOMPOSITION_MAX_BATCHES: usize = 16;

/// Mean and sample standard deviation (n − 1; NaN for n = 1) of `x` (not empty), computed about
/// the first value so that a constant sequence gives exactly zero spread.
pub fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len();
    let shift = x[0];
    let m: f64 = x.iter().map(|v| v - shift).sum::<f64>() / n as f64;
    let ss: f64 = x.iter().map(|v| (v - shift - m).powi(2)).sum();
    let sd = if n > 1 {
        (ss / (n - 1) as f64).sqrt()
    } else {
        f64::NAN
    };
    (m + shift, sd)
}

/// The standard error of the mean of `estimates` (one per batch, B of them), s/√B with s the
/// sample SD about the plain mean; NaN for B < 2.
pub fn batch_means_se(estimates: &[f64]) -> f64 {
    let m = estimates.len();
    if m < 2 {
        return f64::NAN;
    }
    let mean = estimates.iter().sum::<f64>() / m as f64;
    let var = estimates.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m - 1) as f64;
    (var / m as f64).sqrt()
}

/// Running mean and sum of squared deviations (Welford).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Welford {
    /// Values added.
    pub n: usize,
    mean: f64,
    m2: f64,
}

impl Welford {
    /// Adds one value.
    #[inline]
    pub fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    /// The mean (NaN with no value).
    pub fn mean(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.mean
        }
    }

    /// Σ (x − x̄)² over the values added.
    pub fn sum_sq_dev(&self) -> f64 {
        self.m2
    }

    /// The standard error of the mean, √(M₂/(n − 1)/n) (NaN with fewer than two values).
    pub fn se(&self) -> f64 {
        if self.n < 2 {
            f64::NAN
        } else {
            (self.m2 / (self.n - 1) as f64 / self.n as f64).sqrt()
        }
    }
}

/// Sums of a direction-weighted mean v = Σ v_z / Σ d (d = ±1) about a shift c, with
/// w = v_z − c d: sums of two sets pool by addition (the same shift), and the SE is that of a
/// ratio estimator (module doc), Σ e² = Σ w² − 2 (v − c) Σ d w + (v − c)² n.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RatioSums {
    /// Samples of either direction.
    pub n: usize,
    /// Σ d (the net count).
    pub net: i64,
    w: f64,
    w2: f64,
    dw: f64,
}

impl RatioSums {
    /// Adds one sample v_z with direction `d` (±1) about `shift`.
    #[inline]
    pub fn push(&mut self, vz: f64, d: i8, shift: f64) {
        let d = d as f64;
        let w = vz - shift * d;
        self.n += 1;
        self.net += d as i64;
        self.w += w;
        self.w2 += w * w;
        self.dw += d * w;
    }

    /// Adds another set's sums (kept about the same shift).
    pub fn add(&mut self, o: &RatioSums) {
        self.n += o.n;
        self.net += o.net;
        self.w += o.w;
        self.w2 += o.w2;
        self.dw += o.dw;
    }

    /// v − c = Σ w / N (Σ v_z = Σ w + c N), NaN unless N > 0.
    fn offset(&self) -> f64 {
        if self.net > 0 {
            self.w / self.net as f64
        } else {
            f64::NAN
        }
    }

    /// The mean v (NaN unless the net count is positive).
    pub fn mean(&self, shift: f64) -> f64 {
        self.offset() + shift
    }

    /// Its delta-method SE (NaN with fewer than two samples or no mean).
    pub fn se(&self) -> f64 {
        let m = self.offset();
        if self.n < 2 || !m.is_finite() {
            return f64::NAN;
        }
        let n = self.n as f64;
        let ss = (self.w2 - 2.0 * m * self.dw + m * m * n).max(0.0);
        (n / (n - 1.0) * ss).sqrt() / self.net as f64
    }
}

/// The batch-means SE of a ratio v = S/N from per-batch sums (S_b, N_b), B = `sums.len()`
/// batches: SE² = B/(B − 1) Σ_b (S_b − v N_b)²/N² with S = Σ S_b, N = Σ N_b; NaN when N ≤ 0.
/// (The caller checks that at least two batches hold a sample.)
pub fn ratio_batch_se(sums: &[(f64, f64)]) -> f64 {
    let (s, n) = sums
        .iter()
        .fold((0.0, 0.0), |(a, b), &(s, n)| (a + s, b + n));
    if n <= 0.0 {
        return f64::NAN;
    }
    let v = s / n;
    let big_b = sums.len() as f64;
    let ss: f64 = sums.iter().map(|&(sb, nb)| (sb - v * nb).powi(2)).sum();
    (big_b / (big_b - 1.0) * ss).sqrt() / n
}

/// One level of a blocking analysis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockingLevel {
    /// Block length (s).
    pub block_len: f64,
    /// Number of blocks.
    pub n_blocks: usize,
    /// SE estimate s(W_b)/√n_b at this level (kg/s).
    pub se: f64,
    /// Uncertainty of that SE estimate, se/√(2(n_b − 1)) (kg/s).
    pub se_error: f64,
}

/// The levels of a blocking analysis of per-block sums (`sums`, a power-of-two count ≥
/// `min_blocks`, over a span of `span` s): at each level the block rates sum/τ, their SE
/// s/√n_b and its error, then neighbouring pairs merged, down to `min_blocks` blocks. The sums
/// are merged in place. Finest level first.
pub fn blocking_levels(sums: &mut [f64], span: f64, min_blocks: usize) -> Vec<BlockingLevel> {
    let mut levels = Vec::new();
    let mut nb = sums.len();
    loop {
        let tau = span / nb as f64;
        let wb: Vec<f64> = sums[..nb].iter().map(|m| m / tau).collect();
        let (_, sd) = mean_sd(&wb);
        let se = sd / (nb as f64).sqrt();
        levels.push(BlockingLevel {
            block_len: tau,
            n_blocks: nb,
            se,
            se_error: se / (2.0 * (nb - 1) as f64).sqrt(),
        });
        if nb == min_blocks {
            break;
        }
        for k in 0..nb / 2 {
            sums[k] = sums[2 * k] + sums[2 * k + 1];
        }
        nb /= 2;
    }
    levels
}

/// The chosen level of a blocking analysis (`levels` not empty): the first l such that every
/// later level l' has se_{l'} ≤ se_l + 2 √(δ_l² + δ_{l'}²), i.e. no longer block gives a
/// significantly (2σ) larger SE; the last level when none is confirmed. Returns the index and
/// whether a later level confirmed it (the plateau).
pub fn blocking_plateau(levels: &[BlockingLevel]) -> (usize, bool) {
    let chosen = (0..levels.len())
        .find(|&l| {
            let a = levels[l];
            levels[l + 1..]
                .iter()
                .all(|b| b.se <= a.se + 2.0 * a.se_error.hypot(b.se_error))
        })
        .unwrap_or(levels.len() - 1);
    (chosen, chosen + 1 < levels.len())
}

/// The MSER truncation point of `values` (n ≥ `min_kept` ≥ 1): the smallest
/// d ∈ [0, n − min_kept] minimising MSER(d) = Σ_{i ≥ d} (x_i − x̄_d)²/(n − d)², by one backward
/// Welford pass about the last value. Returns (MSER(d*), d*).
pub fn mser_truncation(
    values: impl DoubleEndedIterator<Item = f64> + ExactSizeIterator,
    min_kept: usize,
) -> (f64, usize) {
    let n = values.len();
    let mut it = values.rev().peekable();
    let shift = it.peek().copied().unwrap_or(0.0);
    let mut acc = Welford::default();
    let mut best = (f64::INFINITY, 0usize);
    for (j, x) in it.enumerate() {
        let d = n - 1 - j;
        acc.push(x - shift);
        if d <= n - min_kept {
            let cnt = acc.n as f64;
            let mser = acc.sum_sq_dev() / (cnt * cnt);
            // `<=` while going backwards keeps the smallest d among ties.
            if mser <= best.0 {
                best = (mser, d);
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_sequence_has_exactly_zero_spread() {
        let x = [0.1 + 0.2; 7];
        assert_eq!(mean_sd(&x), (0.1 + 0.2, 0.0));
        let mut w = Welford::default();
        x.iter().for_each(|&v| w.push(v));
        assert_eq!((w.mean(), w.se()), (0.1 + 0.2, 0.0));
        assert_eq!(batch_means_se(&[2.0, 2.0, 2.0]), 0.0);
    }

    #[test]
    fn the_moments_are_the_textbook_ones() {
        // 1..=5: mean 3, sample variance 2.5, SE sqrt(2.5/5).
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let (m, sd) = mean_sd(&x);
        assert_eq!(m, 3.0);
        assert!((sd - 2.5f64.sqrt()).abs() < 1e-15);
        let mut w = Welford::default();
        x.iter().for_each(|&v| w.push(v));
        assert_eq!(w.sum_sq_dev(), 10.0);
        assert!((w.se() - 0.5f64.sqrt()).abs() < 1e-15);
        assert!((batch_means_se(&x) - 0.5f64.sqrt()).abs() < 1e-15);
        assert!(batch_means_se(&[1.0]).is_nan() && Welford::default().mean().is_nan());
    }

    #[test]
    fn the_ratio_estimator_of_downward_samples_is_the_plain_mean_and_its_se() {
        let v = [-1.0, -1.5, -2.0, -2.5];
        let mut s = RatioSums::default();
        v.iter().for_each(|&x| s.push(x, 1, -1.0));
        assert!((s.mean(-1.0) + 1.75).abs() < 1e-15);
        // s = sqrt(Σ(x − x̄)²/3) = sqrt(1.25/3); SE = s/2.
        assert!((s.se() - (1.25f64 / 3.0).sqrt() / 2.0).abs() < 1e-15);
        // Batches of one sample each: the batch SE of the ratio is the same.
        let sums: Vec<(f64, f64)> = v.iter().map(|&x| (x, 1.0)).collect();
        assert!((ratio_batch_se(&sums) - s.se()).abs() < 1e-15);
    }

    #[test]
    fn mser_finds_a_step_and_keeps_the_smallest_d_among_ties() {
        let mut x = vec![10.0; 5];
        x.extend([0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0]);
        let (_, d) = mser_truncation(x.iter().copied(), 4);
        assert_eq!(d, 5);
        assert_eq!(mser_truncation([3.0; 12].into_iter(), 4), (0.0, 0));
    }

    #[test]
    fn blocking_of_independent_blocks_plateaus_at_once() {
        // Alternating sums: every merge gives a constant (SE 0), so no longer block exceeds the
        // finest level's SE, and the finest level is confirmed.
        let mut sums: Vec<f64> = (0..16)
            .map(|i| if i % 2 == 0 { 1.0 } else { 3.0 })
            .collect();
        let levels = blocking_levels(&mut sums, 16.0, 4);
        assert_eq!(
            levels.iter().map(|l| l.n_blocks).collect::<Vec<_>>(),
            [16, 8, 4]
        );
        assert!(levels[0].se > 0.0 && levels[1].se == 0.0 && levels[2].se == 0.0);
        assert_eq!(blocking_plateau(&levels), (0, true));
        // An SE that keeps growing beyond its errors is followed to the last level, unconfirmed;
        // one that stops growing is confirmed where it stops.
        let level = |se: f64| BlockingLevel {
            block_len: 1.0,
            n_blocks: 4,
            se,
            se_error: 0.01 * se,
        };
        let growing = [level(1.0), level(10.0), level(100.0)];
        assert_eq!(blocking_plateau(&growing), (2, false));
        let flat = [level(1.0), level(10.0), level(10.1), level(10.0)];
        assert_eq!(blocking_plateau(&flat), (1, true));
    }
}
