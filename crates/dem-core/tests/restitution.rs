//! Head-on impacts: measured restitution and contact duration against the linear
//! spring–dashpot solution (SPEC.md §1).
//!
//! Tolerances. The spring force is continuous at first touch but the dashpot force jumps from 0 to
//! γ_n v₀; velocity Verlet samples that jump somewhere inside one step, so the impulse is wrong by
//! at most γ_n v₀ Δt/2 on entry and γ_n e v₀ Δt/2 on exit, i.e.
//! |Δe| ≤ (1 + e) γ_n Δt / (2 m_eff). The smooth part of the motion is second order, with a
//! relative error of order (ω₀Δt)²; we allow 2(ω₀Δt)² for it. The contact duration counted in
//! whole steps differs from t_c by less than one step, plus one first-order effect: the dashpot is
//! evaluated with the half-step velocity v(t−Δt/2) = v(t) − a Δt/2, which acts as an effective mass
//! m_eff − γ_nΔt/2 and shifts ω_d by the relative amount (γ_nΔt/4m_eff)(1 − 2ζ²)/(1 − ζ²).

mod common;
use common::*;
use dem_core::material::reduced_mass;
use std::f64::consts::PI;

const DT: f64 = 1e-6;
const V0: f64 = 1.0;

fn bound(e: f64, gamma: f64, m_eff: f64, omega0: f64, dt: f64) -> f64 {
    (1.0 + e) * gamma * dt / (2.0 * m_eff) + 2.0 * (omega0 * dt).powi(2)
}

/// Restitution of a clipped contact: the force k δ + γ δ̇ of the damped oscillation
/// δ(t) = (v₀/ω_d) e^{−βt} sin ω_d t first vanishes at θ = ω_d t* = π − atan(γ ω_d/(k − γβ)); after that
/// the bodies separate at constant speed, so e = −δ̇(t*)/v₀ = −e^{−βt*}(cos θ − (β/ω_d) sin θ).
/// It exceeds the unclipped e because the attractive end of the contact is cut off.
fn clipped_restitution(kn: f64, gamma: f64, m_eff: f64) -> f64 {
    let beta = gamma / (2.0 * m_eff);
    let wd = (kn / m_eff - beta * beta).sqrt();
    let theta = PI - (gamma * wd / (kn - gamma * beta)).atan();
    let t = theta / wd;
    -(-beta * t).exp() * (theta.cos() - beta / wd * theta.sin())
}

fn check(e: f64, clip: bool, wall: bool) {
    let mat = material(e, 0.5, clip);
    let m = mat.sphere_mass(R);
    let m_eff = if wall { m } else { reduced_mass(m, m) };
    let ct = mat.contact_times(m_eff);
    let expected = if clip && e < 1.0 {
        clipped_restitution(mat.kn, ct.gamma_n, m_eff)
    } else {
        e
    };
    let imp = head_on(mat, DT, V0, wall);
    let tol = bound(e, ct.gamma_n, m_eff, ct.omega0, DT);
    assert!(
        (imp.e - expected).abs() <= tol,
        "e={e} clip={clip} wall={wall}: measured {} expected {expected} (tol {tol:e})",
        imp.e
    );
    // Halving the step twice must shrink the error (first order in Δt from the dashpot jump).
    let fine = head_on(mat, DT / 4.0, V0, wall);
    let tol_fine = bound(e, ct.gamma_n, m_eff, ct.omega0, DT / 4.0);
    assert!(
        (fine.e - expected).abs() <= tol_fine,
        "fine e={e}: {} vs {expected} (tol {tol_fine:e})",
        fine.e
    );
    if !clip || e == 1.0 {
        let tc = ct.t_c.unwrap();
        let duration = imp.steps_in_contact as f64 * DT;
        let z2 = ct.zeta * ct.zeta;
        let lag = ct.gamma_n * DT / (4.0 * m_eff) * (1.0 - 2.0 * z2).abs() / (1.0 - z2);
        assert!(
            (duration - tc).abs()
                <= DT * (1.0 + 1e-6) + (lag + 2.0 * (ct.omega0 * DT).powi(2)) * tc,
            "e={e} wall={wall}: contact lasted {duration:e} s, t_c = {tc:e} s"
        );
    }
    if clip && e < 1.0 {
        assert!(
            expected > e,
            "clipping must raise the restitution ({expected} vs {e})"
        );
    }
    // Peak overlap of the undamped oscillator bounds the damped one: δ_max ≤ v₀/ω₀.
    assert!(imp.max_overlap <= V0 / ct.omega0 * (1.0 + 1e-3));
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

#[test]
fn paper_contact_lasts_77_steps() {
    let imp = head_on(material(0.9, 0.5, false), DT, V0, false);
    assert!(
        (76..=78).contains(&imp.steps_in_contact),
        "{}",
        imp.steps_in_contact
    );
}
