//! Re-insertion without a rebuild: a sphere relocated where the current lists need no entry for
//! it keeps the Verlet list (the Verlet argument holds for its new position as for a build), and
//! the run then matches, bit for bit, one in which the relocation is followed by a full rebuild.
//! A sphere relocated within reach of another sphere or of a wall forces the rebuild.

mod common;
use common::*;
use dem_core::{ParticleInit, SceneConfig, Simulation, Vec3, Wall};

/// Four spheres resting on a plate, a fifth falling beside them; no spatial sort, so that the
/// storage order (and with it every force sum's order) is the same with and without rebuilds.
fn scene() -> Simulation {
    let mut cfg = SceneConfig::new(material(0.5, 0.5, false), 1e-6);
    cfg.sort_interval = 0;
    cfg.skin_fraction = 0.2;
    cfg.walls.push(Wall::Plane {
        point: Vec3::zeros(),
        normal: Vec3::new(0.0, 0.0, 1.0),
    });
    let mut sim = Simulation::new(cfg, 1).unwrap();
    let mut init: Vec<ParticleInit> = (0..4)
        .map(|k| ParticleInit::at_rest(Vec3::new(2.0 * R * k as f64, 0.0, 0.999 * R), R))
        .collect();
    init.push(ParticleInit::at_rest(Vec3::new(20.0 * R, 0.0, 5.0 * R), R));
    sim.add_particles(&init).unwrap();
    sim.step(2000).unwrap();
    sim
}

fn same(a: &Simulation, b: &Simulation) {
    for id in 0..5 {
        assert_eq!(pos(a, id), pos(b, id), "position of sphere {id}");
        assert_eq!(vel(a, id), vel(b, id), "velocity of sphere {id}");
    }
}

#[test]
fn a_relocation_clear_of_everything_keeps_the_list_and_misses_no_contact() {
    let mut a = scene();
    let mut b = scene();
    let skin = a.neighbor_list().skin;
    // Just outside the reach r + r_max + s of sphere 1's reference position (it has not moved
    // since the last build by more than s/2, and sits at rest): the falling sphere meets it.
    let above = pos(&a, 1) + Vec3::new(0.0, 0.0, 2.0 * R + 1.05 * skin);
    let rebuilds = a.stats().rebuilds;
    a.relocate(4, above, Vec3::new(0.0, 0.0, -0.5)).unwrap();
    assert_eq!(a.timings().relocations_in_place, 1);
    b.relocate(4, above, Vec3::new(0.0, 0.0, -0.5)).unwrap();
    b.rebuild_neighbors(false);
    a.step(1).unwrap();
    assert_eq!(
        a.stats().rebuilds,
        rebuilds,
        "the in-place relocation rebuilt the list"
    );
    // 0.5 m/s closes the 1.05 s gap (s = 0.4 r = 6.25 mm) in ~12 ms; run past the impact.
    a.step(30_000).unwrap();
    b.step(30_001).unwrap();
    same(&a, &b);
    // The contact happened: the sphere rests on sphere 1 (or has bounced off it), not below it.
    assert!(
        pos(&a, 4).z > pos(&a, 1).z + R,
        "sphere 4 passed through sphere 1: z = {} vs {}",
        pos(&a, 4).z,
        pos(&a, 1).z
    );
}

#[test]
fn a_relocation_within_reach_forces_a_rebuild() {
    let mut a = scene();
    let skin = a.neighbor_list().skin;
    // Within the reach of sphere 2.
    let near = pos(&a, 2) + Vec3::new(0.0, 0.0, 2.0 * R + 0.9 * skin);
    a.relocate(4, near, Vec3::zeros()).unwrap();
    assert_eq!(a.timings().relocations_rebuilt, 1);
    // Within a skin of the plate, clear of every sphere.
    let mut c = scene();
    let low = Vec3::new(-30.0 * R, 0.0, R + 0.5 * skin);
    c.relocate(4, low, Vec3::zeros()).unwrap();
    assert_eq!(c.timings().relocations_rebuilt, 1);
    let rebuilds = c.stats().rebuilds;
    c.step(1).unwrap();
    assert_eq!(c.stats().rebuilds, rebuilds + 1);
}
