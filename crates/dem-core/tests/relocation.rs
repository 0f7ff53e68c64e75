//! Re-insertion without a rebuild: a relocated sphere is put into the current lists (its pairs
//! against the others' reference positions, its wall entries against its new distance to each
//! wall), and the run then matches, bit for bit, one in which the relocation is followed by a full
//! rebuild, and one restored from a checkpoint taken after it. The contacts it meets are not
//! missed. Near a two-sided wall (the orifice plate) the relocation falls back to a rebuild.

mod common;
use common::*;
use dem_core::{EngineState, ParticleInit, SceneConfig, Simulation, Vec3, Wall};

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

/// What a relocated sphere is to meet: another sphere (by id) or the plate (wall 0).
#[derive(Clone, Copy)]
enum Partner {
    Sphere(u32),
    Plate,
}

/// Relocates sphere 4 of [`scene`] to `at`, falling at 0.5 m/s, less than half a skin from
/// `partner`, and checks that the lists were edited, not rebuilt; that the contact happens before
/// anything rebuilds them (the sphere closes the gap before it has moved s/2, so only the edited
/// list can hold the pair); and that the run matches a rebuilt one and one restored from a
/// checkpoint taken after the relocation, bit for bit. Returns the relocated run.
fn edited_matches_rebuilt_and_restored(at: Vec3, partner: Partner) -> Simulation {
    let down = Vec3::new(0.0, 0.0, -0.5);
    let mut a = scene();
    let mut b = scene();
    let rebuilds = a.stats().rebuilds;
    a.relocate(4, at, down).unwrap();
    assert_eq!(a.timings().relocations_in_place, 1);
    assert_eq!(a.timings().relocations_rebuilt, 0);
    b.relocate(4, at, down).unwrap();
    b.rebuild_neighbors(false);
    a.step(1).unwrap();
    let bytes = a.state().to_bytes();
    let state = EngineState::from_bytes(&bytes).unwrap();
    let mut c = Simulation::from_state(a.config().clone(), 1, &state).unwrap();
    let meets = |rec: &dem_core::ContactRecord| match partner {
        Partner::Sphere(id) => (rec.i, rec.j) == (4, id as i64) || (rec.i, rec.j) == (id, 4),
        Partner::Plate => rec.i == 4 && rec.wall == Some(0),
    };
    let mut met = false;
    let mut taken = 1;
    while !met {
        assert!(taken < 20_000, "sphere 4 never met its partner");
        assert_eq!(
            a.stats().rebuilds,
            rebuilds,
            "the list was rebuilt after {taken} steps, before the contact"
        );
        a.step(1).unwrap();
        taken += 1;
        met = a.contacts().iter().any(meets);
    }
    // 30 000 steps in all since the relocation, for each run.
    a.step(30_000 - taken).unwrap();
    b.step(30_000).unwrap();
    c.step(29_999).unwrap();
    same(&a, &b);
    same(&a, &c);
    a
}

#[test]
fn a_relocation_within_reach_of_a_sphere_edits_the_lists_and_meets_it() {
    let a0 = scene();
    let skin = a0.neighbor_list().skin;
    // A gap of 0.3 s above sphere 2's reference position, inside its reach.
    let near = pos(&a0, 2) + Vec3::new(0.0, 0.0, 2.0 * R + 0.3 * skin);
    let a = edited_matches_rebuilt_and_restored(near, Partner::Sphere(2));
    assert!(
        pos(&a, 4).z > pos(&a, 2).z + R,
        "sphere 4 passed through sphere 2: z = {} vs {}",
        pos(&a, 4).z,
        pos(&a, 2).z
    );
}

#[test]
fn a_relocation_within_a_skin_of_a_wall_edits_its_list_and_meets_it() {
    let a0 = scene();
    let skin = a0.neighbor_list().skin;
    // A gap of 0.3 s above the plate, clear of every sphere.
    let low = Vec3::new(-30.0 * R, 0.0, R + 0.3 * skin);
    let a = edited_matches_rebuilt_and_restored(low, Partner::Plate);
    assert!(
        pos(&a, 4).z > 0.9 * R,
        "sphere 4 passed through the plate: z = {}",
        pos(&a, 4).z
    );
}

#[test]
fn a_relocation_next_to_the_orifice_plate_falls_back_to_a_rebuild() {
    let mut cfg = SceneConfig::new(material(0.5, 0.5, false), 1e-6);
    cfg.sort_interval = 0;
    cfg.walls.push(Wall::OrificePlate {
        z: 0.0,
        center_x: 0.0,
        center_y: 0.0,
        hole_radius: 3.0 * R,
    });
    let mut sim = Simulation::new(cfg, 1).unwrap();
    sim.add_particles(&[
        ParticleInit::at_rest(Vec3::new(6.0 * R, 0.0, 0.999 * R), R),
        ParticleInit::at_rest(Vec3::new(-6.0 * R, 0.0, 8.0 * R), R),
    ])
    .unwrap();
    sim.step(10).unwrap();
    let skin = sim.neighbor_list().skin;
    let rebuilds = sim.stats().rebuilds;
    sim.relocate(1, Vec3::new(-6.0 * R, 0.0, R + 0.5 * skin), Vec3::zeros())
        .unwrap();
    assert_eq!(sim.timings().relocations_rebuilt, 1);
    sim.step(1).unwrap();
    assert_eq!(sim.stats().rebuilds, rebuilds + 1);
    // Far from the plate, the same scene edits its lists.
    sim.relocate(1, Vec3::new(-6.0 * R, 0.0, 20.0 * R), Vec3::zeros())
        .unwrap();
    assert_eq!(sim.timings().relocations_in_place, 1);
}
