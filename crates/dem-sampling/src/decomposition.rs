//! Why ρ ∫ ⟨φ⟩⟨v⟩ dA is not the counted W: the paper's estimate of the flow rate from its
//! profiles, taken apart into the three effects that separate it from the counted flow rate.
//!
//! The paper (Maza et al. 2013) writes W = ρ ∫ φ(r) v(r) 2πr dr with φ averaged over a prism
//! whose base is at the outlet and v the mean vertical speed of the crossings of the outlet plane,
//! assuming φ and v independent. Three things make that product differ from the flow rate counted
//! at the plane, and each is measured here from the same data (crossings, and φ snapshots of two
//! prisms taken every `Δ` seconds):
//!
//! * **Position.** φ is averaged over a prism (z ∈ [0, h] in the paper), while v is measured on
//!   the plane. The prism centred on the plane (z ∈ [−h/2, h/2]) samples φ where v is measured.
//! * **Weighting.** The crossings' mean speed is flux-weighted: each grain that passes counts
//!   once, however fast. The grains in a thin slab dz at the plane have, at a given instant, the
//!   volume-weighted mean speed; a grain crossing at speed u spends dz/u in the slab, so in an
//!   interval the volume-weighted speed is the harmonic mean of the crossing speeds,
//!   u^V = Σ d_i / Σ 1/|v_z,i| (d_i = +1 down, −1 up), and the number flux is exactly n u^V.
//! * **Correlation.** φ and the speed fluctuate together in time (denser when slower). The
//!   time average of the product differs from the product of the averages by their covariance.
//!
//! With speeds counted positive downwards, per radial bin b (area A_b) over the window of length
//! T: N_b the net count, H_b = Σ 1/|v_z| over its crossings (either direction),
//! u^F_b = −Σ v_z / N_b the flux-weighted speed (the paper's v(r), sign flipped) and
//! u^V_b = N_b / H_b the volume-weighted one. A grain spends dz/|v_z| in a slab dz at the plane,
//! so H_b / (T A_b) is the number density of centres at the plane and
//! φ_plane,b = V_p H_b / (T A_b) (V_p = m/ρ, one grain's volume) the volume fraction there; then
//! ρ A_b φ_plane,b u^V_b = m N_b / T is the counted flow rate of the bin, exactly. For the
//! correlation, the window is cut into intervals, one per φ snapshot (the crossings nearest in
//! time to it), and in each interval k that some grain crossed, u^V_kb = N_kb / H_kb; cov_b is
//! the covariance of φᶜ_kb and u^V_kb over those intervals. Bars are means over the snapshots.
//!
//! | term | definition |
//! |---|---|
//! | W_paper, the paper's estimate | ρ Σ_b A_b φ̄ᵖ_b u^F_b |
//! | position | ρ Σ_b A_b (φ̄ᵖ_b − φ̄ᶜ_b) u^F_b |
//! | weighting | ρ Σ_b A_b φ̄ᶜ_b (u^F_b − u^V_b) − correlation |
//! | correlation | −ρ Σ_b A_b cov_b(φᶜ, u^V) |
//! | residual | ρ Σ_b A_b (φ̄ᶜ_b − φ_plane,b) u^V_b |
//!
//! (ᵖ: the paper's prism, ᶜ: the centred one.) The terms add up exactly:
//! W_paper − W_counted = position + weighting + correlation + residual, with
//! W_counted = m Σ_i d_i / T over the crossings inside R. The flux-weighted against
//! volume-weighted mean over the whole window holds both the spread of speeds at one instant and
//! their correlation with the density in time (n u^V averaged over time is ⟨n⟩⟨u^V⟩ + cov); the
//! covariance from the intervals takes the second part out. The residual is what is left once φ
//! is taken at the plane: a prism 2 r_p tall against the centres' density in the plane itself.
//!
//! Standard errors are batch means (Flyvbjerg & Petersen 1989): the intervals are split into B
//! consecutive batches of equal length, every term is computed on each batch, and
//! SE = s(term_batch) / √B. The batches should be longer than the flow's correlation time;
//! [`flux_decomposition`] takes B from the caller (the driver passes the window over W's
//! blocking length).

use crate::crossing::Crossing;
use crate::error::{check_len, check_positive, check_window, Result, SamplingError};
use crate::radial::RadialBins;

/// One φ snapshot of both prisms: its time (s) and φ per radial bin (dimensionless) of the
/// paper's prism and of the centred one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrismPair<'a> {
    /// Snapshot time (s).
    pub time: f64,
    /// φ per bin in the paper's prism (z ∈ [0, h]); NaN where a bin has no column.
    pub phi_paper: &'a [f64],
    /// φ per bin in the prism centred on the plane (z ∈ [−h/2, h/2]).
    pub phi_centred: &'a [f64],
}

/// A term with its batch-means standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Term {
    /// Value over the whole window (kg/s).
    pub value: f64,
    /// Batch-means standard error (kg/s; NaN with fewer than 2 batches).
    pub se: f64,
}

/// The decomposition of the paper's flow-rate estimate (module doc), in kg/s.
#[derive(Debug, Clone, PartialEq)]
pub struct FluxDecomposition {
    /// The flow rate counted at the plane, inside R.
    pub w_counted: Term,
    /// ρ Σ A φ̄ᵖ u^F: the paper's estimate (its prism, flux-weighted speeds).
    pub w_paper: Term,
    /// ρ Σ A φ̄ᶜ u^F: the same with the centred prism.
    pub w_centred: Term,
    /// Position term: W_paper − W_centred.
    pub position: Term,
    /// Weighting term: flux-weighted against volume-weighted speeds.
    pub weighting: Term,
    /// Correlation term: −ρ Σ A cov(φᶜ, u^V).
    pub correlation: Term,
    /// Residual term: ρ Σ A (φ̄ᶜ − φ_plane) u^V.
    pub residual: Term,
    /// Per-bin covariance cov(φᶜ, u^V) over the intervals that some grain crossed (m/s; speeds
    /// positive downwards; NaN for a bin that none crossed).
    pub covariance: Vec<f64>,
    /// Per-bin volume fraction at the plane from the crossings, V_p Σ 1/|v_z| / (T A) (1).
    pub phi_plane: Vec<f64>,
    /// Intervals (φ snapshots) used.
    pub intervals: usize,
    /// Batches of the standard errors.
    pub batches: usize,
}

/// Per-bin sums of one interval.
#[derive(Debug, Clone, Copy, Default)]
struct Cell {
    /// Net count Σ d.
    net: f64,
    /// Σ v_z (m/s).
    vz: f64,
    /// Σ 1/|v_z| (s/m).
    inv: f64,
}

/// The decomposition (module doc) of the crossings `crossings` with time in the window
/// (t0, t1) = [t0, t1), binned by
/// their `r` in `bins`, and the φ snapshots `snapshots` (in time order, times within [t0, t1),
/// at least 2 per batch), each crossing going to the interval of its nearest snapshot in time.
/// `mass` is one grain's mass (kg), `density` the solid density (kg/m³); `batches` ≥ 1 the
/// number of batches of the standard errors (1: no SE). Bins where a prism has no column (NaN)
/// count as φ = 0.
pub fn flux_decomposition(
    crossings: &[Crossing],
    snapshots: &[PrismPair<'_>],
    bins: &RadialBins,
    (t0, t1): (f64, f64),
    mass: f64,
    density: f64,
    batches: usize,
) -> Result<FluxDecomposition> {
    check_window(t0, t1)?;
    check_positive("mass", mass, "kg")?;
    check_positive("density", density, "kg/m³")?;
    let nb = bins.nbins();
    let k = snapshots.len();
    if batches == 0 || k < 2 * batches {
        return Err(SamplingError::CountOutOfRange {
            field: "batches",
            value: batches,
            allowed: format!("1 ..= snapshots.len() / 2 = {}", k / 2),
        });
    }
    for (i, s) in snapshots.iter().enumerate() {
        check_len("phi_paper", s.phi_paper.len(), nb, "the bins")?;
        check_len("phi_centred", s.phi_centred.len(), nb, "the bins")?;
        let ordered = i == 0 || s.time > snapshots[i - 1].time;
        if !(s.time.is_finite() && s.time >= t0 && s.time < t1 && ordered) {
            return Err(SamplingError::ElementOutOfRange {
                field: "snapshots.time",
                index: i,
                component: None,
                value: s.time,
                allowed: format!("finite, in [t0, t1) = [{t0}, {t1}) s and increasing"),
            });
        }
    }
    // Sums per interval and bin; an interval spans the times nearest to its snapshot.
    let mut cells = vec![Cell::default(); k * nb];
    for c in crossings {
        if !(c.time >= t0 && c.time < t1) {
            continue;
        }
        let Some(b) = bins.bin_of(c.r) else { continue };
        let j = snapshots.partition_point(|s| s.time <= c.time);
        let i = if j == 0 {
            0
        } else if j == k || c.time - snapshots[j - 1].time <= snapshots[j].time - c.time {
            j - 1
        } else {
            j
        };
        let cell = &mut cells[i * nb + b];
        cell.net += c.direction as f64;
        cell.vz += c.vz;
        if c.vz != 0.0 {
            cell.inv += 1.0 / c.vz.abs();
        }
    }
    // Batch limits: the intervals [lo, hi) of each batch, and the time they span (from midway
    // between snapshots; the first and last batch run to t0 and t1).
    let limit = |i: usize| -> f64 {
        if i == 0 {
            t0
        } else if i == k {
            t1
        } else {
            0.5 * (snapshots[i - 1].time + snapshots[i].time)
        }
    };
    let area: Vec<f64> = bins
        .edges()
        .windows(2)
        .map(|e| std::f64::consts::PI * (e[1] * e[1] - e[0] * e[0]))
        .collect();
    let volume = mass / density;
    let terms = |lo: usize, hi: usize| -> [f64; 7] {
        let n = (hi - lo) as f64;
        let duration = limit(hi) - limit(lo);
        let fin = |x: f64| if x.is_finite() { x } else { 0.0 };
        let (mut counted, mut paper, mut centred, mut volume_weighted, mut covariance) =
            (0.0, 0.0, 0.0, 0.0, 0.0);
        let mut plane = 0.0;
        for b in 0..nb {
            let (mut net, mut vz, mut inv) = (0.0, 0.0, 0.0);
            let (mut phi_p, mut phi_c) = (0.0, 0.0);
            // Covariance over the intervals that some grain crossed.
            let (mut m, mut sp, mut su, mut spu) = (0.0, 0.0, 0.0, 0.0);
            for i in lo..hi {
                let cell = cells[i * nb + b];
                net += cell.net;
                vz += cell.vz;
                inv += cell.inv;
                let pc = fin(snapshots[i].phi_centred[b]);
                phi_p += fin(snapshots[i].phi_paper[b]);
                phi_c += pc;
                if cell.inv > 0.0 {
                    let u = cell.net / cell.inv;
                    m += 1.0;
                    sp += pc;
                    su += u;
                    spu += pc * u;
                }
            }
            let (phi_p, phi_c) = (phi_p / n, phi_c / n);
            let u_f = if net > 0.0 { -vz / net } else { 0.0 };
            let u_v = if inv > 0.0 { net / inv } else { 0.0 };
            let cov = if m > 0.0 {
                spu / m - (sp / m) * (su / m)
            } else {
                0.0
            };
            let phi_plane = volume * inv / (duration * area[b]);
            counted += net;
            paper += area[b] * phi_p * u_f;
            centred += area[b] * phi_c * u_f;
            volume_weighted += area[b] * phi_c * u_v;
            covariance += area[b] * cov;
            plane += area[b] * phi_plane * u_v;
        }
        let counted = mass * counted / duration;
        let correlation = -density * covariance;
        let (paper, centred, volume_weighted) = (
            density * paper,
            density * centred,
            density * volume_weighted,
        );
        [
            counted,
            paper,
            centred,
            paper - centred,
            centred - volume_weighted - correlation,
            correlation,
            volume_weighted - density * plane,
        ]
    };
    let whole = terms(0, k);
    let per_batch: Vec<[f64; 7]> = (0..batches)
        .map(|j| terms(j * k / batches, (j + 1) * k / batches))
        .collect();
    let term = |t: usize| -> Term {
        let estimates: Vec<f64> = per_batch.iter().map(|b| b[t]).collect();
        let se = crate::stats::batch_means_se(&estimates);
        Term {
            value: whole[t],
            se,
        }
    };
    let duration = t1 - t0;
    let mut covariance = vec![0.0; nb];
    let mut phi_plane = vec![0.0; nb];
    for b in 0..nb {
        let (mut m, mut sp, mut su, mut spu, mut inv) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (i, s) in snapshots.iter().enumerate() {
            let cell = cells[i * nb + b];
            inv += cell.inv;
            if cell.inv > 0.0 {
                let u = cell.net / cell.inv;
                let pc = if s.phi_centred[b].is_finite() {
                    s.phi_centred[b]
                } else {
                    0.0
                };
                m += 1.0;
                sp += pc;
                su += u;
                spu += pc * u;
            }
        }
        covariance[b] = if m > 0.0 {
            spu / m - (sp / m) * (su / m)
        } else {
            f64::NAN
        };
        phi_plane[b] = volume * inv / (duration * area[b]);
    }
    Ok(FluxDecomposition {
        w_counted: term(0),
        w_paper: term(1),
        w_centred: term(2),
        position: term(3),
        weighting: term(4),
        correlation: term(5),
        residual: term(6),
        covariance,
        phi_plane,
        intervals: k,
        batches,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crossing::DOWN;

    use crate::Crossing;

    /// One bin of radius 0.1 m; `k` snapshots at the centres of k equal intervals of [0, 1) s.
    fn times(k: usize) -> Vec<f64> {
        (0..k).map(|i| (i as f64 + 0.5) / k as f64).collect()
    }

    fn pairs<'a>(t: &[f64], p: &'a [Vec<f64>], c: &'a [Vec<f64>]) -> Vec<PrismPair<'a>> {
        t.iter()
            .zip(p.iter().zip(c))
            .map(|(&time, (pp, cc))| PrismPair {
                time,
                phi_paper: pp,
                phi_centred: cc,
            })
            .collect()
    }

    const RHO: f64 = 2000.0;
    const M: f64 = 0.01;

    fn area() -> f64 {
        std::f64::consts::PI * 0.1 * 0.1
    }

    #[test]
    fn a_uniform_steady_flow_has_no_terms_but_the_prism_offset() {
        // φ constant, every crossing at 1.5 m/s, 5 per interval: u^F = u^V = 1.5 in every
        // interval, no covariance, no weighting; the position term is ρ A (φp − φc) u exactly.
        let bins = RadialBins::equal_width(0.1, 1).unwrap();
        let k = 20;
        let t = times(k);
        let p = vec![vec![0.62]; k];
        let c = vec![vec![0.55]; k];
        let mut xs = Vec::new();
        for i in 0..k {
            for j in 0..5 {
                xs.push(Crossing::on_x_axis(
                    i as f64 / k as f64 + (j as f64 + 0.5) / (5.0 * k as f64),
                    0.05,
                    -1.5,
                    DOWN,
                ));
            }
        }
        let d = flux_decomposition(&xs, &pairs(&t, &p, &c), &bins, (0.0, 1.0), M, RHO, 4).unwrap();
        let a = area();
        let tol = 1e-12;
        assert!((d.w_counted.value - M * 100.0).abs() < tol);
        assert!((d.w_paper.value - RHO * a * 0.62 * 1.5).abs() < tol * 1e3);
        assert!((d.position.value - RHO * a * 0.07 * 1.5).abs() < tol * 1e3);
        assert!(d.weighting.value.abs() < tol * 1e3);
        assert!(d.correlation.value.abs() < tol * 1e3);
        // φ at the plane from the crossings: V_p Σ 1/|v_z| / (T A) = (M/ρ)(100/1.5)/A.
        let phi_plane = M / RHO * (100.0 / 1.5) / a;
        assert!((d.phi_plane[0] - phi_plane).abs() < 1e-12);
        let residual = RHO * a * (0.55 - phi_plane) * 1.5;
        assert!((d.residual.value - residual).abs() < tol * 1e3);
        // Every batch sees the same flow: the SEs vanish (to round-off).
        assert!(d.position.se < 1e-9 && d.w_counted.se < 1e-9);
        assert!(d.covariance[0].abs() < 1e-15);
    }

    #[test]
    fn two_speeds_give_the_arithmetic_minus_the_harmonic_mean() {
        // In each interval one grain at u1 and one at u2: u^F = (u1 + u2)/2, u^V = 2/(1/u1 + 1/u2),
        // so the weighting term is ρ A φc (arithmetic − harmonic) exactly.
        let bins = RadialBins::equal_width(0.1, 1).unwrap();
        let k = 16;
        let t = times(k);
        let p = vec![vec![0.6]; k];
        let c = vec![vec![0.6]; k];
        let (u1, u2) = (0.5, 2.0);
        let mut xs = Vec::new();
        for &ti in &t {
            xs.push(Crossing::on_x_axis(ti - 0.01, 0.02, -u1, DOWN));
            xs.push(Crossing::on_x_axis(ti + 0.01, 0.07, -u2, DOWN));
        }
        let d = flux_decomposition(&xs, &pairs(&t, &p, &c), &bins, (0.0, 1.0), M, RHO, 4).unwrap();
        let arith = 0.5 * (u1 + u2);
        let harm = 2.0 / (1.0 / u1 + 1.0 / u2);
        let want = RHO * area() * 0.6 * (arith - harm);
        assert!(
            (d.weighting.value - want).abs() < 1e-10 * want,
            "{} vs {want}",
            d.weighting.value
        );
        assert!(d.position.value.abs() < 1e-12);
        // Every interval has the same pair of speeds: no covariance.
        assert!(d.correlation.value.abs() < 1e-9);
    }

    #[test]
    fn phi_and_speed_in_antiphase_give_the_covariance() {
        // φc alternates φ0 ± δ and the speed u0 ∓ ε in step: cov = −δ ε exactly, so the
        // correlation term is +ρ A δ ε (the product of the means overestimates the flux).
        let bins = RadialBins::equal_width(0.1, 1).unwrap();
        let k = 20;
        let t = times(k);
        let (phi0, delta, u0, eps) = (0.58, 0.04, 1.2, 0.3);
        let sign = |i: usize| if i % 2 == 0 { 1.0 } else { -1.0 };
        let c: Vec<Vec<f64>> = (0..k).map(|i| vec![phi0 + sign(i) * delta]).collect();
        let p = c.clone();
        let xs: Vec<Crossing> = (0..k)
            .map(|i| Crossing::on_x_axis(t[i], 0.05, -(u0 - sign(i) * eps), DOWN))
            .collect();
        let d = flux_decomposition(&xs, &pairs(&t, &p, &c), &bins, (0.0, 1.0), M, RHO, 5).unwrap();
        let want = RHO * area() * delta * eps;
        assert!((d.correlation.value - want).abs() < 1e-10 * want);
        assert!((d.covariance[0] + delta * eps).abs() < 1e-14);
        // Over the window u^F = u0 and u^V = the harmonic mean of u0 ± ε = (u0² − ε²)/u0: the
        // weighting term is what of ρ A φ0 (u^F − u^V) the covariance does not explain.
        let total = RHO * area() * phi0 * (u0 - (u0 * u0 - eps * eps) / u0);
        assert!((d.weighting.value - (total - want)).abs() < 1e-10 * want);
    }

    #[test]
    fn the_terms_add_up_to_the_gap_between_estimate_and_count() {
        let mut rng = crate::test_rng::SplitMix64::new(7);
        let bins = RadialBins::equal_width(0.1, 5).unwrap();
        let k = 40;
        let t = times(k);
        let p: Vec<Vec<f64>> = (0..k)
            .map(|_| (0..5).map(|_| 0.5 + 0.1 * rng.next_f64()).collect())
            .collect();
        let c: Vec<Vec<f64>> = (0..k)
            .map(|_| (0..5).map(|_| 0.45 + 0.1 * rng.next_f64()).collect())
            .collect();
        let mut xs = Vec::new();
        for _ in 0..600 {
            let time = rng.next_f64();
            let r = 0.1 * rng.next_f64().sqrt();
            let up = rng.next_f64() < 0.05;
            let speed = 0.3 + 2.0 * rng.next_f64();
            xs.push(if up {
                Crossing::on_x_axis(time, r, speed, crate::crossing::UP)
            } else {
                Crossing::on_x_axis(time, r, -speed, DOWN)
            });
        }
        xs.sort_by(|a, b| a.time.total_cmp(&b.time));
        let d = flux_decomposition(&xs, &pairs(&t, &p, &c), &bins, (0.0, 1.0), M, RHO, 8).unwrap();
        let sum = d.position.value + d.weighting.value + d.correlation.value + d.residual.value;
        let gap = d.w_paper.value - d.w_counted.value;
        assert!((sum - gap).abs() < 1e-12 * d.w_paper.value.abs().max(1.0));
        assert!(d.position.se.is_finite() && d.position.se > 0.0);
        // The counted rate is the net count over the window.
        let net: f64 = xs.iter().map(|c| c.direction as f64).sum();
        assert!((d.w_counted.value - M * net).abs() < 1e-12);
    }

    #[test]
    fn bad_input_names_the_field() {
        let bins = RadialBins::equal_width(0.1, 1).unwrap();
        let t = times(4);
        let p = vec![vec![0.6]; 4];
        let c = vec![vec![0.6]; 4];
        let s = pairs(&t, &p, &c);
        let e = flux_decomposition(&[], &s, &bins, (0.0, 1.0), M, RHO, 3).unwrap_err();
        assert!(e.to_string().contains("batches"), "{e}");
        let e = flux_decomposition(&[], &s, &bins, (0.0, 0.5), M, RHO, 1).unwrap_err();
        assert!(e.to_string().contains("snapshots.time"), "{e}");
        let e = flux_decomposition(&[], &s, &bins, (1.0, 0.0), M, RHO, 1).unwrap_err();
        assert!(e.to_string().contains("t1"), "{e}");
        let bad = vec![vec![0.6, 0.5]; 4];
        let s = pairs(&t, &bad, &c);
        let e = flux_decomposition(&[], &s, &bins, (0.0, 1.0), M, RHO, 1).unwrap_err();
        assert!(e.to_string().contains("phi_paper"), "{e}");
    }
}
