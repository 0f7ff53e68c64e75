//! Head-on impacts: measured restitution and contact duration against the linear
//! spring–dashpot solution (docs/physics.md, the paper scene), and their second order in Δt.
//!
//! Tolerances: the error expansion of the discrete contact (`common::contact_model`). Units 1/ω₀,
//! w = ω₀Δt, q = √(1 − ζ²), the contact δ'' + 2ζδ' + δ = 0 (`dem_core::contact::normal` gives the
//! scheme). Between its opening and closing steps the discrete contact is exactly the linear
//! recurrence x_{n+1} − 2x_n + x_{n−1} + w² x_n + ζw(3x_n − 4x_{n−1} + x_{n−2}) = 0 (the dashpot's
//! extrapolated velocity is (3x_n − 4x_{n−1} + x_{n−2})/2Δt whatever the forces before), so:
//!
//! * **Bulk.** Its samples are those of a damped sinusoid X with the physical root
//!   λ = e^{s_d w} of λ³ + (w² + 3ζw − 2)λ² + (1 − 4ζw)λ + ζw, plus a parasitic mode (λ ≈ −ζw) that
//!   dies within a few steps. Expanding, s_d = −ζ + iq + c₃w² + c₄w³ with
//!   c₃ = [ζ(10ζ² − 3)/6] + i(40ζ⁴ − 32ζ² + 1)/(24q) and c₄ = ζ²(2ζ² − 1) + iζ(8ζ⁴ − 8ζ² + 1)/(4q),
//!   so X alone would give ln e = −π Re/Im = ln e + πζ(20ζ² − 11)w²/(24q³) + πζ²(4ζ² − 3)w³/(4q³)
//!   and a duration π/Im s_d = t_c[1 − (40ζ⁴ − 32ζ² + 1)w²/(24q²)]. The tests take the exact root
//!   (near ζ = 1 the series is one in w/q²).
//! * **Opening.** The bodies arrive at speed u, touching a fraction f of a step before the first
//!   step in contact, whose dashpot carries the weight ½ + f; projecting the recurrence's state
//!   after that step on the physical mode (the left eigenvector of its companion matrix) and
//!   expanding, the slope of X at its zero is Ẋ₀/u = 1 + I₂(f)w² + I₃(f)w³ with
//!   I₂ = (3f² − 3f + 1 − 10ζ²)/6, I₃ = ζ(4f³ − f)/6 + ζ/2 − 2ζ³, and that zero lies ζf²w² before
//!   the touch.
//! * **Closing.** The last samples are X's; with the zero of X a fraction g of a step after the
//!   last step in contact, the closing step (weight g − ½) leaves v_out/Ẋ_z = 1 + O₂(g)w² + O₃(g)w³,
//!   O₂ = −(3g² − 3g + 1 + 8ζ² − 12gζ²)/6, O₃ = −ζ(2g³ + 3g² − 2g − ζ²(12g² − 4g + 2))/6. Clipped,
//!   the force goes to zero continuously at the release X + 2ζẊ = 0 and, with g the release's
//!   phase, v_out/Ẋ_r = 1 − (3g² − 3g + 1)w²/6 − ζg(g − 1)(2g − 1)w³/6; the bulk is then the clipped
//!   restitution of the root s_d (the discrete release differs from X's by O(w²) in time, where
//!   the force vanishes: O(w⁴) in velocity).
//!
//! Hence ln(e_measured/e) = [bulk] + (I₂ + O₂)w² + (I₃ + O₃)w³ + O(w⁴). The start fixes f; g
//! follows from f and t_c/Δt, so the tolerance maximises over both independently, and allows the
//! O(w⁴) rest as w times the bound. (Checked against a model of the scheme for ζ ∈ [0, 0.975] at
//! every accepted Δt, both laws: the worst case over 48 touch phases never exceeded the bound
//! before that allowance.) For e = 1 all terms but I₂ + O₂ = ((f² − f) − (g² − g))/2 vanish and
//! the symmetric impact (g ≈ 1 − f) is of third order.
//!
//! Order: at Δt = t_c/s and t_c/2s (s = 80, 160, 320) (clipped: t_r/s, the release time in whole steps) each touch
//! phase has, to leading order, the same end phase at both steps, so the worst case over phases
//! is W = A w² + B w³ with |B| ≤ max|I₃ + O₃| and W(w)/W(w/2) = 4(1 + r)/(1 + r/2), r = Bw/A.
//! The end phase drifts between the two steps by δg = |Δt_c|/Δt (the bulk's duration error,
//! above), which moves A by at most δg max|∂(I₂ + O₂)/∂g| = δg (½ + 2ζ²) (clipped ½). With
//! ρ = (w max|I₃ + O₃| + δg(½ + 2ζ²))/A the ratio is at least 4(1 − ρ)/(1 + ρ/2).
//!
//! The contact duration counted in whole steps differs from the discrete one by less than a step.

mod common;
use common::contact_model::*;
use common::*;
use dem_core::material::reduced_mass;
use dem_core::Material;
use std::f64::consts::PI;

const DT: f64 = 1e-6;
const V0: f64 = 1.0;

/// The restitution, reduced mass and contact times of a head-on impact of `mat`.
fn setup(mat: Material, wall: bool) -> (f64, dem_core::material::ContactTimes) {
    let m = mat.sphere_mass(R);
    let m_eff = if wall { m } else { reduced_mass(m, m) };
    (m_eff, mat.contact_times(m_eff))
}

fn check(e: f64, clip: bool, wall: bool) {
    let mat = material(e, 0.5, clip);
    let (_, ct) = setup(mat, wall);
    let expected = exact_restitution(ct.zeta, clip);
    for dt in [DT, DT / 4.0] {
        let w = ct.omega0 * dt;
        let imp = head_on(mat, dt, V0, wall);
        let tol = restitution_tolerance(ct.zeta, w, clip);
        assert!(
            (imp.e - expected).abs() <= tol,
            "e={e} clip={clip} wall={wall} dt={dt:e}: measured {} expected {expected} (tol {tol:e})",
            imp.e
        );
        if !clip || e == 1.0 {
            let tc = ct.t_c.unwrap();
            let duration = imp.steps_in_contact as f64 * dt;
            let tol = dt * (1.0 + 1e-6) + duration_bound(ct.zeta, w) * tc;
            assert!(
                (duration - tc).abs() <= tol,
                "e={e} wall={wall}: contact lasted {duration:e} s, t_c = {tc:e} s (tol {tol:e})"
            );
        }
        // Peak overlap of the undamped oscillator bounds the damped one: δ_max ≤ v₀/ω₀.
        assert!(imp.max_overlap <= V0 / ct.omega0 * (1.0 + 1e-3));
    }
    if clip && e < 1.0 {
        assert!(
            expected > e,
            "clipping must raise the restitution ({expected} vs {e})"
        );
    }
}

#[test]
fn particle_particle_unclipped() {
    for e in [0.1, 0.5, 0.9, 1.0] {
        check(e, false, false);
    }
}

#[test]
fn particle_particle_clipped() {
    for e in [0.1, 0.5, 0.9, 1.0] {
        check(e, true, false);
    }
}

#[test]
fn particle_wall_unclipped() {
    for e in [0.1, 0.5, 0.9, 1.0] {
        check(e, false, true);
    }
}

#[test]
fn particle_wall_clipped() {
    for e in [0.1, 0.5, 0.9, 1.0] {
        check(e, true, true);
    }
}

/// A head-on impact of spheres of radius R and R/2 (mass ratio 8): the damping is set per pair
/// from the reduced mass (the engine's per-slot γ_n, used when the masses differ), so the
/// restitution is the target's, within the same discretisation bound at that pair's ω₀Δt.
#[test]
fn unequal_spheres_get_the_restitution_of_their_reduced_mass() {
    use dem_core::ParticleInit;
    for (e, clip) in [(0.5, false), (0.9, false), (0.5, true)] {
        let mat = material(e, 0.5, clip);
        let (r1, r2) = (R, 0.5 * R);
        let (m1, m2) = (mat.sphere_mass(r1), mat.sphere_mass(r2));
        let ct = mat.contact_times(reduced_mass(m1, m2));
        // Zero total momentum: u1 m1 = u2 m2, u1 + u2 = V0.
        let (u1, u2) = (V0 * m2 / (m1 + m2), V0 * m1 / (m1 + m2));
        let gap = V0 * DT + 2e-9;
        let mut sim = dem_core::Simulation::new(free_scene(mat, DT), 1).unwrap();
        let ids = sim
            .add_particles(&[
                ParticleInit {
                    velocity: dem_core::Vec3::new(u1, 0.0, 0.0),
                    ..ParticleInit::at_rest(dem_core::Vec3::new(-r1 - 0.5 * gap, 0.0, 0.0), r1)
                },
                ParticleInit {
                    velocity: dem_core::Vec3::new(-u2, 0.0, 0.0),
                    ..ParticleInit::at_rest(dem_core::Vec3::new(r2 + 0.5 * gap, 0.0, 0.0), r2)
                },
            ])
            .unwrap();
        let (a, b) = (ids[0], ids[1]);
        let (mut touched, mut apart) = (false, 0);
        while apart < 2 {
            sim.step(1).unwrap();
            if r1 + r2 - (pos(&sim, a) - pos(&sim, b)).norm() > 0.0 {
                touched = true;
            } else if touched {
                apart += 1;
            }
        }
        let measured = -(vel(&sim, a).x - vel(&sim, b).x) / V0;
        let expected = exact_restitution(ct.zeta, clip);
        let tol = restitution_tolerance(ct.zeta, ct.omega0 * DT, clip);
        assert!(
            (measured - expected).abs() <= tol,
            "e={e} clip={clip}: measured {measured}, expected {expected} (tol {tol:e})"
        );
    }
}

#[test]
fn paper_contact_lasts_77_steps() {
    let imp = head_on(material(0.9, 0.5, false), DT, V0, false);
    assert!(
        (76..=78).contains(&imp.steps_in_contact),
        "{}",
        imp.steps_in_contact
    );
}

#[test]
fn targets_at_coarse_steps() {
    // e = 0.15 at the paper's 77 steps per contact (ω₀Δt = 0.048): the bound is 0.36 %.
    let mat = material(0.15, 0.5, false);
    let (_, ct) = setup(mat, false);
    let dt = ct.t_c.unwrap() / 77.0;
    let imp = head_on(mat, dt, V0, false);
    let tol = restitution_tolerance(ct.zeta, ct.omega0 * dt, false);
    assert!(tol < 0.01 * 0.15, "bound {tol:e}");
    assert!((imp.e - 0.15).abs() <= tol, "{} (tol {tol:e})", imp.e);
    // e = 0.9 at 20 steps per contact (ω₀Δt = 0.16): within 0.3 % at every touch phase (the
    // bound, which takes the phases of touch and end as independent, is 0.5 %; the worst case
    // over the phases is 0.15 %).
    let mat = material(0.9, 0.5, false);
    let (_, ct) = setup(mat, false);
    let dt = ct.t_c.unwrap() / 20.0;
    let tol = restitution_tolerance(ct.zeta, ct.omega0 * dt, false);
    for k in 0..16 {
        let imp = head_on_at(mat, dt, V0, false, (k as f64 + 0.5) / 16.0);
        assert!((imp.e - 0.9).abs() <= tol, "{} (tol {tol:e})", imp.e);
        assert!((imp.e - 0.9).abs() <= 0.003 * 0.9, "{}", imp.e);
    }
}

/// Largest |I₃ + O₃| over both phases, and the bound on |∂(I₂ + O₂)/∂g|.
fn third_order_and_slope(zeta: f64, clip: bool) -> (f64, f64) {
    let n = 200;
    let mut c3 = 0.0f64;
    for i in 0..=n {
        let (_, o3) = opening_terms(zeta, i as f64 / n as f64);
        for j in 0..=n {
            let (_, e3) = closing_terms(zeta, j as f64 / n as f64, clip);
            c3 = c3.max((o3 + e3).abs());
        }
    }
    (c3, if clip { 0.5 } else { 0.5 + 2.0 * zeta * zeta })
}

/// Worst |ln(e_measured/e)| over `phases` touch phases.
fn worst_over_phases(mat: Material, dt: f64, wall: bool, expected: f64, phases: usize) -> f64 {
    (0..phases)
        .map(|k| {
            let imp = head_on_at(mat, dt, V0, wall, (k as f64 + 0.5) / phases as f64);
            (imp.e / expected).ln().abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn restitution_error_falls_as_dt_squared() {
    for (clip, wall) in [(false, false), (false, true), (true, false), (true, true)] {
        for e in [0.15, 0.5, 0.9] {
            // Friction plays no part in a head-on impact (and its time-step check is left out).
            let mat = material(e, 0.0, clip);
            let (_, ct) = setup(mat, wall);
            let (zeta, q) = (ct.zeta, (1.0 - ct.zeta * ct.zeta).sqrt());
            // Duration of the force in units of 1/ω₀: t_c, or the release of a clipped contact.
            let span = if clip {
                clipped_release(zeta, 1.0, zeta).1
            } else {
                PI / q
            };
            let expected = exact_restitution(zeta, clip);
            let (c3, slope) = third_order_and_slope(zeta, clip);
            let mut last: Option<(f64, f64)> = None;
            for s in [80.0, 160.0, 320.0] {
                let w = span / s;
                let dt = w / ct.omega0;
                let worst = worst_over_phases(mat, dt, wall, expected, 16);
                assert!(worst <= ln_restitution_bound(zeta, w, clip));
                if let Some((w0, worst0)) = last {
                    let (b, wd) = discrete_root(zeta, w0).unwrap();
                    let discrete_span = if clip {
                        clipped_release(b, b * b + wd * wd, zeta).1
                    } else {
                        PI / wd
                    };
                    let drift = (discrete_span - span).abs() / w0;
                    let a = worst0 / (w0 * w0);
                    let rho = (w0 * c3 + drift * slope) / a;
                    let min_ratio = 4.0 * (1.0 - rho) / (1.0 + 0.5 * rho);
                    assert!(min_ratio >= 3.5, "e={e} clip={clip}: margin {min_ratio}");
                    let ratio = worst0 / worst;
                    assert!(
                        ratio >= min_ratio,
                        "e={e} clip={clip} wall={wall} s={s}: error fell by {ratio} (at least {min_ratio})"
                    );
                }
                last = Some((w, worst));
            }
        }
    }
}
