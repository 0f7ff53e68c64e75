//! Neighbour search against brute force, across storage re-ordering, and history carried across
//! rebuilds.

mod common;
use common::*;
use dem_core::neighbor::{brute_force_pairs, partners_of, CellGrid, NeighborList};
use dem_core::{OverlapPolicy, ParticleInit, SceneConfig, Simulation, Vec3, Wall};
use proptest::prelude::*;
use std::collections::BTreeSet;

fn list_pairs(list: &NeighborList) -> BTreeSet<(u32, u32)> {
    let mut out = BTreeSet::new();
    for (i, slots) in list.rows() {
        for s in slots {
            out.insert((i as u32, list.j[s]));
        }
    }
    out
}

fn configuration() -> impl Strategy<Value = (Vec<(f64, f64, f64)>, Vec<f64>, f64)> {
    (1usize..120).prop_flat_map(|n| {
        (
            prop::collection::vec((0.0..0.3f64, -0.2..0.2f64, -1.0..0.05f64), n),
            prop::collection::vec(0.005..0.02f64, n),
            0.0..0.02f64,
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn verlet_list_equals_brute_force((xyz, radius, skin) in configuration()) {
        let pos: Vec<Vec3> = xyz.iter().map(|&(x, y, z)| Vec3::new(x, y, z)).collect();
        let rmax = radius.iter().copied().fold(0.0, f64::max);
        let grid = CellGrid::build(&pos, 2.0 * rmax + skin);
        let list = NeighborList::build(&pos, &radius, skin, &grid);
        let brute: BTreeSet<_> = brute_force_pairs(&pos, &radius, skin).into_iter().collect();
        prop_assert_eq!(list_pairs(&list), brute);
        // Transpose: every slot appears once, under its partner, ascending in i.
        let mut seen = vec![false; list.len()];
        for jj in 0..pos.len() {
            let slots = &list.t_slot[list.t_start[jj] as usize..list.t_start[jj + 1] as usize];
            let mut last = None;
            for &s in slots {
                prop_assert_eq!(list.j[s as usize] as usize, jj);
                let i = list.start.partition_point(|&st| st as usize <= s as usize) - 1;
                prop_assert!(last.is_none_or(|l| l < i));
                last = Some(i);
                seen[s as usize] = true;
            }
        }
        prop_assert!(seen.iter().all(|&x| x));
    }

    /// Re-inserting one sphere into the list (a sphere moved since the build, the others not)
    /// gives the list a build at the new positions gives, array for array, and carries every
    /// kept pair's slot to where that pair now is.
    #[test]
    fn replacing_one_particle_equals_a_build(
        (xyz, radius, skin) in configuration(),
        pick in 0.0..1.0f64,
        near in 0.0..1.0f64,
        offset in (-0.03..0.03f64, -0.03..0.03f64, -0.03..0.03f64),
    ) {
        let mut pos: Vec<Vec3> = xyz.iter().map(|&(x, y, z)| Vec3::new(x, y, z)).collect();
        let n = pos.len();
        let rmax = radius.iter().copied().fold(0.0, f64::max);
        let grid = CellGrid::build(&pos, 2.0 * rmax + skin);
        let mut list = NeighborList::build(&pos, &radius, skin, &grid);
        let old_pairs: Vec<(u32, u32)> = list.row.iter().copied().zip(list.j.iter().copied()).collect();
        // Move particle k next to particle m (itself when n = 1: a move in place), where it
        // meets others, or into the open when the offset is large.
        let k = ((pick * n as f64) as usize).min(n - 1);
        let m = ((near * n as f64) as usize).min(n - 1);
        pos[k] = pos[m] + Vec3::new(offset.0, offset.1, offset.2);
        let (lower, upper) = partners_of(&pos, &radius, skin, k);
        let edit = list.replace_particle(k, &lower, &upper);
        let grid = CellGrid::build(&pos, 2.0 * rmax + skin);
        let built = NeighborList::build(&pos, &radius, skin, &grid);
        prop_assert_eq!(&list.start, &built.start);
        prop_assert_eq!(&list.j, &built.j);
        prop_assert_eq!(&list.row, &built.row);
        prop_assert_eq!(&list.t_start, &built.t_start);
        prop_assert_eq!(&list.t_slot, &built.t_slot);
        prop_assert_eq!(&list.t_col, &built.t_col);
        prop_assert_eq!(edit.len(), built.len());
        // Kept slots hold the same pair as before; the new ones are k's, and only k's.
        let moved = edit.apply(&old_pairs, (u32::MAX, u32::MAX));
        let fresh: Vec<usize> = edit.fresh_slots().collect();
        for (s, &(i, j)) in moved.iter().enumerate() {
            let now = (list.row[s], list.j[s]);
            if fresh.binary_search(&s).is_ok() {
                prop_assert_eq!((i, j), (u32::MAX, u32::MAX));
                prop_assert!(now.0 as usize == k || now.1 as usize == k, "new slot {} is {:?}", s, now);
            } else {
                prop_assert_eq!((i, j), now);
                prop_assert!(i as usize != k && j as usize != k, "k's old pair kept at slot {}", s);
            }
        }
    }

    #[test]
    fn list_after_storage_sort_equals_brute_force((xyz, radius, _skin) in configuration()) {
        let mut cfg = SceneConfig::new(material(0.9, 0.5, false), 1e-7);
        cfg.gravity = Vec3::zeros();
        cfg.sort_interval = 1;
        let mut sim = Simulation::new(cfg, 1).unwrap();
        let init: Vec<_> = xyz.iter().zip(&radius).map(|(&(x, y, z), &r)| ParticleInit::at_rest(Vec3::new(x, y, z), r)).collect();
        // Random positions overlap; only the list is under test here.
        sim.add_particles_with(&init, OverlapPolicy::Allow).unwrap();
        sim.step(1).unwrap();
        let p = sim.particles();
        // Storage was sorted by cell: ids are no longer in insertion order in general.
        let skin = sim.neighbor_list().skin;
        let brute: BTreeSet<_> = brute_force_pairs(&p.pos, &p.radius, skin).into_iter().collect();
        prop_assert_eq!(list_pairs(sim.neighbor_list()), brute);
        for (k, &id) in p.id.iter().enumerate() {
            prop_assert_eq!(p.index_of(id), Some(k));
        }
    }
}

/// A frictional packing settling on a plate, in a scrambled insertion order.
fn settling(sort_interval: u64, skin_fraction: f64) -> Simulation {
    let mut cfg = SceneConfig::new(material(0.5, 0.5, false), 1e-6);
    cfg.sort_interval = sort_interval;
    cfg.skin_fraction = skin_fraction;
    cfg.walls
        .push(Wall::plane(Vec3::zeros(), Vec3::z()).unwrap());
    cfg.walls.push(Wall::Cylinder {
        center_x: 0.0,
        center_y: 0.0,
        radius: 6.0 * R,
    });
    let mut sim = Simulation::new(cfg, 1).unwrap();
    let mut init = Vec::new();
    for k in 0..6 {
        for a in 0..12 {
            let phi = a as f64 * std::f64::consts::TAU / 12.0 + 0.3 * k as f64;
            let rho = if a % 2 == 0 { 2.2 * R } else { 4.4 * R };
            init.push(ParticleInit::at_rest(
                Vec3::new(rho * phi.cos(), rho * phi.sin(), R * (1.0 + 2.1 * k as f64)),
                R,
            ));
        }
    }
    // Scramble so that the cell sort really permutes storage.
    let n = init.len();
    let scrambled: Vec<_> = (0..n).map(|k| init[(k * 37) % n]).collect();
    sim.add_particles(&scrambled).unwrap();
    sim
}

#[test]
fn history_survives_rebuilds_and_resorting() {
    // The same settling run with storage never sorted and re-sorted at every rebuild, and with a
    // skin that forces many more rebuilds. Sorting changes only the order of force sums (round-off), so
    // the runs agree far better than the effect of dropping history, which changes positions at
    // the 1e-6 m level in this run (checked below with a run whose history is dropped each step).
    let steps = 30_000;
    let mut a = settling(0, 0.15);
    let mut b = settling(1, 0.01);
    let mut c = settling(0, 0.01);
    a.step(steps).unwrap();
    b.step(steps).unwrap();
    c.step(steps).unwrap();
    assert!(b.stats().sorts > 20, "{:?}", b.stats());
    assert!(
        c.stats().rebuilds > 5 * a.stats().rebuilds,
        "{:?} {:?}",
        c.stats(),
        a.stats()
    );
    let n = a.particles().len() as u32;
    let mut max_ab: f64 = 0.0;
    let mut max_ac: f64 = 0.0;
    for id in 0..n {
        max_ab = max_ab.max((pos(&a, id) - pos(&b, id)).norm());
        max_ac = max_ac.max((pos(&a, id) - pos(&c, id)).norm());
    }
    assert!(max_ab < 1e-9, "sorted vs unsorted differ by {max_ab:e} m");
    assert!(max_ac < 1e-9, "skin 0.01 vs 0.15 differ by {max_ac:e} m");
    // A frictional packing really carries history: frictionless, the same run ends elsewhere.
    let mut d = settling(0, 0.15);
    let mut cfg = d.config().clone();
    cfg.material.friction = 0.0;
    let mut e = Simulation::new(cfg, 1).unwrap();
    let init: Vec<_> = (0..n)
        .map(|id| ParticleInit::at_rest(pos(&d, id), R))
        .collect();
    e.add_particles(&init).unwrap();
    d.step(steps).unwrap();
    e.step(steps).unwrap();
    let max_de = (0..n)
        .map(|id| (pos(&d, id) - pos(&e, id)).norm())
        .fold(0.0, f64::max);
    assert!(max_de > 1e-6, "friction made no difference ({max_de:e} m)");
}
