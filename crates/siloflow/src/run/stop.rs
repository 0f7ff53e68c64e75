//! Stop rules from the data: when the transient ends and when the sampling has enough.
//!
//! * **Transient**: at every check (each `sampling.flow_interval` after the opening) the flow
//!   series since the opening goes through the steadiness test of
//!   [`dem_sampling::steady_state`] (MSER truncation, then slope and half-means tests on what
//!   follows). The test uses only the data seen so far, so the first check it passes is where the
//!   transient ends and the sampling starts; `discharge.transient` bounds it.
//! * **Sampling**: once at least `sampling.min_configurations` packing snapshots are in, the
//!   window ends at the first check at which W's relative standard error (blocking analysis over
//!   the window so far) is at or below `sampling.target_relative_se`; `discharge.duration`
//!   bounds it.
//!
//! W, the flow series and the blocking analysis are net (each crossing's mass weighted by its
//! direction, down minus up), as in the summary. With `discharge.fixed_windows` both phases last
//! exactly their given lengths.

use super::{times_and_directions, CrossingRec, RunError};
use crate::scene::Scene;
use dem_sampling as ds;

/// Why the transient ends now (`now` s, the outlet opened at `t_open` s), or None.
pub fn transient_end(
    scene: &Scene,
    crossings: &[CrossingRec],
    mass: f64,
    t_open: f64,
    now: f64,
    dt: f64,
) -> Result<Option<String>, RunError> {
    let d = &scene.discharge;
    let at_bound = now >= t_open + d.transient - 0.5 * dt;
    if d.fixed_windows {
        return Ok(
            at_bound.then(|| format!("fixed window: discharge.transient = {} s", d.transient))
        );
    }
    let fi = scene.sampling.flow_interval;
    let criteria = ds::SteadyCriteria::default();
    if now - t_open >= criteria.min_intervals as f64 * fi - 0.5 * dt {
        let (times, direction) = times_and_directions(crossings);
        let net = ds::Masses::Directed {
            mass,
            direction: &direction,
        };
        // Whole intervals only: the last one ends at (or just before) now.
        let span = ((now - t_open) / fi + 1e-6).floor() * fi;
        let series = ds::flow_series(&times, net, t_open, t_open + span, fi)?;
        if series.len() >= criteria.min_intervals {
            if let Ok(s) = ds::steady_state(&series, &criteria) {
                if s.steady {
                    return Ok(Some(format!(
                        "steady flow: the online steadiness test passed at t = {now:.3} s (steady since t = {:.3} s, W = {:.3} ± {:.3} kg/s over {} intervals)",
                        s.start_time, s.mean_w, s.se_w, s.n_intervals
                    )));
                }
            }
        }
    }
    Ok(at_bound.then(|| {
        format!(
            "upper bound: discharge.transient = {} s reached before the flow passed the steadiness test",
            d.transient
        )
    }))
}

/// Why the sampling ends now (it started at `t_sample` s; `snapshots` packing snapshots are in),
/// or None.
pub fn sampling_end(
    scene: &Scene,
    crossings: &[CrossingRec],
    mass: f64,
    t_sample: f64,
    now: f64,
    dt: f64,
    snapshots: usize,
) -> Result<Option<String>, RunError> {
    let d = &scene.discharge;
    let s = &scene.sampling;
    let at_bound = now >= t_sample + d.duration - 0.5 * dt;
    if d.fixed_windows {
        return Ok(at_bound.then(|| format!("fixed window: discharge.duration = {} s", d.duration)));
    }
    if s.target_relative_se > 0.0 && snapshots >= s.min_configurations as usize {
        let in_window: Vec<CrossingRec> = crossings
            .iter()
            .filter(|c| c.0 >= t_sample && c.0 < now)
            .copied()
            .collect();
        let (times, direction) = times_and_directions(&in_window);
        if times.len() >= ds::BLOCKING_BASE_BLOCKS {
            let net = ds::Masses::Directed {
                mass,
                direction: &direction,
            };
            if let Ok(b) = ds::blocking_analysis(
                &times,
                net,
                t_sample,
                now,
                ds::BLOCKING_BASE_BLOCKS,
                ds::BLOCKING_MIN_BLOCKS,
            ) {
                let rel = b.se / b.w;
                if rel <= s.target_relative_se {
                    return Ok(Some(format!(
                        "target reached: W's relative SE {rel:.4} <= sampling.target_relative_se = {} with {snapshots} packing snapshots",
                        s.target_relative_se
                    )));
                }
            }
        }
    }
    Ok(at_bound.then(|| {
        format!(
            "upper bound: discharge.duration = {} s reached before W's relative SE reached sampling.target_relative_se = {}",
            d.duration, s.target_relative_se
        )
    }))
}
