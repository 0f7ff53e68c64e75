//! Mass flow rate through the outlet (docs/physics.md, sampling and statistics; Maza et al. 2013, Eq. 3 and
//! "W = ⟨φ(r)⟩⟨v(r)⟩A").
//!
//! - From crossing times over a window [t0, t1): W = Σ d_i m_i / (t1 − t0) over the crossings with
//!   t0 ≤ t_i < t1 (= m · (down − up) / (t1 − t0) for equal masses), [`flow_rate`]. The
//!   direction d_i is +1 for a downward crossing and −1 for an upward one
//!   ([`Masses::Directed`]; the other variants are all +1), so W is the *net* mass rate: a sphere
//!   that falls through, bounces back above the plane and falls through again counts once. Every
//!   count below (per window, block and interval) is net in the same way.
//! - Its standard error by block averaging: split the window into n_b equal blocks, W_b = mass in
//!   block b / block length, SE = s(W_b)/√n_b, [`block_average`]; and a Flyvbjerg–Petersen
//!   blocking analysis (J. Chem. Phys. 91, 461 (1989)) that doubles the block length until the SE
//!   estimate stops growing, [`blocking_analysis`].
//! - A flow series, W per interval of length Δt, [`flow_series`], and a steady-state check on it
//!   that detects the transient instead of assuming it, [`steady_state`].
//! - From profiles: W = ρ ∫₀^R φ(r) (−v(r)) 2πr dr, done exactly per annulus for piecewise-constant
//!   bins, W = −ρ Σ_k φ_k v_k π (r_{k+1}² − r_k²), with the propagated standard error,
//!   [`w_from_profiles`].
//!
//! Sign convention: v is the vertical velocity, negative downwards (as recorded in a
//! [`crate::Crossing`]); W is the downward mass rate, positive for discharge, so the profile
//! integral uses −v (a bin with a net upward mean velocity counts negative, as mass conservation
//! requires).
//!
//! Units: SI throughout (s, kg, kg/s, m, m/s, kg/m³).

use crate::error::{check_finite, check_greater, check_len, check_positive, Result, SamplingError};
pub use crate::stats::BlockingLevel;
use crate::stats::{blocking_levels, blocking_plateau, mean_sd, mser_truncation};

/// The mass carried by each crossing, and its direction.
#[derive(Debug, Clone, Copy)]
pub enum Masses<'a> {
    /// Every crossing carries the same mass (kg, finite and > 0) downwards.
    Uniform(f64),
    /// One mass per crossing (kg, each finite and > 0), indexed like the times, downwards.
    PerCrossing(&'a [f64]),
    /// Every crossing carries the same mass (kg, finite and > 0) in its direction, one per
    /// crossing indexed like the times: +1 downward, −1 upward ([`crate::Crossing::direction`]).
    /// The crossing's weight in the rate is `mass · direction`, so W is down minus up.
    Directed {
        /// Mass of one sphere (kg).
        mass: f64,
        /// +1 (down) or −1 (up) per crossing.
        direction: &'a [i8],
    },
}

fn validate(times: &[f64], masses: Masses<'_>, t0: f64, t1: f64) -> Result<()> {
    check_finite("t0", t0, "s")?;
    check_greater("t1", t1, "t0", t0, "s")?;
    crate::error::check_all_finite("times", times, "s")?;
    match masses {
        Masses::Uniform(m) => {
            check_positive("mass", m, "kg")?;
        }
        Masses::PerCrossing(ms) => {
            check_len("masses", ms.len(), times.len(), "times")?;
            if let Some(i) = ms.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
                return Err(SamplingError::ElementOutOfRange {
                    field: "masses",
                    index: i,
                    component: None,
                    value: ms[i],
                    allowed: "finite and > 0, in kg".into(),
                });
            }
        }
        Masses::Directed { mass, direction } => {
            check_positive("mass", mass, "kg")?;
            check_len("direction", direction.len(), times.len(), "times")?;
            if let Some(i) = direction.iter().position(|&d| d != 1 && d != -1) {
                return Err(SamplingError::ElementOutOfRange {
                    field: "direction",
                    index: i,
                    component: None,
                    value: direction[i] as f64,
                    allowed: "+1 (down) or -1 (up)".into(),
                });
            }
        }
    }
    Ok(())
}

/// The signed mass (kg) and the direction (+1 down, −1 up) of crossing `i`.
#[inline]
fn mass_of(masses: Masses<'_>, i: usize) -> (f64, i64) {
    match masses {
        Masses::Uniform(m) => (m, 1),
        Masses::PerCrossing(ms) => (ms[i], 1),
        Masses::Directed { mass, direction } => {
            let d = direction[i] as i64;
            (mass * d as f64, d)
        }
    }
}

/// Adds the signed mass and the direction (net count) of each crossing in [t0, t1) to the one of
/// `n` equal sub-intervals holding it. Inputs already validated.
fn histogram(
    times: &[f64],
    masses: Masses<'_>,
    t0: f64,
    t1: f64,
    mass: &mut [f64],
    count: &mut [i64],
) {
    let n = mass.len();
    let scale = n as f64 / (t1 - t0);
    for (i, &t) in times.iter().enumerate() {
        if t >= t0 && t < t1 {
            let k = (((t - t0) * scale) as usize).min(n - 1);
            let (m, d) = mass_of(masses, i);
            mass[k] += m;
            count[k] += d;
        }
    }
}

/// The flow rate over one window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowRate {
    /// Net mass flow rate (kg/s).
    pub w: f64,
    /// Net crossings in [t0, t1): down minus up.
    pub count: i64,
    /// Their net mass (kg).
    pub mass: f64,
    /// Window start (s).
    pub t0: f64,
    /// Window end (s, excluded).
    pub t1: f64,
}

/// W = Σ d_i m_i / (t1 − t0) over the crossing `times` (s) in [t0, t1). Errors on non-finite
/// times, t1 ≤ t0, masses that are not finite and > 0, or directions other than ±1.
pub fn flow_rate(times: &[f64], masses: Masses<'_>, t0: f64, t1: f64) -> Result<FlowRate> {
    validate(times, masses, t0, t1)?;
    let mut mass = [0.0];
    let mut count = [0i64];
    histogram(times, masses, t0, t1, &mut mass, &mut count);
    Ok(FlowRate {
        w: mass[0] / (t1 - t0),
        count: count[0],
        mass: mass[0],
        t0,
        t1,
    })
}

/// A block-averaged flow rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockEstimate {
    /// Mean of the block flow rates = total mass / (t1 − t0) (kg/s).
    pub w: f64,
    /// Standard error s(W_b)/√n_b (kg/s).
    pub se: f64,
    /// Number of blocks.
    pub n_blocks: usize,
    /// Block length (s).
    pub block_len: f64,
}

/// W over [t0, t1) with the standard error from `n_blocks` ≥ 2 equal blocks: W_b = mass in block
/// / block length, SE = s(W_b)/√n_b. Blocks must be longer than the correlation time of the flow
/// for the SE to be right; [`blocking_analysis`] finds such a length.
pub fn block_average(
    times: &[f64],
    masses: Masses<'_>,
    t0: f64,
    t1: f64,
    n_blocks: usize,
) -> Result<BlockEstimate> {
    validate(times, masses, t0, t1)?;
    if n_blocks < 2 {
        return Err(SamplingError::CountOutOfRange {
            field: "n_blocks",
            value: n_blocks,
            allowed: ">= 2".into(),
        });
    }
    let mut mass = vec![0.0; n_blocks];
    let mut count = vec![0i64; n_blocks];
    histogram(times, masses, t0, t1, &mut mass, &mut count);
    let tau = (t1 - t0) / n_blocks as f64;
    let w: Vec<f64> = mass.iter().map(|m| m / tau).collect();
    let (_, sd) = mean_sd(&w);
    Ok(BlockEstimate {
        w: mass.iter().sum::<f64>() / (t1 - t0),
        se: sd / (n_blocks as f64).sqrt(),
        n_blocks,
        block_len: tau,
    })
}

/// Result of a blocking analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockingAnalysis {
    /// W = total mass / (t1 − t0) (kg/s).
    pub w: f64,
    /// The chosen standard error (kg/s).
    pub se: f64,
    /// The chosen block length (s).
    pub block_len: f64,
    /// Blocks at the chosen level.
    pub n_blocks: usize,
    /// Whether a later level confirmed the plateau; if false the chosen level is the last one and
    /// its SE is best read as a lower bound (the window is too short for the correlations).
    pub plateau: bool,
    /// All levels, finest first.
    pub levels: Vec<BlockingLevel>,
}

/// Flyvbjerg–Petersen blocking analysis of W over [t0, t1).
///
/// Level 0 has `base_blocks` blocks; each next level merges neighbouring pairs (block length
/// doubles) down to `min_blocks` blocks. Both counts must be powers of two with
/// 4 ≤ min_blocks ≤ base_blocks. With se_l and δ_l = se_l/√(2(n_l − 1)) at level l, the chosen
/// level is the first l such that every later level l' satisfies
/// se_{l'} ≤ se_l + 2 √(δ_l² + δ_{l'}²), i.e. no longer block length gives a significantly (2σ)
/// larger SE: the SE has stopped growing.
pub fn blocking_analysis(
    times: &[f64],
    masses: Masses<'_>,
    t0: f64,
    t1: f64,
    base_blocks: usize,
    min_blocks: usize,
) -> Result<BlockingAnalysis> {
    validate(times, masses, t0, t1)?;
    if !(min_blocks >= 4 && min_blocks.is_power_of_two()) {
        return Err(SamplingError::CountOutOfRange {
            field: "min_blocks",
            value: min_blocks,
            allowed: "a power of two >= 4".into(),
        });
    }
    if !(base_blocks >= min_blocks && base_blocks.is_power_of_two() && base_blocks <= 1 << 30) {
        return Err(SamplingError::CountOutOfRange {
            field: "base_blocks",
            value: base_blocks,
            allowed: format!("a power of two, min_blocks = {min_blocks} ..= 2^30"),
        });
    }
    let mut mass = vec![0.0; base_blocks];
    let mut count = vec![0i64; base_blocks];
    histogram(times, masses, t0, t1, &mut mass, &mut count);
    let span = t1 - t0;
    let w = mass.iter().sum::<f64>() / span;
    let levels = blocking_levels(&mut mass, span, min_blocks);
    let (chosen, plateau) = blocking_plateau(&levels);
    let c = levels[chosen];
    Ok(BlockingAnalysis {
        w,
        se: c.se,
        block_len: c.block_len,
        n_blocks: c.n_blocks,
        plateau,
        levels,
    })
}

/// One interval of a flow series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowInterval {
    /// Interval start (s).
    pub t_start: f64,
    /// Interval end (s, excluded).
    pub t_end: f64,
    /// Net crossings in [t_start, t_end): down minus up.
    pub count: i64,
    /// Net mass flow rate over the interval (kg/s).
    pub w: f64,
}

/// W per interval: the window [t0, t1) is cut into n = ⌊(t1 − t0)/interval⌋ ≥ 1 intervals of
/// length `interval` (s) starting at t0 (a remainder shorter than one interval at the end is
/// dropped; a relative tolerance of 1e-9 lets (t1 − t0) = n·interval give n intervals).
pub fn flow_series(
    times: &[f64],
    masses: Masses<'_>,
    t0: f64,
    t1: f64,
    interval: f64,
) -> Result<Vec<FlowInterval>> {
    validate(times, masses, t0, t1)?;
    check_positive("interval", interval, "s")?;
    let n = ((t1 - t0) / interval * (1.0 + 1e-9)).floor();
    if !(1.0..=1e8).contains(&n) {
        return Err(crate::error::out_of_range(
            "interval",
            interval,
            format!("(t1 − t0)/1e8 ..= t1 − t0 = {}, in s", t1 - t0),
        ));
    }
    let n = n as usize;
    let end = t0 + n as f64 * interval;
    let mut mass = vec![0.0; n];
    let mut count = vec![0i64; n];
    histogram(times, masses, t0, end, &mut mass, &mut count);
    Ok((0..n)
        .map(|k| FlowInterval {
            t_start: t0 + k as f64 * interval,
            t_end: t0 + (k + 1) as f64 * interval,
            count: count[k],
            w: mass[k] / interval,
        })
        .collect())
}

/// Parameters of [`steady_state`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyCriteria {
    /// Number of standard errors allowed in both tests (default 2).
    pub z: f64,
    /// Fewest intervals a steady window may have (default 10, at least 4).
    pub min_intervals: usize,
}

impl Default for SteadyCriteria {
    fn default() -> Self {
        Self {
            z: 2.0,
            min_intervals: 10,
        }
    }
}

/// Verdict of the steady-state check and the statistics of the window it was based on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyState {
    /// Whether the window [start_time, end) passed all three criteria (see [`steady_state`]).
    pub steady: bool,
    /// Detected truncation point d*: index of the first interval of the window.
    pub start_index: usize,
    /// Start time of the window, `series[start_index].t_start` (s).
    pub start_time: f64,
    /// The MSER statistic at d*, Σ_{i ≥ d*} (W_i − W̄)² / (n − d*)² (kg²/s²).
    pub mser: f64,
    /// Intervals in the window, n − d*.
    pub n_intervals: usize,
    /// Mean W over the window (kg/s).
    pub mean_w: f64,
    /// Its standard error s/√(n − d*) (kg/s).
    pub se_w: f64,
    /// Least-squares slope of W against interval mid-time over the window (kg/s²).
    pub slope: f64,
    /// Standard error of the slope (kg/s²).
    pub slope_se: f64,
    /// Mean W over the first ⌊m/2⌋ intervals of the window (kg/s).
    pub first_half_mean: f64,
    /// Its standard error (kg/s).
    pub first_half_se: f64,
    /// Mean W over the remaining intervals (kg/s).
    pub second_half_mean: f64,
    /// Its standard error (kg/s).
    pub second_half_se: f64,
}

/// Statistics of one candidate window (all sums about the window's first value, so an exactly
/// constant series gives exactly zero spread and slope).
fn window_stats(series: &[FlowInterval], start_index: usize, mser: f64) -> SteadyState {
    let w = &series[start_index..];
    let m = w.len();
    let shift = w[0].w;
    let t_ref = 0.5 * (w[0].t_start + w[0].t_end);
    let mf = m as f64;
    let t = |s: &FlowInterval| 0.5 * (s.t_start + s.t_end) - t_ref;
    let ybar = w.iter().map(|s| s.w - shift).sum::<f64>() / mf;
    let tbar = w.iter().map(t).sum::<f64>() / mf;
    let (mut stt, mut sty, mut syy) = (0.0, 0.0, 0.0);
    for s in w {
        let (dt, dy) = (t(s) - tbar, s.w - shift - ybar);
        stt += dt * dt;
        sty += dt * dy;
        syy += dy * dy;
    }
    let slope = sty / stt;
    let res: f64 = w
        .iter()
        .map(|s| (s.w - shift - ybar - slope * (t(s) - tbar)).powi(2))
        .sum();
    let y: Vec<f64> = w.iter().map(|s| s.w - shift).collect();
    let half = m / 2;
    let (m1, s1) = mean_sd(&y[..half]);
    let (m2, s2) = mean_sd(&y[half..]);
    SteadyState {
        steady: false,
        start_index,
        start_time: w[0].t_start,
        mser,
        n_intervals: m,
        mean_w: ybar + shift,
        se_w: (syy / (mf - 1.0) / mf).sqrt(),
        slope,
        slope_se: (res / (mf - 2.0) / stt).sqrt(),
        first_half_mean: m1 + shift,
        first_half_se: s1 / (half as f64).sqrt(),
        second_half_mean: m2 + shift,
        second_half_se: s2 / ((m - half) as f64).sqrt(),
    }
}

/// A flow series with at least `min` intervals (`reference` says why) and finite W and times.
fn check_series(series: &[FlowInterval], min: usize, reference: &'static str) -> Result<()> {
    if series.len() < min {
        return Err(SamplingError::LengthMismatch {
            field: "series",
            len: series.len(),
            expected: min,
            reference,
        });
    }
    for (i, s) in series.iter().enumerate() {
        crate::error::check_fields_finite(
            i,
            [
                ("series.w", s.w),
                ("series.t_start", s.t_start),
                ("series.t_end", s.t_end),
            ],
        )?;
    }
    Ok(())
}

/// Detects the end of the start-up transient in a flow `series` (from [`flow_series`]) and
/// checks that what follows is steady.
///
/// 1. Truncation point by the Marginal Standard Error Rule (MSER; White 1997, Simulation 69,
///    323): d* = the smallest d ∈ [0, n − min_intervals] minimising
///    MSER(d) = Σ_{i ≥ d} (W_i − W̄_d)² / (n − d)², W̄_d the mean of W_d … W_{n−1}. Leaving out
///    an early interval lowers MSER when its deviation from the later mean exceeds about √2
///    times the noise, so d* lands where the transient has sunk into the noise.
/// 2. The window W_{d*} … W_{n−1} (m = n − d* intervals) is steady when all hold:
///    - d* ≤ n/2 (a truncation point in the second half means the run is still transient);
///    - the least-squares slope b of W against interval mid-time is consistent with zero,
///      |b| ≤ z · SE(b), SE(b) = s_res/√Σ(t − t̄)² from the fit residuals;
///    - the means of its first ⌊m/2⌋ and remaining intervals agree,
///      |W̄₁ − W̄₂| ≤ z · √(SE₁² + SE₂²), SE = s/√count.
///
/// (The slope is tested against its own standard error rather than |b · span| against the SE of
/// the mean: b · span has standard error √12 SE(W̄) for a stationary series, so the latter test
/// would reject most stationary noisy series.) Intervals are treated as independent, so they
/// should be longer than the flow's correlation time (see [`blocking_analysis`]). An exactly
/// constant series has MSER = 0 everywhere, d* = 0, and is steady. Errors if the series is
/// shorter than `min_intervals`, `min_intervals` < 4, z is not finite and > 0, or a W or time is
/// not finite.
pub fn steady_state(series: &[FlowInterval], criteria: &SteadyCriteria) -> Result<SteadyState> {
    check_positive("criteria.z", criteria.z, "standard errors")?;
    if criteria.min_intervals < 4 {
        return Err(SamplingError::CountOutOfRange {
            field: "criteria.min_intervals",
            value: criteria.min_intervals,
            allowed: ">= 4".into(),
        });
    }
    check_series(
        series,
        criteria.min_intervals,
        "criteria.min_intervals (at least that many intervals)",
    )?;
    let n = series.len();
    let best = mser_truncation(series.iter().map(|s| s.w), criteria.min_intervals);
    let (mser, d) = best;
    let mut st = window_stats(series, d, mser);
    let z = criteria.z;
    let slope_ok = st.slope.abs() <= z * st.slope_se;
    let halves_ok = (st.first_half_mean - st.second_half_mean).abs()
        <= z * st.first_half_se.hypot(st.second_half_se);
    st.steady = 2 * d <= n && slope_ok && halves_ok;
    Ok(st)
}

/// The steadiness tests of [`steady_state`] on a whole window, with no truncation: is the
/// sampling window itself steady?
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowSteadiness {
    /// The window's statistics (`start_index` 0, `mser` NaN, `steady` = both tests pass).
    pub stats: SteadyState,
    /// |b| / SE(b), the slope's distance from zero in its standard errors.
    pub slope_z: f64,
    /// |W̄₁ − W̄₂| / √(SE₁² + SE₂²), the halves' difference in its standard errors.
    pub halves_z: f64,
    /// |b| ≤ z SE(b).
    pub slope_ok: bool,
    /// |W̄₁ − W̄₂| ≤ z √(SE₁² + SE₂²).
    pub halves_ok: bool,
}

/// The slope and halves tests of [`steady_state`] at `z` standard errors on every interval of
/// `series` (no truncation point): on a stationary series of m independent intervals each raises
/// a false alarm with probability 2(1 − Φ(z)) in the normal limit (4.55 % at z = 2); with the SEs
/// estimated from the series, the slope's statistic is Student's t with m − 2 degrees of freedom
/// (6.1 % at z = 2, m = 20; unit test below). An exactly constant series
/// passes (both statistics 0). Errors with fewer than 4 intervals, a z that is not finite and
/// > 0, or a W or time that is not finite.
pub fn window_steadiness(series: &[FlowInterval], z: f64) -> Result<WindowSteadiness> {
    check_positive("z", z, "standard errors")?;
    check_series(
        series,
        4,
        "the fewest intervals the slope and halves tests take",
    )?;
    let mut st = window_stats(series, 0, f64::NAN);
    let ratio = |num: f64, den: f64| {
        if num == 0.0 {
            0.0
        } else {
            num / den
        }
    };
    let slope_z = ratio(st.slope.abs(), st.slope_se);
    let halves_z = ratio(
        (st.first_half_mean - st.second_half_mean).abs(),
        st.first_half_se.hypot(st.second_half_se),
    );
    let slope_ok = slope_z <= z;
    let halves_ok = halves_z <= z;
    st.steady = slope_ok && halves_ok;
    Ok(WindowSteadiness {
        stats: st,
        slope_z,
        halves_z,
        slope_ok,
        halves_ok,
    })
}

/// Flow rate from profiles, with its standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileFlowRate {
    /// W = −ρ Σ φ_k v_k π (r_{k+1}² − r_k²) (kg/s).
    pub w: f64,
    /// Propagated standard error (kg/s).
    pub se: f64,
}

/// W = ρ ∫ φ(r) (−v(r)) 2πr dr for piecewise-constant profiles on the bins with `bin_edges`
/// (m, n + 1 strictly increasing values from ≥ 0): W = −ρ Σ_k φ_k v_k A_k, A_k = π (r_{k+1}² − r_k²)
/// exactly. `phi` (dimensionless) and `v` (m/s, negative downwards) have n finite values,
/// `phi_se` and `v_se` their standard errors (finite, ≥ 0), `density` the solid density
/// (kg/m³, finite and positive). The error assumes φ and v independent (the paper's assumption at the outlet) and bins
/// independent: Var W = ρ² Σ A_k² (v_k² σ_φk² + φ_k² σ_vk² + σ_φk² σ_vk²), the exact variance of a
/// product of independent estimates.
pub fn w_from_profiles(
    bin_edges: &[f64],
    phi: &[f64],
    phi_se: &[f64],
    v: &[f64],
    v_se: &[f64],
    density: f64,
) -> Result<ProfileFlowRate> {
    check_positive("density", density, "kg/m³")?;
    if bin_edges.len() < 2 {
        return Err(SamplingError::CountOutOfRange {
            field: "bin_edges.len()",
            value: bin_edges.len(),
            allowed: ">= 2".into(),
        });
    }
    let n = bin_edges.len() - 1;
    check_len("phi", phi.len(), n, "bin_edges minus one")?;
    check_len("phi_se", phi_se.len(), n, "bin_edges minus one")?;
    check_len("v", v.len(), n, "bin_edges minus one")?;
    check_len("v_se", v_se.len(), n, "bin_edges minus one")?;
    let elem = |field: &'static str, i: usize, value: f64, allowed: &str| {
        Err(SamplingError::ElementOutOfRange {
            field,
            index: i,
            component: None,
            value,
            allowed: allowed.into(),
        })
    };
    if !(bin_edges[0].is_finite() && bin_edges[0] >= 0.0) {
        return elem("bin_edges", 0, bin_edges[0], "finite and >= 0, in m");
    }
    for i in 1..=n {
        if !(bin_edges[i].is_finite() && bin_edges[i] > bin_edges[i - 1]) {
            return elem(
                "bin_edges",
                i,
                bin_edges[i],
                &format!(
                    "finite and > bin_edges[{}] = {}, in m",
                    i - 1,
                    bin_edges[i - 1]
                ),
            );
        }
    }
    crate::error::check_all_finite("phi", phi, "1 (dimensionless)")?;
    crate::error::check_all_finite("v", v, "m/s")?;
    for (field, se) in [("phi_se", phi_se), ("v_se", v_se)] {
        if let Some(i) = se.iter().position(|s| !(s.is_finite() && *s >= 0.0)) {
            return elem(field, i, se[i], "finite and >= 0");
        }
    }
    let mut w = 0.0;
    let mut var = 0.0;
    for k in 0..n {
        let area = std::f64::consts::PI * (bin_edges[k + 1].powi(2) - bin_edges[k].powi(2));
        w -= phi[k] * v[k] * area;
        let (sp, sv) = (phi_se[k], v_se[k]);
        var +=
            area * area * (v[k] * v[k] * sp * sp + phi[k] * phi[k] * sv * sv + sp * sp * sv * sv);
    }
    Ok(ProfileFlowRate {
        w: density * w,
        se: density * var.sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::SplitMix64;

    const M: f64 = 0.120162;

    fn poisson_times(rng: &mut SplitMix64, rate: f64, t_end: f64) -> Vec<f64> {
        let mut t = 0.0;
        let mut out = Vec::new();
        loop {
            t += rng.exp() / rate;
            if t >= t_end {
                return out;
            }
            out.push(t);
        }
    }

    /// P(|T| > z) for Student's t with `nu` degrees of freedom, by Simpson's rule on the
    /// unnormalised density (1 + t²/ν)^(−(ν+1)/2) over [0, 400] (the tail beyond is < 1e-20).
    fn student_two_sided_tail(z: f64, nu: f64) -> f64 {
        let f = |t: f64| (1.0 + t * t / nu).powf(-(nu + 1.0) / 2.0);
        let simpson = |a: f64, b: f64, n: usize| {
            let h = (b - a) / n as f64;
            let mut s = f(a) + f(b);
            for i in 1..n {
                s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
            }
            s * h / 3.0
        };
        simpson(z, 400.0, 400_000) / simpson(0.0, 400.0, 400_000)
    }

    /// The window tests' false-alarm rate on stationary series: 20 000 series of m = 20
    /// independent Gaussian intervals. The slope over its fitted SE is Student-t with m − 2 = 18
    /// degrees of freedom, so |b|/SE(b) > 2 with probability 6.1 % (not the normal 4.55 %); the
    /// halves' statistic (two means of 10 with their own SEs, equal variances) is close to the
    /// same t (Welch–Satterthwaite ν ≈ 18). The binomial SD of a rate p from n trials is
    /// √(p(1 − p)/n) = 0.0017 here; the slope is held to 4 SDs, the halves to 4 SDs plus the
    /// Welch approximation's 0.005.
    #[test]
    fn the_window_tests_false_alarm_rate_is_students() {
        let mut rng = SplitMix64::new(20261221);
        let (trials, m) = (20_000usize, 20usize);
        let (mut slope_alarms, mut halves_alarms, mut any) = (0usize, 0usize, 0usize);
        for _ in 0..trials {
            let series: Vec<FlowInterval> = (0..m)
                .map(|i| FlowInterval {
                    t_start: 0.1 * i as f64,
                    t_end: 0.1 * (i + 1) as f64,
                    count: 0,
                    w: 50.0 + 3.0 * rng.normal(),
                })
                .collect();
            let w = window_steadiness(&series, 2.0).unwrap();
            slope_alarms += usize::from(!w.slope_ok);
            halves_alarms += usize::from(!w.halves_ok);
            any += usize::from(!w.stats.steady);
        }
        let p_t = student_two_sided_tail(2.0, (m - 2) as f64);
        assert!((p_t - 0.0608).abs() < 2e-4, "t tail {p_t}");
        let sd = (p_t * (1.0 - p_t) / trials as f64).sqrt();
        let rate = |k: usize| k as f64 / trials as f64;
        assert!(
            (rate(slope_alarms) - p_t).abs() < 4.0 * sd,
            "slope rate {}",
            rate(slope_alarms)
        );
        assert!(
            (rate(halves_alarms) - p_t).abs() < 4.0 * sd + 0.005,
            "halves rate {}",
            rate(halves_alarms)
        );
        // Either test: at most the sum, at least the larger.
        assert!(rate(any) <= rate(slope_alarms) + rate(halves_alarms));
        assert!(rate(any) >= rate(slope_alarms).max(rate(halves_alarms)));
        // A constant series passes; a trend of 1 SE of W per interval fails the slope test.
        let flat: Vec<FlowInterval> = (0..m)
            .map(|i| FlowInterval {
                t_start: 0.1 * i as f64,
                t_end: 0.1 * (i + 1) as f64,
                count: 0,
                w: 50.0,
            })
            .collect();
        assert!(window_steadiness(&flat, 2.0).unwrap().stats.steady);
        let trend: Vec<FlowInterval> = flat
            .iter()
            .enumerate()
            .map(|(i, f)| FlowInterval {
                w: f.w + 3.0 * i as f64 + 0.3 * rng.normal(),
                ..*f
            })
            .collect();
        let t = window_steadiness(&trend, 2.0).unwrap();
        assert!(!t.slope_ok && !t.halves_ok, "{t:?}");
        assert!(window_steadiness(&flat[..3], 2.0).is_err());
        assert!(window_steadiness(&flat, f64::NAN).is_err());
    }

    #[test]
    fn simple_rates_and_windows() {
        let times = [0.0, 0.5, 1.0, 1.5, 2.0];
        let f = flow_rate(&times, Masses::Uniform(2.0), 0.0, 2.0).unwrap();
        assert_eq!(f.count, 4); // 2.0 excluded: [t0, t1)
        assert_eq!(f.w, 4.0);
        let ms = [1.0, 2.0, 3.0, 4.0, 5.0];
        let f = flow_rate(&times, Masses::PerCrossing(&ms), 0.5, 1.5).unwrap();
        assert_eq!((f.count, f.mass, f.w), (2, 5.0, 5.0));
        let e = flow_rate(&times, Masses::Uniform(1.0), 1.0, 1.0).unwrap_err();
        assert!(e
            .to_string()
            .starts_with("t1 = 1 is out of range (allowed: finite and > t0 = 1"));
        assert!(flow_rate(&times, Masses::Uniform(0.0), 0.0, 1.0).is_err());
        assert!(flow_rate(&[f64::NAN], Masses::Uniform(1.0), 0.0, 1.0).is_err());
        assert!(flow_rate(&times, Masses::PerCrossing(&ms[..2]), 0.0, 1.0).is_err());
        assert!(block_average(&times, Masses::Uniform(1.0), 0.0, 2.0, 1).is_err());
        assert!(blocking_analysis(&times, Masses::Uniform(1.0), 0.0, 2.0, 12, 4).is_err());
        assert!(blocking_analysis(&times, Masses::Uniform(1.0), 0.0, 2.0, 16, 2).is_err());
        assert!(flow_series(&times, Masses::Uniform(1.0), 0.0, 2.0, 3.0).is_err());
        let s = flow_series(&times, Masses::Uniform(1.0), 0.0, 2.0, 0.5).unwrap();
        assert_eq!(s.len(), 4);
        assert!(s.iter().all(|i| i.count == 1 && i.w == 2.0));
    }

    /// Directed crossings count net: a sphere down at 0.1 s, back up at 0.2 s and down again at
    /// 0.3 s is one sphere through the plane; an upward crossing alone in an interval makes that
    /// interval's count and rate negative. All arithmetic is exact (small integers times 2).
    #[test]
    fn directed_crossings_count_net() {
        let times = [0.1, 0.2, 0.3, 0.6, 1.2];
        let dirs = [1, -1, 1, 1, -1];
        let m = Masses::Directed {
            mass: 2.0,
            direction: &dirs,
        };
        let f = flow_rate(&times, m, 0.0, 1.0).unwrap();
        assert_eq!((f.count, f.mass, f.w), (2, 4.0, 4.0));
        let f = flow_rate(&times, m, 0.0, 0.5).unwrap();
        assert_eq!((f.count, f.mass, f.w), (1, 2.0, 4.0));
        let s = flow_series(&times, m, 0.0, 1.5, 0.5).unwrap();
        let counts: Vec<i64> = s.iter().map(|i| i.count).collect();
        assert_eq!(counts, vec![1, 1, -1]);
        assert_eq!(s[2].w, -4.0);
        let b = block_average(&times, m, 0.0, 1.5, 3).unwrap();
        assert_eq!(b.w, 2.0 / 1.5);
        // Uniform is Directed with every direction +1.
        let all = [1i8; 5];
        let d = Masses::Directed {
            mass: 2.0,
            direction: &all,
        };
        assert_eq!(
            blocking_analysis(&times, d, 0.0, 2.0, 4, 4).unwrap(),
            blocking_analysis(&times, Masses::Uniform(2.0), 0.0, 2.0, 4, 4).unwrap()
        );
        let bad = [1, -1, 0, 1, 1];
        let e = flow_rate(
            &times,
            Masses::Directed {
                mass: 2.0,
                direction: &bad,
            },
            0.0,
            1.0,
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "direction[2] = 0 is out of range (allowed: +1 (down) or -1 (up))"
        );
        let short = Masses::Directed {
            mass: 2.0,
            direction: &dirs[..2],
        };
        assert!(flow_rate(&times, short, 0.0, 1.0).is_err());
        let massless = Masses::Directed {
            mass: 0.0,
            direction: &dirs,
        };
        assert!(flow_rate(&times, massless, 0.0, 1.0).is_err());
    }

    /// Poisson crossings at rate λ for T: W_true = m λ, SE_true = m √(λ/T). W within 4 SE of the
    /// truth; SE within 30 % of SE_true (the relative sd of an SE estimate from n_b blocks is
    /// 1/√(2(n_b − 1)) ≈ 10 % for n_b = 50, so 30 % is a 3σ criterion).
    #[test]
    fn poisson_flow_rate_and_error() {
        let mut rng = SplitMix64::new(42);
        let (lambda, t_end) = (400.0, 100.0);
        let times = poisson_times(&mut rng, lambda, t_end);
        let w_true = M * lambda;
        let se_true = M * (lambda / t_end).sqrt();
        let b = block_average(&times, Masses::Uniform(M), 0.0, t_end, 50).unwrap();
        assert!((b.w - w_true).abs() <= 4.0 * b.se, "{b:?}");
        assert!((b.se / se_true - 1.0).abs() < 0.3, "{} vs {se_true}", b.se);
        let f = flow_rate(&times, Masses::Uniform(M), 0.0, t_end).unwrap();
        assert!((f.w - b.w).abs() < 1e-12 * f.w);
        let ba = blocking_analysis(&times, Masses::Uniform(M), 0.0, t_end, 1024, 8).unwrap();
        assert!(ba.plateau, "{ba:?}");
        assert!((ba.w - w_true).abs() <= 4.0 * ba.se);
        assert!((ba.se / se_true - 1.0).abs() < 0.3, "{ba:?}");
        assert_eq!(ba.levels.len(), 8);
        // Per-crossing masses equal to M give the same numbers.
        let ms = vec![M; times.len()];
        let b2 = block_average(&times, Masses::PerCrossing(&ms), 0.0, t_end, 50).unwrap();
        assert!((b2.w - b.w).abs() < 1e-12 * b.w && (b2.se - b.se).abs() < 1e-9 * b.se);
    }

    /// Clustered crossings (events at rate μ, each giving K crossings spread over 0.5 s): the
    /// count variance is μ T K², so SE_true = m K √(μ/T), √K times the naive Poisson value.
    /// The blocking analysis must find the plateau at blocks longer than the cluster spread and
    /// an SE within 30 % of SE_true, where small blocks underestimate it.
    #[test]
    fn blocking_finds_correlated_error() {
        let mut rng = SplitMix64::new(7);
        let (mu, k, t_end, spread) = (50.0, 4usize, 400.0, 0.5);
        let mut times = Vec::new();
        for t in poisson_times(&mut rng, mu, t_end) {
            for _ in 0..k {
                times.push(t + spread * rng.next_f64());
            }
        }
        let se_true = M * k as f64 * (mu / t_end).sqrt();
        let ba = blocking_analysis(&times, Masses::Uniform(M), 0.0, t_end, 4096, 16).unwrap();
        let fine = ba.levels[0].se;
        eprintln!(
            "levels: {:?}",
            ba.levels
                .iter()
                .map(|l| (l.block_len, l.se / se_true))
                .collect::<Vec<_>>()
        );
        assert!(
            fine < 0.75 * se_true,
            "finest level should underestimate: {fine} vs {se_true}"
        );
        assert!(ba.plateau);
        assert!(ba.block_len >= spread, "{ba:?}");
        assert!(
            (ba.se / se_true - 1.0).abs() < 0.3,
            "{} vs {se_true}",
            ba.se
        );
    }

    #[test]
    fn constant_series_is_steady() {
        let series: Vec<FlowInterval> = (0..50)
            .map(|k| FlowInterval {
                t_start: 0.1 * k as f64,
                t_end: 0.1 * (k + 1) as f64,
                count: 3,
                w: 0.1 * 3.0 / 0.1,
            })
            .collect();
        let s = steady_state(&series, &SteadyCriteria::default()).unwrap();
        assert!(s.steady);
        assert_eq!(s.start_index, 0);
        assert_eq!(s.slope, 0.0);
        assert_eq!(s.se_w, 0.0);
    }

    /// Stationary Poisson flow: steady, with the detected start early in the series.
    #[test]
    fn stationary_noisy_series_is_steady() {
        let mut rng = SplitMix64::new(11);
        let times = poisson_times(&mut rng, 200.0, 60.0);
        let series = flow_series(&times, Masses::Uniform(M), 0.0, 60.0, 0.5).unwrap();
        let s = steady_state(&series, &SteadyCriteria::default()).unwrap();
        assert!(s.steady);
        assert!(s.start_time <= 15.0, "{s:?}");
        assert!((s.mean_w - M * 200.0).abs() <= 4.0 * s.se_w);
    }

    /// Flow with rate λ(t) = λ∞ (1 − 0.8 e^{−t/τ}) (thinned Poisson process), five seeds: the
    /// untruncated series fails the slope test (the transient is there to be detected), the
    /// detected start lies after τ — up to τ the deficit 0.8 e^{−t/τ} ≥ 29 % is at least three
    /// times the per-interval noise 1/√(λ∞ Δt) = 10 % — and the steady window's mean agrees with
    /// m λ∞ within 4 SE (the transient left in the window is negligible).
    #[test]
    fn exponential_transient_is_flagged() {
        let (lam, tau, t_end) = (200.0, 2.0, 60.0);
        for seed in 1..=5 {
            let mut rng = SplitMix64::new(seed);
            let times: Vec<f64> = poisson_times(&mut rng, lam, t_end)
                .into_iter()
                .filter(|&t| rng.next_f64() < 1.0 - 0.8 * (-t / tau).exp())
                .collect();
            let series = flow_series(&times, Masses::Uniform(M), 0.0, t_end, 0.5).unwrap();
            let full = window_stats(&series, 0, f64::NAN);
            assert!(full.slope.abs() > 2.0 * full.slope_se);
            let s = steady_state(&series, &SteadyCriteria::default()).unwrap();
            eprintln!("seed {seed}: start {} s, steady {}", s.start_time, s.steady);
            assert!(s.steady, "{s:?}");
            assert!(s.start_time >= tau && s.start_time < t_end / 2.0, "{s:?}");
            assert!((s.mean_w - M * lam).abs() <= 4.0 * s.se_w, "{s:?}");
        }
    }

    #[test]
    fn ramp_is_not_steady() {
        let mut rng = SplitMix64::new(5);
        let series: Vec<FlowInterval> = (0..100)
            .map(|k| FlowInterval {
                t_start: k as f64,
                t_end: (k + 1) as f64,
                count: 0,
                w: 10.0 + 0.1 * k as f64 + 0.1 * rng.normal(),
            })
            .collect();
        let s = steady_state(&series, &SteadyCriteria::default()).unwrap();
        assert!(!s.steady);
        assert!(s.start_index > 50, "{s:?}");
        assert!(steady_state(&series[..5], &SteadyCriteria::default()).is_err());
        let bad = SteadyCriteria {
            z: 2.0,
            min_intervals: 3,
        };
        assert!(steady_state(&series, &bad).is_err());
    }

    /// Exact for piecewise-constant profiles, and the SE formula by hand.
    #[test]
    fn w_from_profiles_piecewise_exact() {
        let edges = [0.0, 1.0, 2.0];
        let r = w_from_profiles(
            &edges,
            &[0.5, 0.25],
            &[0.1, 0.0],
            &[-2.0, -1.0],
            &[0.0, 0.2],
            3.0,
        )
        .unwrap();
        let pi = std::f64::consts::PI;
        // A = π, 3π.
        let w = 3.0 * (0.5 * 2.0 * pi + 0.25 * 1.0 * 3.0 * pi);
        assert!((r.w - w).abs() < 1e-14 * w);
        let var = 9.0 * (pi * pi * (4.0 * 0.01) + 9.0 * pi * pi * (0.0625 * 0.04));
        assert!((r.se - var.sqrt()).abs() < 1e-14 * r.se);
        let e = w_from_profiles(
            &[0.0, 1.0, 1.0],
            &[0.5; 2],
            &[0.0; 2],
            &[-1.0; 2],
            &[0.0; 2],
            1.0,
        )
        .unwrap_err();
        assert!(e
            .to_string()
            .starts_with("bin_edges[2] = 1 is out of range"));
        assert!(w_from_profiles(
            &edges,
            &[f64::NAN, 0.1],
            &[0.0; 2],
            &[-1.0; 2],
            &[0.0; 2],
            1.0
        )
        .is_err());
        assert!(
            w_from_profiles(&edges, &[0.1; 2], &[-0.1, 0.0], &[-1.0; 2], &[0.0; 2], 1.0).is_err()
        );
        assert!(w_from_profiles(&edges, &[0.1; 3], &[0.0; 2], &[-1.0; 2], &[0.0; 2], 1.0).is_err());
        assert!(w_from_profiles(&edges, &[0.1; 2], &[0.0; 2], &[-1.0; 2], &[0.0; 2], 0.0).is_err());
    }

    /// The paper's profiles φ = φ0 (1 − x²)^{1/4}, v = −√(2gR)(1 − x²)^{1/2}, x = r/R: with
    /// ∫₀^R (1 − (r/R)²)^a 2πr dr = πR²/(a + 1) and a = 1/4 + 1/2 = 3/4,
    /// W = ρ φ0 √(2gR) π R² · 4/7. Mid-point bin values converge to it as bins are refined.
    #[test]
    fn w_from_profiles_converges_to_closed_form() {
        let (rho, phi0, g): (f64, f64, f64) = (7520.0, 0.6, 10.0);
        let big_r = 11.0 / 64.0;
        let v0 = (2.0 * g * big_r).sqrt();
        let exact = rho * phi0 * v0 * std::f64::consts::PI * big_r * big_r * 4.0 / 7.0;
        let mut last = f64::INFINITY;
        for n in [10usize, 40, 160, 640, 2560] {
            let edges: Vec<f64> = (0..=n).map(|k| big_r * k as f64 / n as f64).collect();
            let mid = |k: usize| (0.5 * (edges[k] + edges[k + 1]) / big_r).powi(2);
            let phi: Vec<f64> = (0..n).map(|k| phi0 * (1.0 - mid(k)).powf(0.25)).collect();
            let v: Vec<f64> = (0..n).map(|k| -v0 * (1.0 - mid(k)).sqrt()).collect();
            let r = w_from_profiles(&edges, &phi, &vec![0.0; n], &v, &vec![0.0; n], rho).unwrap();
            let err = (r.w - exact).abs() / exact;
            eprintln!("n = {n}: rel err {err:.3e}");
            assert!(err < last);
            last = err;
            assert_eq!(r.se, 0.0);
        }
        assert!(last < 1e-4);
    }
}
