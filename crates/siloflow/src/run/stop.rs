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
//! * **Clog**: at every check of either phase, [`clogged`].
//!
//! W, the flow series and the blocking analysis are net (each crossing's mass weighted by its
//! direction, down minus up), as in the summary. With `discharge.fixed_windows` both phases last
//! exactly their given lengths.

use super::study::times_and_directions;
use super::RunError;
use crate::scene::Silo;
use dem_sampling as ds;

/// Why the transient ends now (`now` s, the outlet opened at `t_open` s), or None.
pub fn transient_end(
    scene: &Silo,
    crossings: &[ds::Crossing],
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
    scene: &Silo,
    crossings: &[ds::Crossing],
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
        let in_window: Vec<ds::Crossing> = crossings
            .iter()
            .filter(|c| c.time >= t_sample && c.time < now)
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

/// How long an open outlet may let no sphere through before the run is called clogged, s.
pub const CLOG_TIME: f64 = 1.0;

/// The clog rule, checked at every check of the transient and the sampling: the outlet (opened
/// at `t_open` s) is clogged at `now` when no sphere has left through it for more than
/// [`CLOG_TIME`], or, when the sampling window that began at `closing` s closes now, during that
/// whole window however short. A sphere leaves at a downward crossing: one bouncing back up and
/// down at the plane does not keep a clogged outlet open. A scene without an outlet never clogs.
/// Returns when and why, the detail of the run's [`crate::summary::RunStatus::Clogged`].
pub fn clogged(
    scene: &Silo,
    crossings: &[ds::Crossing],
    t_open: f64,
    now: f64,
    closing: Option<f64>,
) -> Option<String> {
    if scene.outlet.radius <= 0.0 {
        return None;
    }
    let down = |c: &&ds::Crossing| c.direction == ds::DOWN;
    let last = crossings.iter().rev().find(down).map_or(t_open, |c| c.time);
    if now - last > CLOG_TIME {
        return Some(format!(
            "no sphere left through the outlet between t = {last:.3} s and t = {now:.3} s"
        ));
    }
    let t0 = closing?;
    (!crossings.iter().filter(down).any(|c| c.time >= t0)).then(|| {
        format!(
            "no sphere left through the outlet during the sampling window (t = {t0:.3} s to {now:.3} s)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(outlet_radius: f64) -> Silo {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/tiny_R04.toml");
        let mut s = Silo::from_toml(&std::fs::read_to_string(path).unwrap()).unwrap();
        s.outlet.radius = outlet_radius;
        s
    }

    fn crossing(time: f64, direction: i8) -> ds::Crossing {
        ds::Crossing::on_x_axis(time, 0.0, -(direction as f64), direction)
    }

    /// The one clog rule: more than CLOG_TIME without a downward crossing clogs; an upward
    /// crossing does not keep the outlet open; a closing window with no exit clogs however
    /// short; a scene without an outlet never clogs.
    #[test]
    fn the_clog_rule_reads_the_downward_crossings() {
        let s = scene(0.02);
        let open = 1.0;
        let exits = [crossing(1.2, ds::DOWN), crossing(1.9, ds::UP)];
        assert_eq!(clogged(&s, &exits, open, 2.1, None), None);
        let m = clogged(&s, &exits, open, 1.2 + CLOG_TIME + 0.01, None).unwrap();
        assert!(
            m.starts_with("no sphere left") && m.contains("t = 1.200 s"),
            "{m}"
        );
        assert!(clogged(&s, &[], open, open + CLOG_TIME + 0.01, None).is_some());
        assert_eq!(clogged(&s, &[], open, open + 0.5, None), None);
        // A window of 0.3 s from t = 1.5 s with no exit in it, closing at 1.8 s.
        let w = clogged(&s, &exits, open, 1.8, Some(1.5)).unwrap();
        assert!(
            w.contains("sampling window (t = 1.500 s to 1.800 s)"),
            "{w}"
        );
        assert_eq!(clogged(&s, &exits, open, 1.8, Some(1.2)), None);
        assert_eq!(clogged(&scene(0.0), &[], open, 10.0, Some(1.5)), None);
    }
}
