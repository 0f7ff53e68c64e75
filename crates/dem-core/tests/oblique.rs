//! Oblique sphere–wall impacts with friction (Chung & Ooi 2011, test 4 style): a sphere without
//! spin hits a plane with normal speed v_n and tangential speed v_t, ψ = v_t/v_n.
//!
//! Gross sliding (ψ > (7/2) μ (1 + e)): the Coulomb cap holds during the whole contact, so the
//! tangential impulse is μ times the normal impulse m v_n (1 + e) and rigid-body theory gives
//! v_t'/v_t = 1 − μ(1 + e)/ψ and ω' r / v_n = (5/2) μ (1 + e). The normal force is clipped here so
//! that it never pulls (an attractive normal force would switch friction off for part of the
//! contact); in discrete form J_t = μ Σ F_n Δt = μ J_n exactly, so the tolerance is round-off.
//!
//! Sticking (undamped, e = 1): with k_t/k_n = 2/7 and the sphere's tangential effective mass
//! 2m/7 the tangential spring oscillates at ω₀, exactly like the normal one, so |F_t|/F_n stays
//! (2/7) ψ < μ and at the end of the contact the contact-point velocity is reversed, u' = −u₀.
//! Hence v_t' = (3/7) v_t and ω' r = (10/7) v_t. Both springs are advanced by the same second-order
//! leap-frog, so what remains is the O((ω₀Δt)²) integration error; the impact starts at a fraction
//! of a step so that the springs start out of phase, and we allow |Δu/u₀| ≤ (ω₀Δt)².

mod common;
use common::*;
use dem_core::{ParticleInit, Simulation, Vec3, Wall};

const DT: f64 = 1e-6;

/// Returns (v_t', ω_y', v_n') after an impact with normal speed `vn` and tangential speed `vt`.
fn impact(e: f64, mu: f64, clip: bool, vn: f64, vt: f64) -> (f64, f64, f64) {
    let mut cfg = free_scene(material(e, mu, clip), DT);
    cfg.walls
        .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
    let mut sim = Simulation::new(cfg, 1).unwrap();
    let id = sim
        .add_particles(&[ParticleInit {
            velocity: Vec3::new(vt, 0.0, -vn),
            ..ParticleInit::at_rest(Vec3::new(0.0, 0.0, R + 0.3 * vn * DT), R)
        }])
        .unwrap()[0];
    let mut touched = false;
    for _ in 0..100_000 {
        sim.step(1).unwrap();
        let gap = pos(&sim, id).z - R;
        if gap < 0.0 {
            touched = true;
        } else if touched {
            break;
        }
    }
    assert!(touched);
    let v = vel(&sim, id);
    (v.x, omega(&sim, id).y, v.z / vn)
}

#[test]
fn gross_sliding_matches_rigid_body_coulomb_theory() {
    let (e, mu) = (0.9, 0.3);
    let vn = 1.0;
    for psi in [2.5, 4.0, 8.0, 20.0] {
        assert!(psi > 3.5 * mu * (1.0 + e));
        let vt = psi * vn;
        let (vt1, wy1, en) = impact(e, mu, true, vn, vt);
        let et_theory = 1.0 - mu * (1.0 + en) / psi;
        assert!(
            (vt1 / vt - et_theory).abs() < 1e-9,
            "psi={psi}: e_t {} vs {et_theory}",
            vt1 / vt
        );
        let spin_theory = 2.5 * mu * (1.0 + en);
        assert!(
            (wy1 * R / vn - spin_theory).abs() < 1e-9,
            "psi={psi}: spin {} vs {spin_theory}",
            wy1 * R / vn
        );
    }
}

#[test]
fn sticking_regime_matches_the_spring_solution() {
    let mu = 0.5;
    let vn = 1.0;
    let omega0 = (1e8 / material(1.0, mu, false).sphere_mass(R)).sqrt();
    for psi in [0.1, 0.5, 1.0] {
        assert!(2.0 / 7.0 * psi < mu);
        let vt = psi * vn;
        let (vt1, wy1, en) = impact(1.0, mu, false, vn, vt);
        assert!((en - 1.0).abs() < 1e-4);
        let u1 = vt1 - R * wy1;
        assert!(
            (u1 / vt + 1.0).abs() <= (omega0 * DT).powi(2),
            "psi={psi}: u'/u0 = {}",
            u1 / vt
        );
        assert!(
            (vt1 / vt - 3.0 / 7.0).abs() <= (omega0 * DT).powi(2),
            "psi={psi}: v_t'/v_t = {}",
            vt1 / vt
        );
        assert!(
            (wy1 * R / vt - 10.0 / 7.0).abs() <= (omega0 * DT).powi(2),
            "psi={psi}: w'r/v_t = {}",
            wy1 * R / vt
        );
    }
}

#[test]
fn frictionless_oblique_impact_keeps_tangential_velocity() {
    let (vt1, wy1, en) = impact(0.9, 0.0, false, 1.0, 3.0);
    assert_eq!(vt1, 3.0);
    assert_eq!(wy1, 0.0);
    assert!((en - 0.9).abs() < 0.01);
}
