//! The engine at the edges of its parameter space: it either stays physically right (within
//! tolerances derived below from the known error sources) or stops with a clear error.
//!
//! Error model of an isolated linear spring–dashpot contact at w = ω₀Δt (used throughout; derived
//! in `tests/restitution.rs`, evaluated by `common::contact_model`): the dashpot uses the velocity
//! extrapolated to the force evaluation and the steps in which the overlap opens and closes are
//! weighted by their fraction in contact (`dem_core::contact::normal`), so every error is of
//! second order:
//!
//! * **Bulk.** Inside the contact the scheme is a linear recurrence whose physical root s_d
//!   (λ = e^{s_d w}) replaces −ζ + i√(1 − ζ²): the restitution exp(−π b/ω_d) and the peak of the
//!   discrete motion differ from the exact ones by O(w²) (by O(w²/(1 − ζ²)^{3/2}) near critical
//!   damping, where the tests take the exact root). The critically damped contact (ζ = 1)
//!   becomes slightly underdamped (ω_d ∝ √w), with a rebound of exp(−π b/ω_d) ≈ e^{−50}.
//! * **Opening and closing.** The touch and the release are resolved to O(w²) at each end, with
//!   coefficients that depend on where they fall between steps; the bounds take the worst phases.
//! * **Sampling.** Quantities are read at step ends: a maximum is missed by ≤ (ω₀Δt)²/8 of itself.
//! * **Round-off.** ε = 2.2e-16 per operation; bounds are stated where they matter.
//!
//! The suite runs in either arithmetic of the pair kernel (`common::test_precision`; the walls
//! are f64 in both). In mixed precision a contact's force carries a further relative error of at
//! most K u per evaluation (u = 2⁻²⁴, K = 32; derived in `tests/mixed_precision.rs`), and the
//! tolerances below that are tighter than the O(w²) terms name it where it enters.

mod common;
use common::contact_model::{
    discrete_root, exact_restitution, ln_peak_bound, restitution_of_root, restitution_tolerance,
};
use common::{free_scene, omega, pos, vel, R};
use dem_core::material::reduced_mass;
use dem_core::neighbor::{CellGrid, NeighborList};
use dem_core::{
    DemError, EngineState, Material, OverlapPolicy, ParticleInit, Safeguards, SceneConfig,
    Simulation, Vec3, Wall,
};

const EPS: f64 = f64::EPSILON;
/// f32's unit roundoff, and the roundings per evaluation of the mixed kernel's law
/// (`tests/mixed_precision.rs`).
const U_MIXED: f64 = f32::EPSILON as f64 / 2.0;
const K_MIXED: f64 = 32.0;

/// K u × `scale` when the suite runs in mixed precision, else 0: the extra error of the f32 law
/// on a quantity whose f64 error model is `scale` (in units of K u).
fn mixed_bound(scale: f64) -> f64 {
    if common::test_precision() == dem_core::Precision::Mixed {
        K_MIXED * U_MIXED * scale
    } else {
        0.0
    }
}
const G: f64 = 10.0;

/// The paper's beads with stiffness `kn`, restitution `e`, friction `mu`, unclipped.
fn paper(kn: f64, e: f64, mu: f64) -> Material {
    Material {
        kn,
        restitution: e,
        friction: mu,
        ..Material::paper()
    }
}

/// The largest time step the engine accepts for this simulation's particles and walls.
fn largest_dt(sim: &Simulation) -> f64 {
    sim.time_step_verdict().unwrap().unwrap().dt_max
}

/// The largest accepted time step for spheres of radius `R` of `mat`, with or without walls.
fn largest_dt_for(mat: Material, walls: bool) -> f64 {
    let mut cfg = free_scene(mat, 1e-30);
    if walls {
        cfg.walls
            .push(Wall::plane(Vec3::new(0.0, 0.0, -1.0), Vec3::z()).unwrap());
    }
    let mut sim = Simulation::new(cfg, 1).unwrap();
    sim.add_particles(&[ParticleInit::at_rest(Vec3::zeros(), R)])
        .unwrap();
    largest_dt(&sim)
}

/// Peak overlap of the damped oscillator δ(t) = (v₀/ω_d) e^{−ζω₀t} sin ω_d t, as a multiple of
/// v₀/ω₀: exp(−(ζ/√(1−ζ²)) atan(√(1−ζ²)/ζ)).
fn peak_factor(zeta: f64) -> f64 {
    if zeta == 0.0 {
        return 1.0;
    }
    let q = (1.0 - zeta * zeta).sqrt();
    (-(zeta / q) * (q / zeta).atan()).exp()
}

/// Bound on |e_measured − e| for a head-on impact at ω₀Δt = `w` (header).
fn restitution_bound(zeta: f64, w: f64, clip: bool) -> f64 {
    restitution_tolerance(zeta, w, clip)
}

/// Bound on the relative error of the sampled peak overlap (header).
fn peak_bound(zeta: f64, w: f64) -> f64 {
    ln_peak_bound(zeta, w).exp_m1()
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Target {
    /// Two equal spheres head-on.
    Pair,
    /// A sphere falling on the plane z = 0.
    Plane,
    /// A sphere falling on the top face of a plate at z = 0, 10 r from a hole of radius 2 r.
    PlateTop,
    /// A sphere rising against the underside of that plate.
    PlateBottom,
    /// A sphere flying radially into a cylinder of radius 20 r.
    Cylinder,
}

const CYL: f64 = 20.0 * R;

struct Impact {
    /// −(normal velocity after) / (normal velocity before).
    e: f64,
    /// Largest sampled overlap, m.
    max_overlap: f64,
    /// Largest `health().max_overlap_ratio` and `max_overlap_ratio()` seen.
    health_ratio: f64,
    reported_ratio: f64,
    /// Largest |health ratio − sampled overlap / r| (the two must agree).
    ratio_mismatch: f64,
    /// Smallest and final signed distance of the centre from the contact surface, m (negative:
    /// the centre is past the surface).
    min_signed: f64,
    final_signed: f64,
    /// Final position (for the plate: the particle must still be away from the hole).
    final_pos: Vec3,
}

/// Runs an impact at normal speed `v0`, starting a fraction `phase` of a step's travel away from
/// touching (a fixed phase makes runs at different k_n exactly similar).
fn impact(mat: Material, dt: f64, v0: f64, target: Target, phase: f64) -> Impact {
    let mut cfg = free_scene(mat, dt);
    let gap = phase * v0 * dt;
    let plate = Wall::OrificePlate {
        z: 0.0,
        center_x: 0.0,
        center_y: 0.0,
        hole_radius: 2.0 * R,
    };
    let (wall, x0, v) = match target {
        Target::Pair => (None, Vec3::zeros(), Vec3::zeros()),
        Target::Plane => (
            Some(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap()),
            Vec3::new(0.0, 0.0, R + gap),
            Vec3::new(0.0, 0.0, -v0),
        ),
        Target::PlateTop => (
            Some(plate),
            Vec3::new(10.0 * R, 0.0, R + gap),
            Vec3::new(0.0, 0.0, -v0),
        ),
        Target::PlateBottom => (
            Some(plate),
            Vec3::new(10.0 * R, 0.0, -R - gap),
            Vec3::new(0.0, 0.0, v0),
        ),
        Target::Cylinder => (
            Some(Wall::Cylinder {
                center_x: 0.0,
                center_y: 0.0,
                radius: CYL,
            }),
            Vec3::new(CYL - R - gap, 0.0, 0.0),
            Vec3::new(v0, 0.0, 0.0),
        ),
    };
    cfg.walls.extend(wall);
    let mut sim = Simulation::new(cfg, 1).unwrap();
    if target == Target::Pair {
        sim.add_particles(&[
            ParticleInit {
                velocity: Vec3::new(0.5 * v0, 0.0, 0.0),
                ..ParticleInit::at_rest(Vec3::new(-R - 0.5 * gap, 0.0, 0.0), R)
            },
            ParticleInit {
                velocity: Vec3::new(-0.5 * v0, 0.0, 0.0),
                ..ParticleInit::at_rest(Vec3::new(R + 0.5 * gap, 0.0, 0.0), R)
            },
        ])
        .unwrap();
    } else {
        sim.add_particles(&[ParticleInit {
            velocity: v,
            ..ParticleInit::at_rest(x0, R)
        }])
        .unwrap();
    }
    // Signed distance of the centre from the contact surface (the overlap is r − signed) and the
    // normal velocity towards the surface.
    let signed = |sim: &Simulation| -> f64 {
        let x = pos(sim, 0);
        match target {
            Target::Pair => (pos(sim, 1) - x).norm() - R,
            Target::Plane | Target::PlateTop => x.z,
            Target::PlateBottom => -x.z,
            Target::Cylinder => CYL - x.x.hypot(x.y),
        }
    };
    let approach = |sim: &Simulation| -> f64 {
        match target {
            Target::Pair => vel(sim, 0).x - vel(sim, 1).x,
            _ => vel(sim, 0).dot(&v) / v0,
        }
    };
    let mut out = Impact {
        e: f64::NAN,
        max_overlap: 0.0,
        health_ratio: 0.0,
        reported_ratio: 0.0,
        ratio_mismatch: 0.0,
        min_signed: f64::INFINITY,
        final_signed: f64::NAN,
        final_pos: Vec3::zeros(),
    };
    let mut touched = false;
    let mut after = 0;
    for _ in 0..100_000 {
        sim.step(1).unwrap();
        let s = signed(&sim);
        let d = R - s;
        out.min_signed = out.min_signed.min(s);
        let h = sim.health();
        assert!(h.is_finite());
        out.health_ratio = out.health_ratio.max(h.max_overlap_ratio);
        out.reported_ratio = out.reported_ratio.max(sim.max_overlap_ratio());
        out.ratio_mismatch = out
            .ratio_mismatch
            .max((h.max_overlap_ratio - d.max(0.0) / R).abs());
        if d > 0.0 {
            touched = true;
            out.max_overlap = out.max_overlap.max(d);
        } else if touched {
            // Out of contact: a few more steps to see it keep going.
            after += 1;
            if after == 5 {
                break;
            }
        }
    }
    assert!(
        touched && after == 5,
        "{target:?}: the impact did not end; the centre is {:.2} r from the surface (tunnelled?)",
        signed(&sim) / R
    );
    out.e = -approach(&sim) / v0;
    out.final_signed = signed(&sim);
    out.final_pos = pos(&sim, 0);
    out
}

// ---------------------------------------------------------------------------------------------
// Stiffness from 1e4 to 1e12 N/m at 50 steps per contact.
// ---------------------------------------------------------------------------------------------

#[test]
fn stiffness_sweep_restitution_peak_overlap_and_refused_time_step() {
    let v0 = 1.0;
    // Every run starts the same fraction of a step before touching, so with Δt = t_c/50 the
    // discrete problems at different k_n are exactly similar (lengths scale with v₀/ω₀): e and
    // δ_max ω₀/v₀ may differ only by round-off. The overlap is computed from positions of size
    // X ≈ r with an absolute error ≤ ε X, a relative force error ε X ω₀/v₀ per step; over the
    // ~50 steps of a contact the relative error stays ≤ 50 ε X ω₀/v₀ (worst case, no cancelling).
    // Three touch phases: the opening and closing errors depend on where in a step the touch
    // falls (the bounds take the worst phase).
    for (target, e, phase) in [Target::Pair, Target::Plane]
        .into_iter()
        .flat_map(|t| [1.0, 0.9].map(|e| (t, e)))
        .flat_map(|(t, e)| [0.05, 0.37, 0.95].map(|p| (t, e, p)))
    {
        let mut reference: Option<(f64, f64)> = None;
        for decade in 4..=12 {
            let kn = 10f64.powi(decade);
            let mat = paper(kn, e, 0.5);
            let m = mat.sphere_mass(R);
            let m_eff = if target == Target::Pair {
                reduced_mass(m, m)
            } else {
                m
            };
            let ct = mat.contact_times(m_eff);
            let dt = ct.t_c.unwrap() / 50.0;
            let w = ct.omega0 * dt;
            let imp = impact(mat, dt, v0, target, phase);
            let tol_e = restitution_bound(ct.zeta, w, false);
            assert!(
                (imp.e - e).abs() <= tol_e,
                "{target:?} kn={kn:e} e={e} phase={phase}: measured {} (tol {tol_e:e})",
                imp.e
            );
            let peak = v0 / ct.omega0 * peak_factor(ct.zeta);
            let tol_p = peak_bound(ct.zeta, w);
            assert!(
                    (imp.max_overlap / peak - 1.0).abs() <= tol_p,
                    "{target:?} kn={kn:e} e={e} phase={phase}: peak overlap {:e} vs {peak:e} (tol {tol_p:e})",
                    imp.max_overlap
                );
            // The engine's own overlap diagnostics agree with the geometry.
            assert!(imp.ratio_mismatch <= 1e-12 && imp.reported_ratio == imp.health_ratio);
            let scaled = (imp.e, imp.max_overlap * ct.omega0 / v0);
            let round_off = 50.0 * EPS * R * ct.omega0 / v0;
            match reference {
                None => reference = Some((scaled.0, scaled.1)),
                Some((e_ref, p_ref)) => {
                    // The reference (k_n = 1e4) has the smallest round-off; allow both. In
                    // mixed precision each run's e and scaled peak differ from f64's by at most
                    // K u (2 + 6ζ) (tests/mixed_precision.rs; the peak through the energy norm,
                    // ω₀|Δx|/v₀), and f32's rounding is not scale-free: allow it for both runs.
                    let tol =
                        2.0 * round_off + 1e3 * EPS + mixed_bound(2.0 * (2.0 + 6.0 * ct.zeta));
                    assert!(
                            (scaled.0 - e_ref).abs() <= tol && (scaled.1 - p_ref).abs() <= tol,
                            "{target:?} kn={kn:e}: not similar to k_n = 1e4: e {} vs {e_ref}, peak {} vs {p_ref} (tol {tol:e})",
                            scaled.0,
                            scaled.1
                        );
                }
            }

            // Twice the largest accepted step is refused when the particles are added, with the
            // time-step message; the largest accepted step itself is accepted.
            let walls = target != Target::Pair;
            let dt_max = largest_dt_for(mat, walls);
            let pp = mat.contact_times(reduced_mass(m, m));
            // For e >= 0.9 the particle–particle contact time limits (t_c/10): it is the
            // shorter one, and the stability limits are not reached.
            assert_eq!(dt_max, pp.t_c.unwrap() / 10.0);
            for (dt, accepted) in [(2.0 * dt_max, false), (dt_max, true)] {
                let mut cfg = free_scene(mat, dt);
                if walls {
                    cfg.walls
                        .push(Wall::plane(Vec3::new(0.0, 0.0, -1.0), Vec3::z()).unwrap());
                }
                let mut sim = Simulation::new(cfg, 1).expect("no particles: nothing to check");
                let r = sim.add_particles(&[ParticleInit::at_rest(Vec3::zeros(), R)]);
                if accepted {
                    assert!(r.is_ok(), "{r:?}");
                    continue;
                }
                match r {
                    Err(DemError::UnstableTimeStep {
                        dt: got,
                        dt_max: limit,
                        ref reason,
                    }) => {
                        assert_eq!((got, limit), (dt, dt_max));
                        assert!(reason.contains("particle-particle contact"), "{reason}");
                    }
                    other => panic!("kn={kn:e}: expected a time-step refusal, got {other:?}"),
                }
                let msg = r.unwrap_err().to_string();
                assert!(
                    msg.starts_with(&format!("time step dt = {dt:e} s is too large")),
                    "{msg}"
                );
                assert_eq!(sim.particles().len(), 0);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Undamped contacts: energy and momentum.
// ---------------------------------------------------------------------------------------------

/// A sphere bouncing (e = 1, μ = 0) on a plane under gravity with impact speed `u`, for `bounces`
/// bounces. Returns the largest change of the bounce energy in one contact, its final and its
/// largest deviation, all relative to the initial bounce energy, and ω₀Δt.
fn bouncing(u: f64, bounces: usize) -> (f64, f64, f64, f64) {
    let mat = paper(1e5, 1.0, 0.0);
    let m = mat.sphere_mass(R);
    let ct = mat.contact_times(m);
    let dt = ct.t_c.unwrap() / 50.0;
    let mut cfg = common::scene(mat, dt);
    cfg.walls
        .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
    let mut sim = Simulation::new(cfg, 1).unwrap();
    let h = u * u / (2.0 * G);
    sim.add_particles(&[ParticleInit::at_rest(Vec3::new(0.0, 0.0, R + h), R)])
        .unwrap();
    // Energy of the bounce: total minus the potential at touching height, read in flight where
    // VV conserves it exactly (exact for a constant force).
    let bounce_energy = |sim: &Simulation| sim.energy().total() - m * G * R;
    let e0 = bounce_energy(&sim);
    let (mut in_contact, mut n) = (false, 0);
    let (mut last, mut max_step, mut worst) = (e0, 0.0f64, 0.0f64);
    while n < bounces {
        sim.step(1).unwrap();
        let c = pos(&sim, 0).z < R;
        if in_contact && !c {
            n += 1;
            let e = bounce_energy(&sim);
            max_step = max_step.max((e - last).abs() / e0);
            worst = worst.max((e - e0).abs() / e0);
            last = e;
        }
        in_contact = c;
    }
    (max_step, (last - e0) / e0, worst, ct.omega0 * dt)
}

#[test]
fn undamped_bouncing_ball_energy_has_no_secular_drift_over_2000_bounces() {
    // One contact (header, exact for e = 1): inside the contact VV conserves
    // I = v² + ω₀²(1 − (ω₀Δt)²/4) y² (y measured from the equilibrium; gravity only shifts it), and
    // the step straddling the touch gives I = u² (1 − (ω₀Δt)² p(φ)), p(φ) = φ(1−φ) ∈ [0, 1/4],
    // φ the fraction of a step between touch and sample; the same at the exit with φ'. So one
    // bounce changes the energy by the factor (1 − (ω₀Δt)² p(φ)) / (1 − (ω₀Δt)² p(φ')):
    // at most (ω₀Δt)²/4 / (1 − (ω₀Δt)²/4), asserted for every bounce.
    // Many bounces: entry and exit phases are both equidistributed, so the change has zero mean —
    // no secular drift — but with the kink of the contact force the map has no smooth invariant
    // and successive phases decorrelate: the errors add as a random walk of step
    // σ ≤ (ω₀Δt)² √(2 Var p) = (ω₀Δt)²/√90 (Var p = 1/180 for a uniform phase). We allow
    // 4 σ √N. (At some speeds the phases lock and the energy merely oscillates, at u = 0.3 within
    // 1.4× one contact; at u = 0.5 it wanders to ~25 contacts' worth.) A bias of 1/20 of the
    // per-contact maximum would give N (ω₀Δt)²/80 = 25 (ω₀Δt)² > 4σ√N = 18.9 (ω₀Δt)² after 2000
    // bounces, so the test sees a secular drift well below one contact's error.
    let n = 2000;
    for u in [0.3, 0.5] {
        let (max_step, last, worst, w) = bouncing(u, n);
        let per_contact = w * w / 4.0 / (1.0 - w * w / 4.0);
        assert!(
            max_step <= per_contact,
            "u={u}: one contact changed the energy by {max_step:e} > {per_contact:e}"
        );
        // The test sees the error it bounds: it is not hidden by an integer number of steps.
        assert!(max_step > 0.1 * per_contact, "u={u}: {max_step:e}");
        let walk = 4.0 * w * w / 90f64.sqrt() * (n as f64).sqrt();
        assert!(
            worst <= walk,
            "u={u}: energy wandered by {worst:e} (random-walk bound {walk:e})"
        );
        assert!(last.abs() <= walk, "u={u}: final drift {last:e}");
    }
}

#[test]
fn elastic_collisions_of_unequal_spheres_conserve_energy_and_momentum() {
    // Oblique frictionless e = 1 impacts of r and 0.6 r spheres at several impact parameters.
    // Momentum: the pair force is applied as ±f, so Σ m v changes only by the rounding of each
    // velocity update, ≤ 2 ε Σ m|v| per step. Energy: the per-contact bound (ω₀Δt)²/4 of the
    // bouncing test (the normal motion is the same oscillator; the tangential motion is force-free).
    let mat = paper(1e8, 1.0, 0.0);
    let (r1, r2) = (R, 0.6 * R);
    let (m1, m2) = (mat.sphere_mass(r1), mat.sphere_mass(r2));
    let ct = mat.contact_times(reduced_mass(m1, m2));
    let dt = ct.t_c.unwrap() / 50.0;
    let w = ct.omega0 * dt;
    for b in [0.0, 0.3, 0.7, 0.95] {
        let mut sim = Simulation::new(free_scene(mat, dt), 1).unwrap();
        let impact_parameter = b * (r1 + r2);
        sim.add_particles(&[
            ParticleInit {
                velocity: Vec3::new(0.8, 0.1, 0.0),
                ..ParticleInit::at_rest(Vec3::new(-R, 0.0, 0.0), r1)
            },
            ParticleInit {
                velocity: Vec3::new(-1.2, 0.0, 0.05),
                ..ParticleInit::at_rest(Vec3::new(0.7 * R, impact_parameter, 0.0), r2)
            },
        ])
        .unwrap();
        let p0 = sim.linear_momentum();
        let l0 = sim.angular_momentum();
        let e0 = sim.energy().total();
        let scale = m1 * 0.81f64.hypot(0.1) + m2 * 1.2f64.hypot(0.05);
        let mut touched = false;
        let mut steps = 0u64;
        loop {
            sim.step(1).unwrap();
            steps += 1;
            let c = !sim.contacts().is_empty();
            touched |= c;
            if (touched && !c) || steps > 20_000 {
                break;
            }
        }
        assert!(touched, "b={b}: no collision");
        let dp = (sim.linear_momentum() - p0).norm();
        assert!(
            dp <= 2.0 * EPS * scale * steps as f64,
            "b={b}: |dP| = {dp:e}"
        );
        // Central forces: Σ m x × v is conserved by VV up to the same kind of round-off, with
        // arms of at most 4 r.
        let dl = (sim.angular_momentum() - l0).norm();
        // In mixed precision the force leaves the line of centres by at most 4u of itself (n's
        // components carry 3 roundings, the product one), a torque |d × F| ≤ 4u (r₁ + r₂)|F|
        // of the pair, over an impulse Σ|F|Δt ≤ 2 m_eff |v_rel| (e = 1).
        let m_eff = reduced_mass(m1, m2);
        let v_rel = (Vec3::new(0.8, 0.1, 0.0) - Vec3::new(-1.2, 0.0, 0.05)).norm();
        let non_central = mixed_bound(4.0 / K_MIXED * (r1 + r2) * 2.0 * m_eff * v_rel);
        assert!(
            dl <= 8.0 * EPS * scale * 4.0 * R * steps as f64 + non_central,
            "b={b}: |dL| = {dl:e}"
        );
        let de = (sim.energy().total() - e0).abs() / e0;
        assert!(de <= w * w / 4.0, "b={b}: energy error {de:e}");
    }
}

// ---------------------------------------------------------------------------------------------
// Near-critical and critical damping.
// ---------------------------------------------------------------------------------------------

#[test]
fn near_critical_and_critical_contacts_settle_at_the_static_overlap() {
    // A sphere released touching a plane under gravity (a step load from δ = 0, δ̇ = 0, so no
    // dashpot jump) at the largest accepted Δt. The linear law's step response overshoots to
    // δ_s (1 + e) with δ_s = m g / k_n, e the restitution. The discrete motion after the first two
    // steps is the recurrence of the bulk (header) about δ_s: with its physical root −b + iω_d the
    // overshoot is e_d = exp(−π b/ω_d) times the amplitude of the first extremum, which the start
    // (the first step in contact carries the opening weight 3/2 at f = 1) leaves at 1 − ζw³ + O(w⁴)
    // (expanding as for the opening in `tests/restitution.rs`); the sampled maximum is low by at
    // most |s_d|² w²/8 of it. We allow both with the factor (1 + w). e_d is above e for e = 0.01
    // (ζ = 0.83) and 1e-6, and the critically damped contact overshoots by e^{−50} (header). The
    // contact force kδ + γδ̇ never pulls (γ|δ̇| < kδ on the way back, since |δ̇| ≤ ω₀ e δ_s), so
    // clipping changes nothing, bit for bit. It ends at rest at δ_s to round-off of positions (ε r).
    for e in [0.01, 1e-6, 0.0] {
        let runs: Vec<_> = [false, true]
            .iter()
            .map(|&clip| {
                let mat = Material {
                    clip_attraction: clip,
                    ..paper(1e8, e, 0.0)
                };
                let m = mat.sphere_mass(R);
                let ct = mat.contact_times(m);
                let mut cfg = common::scene(mat, 1.0);
                cfg.walls
                    .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
                cfg.dt = largest_dt_for(mat, true);
                let dt = cfg.dt;
                let mut sim = Simulation::new(cfg, 1).unwrap();
                sim.add_particles(&[ParticleInit::at_rest(Vec3::new(0.0, 0.0, R), R)])
                    .unwrap();
                let ds = m * G / mat.kn;
                let (mut peak, mut f_min) = (0.0f64, f64::INFINITY);
                let mut trace = Vec::new();
                // 60 e-folds of ζω₀ (the discrete decay rate b is within 1 % of ζω₀ here).
                let steps = (60.0 / (ct.zeta * ct.omega0 * dt)) as u64;
                for _ in 0..steps {
                    sim.step(1).unwrap();
                    let d = R - pos(&sim, 0).z;
                    peak = peak.max(d);
                    f_min = f_min.min(sim.particles().force[0].z + m * G);
                    trace.push(d.to_bits());
                }
                assert!(sim.health().is_finite());
                (
                    ct,
                    dt,
                    ds,
                    peak,
                    f_min,
                    R - pos(&sim, 0).z,
                    vel(&sim, 0).z,
                    trace,
                )
            })
            .collect();
        let (ct, dt, ds, peak, f_min, last, v_last, _) = &runs[0];
        assert_eq!(runs[0].7, runs[1].7, "e={e}: clipping changed a step load");
        let w = ct.omega0 * dt;
        let (b, wd) = discrete_root(ct.zeta, w).unwrap();
        let e_d = restitution_of_root(b, wd);
        let tol = e_d * (ct.zeta * w.powi(3) + (b * b + wd * wd) * w * w / 8.0) * (1.0 + w);
        let overshoot = peak / ds - 1.0;
        // Round-off: z ≈ r has a spacing of ulp(r) = ε r; the motion freezes once |v| Δt is below
        // half of it, where the residual force k |δ − δ_s| gives |v| ≈ ω₀ |δ − δ_s|: so the sphere
        // stops within ε r (1 + 1/ω₀Δt) of δ_s, with |v| ≤ ε r / Δt.
        let round_off = EPS * R * (1.0 + 1.0 / w) / ds;
        assert!(
            (overshoot - e_d).abs() <= tol + round_off,
            "e={e}: overshoot {overshoot:e}, expected {e_d:e} ± {tol:e}"
        );
        assert!(*f_min >= 0.0, "e={e}: the plane pulled ({f_min:e} N)");
        assert!(
            (last / ds - 1.0).abs() <= round_off,
            "e={e}: ended at {:e} of the static overlap",
            last / ds
        );
        assert!(v_last.abs() <= EPS * R / dt, "e={e}: v = {v_last:e}");
    }
}

#[test]
fn near_critical_impacts_restitution_with_and_without_clipping() {
    // A sphere hitting a plane at v₀ without gravity, at a tenth of the largest accepted Δt.
    // Unclipped: e within the head-on bound (header; it includes the discrete bulk's shift, large
    // near ζ = 1). For e = 0 (ζ = 1) the sphere never separates in continuous time,
    // δ = v₀ t e^{−ω₀t}: it is pulled back by the dashpot and stays at the surface with a
    // vanishing speed (no rebound, no tunnelling into the plane; the discrete rebound is e^{−50}).
    // Clipped (no attraction): the sphere is released when kδ + γδ̇ = 0, which gives a restitution
    // well above the target for strong damping, e^{−2} = 0.135 for e = 0; the discrete scheme
    // gives it within the clipped head-on bound.
    let v0 = 1.0;
    for e in [0.01, 1e-6, 0.0] {
        for clip in [false, true] {
            let mat = Material {
                clip_attraction: clip,
                ..paper(1e8, e, 0.0)
            };
            let m = mat.sphere_mass(R);
            let ct = mat.contact_times(m);
            let dt = largest_dt_for(mat, true) / 10.0;
            let w = ct.omega0 * dt;
            let mut cfg = free_scene(mat, dt);
            cfg.walls
                .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
            let mut sim = Simulation::new(cfg, 1).unwrap();
            sim.add_particles(&[ParticleInit {
                velocity: Vec3::new(0.0, 0.0, -v0),
                ..ParticleInit::at_rest(Vec3::new(0.0, 0.0, R + 0.37 * v0 * dt), R)
            }])
            .unwrap();
            let (mut f_min, mut d_max) = (f64::INFINITY, 0.0f64);
            let steps = (40.0 / w) as u64;
            for _ in 0..steps {
                sim.step(1).unwrap();
                f_min = f_min.min(sim.particles().force[0].z);
                d_max = d_max.max(R - pos(&sim, 0).z);
            }
            assert!(sim.health().is_finite());
            // Never deeper than the undamped peak v₀/ω₀.
            assert!(d_max <= v0 / ct.omega0, "e={e} clip={clip}: {d_max:e}");
            let v_out = vel(&sim, 0).z;
            if clip {
                assert!(f_min >= 0.0, "e={e}: clipped contact pulled ({f_min:e} N)");
                let ec = exact_restitution(ct.zeta, true);
                let tol = restitution_bound(ct.zeta, w, true);
                assert!(
                    (v_out / v0 - ec).abs() <= tol,
                    "e={e} clipped: {} vs {ec} (tol {tol:e})",
                    v_out / v0
                );
                assert!(
                    ec > 0.1,
                    "clipping lifts the restitution of a near-critical contact"
                );
            } else if ct.zeta < 1.0 {
                let tol = restitution_bound(ct.zeta, w, false);
                assert!(
                    (v_out / v0 - e).abs() <= tol,
                    "e={e}: {} vs {e} (tol {tol:e})",
                    v_out / v0
                );
                assert!(
                    f_min < 0.0,
                    "the unclipped dashpot pulls at the end of the contact"
                );
            } else {
                // ζ = 1: the discrete motion decays at b ≈ ω₀ with a rebound of e^{−50}: after
                // ω₀t = 40 what is left is below e^{−20} of v₀ and of v₀/ω₀, or the round-off
                // floor ε r/Δt (as above).
                let tail = (-20.0f64).exp();
                assert!(
                    v_out.abs() <= v0 * tail + EPS * R / dt,
                    "e={e}: v = {v_out:e}"
                );
                let z = pos(&sim, 0).z;
                assert!(
                    (R - z).abs() <= v0 / ct.omega0 * tail + EPS * R,
                    "e={e}: not at the surface: {:e}",
                    R - z
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Friction extremes on an inclined plane.
// ---------------------------------------------------------------------------------------------

/// A sphere on the plane z = 0 with gravity tilted by `theta`, at the largest accepted Δt.
fn incline(mat: Material, theta_deg: f64) -> (Simulation, f64) {
    let th = theta_deg.to_radians();
    let m = mat.sphere_mass(R);
    let mut cfg = common::scene(mat, 1.0);
    cfg.gravity = Vec3::new(G * th.sin(), 0.0, -G * th.cos());
    cfg.walls
        .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
    cfg.dt = largest_dt_for(mat, true);
    let mut sim = Simulation::new(cfg, 1).unwrap();
    // At the equilibrium overlap, so that the normal motion starts at rest.
    let z0 = R - m * G * th.cos() / mat.kn;
    sim.add_particles(&[ParticleInit::at_rest(Vec3::new(0.0, 0.0, z0), R)])
        .unwrap();
    (sim, m)
}

/// Runs `steps` steps checking |F_t| ≤ μ F_n at every step; returns the largest |F_t| / F_n.
fn run_checking_coulomb(sim: &mut Simulation, m: f64, mu: f64, steps: u64) -> f64 {
    let g = sim.config().gravity;
    let mut ratio = 0.0f64;
    for _ in 0..steps {
        sim.step(1).unwrap();
        let f = sim.particles().force[0] - g * m;
        let (fn_, ft) = (f.z, f.x.hypot(f.y));
        // The kernel scales F_t to exactly μ F_n when sliding; reading it back from the total
        // force (contact + m g) costs a rounding of each term.
        let tol = 4.0 * EPS * (f.norm() + m * G);
        assert!(fn_ > 0.0, "lost contact");
        assert!(
            ft <= mu * fn_ + tol,
            "|F_t| = {ft:e} > mu F_n = {:e}",
            mu * fn_
        );
        ratio = ratio.max(ft / fn_);
    }
    ratio
}

#[test]
fn frictionless_sphere_slides_at_exactly_g_sin_theta_without_spin() {
    // μ = 0 switches the tangential law off: the only force along the slope is m g sinθ, constant,
    // and VV is exact for a constant force, so x(t) = ½ g sinθ t² up to round-off (bound derived in
    // `free_fall_is_exact_to_round_off`), and ω stays exactly zero.
    for theta in [30.0, 80.0] {
        let (mut sim, _) = incline(paper(1e8, 0.9, 0.0), theta);
        let dt = sim.config().dt;
        let n = 50_000u64;
        sim.step(n).unwrap();
        let t = n as f64 * dt;
        let a = G * f64::to_radians(theta).sin();
        let (x, v) = (pos(&sim, 0).x, vel(&sim, 0).x);
        let (xm, vm) = (0.5 * a * t * t, a * t);
        let tol_x = EPS * (n as f64 * xm + 2.0 * vm * t * n as f64);
        assert!((x - xm).abs() <= tol_x, "theta={theta}: x {x} vs {xm}");
        assert!((v - vm).abs() <= 2.0 * EPS * vm * n as f64);
        assert_eq!(omega(&sim, 0), Vec3::zeros());
        assert_eq!(sim.particles().torque[0], Vec3::zeros());
    }
}

#[test]
fn huge_friction_rolls_without_slip_at_five_sevenths_g_sin_theta() {
    // μ = 1e3: tanθ < (7/2)μ for any slope, so the sphere rolls without slipping, a = (5/7) g sinθ,
    // whatever k_t/k_n (the static spring only sets the elongation carrying F_t = (2/7) m g sinθ).
    // The tangential transient decays at β_t = γ_t/(2 m_t) = (7/6) ζ ω₀ ≈ 1100 1/s for every
    // k_t/k_n, so after 0.02 s it is e^{−22} smaller and the acceleration measured over
    // [0.02 s, 0.05 s] is exact to 1e-6 (inclined_plane.rs). The contact point's velocity
    // v − ω r is zero but for the half-step lag of ω (leap-frog): |v − ω r| ≤ a Δt.
    // k_t/k_n = 1 is accepted only at a smaller Δt than 2/7 (its tangential oscillator is 1.9×
    // faster): the time-step check now covers it.
    for kt_over_kn in [1e-3, 2.0 / 7.0, 1.0] {
        for theta in [30.0, 80.0] {
            let mat = Material {
                kt_over_kn,
                ..paper(1e8, 0.9, 1e3)
            };
            let (mut sim, m) = incline(mat, theta);
            let dt = sim.config().dt;
            let steps = |t: f64| (t / dt).round() as u64;
            let n1 = steps(0.02);
            let n2 = steps(0.05);
            let ratio = run_checking_coulomb(&mut sim, m, 1e3, n1);
            let v1 = vel(&sim, 0).x;
            sim.step(n2 - n1).unwrap();
            let v2 = vel(&sim, 0).x;
            let a = (v2 - v1) / ((n2 - n1) as f64 * dt);
            let th = f64::to_radians(theta);
            let expected = 5.0 / 7.0 * G * th.sin();
            assert!(
                (a / expected - 1.0).abs() < 1e-6,
                "kt/kn={kt_over_kn} theta={theta}: a = {a} vs {expected}"
            );
            let slip = vel(&sim, 0).x - omega(&sim, 0).y * R;
            assert!(slip.abs() <= expected * dt, "slip {slip:e}");
            // Steady rolling: F_t = (2/7) m g sinθ, F_n = m g cosθ, far below the cap μ F_n.
            let f = sim.particles().force[0] - sim.config().gravity * m;
            let steady = f.x.hypot(f.y) / f.z;
            assert!(
                (steady / (2.0 / 7.0 * th.tan()) - 1.0).abs() < 1e-6,
                "F_t/F_n = {steady}"
            );
            assert!(ratio < 1e3, "{ratio}");
            assert!(sim.health().is_finite());
        }
    }
}

#[test]
fn sliding_at_the_coulomb_cap_with_extreme_tangential_stiffness() {
    // μ = 0.1 at 40° (tanθ > (7/2)μ): the sphere slides, a = g (sinθ − μ cosθ), with the
    // tangential force at the cap every step and never above it.
    for kt_over_kn in [1e-3, 2.0 / 7.0, 1.0] {
        let mu = 0.1;
        let mat = Material {
            kt_over_kn,
            ..paper(1e8, 0.9, mu)
        };
        let (mut sim, m) = incline(mat, 40.0);
        let dt = sim.config().dt;
        let n1 = (0.02 / dt).round() as u64;
        let ratio = run_checking_coulomb(&mut sim, m, mu, n1);
        let v1 = vel(&sim, 0).x;
        run_checking_coulomb(&mut sim, m, mu, n1);
        let a = (vel(&sim, 0).x - v1) / (n1 as f64 * dt);
        let th = f64::to_radians(40.0);
        let expected = G * (th.sin() - mu * th.cos());
        assert!(
            (a / expected - 1.0).abs() < 1e-6,
            "kt/kn={kt_over_kn}: a = {a} vs {expected}"
        );
        assert!((ratio / mu - 1.0).abs() < 1e-9, "not at the cap: {ratio}");
    }
}

#[test]
fn stiff_or_overdamped_tangential_springs_are_refused_at_the_normal_time_step() {
    // Validation accepts any k_t/k_n and γ_t/γ_n >= 0. At the Δt that suffices for the normal
    // contact, k_t/k_n = 100 (ω_t Δt ≈ 4) or γ_t/γ_n = 100 (β_t Δt ≈ 2.6) make the explicit
    // tangential update unstable; the Coulomb cap bounds the force, but it chatters and feeds the
    // motion (a sphere on a 60° slope then accelerated faster than frictionless sliding). The
    // time step is now refused, naming the tangential spring; at the Δt the check accepts, the
    // sphere rolls at (5/7) g sinθ.
    let base = paper(1e8, 0.9, 1e3);
    let dt_normal = largest_dt_for(base, true);
    for mat in [
        Material {
            kt_over_kn: 100.0,
            ..base
        },
        Material {
            gamma_t_over_gamma_n: 100.0,
            ..base
        },
    ] {
        let mut cfg = common::scene(mat, dt_normal);
        cfg.walls
            .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
        let mut sim = Simulation::new(cfg, 1).unwrap();
        let err = sim
            .add_particles(&[ParticleInit::at_rest(Vec3::new(0.0, 0.0, R), R)])
            .unwrap_err();
        let msg = err.to_string();
        assert!(
            matches!(err, DemError::UnstableTimeStep { .. }) && msg.contains("tangential spring"),
            "{msg}"
        );
        let (mut sim, _) = incline(mat, 60.0);
        assert!(sim.config().dt < dt_normal);
        let dt = sim.config().dt;
        let n1 = (0.02 / dt).round() as u64;
        sim.step(n1).unwrap();
        let v1 = vel(&sim, 0).x;
        sim.step(n1).unwrap();
        let a = (vel(&sim, 0).x - v1) / (n1 as f64 * dt);
        let expected = 5.0 / 7.0 * G * f64::to_radians(60.0).sin();
        assert!((a / expected - 1.0).abs() < 1e-6, "a = {a} vs {expected}");
    }
}

// ---------------------------------------------------------------------------------------------
// Fast impacts: no tunnelling.
// ---------------------------------------------------------------------------------------------

#[test]
fn fast_impacts_do_not_tunnel_through_plane_plate_or_cylinder() {
    // k_n = 1e6 N/m (ω₀ = 2.9e3 1/s for a wall contact) at the largest accepted Δt, whatever the
    // speed (the check knows no speed): ω₀Δt = 0.22, 14 steps per contact. At 100 m/s the peak
    // overlap v/ω₀ ≈ 2.2 r: the centre goes 1.1 r past the surface. The plane and the cylinder
    // are one-sided (the distance is signed), and the plate remembers which face was touched, so
    // the sphere comes back on its own side with the linear law's restitution (the law is linear
    // in δ beyond δ = r too: same e and peak bounds as the head-on tests). Without the face memory
    // the plate's normal flips when the centre crosses the mid-plane and the sphere goes through.
    let mat = paper(1e6, 0.9, 0.5);
    let dt = largest_dt_for(mat, true);
    let ct = mat.contact_times(mat.sphere_mass(R));
    let w = ct.omega0 * dt;
    for v0 in [10.0, 30.0, 100.0] {
        let peak = v0 / ct.omega0 * peak_factor(ct.zeta);
        for target in [
            Target::Plane,
            Target::PlateTop,
            Target::PlateBottom,
            Target::Cylinder,
        ] {
            let imp = impact(mat, dt, v0, target, 0.37);
            assert!(
                imp.final_signed > R,
                "v={v0} {target:?}: ended {:.3} r from the surface, on the wrong side or inside",
                imp.final_signed / R
            );
            let tol_e = restitution_bound(ct.zeta, w, false);
            assert!(
                (imp.e - 0.9).abs() <= tol_e,
                "v={v0} {target:?}: e = {} (tol {tol_e:e})",
                imp.e
            );
            // The deepest point: as the analytic peak, reported as such by health() and by
            // max_overlap_ratio().
            let tol_p = peak_bound(ct.zeta, w);
            assert!(
                (imp.max_overlap / peak - 1.0).abs() <= tol_p,
                "v={v0} {target:?}: peak {:e} vs {peak:e}",
                imp.max_overlap
            );
            assert!((imp.min_signed - (R - imp.max_overlap)).abs() <= 1e-12);
            assert!(
                imp.ratio_mismatch <= 1e-12,
                "{target:?}: {}",
                imp.ratio_mismatch
            );
            assert_eq!(imp.health_ratio, imp.reported_ratio);
            if v0 == 100.0 {
                assert!(imp.health_ratio > 2.0, "health missed the deep overlap");
                assert!(imp.min_signed < -R, "the centre went past the surface");
            }
            if matches!(target, Target::PlateTop | Target::PlateBottom) {
                assert_eq!(imp.final_pos.x, 10.0 * R, "moved towards the hole");
            }
            if target == Target::Cylinder {
                // Never further out than the peak overlap allows, and back inside.
                assert!(CYL - imp.min_signed <= CYL - R + peak * (1.0 + tol_p));
                assert!(imp.final_pos.norm() < CYL - R);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Dense initial overlaps.
// ---------------------------------------------------------------------------------------------

fn closed_box(cfg: &mut SceneConfig, l: f64) {
    for k in 0..3 {
        let mut e = Vec3::zeros();
        e[k] = 1.0;
        cfg.walls.push(Wall::plane(Vec3::zeros(), e).unwrap());
        cfg.walls.push(Wall::plane(e * l, -e).unwrap());
    }
}

#[test]
fn dense_overlaps_are_refused_then_relaxed_and_the_run_stays_bounded() {
    // 216 spheres on a cubic lattice of spacing 1.7 r (30 % overlaps with each neighbour) in a
    // closed box of side 14 r with room for them, no gravity.
    let mat = paper(1e8, 0.5, 0.5);
    let mut cfg = free_scene(mat, 1e-6);
    let l = 14.0 * R;
    closed_box(&mut cfg, l);
    let mut sim = Simulation::new(cfg, 1).unwrap();
    let (n, a) = (6, 1.7 * R);
    let c = 0.5 * l - 0.5 * (n - 1) as f64 * a;
    let mut init = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let x = Vec3::new(i as f64, j as f64, k as f64) * a + Vec3::repeat(c);
                init.push(ParticleInit::at_rest(x, R));
            }
        }
    }
    let err = sim.add_particles(&init).unwrap_err();
    match &err {
        DemError::InitialOverlap {
            first,
            second,
            ratio,
            max_ratio,
            more,
        } => {
            assert!(first.starts_with("particles[") && second.starts_with("particles["));
            assert!((ratio - 0.3).abs() < 1e-12 && *max_ratio == 0.05);
            // 3 n²(n−1) lattice bonds, all over the limit.
            assert_eq!(*more + 1, 3 * n * n * (n - 1));
        }
        other => panic!("{other:?}"),
    }
    let msg = err.to_string();
    for part in [
        "overlap = 0.3000 of the smaller radius",
        "allowed <= 0.05",
        "OverlapPolicy::Allow",
        "relax_overlaps",
    ] {
        assert!(msg.contains(part), "{msg}");
    }
    assert_eq!(sim.particles().len(), 0, "a refused batch adds nothing");

    // Add them anyway and relax: at most 0.1 % of r afterwards.
    let ids = sim.add_particles_with(&init, OverlapPolicy::Allow).unwrap();
    let before = sim.health();
    assert!((before.max_overlap_ratio - 0.3).abs() < 1e-12);
    let target = 1e-3;
    let report = sim.relax_overlaps(target, 1000).unwrap();
    let h = sim.health();
    assert!(report.iterations > 0 && report.max_overlap_ratio <= target);
    assert_eq!(h.max_overlap_ratio, report.max_overlap_ratio);
    assert!(report.max_displacement > 0.1 * R && report.max_displacement < l);
    for &id in &ids {
        let x = pos(&sim, id);
        assert!(x.iter().all(|c| *c > 0.0 && *c < l), "left the box: {x:?}");
        assert_eq!(vel(&sim, id), Vec3::zeros(), "velocities are kept");
    }
    // The run: energy can only be lost (e < 1), so the kinetic energy stays below the elastic
    // energy left by the relaxation, up to VV's per-contact error (ω₀Δt)²/4 of it; and no overlap
    // can exceed √(2 E_el / k_n) (all of it stored in one contact).
    let e_el = h.energy.elastic_normal;
    // Every overlap is now <= target r, and an equal sphere touches at most 12 others and 3 walls.
    let per_contact = 0.5 * mat.kn * (target * R).powi(2);
    assert!(e_el > 0.0 && e_el <= init.len() as f64 * (6.0 + 3.0) * per_contact);
    assert!(before.energy.elastic_normal > 1e5 * e_el);
    let m = mat.sphere_mass(R);
    let w = mat.contact_times(reduced_mass(m, m)).omega0 * 1e-6;
    let e_allowed = e_el * (1.0 + w * w / 4.0);
    let d_allowed = (2.0 * e_allowed / mat.kn).sqrt() / R;
    for _ in 0..40 {
        sim.step(50).unwrap();
        let h = sim.health();
        assert!(h.is_finite());
        let k = h.energy.kinetic_translational + h.energy.kinetic_rotational;
        assert!(k <= e_allowed, "kinetic energy {k:e} > released {e_el:e}");
        assert!(
            h.energy.total() <= e_allowed,
            "energy gained: {:e}",
            h.energy.total()
        );
        assert!(h.max_overlap_ratio <= d_allowed);
    }
}

#[test]
fn relaxation_that_cannot_converge_fails_and_changes_nothing() {
    // 27 spheres in a box of side 4 r, which holds 8 without overlap.
    let mut cfg = free_scene(paper(1e8, 0.5, 0.5), 1e-6);
    closed_box(&mut cfg, 4.0 * R);
    let mut sim = Simulation::new(cfg, 1).unwrap();
    let mut init = Vec::new();
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                init.push(ParticleInit::at_rest(
                    Vec3::new(1.0 + i as f64, 1.0 + j as f64, 1.0 + k as f64) * R,
                    R,
                ));
            }
        }
    }
    sim.add_particles_with(&init, OverlapPolicy::Allow).unwrap();
    let before = sim.particles().pos.clone();
    let err = sim.relax_overlaps(0.01, 200).unwrap_err();
    assert!(
        matches!(err, DemError::RelaxNotConverged { iterations: 200, target, .. } if target == 0.01),
        "{err:?}"
    );
    assert!(err.to_string().contains("did not converge"), "{err}");
    assert_eq!(sim.particles().pos, before);
    // Bad arguments name themselves.
    for bad in [f64::NAN, -0.1, f64::INFINITY] {
        let e = sim.relax_overlaps(bad, 10).unwrap_err().to_string();
        assert!(e.contains("relax_overlaps.max_overlap"), "{e}");
    }
}

#[test]
fn overlap_check_covers_walls_existing_particles_and_its_limit() {
    let mut cfg = free_scene(paper(1e8, 0.5, 0.5), 1e-6);
    cfg.walls.push(Wall::OrificePlate {
        z: 0.0,
        center_x: 0.0,
        center_y: 0.0,
        hole_radius: 2.0 * R,
    });
    let mut sim = Simulation::new(cfg, 1).unwrap();
    // 4 % into the plate, beside the hole: accepted; 6 %: refused, naming the wall.
    sim.add_particles(&[ParticleInit::at_rest(Vec3::new(5.0 * R, 0.0, 0.96 * R), R)])
        .unwrap();
    let e = sim
        .add_particles(&[ParticleInit::at_rest(Vec3::new(-5.0 * R, 0.0, 0.94 * R), R)])
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("particles[0] overlaps wall 0 (orifice plate)"),
        "{e}"
    );
    // A sphere 10 % into the one already there: named by id.
    let e = sim
        .add_particles(&[
            ParticleInit::at_rest(Vec3::new(0.0, 5.0 * R, 3.0 * R), R),
            ParticleInit::at_rest(Vec3::new(6.9 * R, 0.0, 0.96 * R), R),
        ])
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("particles[1] overlaps particle id 0 (already in the scene)"),
        "{e}"
    );
    // A looser limit admits it.
    sim.set_safeguards(Safeguards {
        max_initial_overlap: 0.2,
        ..Safeguards::default()
    })
    .unwrap();
    sim.add_particles(&[ParticleInit::at_rest(Vec3::new(6.9 * R, 0.0, 0.96 * R), R)])
        .unwrap();
    for bad in [f64::NAN, -1.0, f64::INFINITY] {
        let e = sim
            .set_safeguards(Safeguards {
                max_initial_overlap: bad,
                ..Safeguards::default()
            })
            .unwrap_err()
            .to_string();
        assert!(e.contains("safeguards.max_initial_overlap"), "{e}");
    }
    let e = sim
        .set_safeguards(Safeguards {
            health_interval: 0,
            ..Safeguards::default()
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("safeguards.health_interval"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// Long rest.
// ---------------------------------------------------------------------------------------------

#[test]
fn frictional_column_at_rest_does_not_creep_or_gain_energy() {
    // 15 spheres stacked in a zigzag in a tube of radius 1.5 r on a plane, friction 0.5 on every
    // contact (k_n = 1e5 N/m, e = 0.1, 50 steps per contact): a jammed column held partly by the
    // tube wall through the tangential springs (the floor carries ~80 % of the weight). After 4 s
    // of settling it is a damped linear elastic network around its equilibrium (all contacts
    // below the Coulomb cap), so over the next 4 s (80 000 steps) nothing may move by more than
    // 1e-3 of the elastic scale δ_s = m g / k_n (a lost or ratcheting tangential history lets the
    // column slide down the tube at once), the energy may not grow beyond its round-off
    // (ε per term of Σ m g z), and it ends at rest.
    let mat = paper(1e5, 0.1, 0.5);
    let m = mat.sphere_mass(R);
    let dt = mat.contact_times(reduced_mass(m, m)).t_c.unwrap() / 50.0;
    let mut cfg = common::scene(mat, dt);
    cfg.walls
        .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
    cfg.walls.push(Wall::Cylinder {
        center_x: 0.0,
        center_y: 0.0,
        radius: 1.5 * R,
    });
    let mut sim = Simulation::new(cfg, 1).unwrap();
    let n = 15;
    let init: Vec<_> = (0..n)
        .map(|k| {
            let x = if k % 2 == 0 { 0.5 * R } else { -0.5 * R };
            let z = R * (1.0 + 3f64.sqrt() * 1.02 * k as f64);
            ParticleInit::at_rest(Vec3::new(x, 0.0, z), R)
        })
        .collect();
    sim.add_particles(&init).unwrap();
    let per_s = (1.0 / dt).round() as u64;
    sim.step(4 * per_s).unwrap();
    let snap = |sim: &Simulation| (0..n as u32).map(|id| pos(sim, id)).collect::<Vec<_>>();
    let p0 = snap(&sim);
    let e0 = sim.energy().total();
    let com = |p: &[Vec3]| p.iter().sum::<Vec3>() / n as f64;
    let ds = m * G / mat.kn;
    let top = p0.iter().map(|x| x.z).fold(0.0, f64::max);
    assert!(
        top > 20.0 * R,
        "the column fell over (top at {:.1} r)",
        top / R
    );
    let wall_contacts = sim.contacts().iter().filter(|c| c.j == -2).count();
    assert!(
        wall_contacts >= n - 2,
        "not jammed: {wall_contacts} tube contacts"
    );
    // Evaluating E sums n gravitational terms and a few dozen contact terms: each evaluation is
    // off by at most (number of terms) ε Σ|terms|; two evaluations are compared.
    let e_parts = sim.energy();
    let terms = e_parts.gravitational.abs()
        + e_parts.elastic_normal
        + e_parts.elastic_tangential
        + e_parts.kinetic_translational
        + e_parts.kinetic_rotational;
    let count = (n + sim.contacts().len() + 5) as f64;
    let round_off = 2.0 * count * EPS * terms;
    for _ in 0..8 {
        sim.step(per_s / 2).unwrap();
        let p = snap(&sim);
        let moved = p
            .iter()
            .zip(&p0)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(moved <= 1e-3 * ds, "crept by {moved:e} m (δ_s = {ds:e} m)");
        let drift = com(&p) - com(&p0);
        assert!(
            drift.norm() <= 1e-3 * ds,
            "centre of mass drifted {drift:?}"
        );
        let e = sim.energy().total();
        assert!(e <= e0 + round_off, "energy grew by {:e} J", e - e0);
    }
    let (kt, kr) = sim.kinetic_energy();
    let elastic = sim.energy().elastic_normal;
    assert!(kt + kr <= 1e-12 * elastic, "not at rest: {:e} J", kt + kr);
}

// ---------------------------------------------------------------------------------------------
// Degenerate scenes.
// ---------------------------------------------------------------------------------------------

#[test]
fn an_empty_scene_steps_and_reports_nothing() {
    let mut cfg = common::scene(paper(1e8, 0.9, 0.5), 1e-6);
    cfg.walls = Wall::silo(10.0 * R, 2.0 * R);
    cfg.walls
        .push(Wall::plane(Vec3::new(0.0, 0.0, -1.0), Vec3::z()).unwrap());
    let mut sim = Simulation::new(cfg, 1).unwrap();
    sim.add_particles(&[]).unwrap();
    assert!(sim.time_step_verdict().unwrap().is_none());
    sim.step(100).unwrap();
    assert_eq!(sim.steps(), 100);
    assert!((sim.time() - 1e-4).abs() < 1e-18);
    assert_eq!(sim.energy().total(), 0.0);
    assert!(sim.contacts().is_empty());
    assert_eq!(sim.max_overlap_ratio(), 0.0);
    assert_eq!(sim.linear_momentum(), Vec3::zeros());
    let h = sim.health();
    assert_eq!(
        (h.particles, h.max_overlap_ratio, h.non_finite),
        (0, 0.0, None)
    );
    assert_eq!(h.energy.total(), 0.0);
    assert_eq!(sim.relax_overlaps(0.0, 10).unwrap().iterations, 0);
    let state = sim.state();
    let mut back = Simulation::from_state(sim.config().clone(), 1, &state).unwrap();
    back.step(10).unwrap();
}

#[test]
fn free_fall_is_exact_to_round_off() {
    // VV is exact for a constant force: x_N = x₀ + v₀t + ½ g t² with t = NΔt, in exact arithmetic.
    // Round-off: each of the two half kicks per step rounds v by ≤ ε/2 |v|, so after k steps the
    // velocity is off by ≤ k ε V (V = max |v|); each drift rounds x by ≤ ε/2 (|x| + |v|Δt) and
    // carries the velocity error: |Δx_N| ≤ ε (N X + V T) / 2 + Δt Σ_k k ε V ≤ ε (N X + V T N) per
    // component (X = max |x|, T = NΔt). A first-order integrator would be off by g Δt t / 2.
    let mut sim = Simulation::new(common::scene(paper(1e8, 0.9, 0.5), 5e-6), 1).unwrap();
    let (x0, v0) = (Vec3::new(0.1, -0.2, 1.0), Vec3::new(0.3, -0.2, 1.5));
    sim.add_particles(&[ParticleInit {
        velocity: v0,
        angular_velocity: Vec3::new(0.0, 7.0, 0.0),
        ..ParticleInit::at_rest(x0, R)
    }])
    .unwrap();
    let n = 100_000u64;
    sim.step(n).unwrap();
    let t = n as f64 * 5e-6;
    let g = Vec3::new(0.0, 0.0, -G);
    let x_exact = x0 + v0 * t + g * (0.5 * t * t);
    let v_exact = v0 + g * t;
    let (x, v) = (pos(&sim, 0), vel(&sim, 0));
    for k in 0..3 {
        let xmax = x0[k].abs().max(x_exact[k].abs()) + (v0[k] * t).abs();
        let vmax = v0[k].abs().max(v_exact[k].abs());
        let tol_x = EPS * (n as f64 * xmax + vmax * t * n as f64);
        let tol_v = EPS * n as f64 * (vmax + G * 5e-6);
        assert!(
            (x[k] - x_exact[k]).abs() <= tol_x,
            "x[{k}]: {} vs {}",
            x[k],
            x_exact[k]
        );
        assert!(
            (v[k] - v_exact[k]).abs() <= tol_v,
            "v[{k}]: {} vs {}",
            v[k],
            v_exact[k]
        );
        assert!(
            tol_x < 1e-3 * G * 5e-6 * t,
            "the bound would not catch a first-order error"
        );
    }
    // No torque, no change of spin.
    assert_eq!(omega(&sim, 0), Vec3::new(0.0, 7.0, 0.0));
}

// ---------------------------------------------------------------------------------------------
// Non-finite input and non-finite state.
// ---------------------------------------------------------------------------------------------

fn field_of(e: DemError) -> String {
    match e {
        DemError::InvalidInput { field, .. } => field,
        other => panic!("expected InvalidInput, got {other:?}"),
    }
}

#[test]
fn non_finite_input_is_refused_everywhere_with_the_field_name() {
    let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    let good = paper(1e8, 0.9, 0.5);
    let cfg = || {
        let mut c = common::scene(good, 1e-6);
        c.walls = Wall::silo(10.0 * R, 2.0 * R);
        c
    };
    // Material fields, dt, gravity, skin, at Simulation::new and set_material.
    for &x in &bad {
        let materials: [(&str, Material); 6] = [
            ("material.density", Material { density: x, ..good }),
            ("material.kn", Material { kn: x, ..good }),
            (
                "material.kt_over_kn",
                Material {
                    kt_over_kn: x,
                    ..good
                },
            ),
            (
                "material.restitution",
                Material {
                    restitution: x,
                    ..good
                },
            ),
            (
                "material.friction",
                Material {
                    friction: x,
                    ..good
                },
            ),
            (
                "material.gamma_t_over_gamma_n",
                Material {
                    gamma_t_over_gamma_n: x,
                    ..good
                },
            ),
        ];
        let mut sim = Simulation::new(cfg(), 1).unwrap();
        for (name, mat) in materials {
            let c = SceneConfig {
                material: mat,
                ..cfg()
            };
            assert_eq!(field_of(Simulation::new(c, 1).err().unwrap()), name);
            assert_eq!(field_of(sim.set_material(mat).unwrap_err()), name);
        }
        let c = SceneConfig { dt: x, ..cfg() };
        assert_eq!(field_of(Simulation::new(c, 1).err().unwrap()), "dt");
        for k in 0..3 {
            let mut c = cfg();
            c.gravity[k] = x;
            assert_eq!(
                field_of(Simulation::new(c, 1).err().unwrap()),
                format!("gravity[{k}]")
            );
        }
        let c = SceneConfig {
            skin_fraction: x,
            ..cfg()
        };
        assert_eq!(
            field_of(Simulation::new(c, 1).err().unwrap()),
            "skin_fraction"
        );
        // Wall parameters, at Simulation::new and set_walls.
        let walls: [(&str, Wall); 9] = [
            (
                "plane.point",
                Wall::Plane {
                    point: Vec3::new(0.0, x, 0.0),
                    normal: Vec3::z(),
                },
            ),
            (
                "plane.normal",
                Wall::Plane {
                    point: Vec3::zeros(),
                    normal: Vec3::new(x, 0.0, 1.0),
                },
            ),
            (
                "cylinder.center_x",
                Wall::Cylinder {
                    center_x: x,
                    center_y: 0.0,
                    radius: 1.0,
                },
            ),
            (
                "cylinder.center_y",
                Wall::Cylinder {
                    center_x: 0.0,
                    center_y: x,
                    radius: 1.0,
                },
            ),
            (
                "cylinder.radius",
                Wall::Cylinder {
                    center_x: 0.0,
                    center_y: 0.0,
                    radius: x,
                },
            ),
            (
                "orifice_plate.z",
                Wall::OrificePlate {
                    z: x,
                    center_x: 0.0,
                    center_y: 0.0,
                    hole_radius: 0.1,
                },
            ),
            (
                "orifice_plate.center_x",
                Wall::OrificePlate {
                    z: 0.0,
                    center_x: x,
                    center_y: 0.0,
                    hole_radius: 0.1,
                },
            ),
            (
                "orifice_plate.center_y",
                Wall::OrificePlate {
                    z: 0.0,
                    center_x: 0.0,
                    center_y: x,
                    hole_radius: 0.1,
                },
            ),
            (
                "orifice_plate.hole_radius",
                Wall::OrificePlate {
                    z: 0.0,
                    center_x: 0.0,
                    center_y: 0.0,
                    hole_radius: x,
                },
            ),
        ];
        for (name, wall) in walls {
            let mut c = cfg();
            c.walls.push(wall);
            assert_eq!(field_of(Simulation::new(c, 1).err().unwrap()), name);
            assert_eq!(field_of(sim.set_walls(vec![wall]).unwrap_err()), name);
        }
        assert_eq!(
            field_of(Wall::plane(Vec3::new(x, 0.0, 0.0), Vec3::z()).unwrap_err()),
            "plane.point"
        );
        assert_eq!(
            field_of(Wall::plane(Vec3::zeros(), Vec3::new(0.0, x, 1.0)).unwrap_err()),
            "plane.normal"
        );
    }

    // Particles: add_particles (nothing is added) and relocate.
    let mut sim = Simulation::new(cfg(), 1).unwrap();
    let ok = ParticleInit::at_rest(Vec3::new(0.0, 0.0, 3.0 * R), R);
    let id = sim.add_particles(&[ok]).unwrap()[0];
    let other = ParticleInit::at_rest(Vec3::new(0.0, 3.0 * R, 3.0 * R), R);
    for &x in &bad {
        let v = Vec3::new(0.0, x, 0.0);
        for (name, p) in [
            (
                "position",
                ParticleInit {
                    position: v,
                    ..other
                },
            ),
            (
                "velocity",
                ParticleInit {
                    velocity: v,
                    ..other
                },
            ),
            (
                "angular_velocity",
                ParticleInit {
                    angular_velocity: v,
                    ..other
                },
            ),
            ("radius", ParticleInit { radius: x, ..other }),
        ] {
            let e = sim.add_particles(&[other, p]).unwrap_err();
            assert_eq!(field_of(e), format!("particles[1].{name}"));
            assert_eq!(sim.particles().len(), 1);
        }
        assert_eq!(
            field_of(sim.relocate(id, v, Vec3::zeros()).unwrap_err()),
            "position"
        );
        assert_eq!(
            field_of(sim.relocate(id, ok.position, v).unwrap_err()),
            "velocity"
        );
    }
    // A finite radius whose mass overflows (or whose moment of inertia underflows).
    for r in [1e120, 1e-90] {
        let e = sim
            .add_particles(&[ParticleInit { radius: r, ..other }])
            .unwrap_err();
        assert_eq!(field_of(e), "particles[0].radius");
    }

    // Checkpoints: a non-finite or inconsistent state is refused when restored.
    sim.step(10).unwrap();
    let state = sim.state();
    let restore = |s: &EngineState| field_of(Simulation::from_state(cfg(), 1, s).err().unwrap());
    let mut s = state.clone();
    s.vel[0][2] = f64::NAN;
    assert_eq!(restore(&s), "checkpoint.vel[0]");
    let mut s = state.clone();
    s.pos[0][0] = f64::INFINITY;
    assert_eq!(restore(&s), "checkpoint.pos[0]");
    let mut s = state.clone();
    s.omega[0][1] = f64::NAN;
    assert_eq!(restore(&s), "checkpoint.omega[0]");
    let mut s = state.clone();
    s.radius[0] = f64::NAN;
    assert_eq!(restore(&s), "checkpoint.radius[0]");
    let mut s = state.clone();
    s.radius.push(R);
    assert_eq!(restore(&s), "checkpoint.radius");
    let mut s = state.clone();
    s.next_id = 0;
    assert_eq!(restore(&s), "checkpoint.id[0]");
    assert!(Simulation::from_state(cfg(), 1, &state).is_ok());
}

#[test]
fn a_nan_produced_during_a_run_stops_it_with_the_particle_and_step() {
    // A legitimate but absurd input: a sphere of radius 2 m spinning at 1e308 rad/s, touching a
    // frictional plane. Its surface speed ω r overflows, ω r × n has an ∞·0 = NaN component, and
    // the first force evaluation is NaN; positions then are NaN without an infinite displacement,
    // so no rebuild is forced: the periodic scan finds it at the first multiple of
    // health_interval.
    let mut cfg = common::scene(paper(1e8, 0.9, 0.5), 1e-3);
    cfg.walls
        .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
    let mut sim = Simulation::new(cfg, 1).unwrap();
    sim.set_safeguards(Safeguards {
        health_interval: 7,
        ..Safeguards::default()
    })
    .unwrap();
    let r = 2.0;
    let ids = sim
        .add_particles(&[
            ParticleInit::at_rest(Vec3::new(10.0, 0.0, 0.5), 0.5),
            ParticleInit {
                angular_velocity: Vec3::new(1e308, 0.0, 0.0),
                ..ParticleInit::at_rest(Vec3::new(0.0, 0.0, 0.999 * r), r)
            },
        ])
        .unwrap();
    sim.step(3).unwrap();
    let err = sim.step(100).unwrap_err();
    assert_eq!(
        err,
        DemError::NonFinite {
            step: 7,
            id: ids[1],
            quantity: "position".into()
        }
    );
    assert_eq!(
        err.to_string(),
        "non-finite position of particle id 1 at step 7"
    );
    assert_eq!(sim.steps(), 7, "the state is left where it was found");
    let h = sim.health();
    assert_eq!(
        h.non_finite.map(|b| (b.id, b.quantity)),
        Some((ids[1], "position"))
    );
    assert!(pos(&sim, ids[0]).iter().all(|c| c.is_finite()));
    // Stepping again fails at once, without advancing.
    assert_eq!(sim.step(1).unwrap_err(), err);
    assert_eq!(sim.steps(), 7);
    // relax_overlaps refuses a non-finite state too.
    assert!(matches!(
        sim.relax_overlaps(0.01, 10),
        Err(DemError::NonFinite { .. })
    ));
}

#[test]
fn an_infinite_position_is_caught_in_the_step_it_appears() {
    // Gravity 1e306 m/s² is finite, but the weight of a 3.9 t sphere overflows: its velocity and
    // position become infinite in the first drift, which forces a neighbour-list rebuild; the scan
    // before the rebuild stops the step (a grid over an infinite extent used to loop forever).
    let mut cfg = common::scene(paper(1e8, 0.9, 0.5), 5e-6);
    cfg.gravity = Vec3::new(0.0, 0.0, -1e306);
    let mut sim = Simulation::new(cfg, 1).unwrap();
    let ids = sim
        .add_particles(&[
            ParticleInit::at_rest(Vec3::zeros(), R),
            ParticleInit::at_rest(Vec3::new(5.0, 0.0, 0.0), 0.5),
        ])
        .unwrap();
    let err = sim.step(10).unwrap_err();
    assert_eq!(
        err,
        DemError::NonFinite {
            step: 1,
            id: ids[1],
            quantity: "position".into()
        }
    );
    assert_eq!(sim.steps(), 1);
    assert!(!sim.health().is_finite());
    // The cell grid itself copes with infinite and NaN positions.
    let pos = vec![
        Vec3::zeros(),
        Vec3::new(0.0, 0.0, f64::NEG_INFINITY),
        Vec3::new(f64::NAN, 0.0, 0.0),
        Vec3::new(1.5 * R, 0.0, 0.0),
    ];
    let radius = vec![R; 4];
    let grid = CellGrid::build(&pos, 2.2 * R);
    let list = NeighborList::build(&pos, &radius, 0.2 * R, &grid);
    assert_eq!(list.len(), 1);
    let grid = CellGrid::build(&[Vec3::repeat(-f64::MAX), Vec3::repeat(f64::MAX)], 1.0);
    assert_eq!(grid.dims, [1, 1, 1]);
}
