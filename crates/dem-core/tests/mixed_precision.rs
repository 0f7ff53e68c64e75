//! The mixed-precision pair kernel (`dem_core::precision`) against the f64 kernel on single
//! contacts, with tolerances derived from f32's unit roundoff u = 2⁻²⁴.
//!
//! **Per evaluation.** The mixed kernel rounds the pair-relative inputs formed in f64 (d, |d|, δ,
//! the two relative velocities, the history; one rounding each), the parameters (k_n, k_t, γ_n,
//! γ_t, μ, Δt; one each) and then evaluates the law in f32: n = d/|d| (two roundings per
//! component), dot products of length 3 (γ₃ ≈ 3u relative to Σ|aᵢbᵢ|), the spring and dashpot
//! products and their difference, the Coulomb cap (a square root and a division) and the force
//! n·F_n + F_t. Counting every rounding once gives fewer than K = 32 of them on any path through
//! the law, each of at most u relative to the largest term it touches, so one evaluation's force
//! differs from f64's by at most K u F_s, with F_s = k_n|δ| + γ_n|δ̇| + k_t|ξ| + γ_t|v_t| the sum of
//! the magnitudes of the law's terms.
//!
//! **Over a contact.** Positions, velocities and the integrator stay f64, so the rounding enters
//! the motion only as a force error ΔF_n at each step. The contact is a linear oscillator whose
//! energy norm (|Δv|² + ω₀²|Δx|²)^½ does not grow (it decays with damping), so the relative
//! velocity after the contact differs by at most Σ_n |ΔF_n| Δt / m_eff ≤ K u Σ_n F_s,n Δt / m_eff.
//! For a head-on impact at speed v₀, ∫ k_n δ dt = (1 + e) m_eff v₀ unclipped (the dashpot's
//! integral γ[δ] vanishes between touch and release), at most (2 + 2ζ) m_eff v₀ clipped (it
//! releases at δ_r ≤ δ_max ≤ v₀/ω₀), and ∫ γ_n |δ̇| dt ≤ 2 γ_n δ_max ≤ 4ζ m_eff v₀ (γ_n = 2ζ m_eff ω₀).
//! Hence |e_mixed − e_f64| ≤ K u (2 + 6ζ). Contact detection is f64 in both kernels, so the steps
//! in contact agree, up to one where the release falls within the perturbation of a step's end.
//!
//! **History.** The tangential elongation ξ is advanced in f32 every step (ξ ← rot(ξ) + v_t Δt,
//! then rounded on the way to storage), so its error grows by at most 2u|ξ| a step: 2 N_c u |ξ|max
//! after N_c = t_c/Δt steps, a spring-force error of 2 N_c u k_t|ξ|max on top of the per-step K u.
//! A sticking contact's tangential impulse ∫|F_t| dt is that of half an oscillation of the
//! tangential spring, 2 m_t u₀ ≤ 2 m_eff v₀ here, so its velocities differ by at most
//! u [(K + 2N_c) · 2 + K (2 + 6ζ)] v₀.
//!
//! **Sliding.** While the Coulomb cap holds, F_t = μ F_n n_t per step in either kernel: in f32 the
//! cap's square root, division and product add at most 4 roundings to those of F_n, so the
//! tangential impulse is μ times the normal one to (1 ± K u) in mixed precision. Both kernels see
//! the same slight turn of the normal during the contact, so the ratio J_t/(μ J_n) measured along
//! fixed axes agrees between them to within 2 K u.

mod common;
use common::*;
use dem_core::material::reduced_mass;
use dem_core::{ParticleInit, Precision, Simulation, Vec3};

/// f32's unit roundoff, 2⁻²⁴.
const U: f64 = f32::EPSILON as f64 / 2.0;
/// Roundings per evaluation of the law (module documentation).
const K: f64 = 32.0;
const DT: f64 = 1e-6;

/// The bound on |e_mixed − e_f64| of a head-on impact with damping ratio `zeta`.
fn restitution_bound(zeta: f64) -> f64 {
    K * U * (2.0 + 6.0 * zeta)
}

#[test]
fn head_on_restitution_and_duration_agree_with_f64_within_the_f32_bound() {
    let mut any_differs = false;
    for clip in [false, true] {
        for e in [0.1, 0.5, 0.9, 1.0] {
            let mat = material(e, 0.5, clip);
            let m = mat.sphere_mass(R);
            let zeta = mat.contact_times(reduced_mass(m, m)).zeta;
            for dt in [DT, DT / 4.0] {
                let a = head_on_in(Precision::F64, mat, dt, 1.0, false);
                let b = head_on_in(Precision::Mixed, mat, dt, 1.0, false);
                let bound = restitution_bound(zeta);
                assert!(
                    (b.e - a.e).abs() <= bound,
                    "e={e} clip={clip} dt={dt:e}: mixed {} vs f64 {} (bound {bound:e})",
                    b.e,
                    a.e
                );
                assert!(
                    a.steps_in_contact.abs_diff(b.steps_in_contact) <= 1,
                    "e={e} clip={clip}: {} vs {} steps in contact",
                    b.steps_in_contact,
                    a.steps_in_contact
                );
                any_differs |= b.e != a.e;
            }
        }
    }
    assert!(
        any_differs,
        "the mixed kernel gave f64's bits in every case"
    );
}

/// The frictionless elastic collision: kinetic energy is conserved to the f64 scheme's error, and
/// mixed precision adds at most 2 K u (2 + 6ζ) to the energy ratio e² (ζ = 0 here).
#[test]
fn frictionless_elastic_collision_keeps_its_energy() {
    let mat = material(1.0, 0.0, false);
    let a = head_on_in(Precision::F64, mat, DT, 1.0, false);
    let b = head_on_in(Precision::Mixed, mat, DT, 1.0, false);
    let bound = 2.0 * restitution_bound(0.0);
    assert!(
        (b.e * b.e - a.e * a.e).abs() <= bound,
        "energy ratio: mixed {} vs f64 {} (bound {bound:e})",
        b.e * b.e,
        a.e * a.e
    );
}

/// Two equal spheres meet with relative normal speed `vn` and relative tangential speed `vt`
/// (along y), without spin. Returns the state of the first after the contact: velocity, angular
/// velocity, and the number of steps in contact.
fn oblique_pair(
    precision: Precision,
    e: f64,
    mu: f64,
    clip: bool,
    vn: f64,
    vt: f64,
) -> (Vec3, Vec3, u64) {
    let mut cfg = free_scene(material(e, mu, clip), DT);
    cfg.precision = precision;
    let mut sim = Simulation::new(cfg, 1).unwrap();
    // The surfaces start 1.3 vn Δt apart, so that the springs start at a fraction of a step.
    let half_gap = 0.65 * vn * DT;
    let ids = sim
        .add_particles(&[
            ParticleInit {
                velocity: Vec3::new(0.5 * vn, 0.5 * vt, 0.0),
                ..ParticleInit::at_rest(Vec3::new(-R - half_gap, 0.0, 0.0), R)
            },
            ParticleInit {
                velocity: Vec3::new(-0.5 * vn, -0.5 * vt, 0.0),
                ..ParticleInit::at_rest(Vec3::new(R + half_gap, 0.0, 0.0), R)
            },
        ])
        .unwrap();
    let (a, b) = (ids[0], ids[1]);
    let (mut touched, mut steps, mut apart) = (false, 0, 0);
    for _ in 0..100_000 {
        sim.step(1).unwrap();
        if (pos(&sim, a) - pos(&sim, b)).norm() < 2.0 * R {
            touched = true;
            steps += 1;
        } else if touched {
            apart += 1;
            if apart == 2 {
                break;
            }
        }
    }
    assert!(touched);
    (vel(&sim, a), omega(&sim, a), steps)
}

#[test]
fn gross_sliding_transmits_mu_times_the_normal_impulse() {
    let (e, mu, vn) = (0.9, 0.3, 1.0);
    for psi in [4.0, 8.0] {
        let vt = psi * vn;
        let ratio = |p: Precision| {
            let (v, w, _) = oblique_pair(p, e, mu, true, vn, vt);
            // Impulses on the first sphere, per unit mass: normal −Δv_x, tangential −Δv_y.
            let (jn, jt) = (0.5 * vn - v.x, 0.5 * vt - v.y);
            assert!(w.z.abs() > 0.0, "no spin: the contact did not slide");
            jt / (mu * jn)
        };
        let (a, b) = (ratio(Precision::F64), ratio(Precision::Mixed));
        let bound = 2.0 * K * U;
        assert!(
            (b - a).abs() <= bound,
            "psi={psi}: J_t/(μ J_n) mixed {b} vs f64 {a} (bound {bound:e})"
        );
    }
}

#[test]
fn sticking_contact_agrees_with_f64_within_the_history_bound() {
    let (mu, vn) = (0.5, 1.0);
    let mat = material(1.0, mu, false);
    let m = mat.sphere_mass(R);
    let tc = mat.contact_times(reduced_mass(m, m)).t_c.unwrap();
    let nc = tc / DT;
    let bound = U * ((K + 2.0 * nc) * 2.0 + K * 2.0);
    for psi in [0.1, 0.5, 1.0] {
        let vt = psi * vn;
        let (va, wa, na) = oblique_pair(Precision::F64, 1.0, mu, false, vn, vt);
        let (vb, wb, nb) = oblique_pair(Precision::Mixed, 1.0, mu, false, vn, vt);
        assert!(na.abs_diff(nb) <= 1, "{na} vs {nb} steps in contact");
        let rel = (vn * vn + vt * vt).sqrt();
        let dv = (vb - va).norm() / rel;
        let dw = R * (wb - wa).norm() / rel;
        assert!(
            dv <= bound && dw <= bound,
            "psi={psi}: |Δv|/v₀ = {dv:e}, r|Δω|/v₀ = {dw:e} (bound {bound:e}, N_c = {nc:.1})"
        );
    }
}
