//! The end of a run: v(r), φ(r), W ± SE (blocking analysis), W from the profiles and the
//! steady-state check of the flow series over the sampling window; the tables and `run.json`.
//!
//! W, the flow series, the per-bin counts and v(r) are net: each crossing weighted by its
//! direction (+1 down, −1 up), so a sphere that bounces back above the outlet plane and falls
//! through again counts once. `run.json` also gives the downward-only W (what counting the
//! downward crossings alone would give) and the number of upward crossings beside it.

use super::{
    arrow_err, nan_as_json as nan_to_null, times_and_directions, CrossingRec, DriverState,
    RunError, SnapshotRec,
};
use crate::files;
use crate::scene::Scene;
use crate::tables::{self, PackingSnapshot, Profiles};
use dem_core::Simulation;
use dem_sampling as ds;
use serde_json::json;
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
    pub fn new(scene: &Scene) -> Result<Self, RunError> {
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

/// What [`finish`] summarises.
pub struct Finished<'a> {
    /// The driver's state.
    pub st: &'a DriverState,
    /// The simulation at the end.
    pub sim: &'a Simulation,
    /// Threads used.
    pub threads: usize,
    /// Whether the run reached its end.
    pub complete: bool,
}

/// Analyses the sampling window, writes the tables and `run.json`, and returns the summary.
pub fn finish(scene: &Scene, f: &Finished<'_>, out: &Path) -> Result<serde_json::Value, RunError> {
    let (st, sim, threads, complete) = (f.st, f.sim, f.threads, f.complete);
    let radius = scene.particles.radius;
    let mass = scene.material.material().sphere_mass(radius);
    let now = sim.time();
    let crossings: Vec<ds::Crossing> = st.crossings.iter().map(Into::into).collect();
    let opened = st.t_open.is_finite();
    let t_sample = st.t_sample;
    let t_end = if st.t_stop.is_finite() {
        st.t_stop
    } else {
        now
    };
    let in_window: Vec<CrossingRec> = st
        .crossings
        .iter()
        .filter(|c| c.0 >= t_sample && c.0 < t_end)
        .copied()
        .collect();
    let window: Vec<ds::Crossing> = in_window.iter().map(Into::into).collect();
    let (times, direction) = times_and_directions(&in_window);
    let net = ds::Masses::Directed {
        mass,
        direction: &direction,
    };
    let upward = window.iter().filter(|c| c.direction == ds::UP).count();
    let (all_times, all_directions) = times_and_directions(&st.crossings);
    // Net flow rate over the window, with a blocking-analysis standard error; and the rate the
    // downward crossings alone would give.
    let (mut w, mut w_se, mut block_len) = (f64::NAN, f64::NAN, f64::NAN);
    let mut w_down = f64::NAN;
    if opened && t_sample.is_finite() && t_end > t_sample {
        let simple = ds::flow_rate(&times, net, t_sample, t_end)?;
        w = simple.w;
        let down: Vec<f64> = in_window
            .iter()
            .filter(|c| c.is_down())
            .map(|c| c.0)
            .collect();
        w_down = ds::flow_rate(&down, ds::Masses::Uniform(mass), t_sample, t_end)?.w;
        if times.len() >= 64 {
            if let Ok(b) = ds::blocking_analysis(&times, net, t_sample, t_end, 64, 4) {
                w = b.w;
                w_se = b.se;
                block_len = b.block_len;
            }
        }
    }
    // Flow series over the whole discharge, and the steady-state check.
    let mut flow = Vec::new();
    let mut steady = serde_json::Value::Null;
    if opened && now - st.t_open >= scene.sampling.flow_interval {
        flow = ds::flow_series(
            &all_times,
            ds::Masses::Directed {
                mass,
                direction: &all_directions,
            },
            st.t_open,
            now,
            scene.sampling.flow_interval,
        )?;
        if flow.len() >= 10 {
            if let Ok(s) = ds::steady_state(&flow, &ds::SteadyCriteria::default()) {
                steady = json!({
                    "steady": s.steady,
                    "detected_start_time_s": s.start_time,
                    "sampling_starts_after_transient": t_sample >= s.start_time,
                    "mean_w_kg_s": s.mean_w,
                    "se_w_kg_s": s.se_w,
                    "slope_kg_s2": s.slope,
                    "slope_se_kg_s2": s.slope_se,
                });
            }
        }
    }
    // Profiles.
    let mut profiles = Profiles::default();
    let mut v0 = (f64::NAN, f64::NAN);
    let mut phi0 = (f64::NAN, f64::NAN);
    let mut w_prof = (f64::NAN, f64::NAN);
    let mut w_prof_paper = (f64::NAN, f64::NAN);
    let mut w_prof_centred = (f64::NAN, f64::NAN);
    let mut decomposition = serde_json::Value::Null;
    let mut profile_se = json!({"method": "independent samples"});
    if let Some(bins) = &sampler_bins(scene)? {
        let nb = bins.nbins();
        let mut vp = ds::velocity_profile(&window, bins)?;
        // Batch means as long as W's blocking length (docs/physics.md, statistics).
        let batching = ProfileBatches::new(t_sample, t_end, block_len);
        let batched = batching.and_then(|b| {
            ds::BatchedVelocity::new(&window, bins, (t_sample, t_end), b.batches).ok()
        });
        if let Some(bv) = &batched {
            vp.se = bv.se_per_bin();
        }
        // v(0): the innermost bins holding at least 50 net crossings (at most a quarter of R, where
        // √(1 − (r/R)²) stays within 1.6 % of 1).
        let kmax = (nb / 4).max(1);
        let mut k = 1;
        while k < kmax && vp.count[..k].iter().sum::<i64>() < 50 {
            k += 1;
        }
        if let Ok(c) = vp.central(k) {
            v0 = (c.mean, batched.as_ref().map_or(c.se, |bv| bv.se(0..k)));
        }
        let mut acc = ds::ProfileAccumulator::new(nb)?;
        let in_window: Vec<&SnapshotRec> = st
            .snapshots
            .iter()
            .filter(|s| s.time >= t_sample - 1e-9 && s.time <= t_end + 1e-9)
            .collect();
        let mut acc_paper = ds::ProfileAccumulator::new(nb)?;
        let mut acc_centred = ds::ProfileAccumulator::new(nb)?;
        for s in &in_window {
            acc.add(&s.phi)?;
            if s.phi_paper.len() == nb && s.phi_centred.len() == nb {
                acc_paper.add(&s.phi_paper)?;
                acc_centred.add(&s.phi_centred)?;
            }
        }
        let (pm, mut pse, pc) = (acc.mean(), acc.standard_error(), acc.counts());
        let mut paper = (acc_paper.mean(), acc_paper.standard_error());
        let mut centred = (acc_centred.mean(), acc_centred.standard_error());
        if let Some(b) = batching {
            let batches = b.batches.min(in_window.len());
            let series = |f: fn(&SnapshotRec) -> &Vec<f64>| -> Option<Vec<f64>> {
                let v: Vec<&[f64]> = in_window
                    .iter()
                    .map(|s| f(s).as_slice())
                    .filter(|v| v.len() == nb)
                    .collect();
                (v.len() == in_window.len())
                    .then(|| ds::snapshot_batch_se(&v, batches).ok())
                    .flatten()
            };
            if let Some(se) = series(|s| &s.phi) {
                pse = se;
            }
            if let Some(se) = series(|s| &s.phi_paper) {
                paper.1 = se;
            }
            if let Some(se) = series(|s| &s.phi_centred) {
                centred.1 = se;
            }
            profile_se = json!({
                "method": "batch means",
                "batch_length_s": (t_end - t_sample) / b.batches as f64,
                "v_batches": b.batches,
                "phi_batches": batches,
            });
        }
        phi0 = (pm[0], pse[0]);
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
                scene.material.density,
            )
            .map_or((f64::NAN, f64::NAN), |f| (f.w, f.se))
        };
        w_prof = w_of(&pm, &pse);
        w_prof_paper = w_of(&paper.0, &paper.1);
        w_prof_centred = w_of(&centred.0, &centred.1);
        decomposition = flux_decomposition_json(
            scene,
            &st.fine,
            &window,
            bins,
            (t_sample, t_end),
            mass,
            block_len,
        )?;
        let phi_v_cov: Vec<f64> = match decomposition.get("covariance_per_bin") {
            Some(serde_json::Value::Array(c)) if c.len() == nb => {
                c.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect()
            }
            _ => vec![f64::NAN; nb],
        };
        profiles = Profiles {
            edges: bins.edges().to_vec(),
            v_mean: vp.mean.clone(),
            v_se: vp.se.clone(),
            v_count: vp.count.clone(),
            phi_mean: pm,
            phi_se: pse,
            phi_snapshots: pc.iter().map(|&c| c as u64).collect(),
            phi_paper_mean: paper.0,
            phi_paper_se: paper.1,
            phi_centred_mean: centred.0,
            phi_centred_se: centred.1,
            phi_v_cov,
        };
    }
    // Tables.
    files::write_parquet(
        &out.join("crossings.parquet"),
        &tables::crossings_batch(&crossings).map_err(arrow_err)?,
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
        &tables::profiles_batch(&profiles).map_err(arrow_err)?,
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
    let results = json!({
        "w_kg_s": nan_to_null(w),
        "w_se_kg_s": nan_to_null(w_se),
        "w_down_only_kg_s": nan_to_null(w_down),
        "upward_crossings": upward,
        "w_block_length_s": nan_to_null(block_len),
        "w_from_profiles_kg_s": nan_to_null(w_prof.0),
        "w_from_profiles_se_kg_s": nan_to_null(w_prof.1),
        "w_from_profiles_paper_prism_kg_s": nan_to_null(w_prof_paper.0),
        "w_from_profiles_paper_prism_se_kg_s": nan_to_null(w_prof_paper.1),
        "w_from_profiles_centred_prism_kg_s": nan_to_null(w_prof_centred.0),
        "w_from_profiles_centred_prism_se_kg_s": nan_to_null(w_prof_centred.1),
        "flux_decomposition": decomposition,
        "profile_se": profile_se,
        "v0_m_s": nan_to_null(v0.0),
        "v0_se_m_s": nan_to_null(v0.1),
        "sqrt_2gR_m_s": (2.0 * g * scene.outlet.radius).sqrt(),
        "phi0": nan_to_null(phi0.0),
        "phi0_se": nan_to_null(phi0.1),
        "packing_snapshots": st.snapshots.iter().filter(|s| s.time >= t_sample - 1e-9 && s.time <= t_end + 1e-9).count(),
        "steady_state": steady,
        "beverloo_w_kg_s": d.beverloo_w,
    });
    let summary = json!({
        "siloflow_version": env!("CARGO_PKG_VERSION"),
        "complete": complete,
        "status": st.status.clone().unwrap_or_else(|| if complete { "finished".into() } else { "stopped early (--until); continue with --resume".into() }),
        "scene": serde_json::to_value(scene).map_err(|e| RunError::Failed(e.to_string()))?,
        "seed": scene.run.seed,
        "threads": threads,
        "wall_time_s": st.wall_time,
        "particle_steps": st.particle_steps,
        "particle_steps_per_s": st.particle_steps / st.wall_time.max(1e-9),
        "timing": st.timing.to_json(st.wall_time),
        "simulated_time_s": now,
        "t_open_s": nan_to_null(st.t_open),
        "sampling_window_s": [nan_to_null(t_sample), nan_to_null(t_end)],
        "phases": {
            "fill_stages": st.log.fill,
            "transient_ended_by": st.log.transient,
            "sampling_ended_by": st.log.sampling,
            "wall_time_s": {
                "fill": st.log.wall_fill_s,
                "transient": st.log.wall_transient_s,
                "sampling": st.log.wall_sampling_s,
            },
            "discharge_particle_steps_per_s": nan_to_null(if opened {
                (now - st.t_open) / scene.run.dt * scene.particles.count as f64
                    / (st.log.wall_transient_s + st.log.wall_sampling_s)
            } else {
                f64::NAN
            }),
        },
        "fill": st.fill_report,
        "opened_from": st.from.as_ref().map(|p| p.display().to_string()),
        "fill_wall_time_s": st.fill_wall_time,
        "fill_particle_steps": st.fill_particle_steps,
        "crossings_in_window": window.len(),
        "upward_crossings_in_window": upward,
        "net_crossings_in_window": window.len() as i64 - 2 * upward as i64,
        "reinsertions": st.reinsertions,
        "particles_at_end": sim.particles().len(),
        "distinct_ids_at_end": distinct_ids,
        "results": results,
        "error_budget": {
            "dt_over_tc": d.t_c_pp.map(|tc| scene.run.dt / tc),
            "steps_per_contact": d.steps_per_contact,
            "max_overlap_over_radius": st.max_overlap_ratio,
            "w_relative_se": nan_to_null(w_se / w),
            "v0_relative_se": nan_to_null(v0.1 / v0.0.abs()),
            "phi0_relative_se": nan_to_null(phi0.1 / phi0.0),
            "energy": {
                "first_check_j": st.guard.initial_energy.map(nan_to_null),
                "injected_by_reinsertion_j": st.guard.injected,
                "at_end_j": nan_to_null(e.total()),
                "dissipated_j": st.guard.initial_energy.map(|e0| nan_to_null(e0 + st.guard.injected - e.total())),
                "largest_unexplained_growth_j": st.guard.max_unexplained_growth,
                "elastic_over_kinetic_at_end": nan_to_null((e.elastic_normal + e.elastic_tangential) / (e.kinetic_translational + e.kinetic_rotational)),
            },
        },
        "guard": st.guard.to_json(&scene.guard),
        "energy_at_end": {
            "kinetic_j": e.kinetic_translational + e.kinetic_rotational,
            "gravitational_j": e.gravitational,
            "elastic_j": e.elastic_normal + e.elastic_tangential,
        },
    });
    files::write_json(&out.join("run.json"), &summary)?;
    Ok(summary)
}

fn sampler_bins(scene: &Scene) -> Result<Option<ds::RadialBins>, RunError> {
    Ok(if scene.outlet.radius > 0.0 {
        Some(ds::RadialBins::equal_width(
            scene.outlet.radius,
            scene.sampling.radial_bins,
        )?)
    } else {
        None
    })
}

/// `run.json`'s `flux_decomposition` ([`ds::flux_decomposition`]) from the fine φ snapshots in
/// the window: every term with its batch-means SE, in kg/s; null without an outlet or with
/// fewer than 4 snapshots. The batches are as long as W's blocking length (at least 2, at most
/// 16 of them, and at least 2 snapshots each); without a blocking length, 8.
fn flux_decomposition_json(
    scene: &Scene,
    fine: &[SnapshotRec],
    window: &[ds::Crossing],
    bins: &ds::RadialBins,
    (t0, t1): (f64, f64),
    mass: f64,
    block_len: f64,
) -> Result<serde_json::Value, RunError> {
    let nb = bins.nbins();
    let snaps: Vec<ds::PrismPair<'_>> = fine
        .iter()
        .filter(|s| s.time >= t0 && s.time < t1)
        .filter(|s| s.phi_paper.len() == nb && s.phi_centred.len() == nb)
        .map(|s| ds::PrismPair {
            time: s.time,
            phi_paper: &s.phi_paper,
            phi_centred: &s.phi_centred,
        })
        .collect();
    if snaps.len() < 4 || t1 <= t0 || !t1.is_finite() || !t0.is_finite() {
        return Ok(serde_json::Value::Null);
    }
    let by_blocking = if block_len.is_finite() && block_len > 0.0 {
        ((t1 - t0) / block_len).floor() as usize
    } else {
        8
    };
    let batches = by_blocking.clamp(2, 16).min(snaps.len() / 2);
    let d = ds::flux_decomposition(
        window,
        &snaps,
        bins,
        (t0, t1),
        mass,
        scene.material.density,
        batches,
    )?;
    let term = |t: ds::Term| json!({"kg_s": nan_to_null(t.value), "se_kg_s": nan_to_null(t.se)});
    Ok(json!({
        "w_counted": term(d.w_counted),
        "w_paper_estimate": term(d.w_paper),
        "w_centred_estimate": term(d.w_centred),
        "position": term(d.position),
        "weighting": term(d.weighting),
        "correlation": term(d.correlation),
        "residual": term(d.residual),
        // Public sign convention: v negative downwards, so cov(φ, v_z) = −cov(φ, u).
        "covariance_per_bin": d.covariance.iter().map(|c| nan_to_null(-c)).collect::<Vec<_>>(),
        "phi_plane_per_bin": d.phi_plane.iter().map(|&p| nan_to_null(p)).collect::<Vec<_>>(),
        "intervals": d.intervals,
        "batches": d.batches,
        "interval_s": scene.sampling.correlation_interval,
    }))
}

/// How the profiles' SEs are batched: B batches of the sampling window, as long as W's blocking
/// length (the flow's correlation time), 2 ≤ B ≤ 32; without a blocking length (fewer than 64
/// crossings), none, and the SEs treat the samples as independent.
#[derive(Debug, Clone, Copy)]
struct ProfileBatches {
    batches: usize,
}

impl ProfileBatches {
    fn new(t0: f64, t1: f64, block_len: f64) -> Option<Self> {
        if !(t0.is_finite()
            && t1.is_finite()
            && t1 > t0
            && block_len.is_finite()
            && block_len > 0.0)
        {
            return None;
        }
        let batches = ((t1 - t0) / block_len).floor().clamp(2.0, 32.0) as usize;
        Some(Self { batches })
    }
}
