//! The end of a run: v(r), φ(r), W ± SE (blocking analysis), W from the profiles and the
//! steady-state check of the flow series over the sampling window; the tables and `run.json`.
//!
//! W, the flow series, the per-bin counts and v(r) are net: each crossing weighted by its
//! direction (+1 down, −1 up), so a sphere that bounces back above the outlet plane and falls
//! through again counts once. `run.json` also gives the downward-only W (what counting the
//! downward crossings alone would give) and the number of upward crossings beside it.

use super::phase::Window;
use super::study::{times_and_directions, SnapshotRec, Study};
use super::window::{window_stats, PhiSnapshot, WindowInput, WindowScene};
use super::{arrow_err, RunError};
use crate::files;
use crate::guard::GuardSection;
use crate::guard::GuardState;
use crate::scene::Silo;
use crate::summary::{
    finite, EnergyAtEnd, EnergyBudget, ErrorBudget, FillSummary, GuardRecord, Header, Outcome,
    PhaseWallTimes, Phases, Results, RunStatus, RunSummary, Steadiness, SteadinessFlag,
    SteadyState, SummaryFile, WindowSteadiness,
};
use crate::tables::{self, PackingSnapshot};
use dem_core::Simulation;
use dem_sampling as ds;
use std::path::Path;

/// The outlet plane and, with an outlet, the prisms and radial bins.
pub struct Sampler {
    pub plane: ds::OutletPlane,
    prisms: Option<Prisms>,
    bins: Option<ds::RadialBins>,
}

/// The scene's prism (`sampling.prism_bottom`: feeds φ(r), φ(0) and the fits) and the two
/// named positions every snapshot also measures: the paper's, its base on the outlet plane
/// (z ∈ [0, h]), and the one centred on the plane where the velocities are measured
/// (z ∈ [−h/2, h/2]).
struct Prisms {
    scene: ds::PrismGrid,
    paper: ds::PrismGrid,
    centred: ds::PrismGrid,
}

/// Where the scene's prism sits relative to the two named ones (to compute each φ once).
fn same_grid(a: &ds::PrismGrid, b: &ds::PrismGrid) -> bool {
    a.z_lo() == b.z_lo() && a.z_hi() == b.z_hi()
}

impl Sampler {
    pub fn new(scene: &Silo) -> Result<Self, RunError> {
        let s = &scene.sampling;
        let (prisms, bins) = if scene.outlet.radius > 0.0 {
            let grid = |bottom: f64| {
                ds::PrismGrid::around_outlet(
                    0.0,
                    0.0,
                    scene.outlet.radius,
                    bottom,
                    s.prism_height,
                    s.column_width,
                )
            };
            (
                Some(Prisms {
                    scene: grid(s.prism_bottom)?,
                    paper: grid(0.0)?,
                    centred: grid(-0.5 * s.prism_height)?,
                }),
                Some(ds::RadialBins::equal_width(
                    scene.outlet.radius,
                    s.radial_bins,
                )?),
            )
        } else {
            (None, None)
        };
        Ok(Sampler {
            plane: ds::OutletPlane::new(0.0, 0.0, 0.0)?,
            prisms,
            bins,
        })
    }

    /// Volume-fraction snapshot of the scene's prism and of the paper's and the centred one.
    pub fn packing(&self, sim: &Simulation) -> Result<Option<SnapshotRec>, RunError> {
        let (Some(prisms), Some(bins)) = (&self.prisms, &self.bins) else {
            return Ok(None);
        };
        let scene = phi_of(&prisms.scene, bins, sim)?;
        let of = |g: &ds::PrismGrid| -> Result<Vec<f64>, RunError> {
            Ok(if same_grid(g, &prisms.scene) {
                scene.phi.clone()
            } else {
                phi_of(g, bins, sim)?.phi
            })
        };
        Ok(Some(SnapshotRec {
            time: sim.time(),
            phi_paper: of(&prisms.paper)?,
            phi_centred: of(&prisms.centred)?,
            phi: scene.phi,
            columns: scene.columns.iter().map(|&c| c as u32).collect(),
        }))
    }
}

/// φ(r) of one prism: the exact solid volume of the spheres in each column, binned by radius.
fn phi_of(
    grid: &ds::PrismGrid,
    bins: &ds::RadialBins,
    sim: &Simulation,
) -> Result<ds::ColumnProfile, RunError> {
    let p = sim.particles();
    let mut centres = Vec::new();
    let mut radii = Vec::new();
    for (x, &r) in p.pos.iter().zip(&p.radius) {
        if x.z + r > grid.z_lo()
            && x.z - r < grid.z_hi()
            && x.x + r > grid.x_min()
            && x.x - r < grid.x_max()
            && x.y + r > grid.y_min()
            && x.y - r < grid.y_max()
        {
            centres.push([x.x, x.y, x.z]);
            radii.push(r);
        }
    }
    let mut vol = grid.zeroed_columns();
    ds::solid_volume_per_column(grid, &centres, &radii, &mut vol)?;
    let mut frac = grid.zeroed_columns();
    ds::column_fractions(grid, &vol, &mut frac)?;
    Ok(ds::phi_profile(grid, &frac, 0.0, 0.0, bins)?)
}

/// A recorded snapshot as the window statistics read it.
fn phi_snapshot(s: &SnapshotRec) -> PhiSnapshot<'_> {
    PhiSnapshot {
        time: s.time,
        phi: &s.phi,
        phi_paper: &s.phi_paper,
        phi_centred: &s.phi_centred,
    }
}

/// What [`finish`] summarises.
pub struct Finished<'a> {
    /// What the run measured.
    pub study: &'a Study,
    /// Its opening and sampling window, as far as reached.
    pub window: Window,
    /// The simulation at the end.
    pub sim: &'a Simulation,
    /// Threads used.
    pub threads: usize,
    /// Whether the run reached its end.
    pub complete: bool,
}

/// Analyses the sampling window, writes the tables and `run.json`, and returns the summary.
pub fn finish(scene: &Silo, f: &Finished<'_>, out: &Path) -> Result<RunSummary, RunError> {
    let (st, sim, threads, complete) = (f.study, f.sim, f.threads, f.complete);
    let mass = scene.sphere_mass();
    let now = sim.time();
    let crossings = &st.crossings;
    let opened = f.window.opened.is_some();
    // The window statistics take NaN for a window not yet begun.
    let t_sample = f.window.sampled_from.unwrap_or(f64::NAN);
    let t_end = f.window.stopped.unwrap_or(now);
    let (all_times, all_directions) = times_and_directions(&st.crossings);
    // The window statistics: the same function that evaluates any window of the run's tables.
    let snapshots: Vec<PhiSnapshot<'_>> = st.snapshots.iter().map(phi_snapshot).collect();
    let fine: Vec<PhiSnapshot<'_>> = st.fine.iter().map(phi_snapshot).collect();
    let ws = window_stats(
        &WindowScene::of(scene),
        &WindowInput {
            crossings,
            snapshots: &snapshots,
            fine: &fine,
        },
        t_sample,
        t_end,
        opened,
    )?;
    let (w, w_se, v0, phi0) = (ws.w, ws.w_se, ws.v0, ws.phi0);
    let profiles = &ws.profiles;
    // Flow series over the whole discharge, and the steady-state check.
    let mut flow = Vec::new();
    let mut steady_state = None;
    let t_open = f.window.opened.unwrap_or(f64::NAN);
    if opened && now - t_open >= scene.sampling.flow_interval {
        flow = ds::flow_series(
            &all_times,
            ds::Masses::Directed {
                mass,
                direction: &all_directions,
            },
            t_open,
            now,
            scene.sampling.flow_interval,
        )?;
        if flow.len() >= ds::SteadyCriteria::default().min_intervals {
            steady_state = ds::steady_state(&flow, &ds::SteadyCriteria::default()).ok();
        }
    }
    let steadiness = steadiness(
        scene,
        &SteadinessInput {
            transient_ended_by: st.log.transient.as_deref(),
            series: steady_state.as_ref(),
            window: if opened && t_sample.is_finite() && t_end > t_sample {
                window_series(
                    &all_times,
                    &all_directions,
                    mass,
                    t_sample,
                    t_end,
                    scene.sampling.flow_interval,
                )?
            } else {
                None
            },
            t_sample,
        },
    );
    // Tables.
    files::write_parquet(
        &out.join("crossings.parquet"),
        &tables::crossings_batch(crossings).map_err(arrow_err)?,
    )?;
    let snapshots: Vec<PackingSnapshot> = st
        .snapshots
        .iter()
        .enumerate()
        .map(|(k, s)| PackingSnapshot {
            snapshot: k as u32,
            time: s.time,
            edges: profiles.edges.clone(),
            phi: s.phi.clone(),
            columns: s.columns.clone(),
        })
        .collect();
    files::write_parquet(
        &out.join("packing.parquet"),
        &tables::packing_batch(&snapshots).map_err(arrow_err)?,
    )?;
    files::write_parquet(
        &out.join("flow.parquet"),
        &tables::flow_batch(&flow).map_err(arrow_err)?,
    )?;
    files::write_parquet(
        &out.join("profiles.parquet"),
        &tables::profiles_batch(profiles).map_err(arrow_err)?,
    )?;
    let e = sim.energy();
    let d = scene.derived()?;
    let g = scene.gravity().norm();
    let distinct_ids = {
        let mut ids = sim.particles().id.clone();
        ids.sort_unstable();
        ids.dedup();
        ids.len()
    };
    let scale = (2.0 * g * scene.outlet.radius).sqrt();
    let ratio = finite(v0.0.abs() / scale);
    let results = Results {
        window: ws.results(),
        sqrt_2g_r_m_s: finite(scale),
        v0_over_sqrt_2g_r: ratio,
        v0_within_10pct_of_sqrt_2g_r: ratio.map(|r| (r - 1.0).abs() <= 0.10),
        beverloo_w_kg_s: finite(d.beverloo_w),
        steady_state: steady_state.map(|s| SteadyState {
            steady: s.steady,
            detected_start_time_s: finite(s.start_time),
            sampling_starts_after_transient: t_sample >= s.start_time,
            mean_w_kg_s: finite(s.mean_w),
            se_w_kg_s: finite(s.se_w),
            slope_kg_s2: finite(s.slope),
            slope_se_kg_s2: finite(s.slope_se),
        }),
    };
    let kinetic = e.kinetic_translational + e.kinetic_rotational;
    let elastic = e.elastic_normal + e.elastic_tangential;
    let outcome = outcome(st, complete, RunStatus::Finished, "continue with --resume");
    let summary = RunSummary {
        header: Header::now(complete, outcome),
        scene: serde_json::to_value(scene).map_err(|e| RunError::Failed(e.to_string()))?,
        seed: scene.run.seed,
        threads,
        wall_time_s: st.wall_time,
        particle_steps: st.particle_steps,
        particle_steps_per_s: st.particle_steps / st.wall_time.max(1e-9),
        timing: st.timing.record(st.wall_time),
        simulated_time_s: now,
        t_open_s: f.window.opened,
        sampling_window_s: [finite(t_sample), finite(t_end)],
        phases: Phases {
            fill_stages: st.log.fill.clone(),
            transient_ended_by: st.log.transient.clone(),
            sampling_ended_by: st.log.sampling.clone(),
            wall_time_s: PhaseWallTimes {
                fill: st.log.wall_fill_s,
                transient: st.log.wall_transient_s,
                sampling: st.log.wall_sampling_s,
            },
            discharge_particle_steps_per_s: if opened {
                finite(
                    (now - t_open) / scene.run.dt * scene.particles.count as f64
                        / (st.log.wall_transient_s + st.log.wall_sampling_s),
                )
            } else {
                None
            },
        },
        fill: fill_report(&st.fill.report)?,
        opened_from: st.from.as_ref().map(|p| p.display().to_string()),
        fill_wall_time_s: st.fill.wall_time,
        fill_particle_steps: st.fill.particle_steps,
        crossings_in_window: ws.crossings as u64,
        upward_crossings_in_window: ws.upward as u64,
        net_crossings_in_window: ws.net_crossings(),
        reinsertions: st.reinsertions,
        particles_at_end: sim.particles().len() as u64,
        distinct_ids_at_end: distinct_ids as u64,
        results,
        steadiness: Some(steadiness),
        error_budget: Some(ErrorBudget {
            dt_over_tc: d.t_c_pp.map(|tc| scene.run.dt / tc),
            steps_per_contact: finite(d.steps_per_contact),
            max_overlap_over_radius: st.max_overlap_ratio,
            w_relative_se: finite(w_se / w),
            v0_relative_se: finite(v0.1 / v0.0.abs()),
            phi0_relative_se: finite(phi0.1 / phi0.0),
            energy: EnergyBudget {
                first_check_j: st.guard.initial_energy.and_then(finite),
                injected_by_reinsertion_j: st.guard.injected,
                at_end_j: finite(e.total()),
                dissipated_j: st
                    .guard
                    .initial_energy
                    .and_then(|e0| finite(e0 + st.guard.injected - e.total())),
                largest_unexplained_growth_j: st.guard.max_unexplained_growth,
                elastic_over_kinetic_at_end: finite(elastic / kinetic),
            },
        }),
        guard: Some(guard_record(&st.guard, &scene.guard)),
        energy_at_end: Some(EnergyAtEnd {
            kinetic_j: finite(kinetic),
            gravitational_j: finite(e.gravitational),
            elastic_j: finite(elastic),
        }),
    };
    files::write_json(&out.join("run.json"), &summary.to_json())?;
    Ok(summary)
}

/// How the study ended: what stopped it, else `done` when complete, else stopped early with how
/// to continue.
fn outcome(st: &Study, complete: bool, done: RunStatus, resume: &str) -> Outcome {
    st.status.clone().unwrap_or_else(|| match complete {
        true => Outcome::new(done, None),
        false => Outcome::new(RunStatus::StoppedEarly, Some(resume.into())),
    })
}

/// The fill report a study carries as JSON (null: not settled), typed.
fn fill_report(v: &serde_json::Value) -> Result<Option<crate::run::fill::FillReport>, RunError> {
    serde_json::from_value(v.clone())
        .map_err(|e| RunError::Failed(format!("the fill report does not read back: {e}")))
}

/// The guard's settings and what it saw.
fn guard_record(g: &GuardState, cfg: &GuardSection) -> GuardRecord {
    GuardRecord {
        interval_steps: cfg.interval_steps,
        max_overlap: cfg.max_overlap,
        on_overlap: cfg.on_overlap,
        energy_growth: cfg.energy_growth,
        on_energy_growth: cfg.on_energy_growth,
        checks: g.checks,
        events: g.events.clone(),
    }
}

/// The summary of `siloflow fill` (`fill.json`): the report, the stages and the costs.
pub fn fill_summary(
    scene: &Silo,
    st: &Study,
    sim: &Simulation,
    threads: usize,
    complete: bool,
) -> Result<FillSummary, RunError> {
    let outcome = outcome(
        st,
        complete,
        RunStatus::Settled,
        "continue with siloflow fill --resume",
    );
    Ok(FillSummary {
        header: Header::now(complete, outcome),
        seed: scene.run.seed,
        threads,
        simulated_time_s: sim.time(),
        wall_time_s: st.wall_time,
        particle_steps: st.particle_steps,
        particle_steps_per_s: st.particle_steps / st.wall_time.max(1e-9),
        stages: st.log.fill.clone(),
        timing: st.timing.record(st.wall_time),
        report: fill_report(&st.fill.report)?,
        guard: Some(guard_record(&st.guard, &scene.guard)),
    })
}

/// The threshold of every steadiness test, in standard errors (docs/physics.md §9).
pub const STEADY_Z: f64 = 2.0;

/// What the steadiness flags are read from.
struct SteadinessInput<'a> {
    /// Why the transient ended (`phases.transient_ended_by`).
    transient_ended_by: Option<&'a str>,
    /// The steadiness test of the whole flow series since the opening.
    series: Option<&'a ds::SteadyState>,
    /// The slope and halves tests of the sampling window's own flow series.
    window: Option<ds::WindowSteadiness>,
    /// Start of the sampling window, s.
    t_sample: f64,
}

/// The window's own tests: its whole intervals of `interval` s from `t0`, None with fewer than 4.
fn window_series(
    times: &[f64],
    directions: &[i8],
    mass: f64,
    t0: f64,
    t1: f64,
    interval: f64,
) -> Result<Option<ds::WindowSteadiness>, RunError> {
    let n = ((t1 - t0) / interval + 1e-6).floor();
    if n < 4.0 {
        return Ok(None);
    }
    let series = ds::flow_series(
        times,
        ds::Masses::Directed {
            mass,
            direction: directions,
        },
        t0,
        t0 + n * interval,
        interval,
    )?;
    Ok(ds::window_steadiness(&series, STEADY_Z).ok())
}

/// `run.json`'s `steadiness`: the flags (docs/physics.md §9) and the numbers behind them.
///
/// * `transient_at_bound`: the transient ended at `discharge.transient` without the online test
///   passing (never with `discharge.fixed_windows`, which asks for no test);
/// * `window_slope`, `window_halves`: the sampling window's own flow series fails the slope or
///   the halves test at z = [`STEADY_Z`]; `window_too_short`: it has fewer than 4 intervals;
/// * `series_not_steady`: the test of the whole series since the opening fails;
///   `steady_start_after_sampling`: its truncation point lies after the sampling began.
fn steadiness(scene: &Silo, s: &SteadinessInput<'_>) -> Steadiness {
    let mut flags = Vec::new();
    let at_bound = !scene.discharge.fixed_windows
        && s.transient_ended_by
            .is_some_and(|w| w.starts_with("upper bound"));
    if at_bound {
        flags.push(SteadinessFlag::TransientAtBound);
    }
    match &s.window {
        Some(w) => {
            if !w.slope_ok {
                flags.push(SteadinessFlag::WindowSlope);
            }
            if !w.halves_ok {
                flags.push(SteadinessFlag::WindowHalves);
            }
        }
        None => flags.push(SteadinessFlag::WindowTooShort),
    }
    if let Some(ss) = s.series {
        if !ss.steady {
            flags.push(SteadinessFlag::SeriesNotSteady);
        }
        if s.t_sample < ss.start_time {
            flags.push(SteadinessFlag::SteadyStartAfterSampling);
        }
    }
    let window = s.window.map(|w| WindowSteadiness {
        intervals: w.stats.n_intervals as u64,
        slope_kg_s2: finite(w.stats.slope),
        slope_se_kg_s2: finite(w.stats.slope_se),
        slope_z: finite(w.slope_z),
        halves_difference_kg_s: finite(w.stats.first_half_mean - w.stats.second_half_mean),
        halves_se_kg_s: finite(w.stats.first_half_se.hypot(w.stats.second_half_se)),
        halves_z: finite(w.halves_z),
    });
    Steadiness {
        z: STEADY_Z,
        min_intervals: ds::SteadyCriteria::default().min_intervals as u64,
        fixed_windows: scene.discharge.fixed_windows,
        flagged: !flags.is_empty(),
        flags,
        transient_at_bound: at_bound,
        window,
        series_steady: s.series.map(|x| x.steady),
        series_steady_start_s: s.series.and_then(|x| finite(x.start_time)),
    }
}
