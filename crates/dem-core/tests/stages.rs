//! What a staged fill relies on: changing Δt mid-run keeps the clock running (and survives a
//! checkpoint bit for bit), and rescaling the tangential history by k_t/k_t' keeps every stored
//! tangential spring force when the stiffness changes.

mod common;
use common::*;
use dem_core::{EngineState, ParticleInit, SceneConfig, Simulation, Vec3, Wall};

fn scene(kn_factor: f64, dt: f64) -> SceneConfig {
    let mut m = material(0.7, 0.5, false);
    m.kn *= kn_factor;
    let mut cfg = SceneConfig::new(m, dt);
    cfg.walls.push(Wall::Plane {
        point: Vec3::zeros(),
        normal: Vec3::new(0.0, 0.0, 1.0),
    });
    cfg
}

/// Spheres touching in a square grid on a plane, sliding: contacts with tangential history.
fn pile(sim: &mut Simulation) {
    let init: Vec<ParticleInit> = (0..12)
        .map(|k| ParticleInit {
            velocity: Vec3::new(0.05 * (k % 3) as f64, -0.03 * (k % 2) as f64, 0.0),
            ..ParticleInit::at_rest(
                Vec3::new(
                    1.995 * R * (k % 4) as f64,
                    1.995 * R * (k / 4) as f64,
                    0.999 * R,
                ),
                R,
            )
        })
        .collect();
    sim.add_particles(&init).unwrap();
}

#[test]
fn the_clock_runs_on_across_a_time_step_change_and_a_checkpoint() {
    let dt = 1e-6;
    let mut a = Simulation::new(scene(1.0, 4.0 * dt), 1).unwrap();
    pile(&mut a);
    a.step(250).unwrap();
    assert_eq!(a.time(), 250.0 * 4.0 * dt);
    a.set_time_step(dt).unwrap();
    a.step(300).unwrap();
    // 1e-3 s, then 300 steps of 1e-6 s.
    assert_eq!(a.time(), 250.0 * 4.0 * dt + 300.0 * dt);
    let state = EngineState::from_bytes(&a.state().to_bytes()).unwrap();
    let mut b = Simulation::from_state(scene(1.0, dt), 1, &state).unwrap();
    a.step(500).unwrap();
    b.step(500).unwrap();
    assert_eq!(a.time(), b.time());
    assert_eq!(a.particles().pos, b.particles().pos);
    assert_eq!(a.particles().vel, b.particles().vel);
    // A time step the contact cannot resolve is refused, and nothing changes.
    let t = a.time();
    assert!(a.set_time_step(1e-3).is_err());
    assert_eq!((a.time(), a.config().dt), (t, dt));
}

/// Every stored elongation, of pairs and walls, in a running simulation and in one just restored
/// from a checkpoint, is multiplied by the factor (k_t/k_t'), so that k_t' ξ' = k_t ξ.
#[test]
fn rescaled_history_keeps_the_tangential_spring_forces() {
    let mut sim = Simulation::new(scene(1.0, 1e-6), 1).unwrap();
    pile(&mut sim);
    // Within the first contact time (77 steps) every contact is still closed.
    sim.step(40).unwrap();
    let before = sim.state();
    let (np, nw) = (before.pair_history.len(), before.wall_history.len());
    assert!(np >= 2 && nw >= 4, "{np} pair and {nw} wall histories");
    let f = 0.1;
    let mut live = Simulation::from_state(scene(1.0, 1e-6), 1, &before).unwrap();
    live.step(10).unwrap();
    let restored = Simulation::from_state(scene(1.0, 1e-6), 1, &before).unwrap();
    live.step(0).unwrap();
    let live_before = live.state();
    for (sim, before) in [(&mut live, &live_before), (&mut { restored }, &before)] {
        let mut stiff = sim.config().material;
        stiff.kn /= f;
        sim.set_material(stiff).unwrap();
        sim.scale_tangential_history(f).unwrap();
        let after = sim.state();
        let scaled = |h: &[(u32, u32, [f64; 3])]| -> Vec<(u32, u32, [f64; 3])> {
            h.iter()
                .map(|&(a, b, x)| (a, b, x.map(|c| c * f)))
                .collect()
        };
        assert_eq!(after.pair_history, scaled(&before.pair_history));
        assert_eq!(after.wall_history, scaled(&before.wall_history));
    }
    assert!(sim.scale_tangential_history(0.0).is_err());
}

/// The energy of a state does not depend on whether the neighbour list is valid: a change of
/// material (the same material) invalidates the list, and the elastic energy, counted then from
/// the positions alone, is the same as the one counted over the list before.
#[test]
fn the_energy_is_the_same_with_and_without_a_valid_list() {
    let mut sim = Simulation::new(scene(1.0, 1e-6), 1).unwrap();
    pile(&mut sim);
    // One step: the list is built and the spheres still overlap the plate and each other.
    sim.step(1).unwrap();
    let before = sim.energy();
    assert!(before.elastic_normal > 0.0, "the pile has contacts");
    let m = sim.config().material;
    sim.set_material(m).unwrap();
    let after = sim.energy();
    let rel = |a: f64, b: f64| (a - b).abs() / a.abs().max(1e-300);
    assert!(
        rel(before.elastic_normal, after.elastic_normal) < 1e-12,
        "{before:?} {after:?}"
    );
    assert_eq!(before.elastic_tangential, after.elastic_tangential);
    assert_eq!(before.gravitational, after.gravitational);
    assert_eq!(sim.health().energy, after);
}
