//! Batch-means standard errors of the profiles: v(r) from the crossings and φ(r) from the
//! snapshots, without assuming the samples independent.
//!
//! Crossings that follow each other closely are not independent: a slow pulse of the flow moves
//! every grain of the outlet together, and a sphere's neighbours cross with similar speeds. The
//! SE s/√n over crossings then understates the error. Batch means (Flyvbjerg & Petersen 1989):
//! cut the window into B consecutive batches longer than the correlation time, and take the
//! spread of the per-batch estimates.
//!
//! * **v(r)** is a ratio v = S / N of sums over the crossings of a bin (S = Σ v_z, N = Σ d, the
//!   net count). With S_b and N_b the batch sums, the batch-means SE of the ratio is
//!   SE² = B/(B − 1) Σ_b (S_b − v N_b)² / N², which for equal batch counts is s(v_b)/√B; a
//!   pool of bins (v(0)) adds their sums first.
//! * **φ(r)** is a mean over snapshots: batches of consecutive snapshots, SE = s(φ̄_b)/√B.
//!
//! The caller picks the batches: the driver takes them as long as W's blocking length (the flow's
//! own correlation time, where the blocking analysis reaches its plateau).

use crate::crossing::Crossing;
use crate::error::{check_window, Result, SamplingError};
use crate::radial::RadialBins;
use std::ops::Range;

/// Per-batch sums of v(r): S (m/s) and the net count N of each bin in each batch.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchedVelocity {
    batches: usize,
    nbins: usize,
    /// s[b · nbins + k] = Σ v_z of bin k in batch b (m/s).
    s: Vec<f64>,
    /// n[b · nbins + k] = net count of bin k in batch b.
    n: Vec<f64>,
    /// c[b · nbins + k] = crossings of either direction of bin k in batch b.
    c: Vec<u32>,
}

fn check_batches(batches: usize, most: usize, what: &str) -> Result<()> {
    if batches < 2 || batches > most {
        return Err(SamplingError::CountOutOfRange {
            field: "batches",
            value: batches,
            allowed: format!("2 ..= {most} ({what})"),
        });
    }
    Ok(())
}

impl BatchedVelocity {
    /// Sums the crossings with time in [t0, t1) into `batches` ≥ 2 batches of equal length,
    /// binned by their `r` in `bins` (crossings beyond R are left out, as in v(r)).
    pub fn new(
        crossings: &[Crossing],
        bins: &RadialBins,
        (t0, t1): (f64, f64),
        batches: usize,
    ) -> Result<Self> {
        check_window(t0, t1)?;
        check_batches(
            batches,
            usize::MAX / bins.nbins().max(1),
            "batches of the window",
        )?;
        let nbins = bins.nbins();
        let mut s = vec![0.0; batches * nbins];
        let mut n = vec![0.0; batches * nbins];
        let mut count = vec![0u32; batches * nbins];
        for c in crossings {
            if !(c.time >= t0 && c.time < t1) {
                continue;
            }
            let Some(k) = bins.bin_of(c.r) else { continue };
            let b = (((c.time - t0) / (t1 - t0) * batches as f64) as usize).min(batches - 1);
            s[b * nbins + k] += c.vz;
            n[b * nbins + k] += c.direction as f64;
            count[b * nbins + k] += 1;
        }
        Ok(Self {
            batches,
            nbins,
            s,
            n,
            c: count,
        })
    }

    /// Number of batches.
    pub fn batches(&self) -> usize {
        self.batches
    }

    /// The batch-means SE (m/s) of the direction-weighted mean v_z pooled over the bins `pool`
    /// (module doc); NaN when the pool's net count is not positive or fewer than two batches
    /// hold a crossing of it (one batch's spread is no spread).
    pub fn se(&self, pool: Range<usize>) -> f64 {
        let pool = pool.start.min(self.nbins)..pool.end.min(self.nbins);
        let filled = (0..self.batches)
            .filter(|&b| pool.clone().any(|k| self.c[b * self.nbins + k] > 0))
            .count();
        if filled < 2 {
            return f64::NAN;
        }
        let sums: Vec<(f64, f64)> = (0..self.batches)
            .map(|b| {
                pool.clone().fold((0.0, 0.0), |(s, n), k| {
                    (
                        s + self.s[b * self.nbins + k],
                        n + self.n[b * self.nbins + k],
                    )
                })
            })
            .collect();
        crate::stats::ratio_batch_se(&sums)
    }

    /// The batch-means SE of v(r) per bin (m/s).
    pub fn se_per_bin(&self) -> Vec<f64> {
        (0..self.nbins).map(|k| self.se(k..k + 1)).collect()
    }
}

/// The batch-means SE per bin of the mean of `snapshots` (each one profile of the same length;
/// NaN marks an empty bin and is skipped), in time order, cut into `batches` ≥ 2 runs of
/// consecutive snapshots of (nearly) equal size: SE = s(batch means)/√B over the batches where
/// the bin has a value (NaN with fewer than two such batches).
pub fn snapshot_batch_se(snapshots: &[&[f64]], batches: usize) -> Result<Vec<f64>> {
    check_batches(batches, snapshots.len(), "at most one batch per snapshot")?;
    let nbins = snapshots[0].len();
    for (i, s) in snapshots.iter().enumerate() {
        if s.len() != nbins {
            return Err(SamplingError::LengthMismatch {
                field: "snapshots",
                len: s.len(),
                expected: nbins,
                reference: if i == 0 {
                    "itself"
                } else {
                    "the first snapshot"
                },
            });
        }
    }
    let k = snapshots.len();
    Ok((0..nbins)
        .map(|bin| {
            let means: Vec<f64> = (0..batches)
                .filter_map(|b| {
                    let vals: Vec<f64> = snapshots[b * k / batches..(b + 1) * k / batches]
                        .iter()
                        .map(|s| s[bin])
                        .filter(|v| !v.is_nan())
                        .collect();
                    (!vals.is_empty()).then(|| vals.iter().sum::<f64>() / vals.len() as f64)
                })
                .collect();
            crate::stats::batch_means_se(&means)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crossing::{DOWN, UP};
    use crate::radial::velocity_profile;
    use crate::test_rng::SplitMix64;

    use crate::Crossing;

    /// Independent crossings: the batch SE estimates the same σ/√n as the crossing SE. With
    /// B = 50 batches the estimate of an SE has a relative spread of 1/√(2(B − 1)) = 10 %, so it
    /// lies within 30 % (3σ) of the crossing SE.
    #[test]
    fn independent_crossings_agree_with_the_crossing_se() {
        let mut rng = SplitMix64::new(11);
        let bins = RadialBins::equal_width(0.1, 2).unwrap();
        let xs: Vec<Crossing> = (0..20_000)
            .map(|i| {
                let t = i as f64 / 20_000.0;
                Crossing::on_x_axis(t, 0.1 * rng.next_f64(), -1.0 - 0.3 * rng.normal(), DOWN)
            })
            .collect();
        let vp = velocity_profile(&xs, &bins).unwrap();
        let bv = BatchedVelocity::new(&xs, &bins, (0.0, 1.0), 50).unwrap();
        for (k, se) in bv.se_per_bin().iter().enumerate() {
            let ratio = se / vp.se[k];
            assert!((ratio - 1.0).abs() < 0.3, "bin {k}: {se} vs {}", vp.se[k]);
        }
    }

    /// A flow whose speed jumps between 10 levels (one per 0.1 s, spread 0.2 m/s) with much
    /// smaller noise within: the crossing SE sees only the noise; the batch SE over 10 batches,
    /// one per level, is the spread of the levels over √10. Its estimate from 10 batches
    /// (χ² with 9 dof) lies within [0.55, 1.45] of the truth 95 % of the time; the levels are
    /// fixed by the seed, so the test compares with the levels' own sample spread exactly.
    #[test]
    fn correlated_speeds_are_caught_by_the_batches() {
        let mut rng = SplitMix64::new(5);
        let bins = RadialBins::equal_width(0.1, 1).unwrap();
        let levels: Vec<f64> = (0..10).map(|_| -1.0 - 0.2 * rng.normal()).collect();
        let per = 1000;
        let mut xs = Vec::new();
        for (j, level) in levels.iter().enumerate() {
            for i in 0..per {
                let t = (j * per + i) as f64 / (10 * per) as f64;
                xs.push(Crossing::on_x_axis(
                    t,
                    0.05,
                    level + 0.001 * rng.normal(),
                    DOWN,
                ));
            }
        }
        let vp = velocity_profile(&xs, &bins).unwrap();
        let bv = BatchedVelocity::new(&xs, &bins, (0.0, 1.0), 10).unwrap();
        let se = bv.se(0..1);
        let m = levels.iter().sum::<f64>() / 10.0;
        let s = (levels.iter().map(|l| (l - m).powi(2)).sum::<f64>() / 9.0).sqrt();
        let want = s / 10f64.sqrt();
        // Equal counts per batch: the ratio estimator is exactly s(v_b)/√B up to the noise
        // within the batches (1e-3/√1000 per batch mean).
        assert!((se - want).abs() < 1e-3 * want + 1e-4, "{se} vs {want}");
        assert!(se > 20.0 * vp.se[0], "batch {se} vs crossing {}", vp.se[0]);
    }

    #[test]
    fn an_upward_crossing_enters_the_batch_sums_with_its_sign() {
        // Two batches: (−1, −1) and (−1, down −2 then up +2 cancelling): S = −3, N = 3.
        let bins = RadialBins::equal_width(0.1, 1).unwrap();
        let xs = [
            Crossing::on_x_axis(0.1, 0.05, -1.0, DOWN),
            Crossing::on_x_axis(0.2, 0.05, -1.0, DOWN),
            Crossing::on_x_axis(0.6, 0.05, -1.0, DOWN),
            Crossing::on_x_axis(0.7, 0.05, -2.0, DOWN),
            Crossing::on_x_axis(0.8, 0.05, 2.0, UP),
        ];
        let bv = BatchedVelocity::new(&xs, &bins, (0.0, 1.0), 2).unwrap();
        // v = −1; batch 1: S = −2, N = 2 → 0; batch 2: S = −1, N = 1 → 0: no spread.
        assert_eq!(bv.se(0..1), 0.0);
        // All crossings in one batch of four: no SE.
        let bv = BatchedVelocity::new(&xs[..2], &bins, (0.0, 1.0), 4).unwrap();
        assert!(bv.se(0..1).is_nan());
    }

    #[test]
    fn snapshot_batches_of_a_step_change() {
        // 8 snapshots, φ = 0.5 for the first four and 0.6 for the rest, in 2 batches: the batch
        // means are 0.5 and 0.6, SE = s/√2 = (0.1/√2)/√2 = 0.05. A NaN bin is skipped.
        let a = [0.5, f64::NAN];
        let b = [0.6, f64::NAN];
        let snaps: Vec<&[f64]> = [&a; 4].into_iter().chain([&b; 4]).map(|x| &x[..]).collect();
        let se = snapshot_batch_se(&snaps, 2).unwrap();
        assert!((se[0] - 0.05).abs() < 1e-15);
        assert!(se[1].is_nan());
    }

    #[test]
    fn bad_input_names_the_field() {
        let bins = RadialBins::equal_width(0.1, 1).unwrap();
        let e = BatchedVelocity::new(&[], &bins, (0.0, 1.0), 1).unwrap_err();
        assert!(e.to_string().contains("batches"), "{e}");
        let e = BatchedVelocity::new(&[], &bins, (1.0, 1.0), 4).unwrap_err();
        assert!(e.to_string().contains("t1"), "{e}");
        let a = [0.5];
        let e = snapshot_batch_se(&[&a[..]], 2).unwrap_err();
        assert!(e.to_string().contains("batches"), "{e}");
        let b = [0.5, 0.6];
        let e = snapshot_batch_se(&[&a[..], &b[..]], 2).unwrap_err();
        assert!(e.to_string().contains("snapshots"), "{e}");
    }
}
