//! The engine's contact lists: the Verlet list of particle pairs and one list per wall, with
//! what they carry per entry (γ_n, the tangential history, the face a two-sided wall touches),
//! the reference positions the Verlet test measures from, and the history waiting to be put
//! back at the next build (a restored checkpoint).
//!
//! A build ([`ContactLists::build`]) lists every pair and every wall entry within a skin at the
//! current positions (`neighbor`), carrying the history by particle id from the lists it
//! replaces ([`ContactLists::carry`], `history`). A relocated sphere is put into the lists in
//! place when it can be ([`ContactLists::can_edit`], [`ContactLists::reinsert`]): the lists a
//! build at the reference positions would give, slot for slot.

use crate::forces::{PairGamma, Scratch, WallList, CHUNK};
use crate::history::{self, SavedHistory};
use crate::material::ContactLaw;
use crate::neighbor::{self, CellGrid, NeighborList};
use crate::particles::{Particles, Vec3};
use crate::walls::Wall;

/// The pair list, the walls' lists and what they carry.
#[derive(Debug, Clone)]
pub(crate) struct ContactLists {
    /// The Verlet list of particle pairs.
    pub pairs: NeighborList,
    /// γ_n of each pair slot, kg/s.
    pub gamma: PairGamma,
    /// Tangential history of each pair slot (empty without friction), m.
    pub history: Vec<Vec3>,
    /// One list per wall of the scene, in scene order.
    pub walls: Vec<WallList>,
    /// The positions at the last build, m: the Verlet test measures displacements from them.
    pub reference: Vec<Vec3>,
    /// Particle chunk limits of the pair pass (multiples of [`CHUNK`]).
    pub bounds: Vec<usize>,
    /// Whether the lists were built for the current particles and walls.
    pub valid: bool,
    /// History to restore at the next build instead of the lists' own (set by a restore).
    pub pending_history: Option<(SavedHistory, Vec<SavedHistory>)>,
}

/// What a build carries over from the lists it replaces, by particle id.
pub(crate) struct Carried {
    pairs: SavedHistory,
    walls: Vec<SavedHistory>,
    /// The faces remembered by two-sided walls.
    sides: Vec<Vec<(u32, i8)>>,
}

impl ContactLists {
    /// Empty lists for a scene of `walls` walls (not valid: the first step builds them).
    pub fn new(walls: usize) -> Self {
        ContactLists {
            pairs: NeighborList::default(),
            gamma: PairGamma::default(),
            history: Vec::new(),
            walls: vec![WallList::default(); walls],
            reference: Vec::new(),
            bounds: vec![0],
            valid: false,
            pending_history: None,
        }
    }

    /// The history (the pending one of a restore, else the lists' own) and the faces of the
    /// two-sided walls, by particle id; taken before storage is permuted.
    pub fn carry(&mut self, id: &[u32], friction: bool) -> Carried {
        let (pairs, walls) = match self.pending_history.take() {
            Some(saved) => saved,
            None => {
                let pairs = if friction && !self.history.is_empty() {
                    history::save_pairs(&self.pairs, &self.history, id)
                } else {
                    Default::default()
                };
                let walls: Vec<_> = self
                    .walls
                    .iter()
                    .map(|wl| {
                        if friction {
                            history::save_wall(&wl.particle, &wl.hist, id)
                        } else {
                            Default::default()
                        }
                    })
                    .collect();
                (pairs, walls)
            }
        };
        let sides = self
            .walls
            .iter()
            .map(|wl| {
                let mut v: Vec<(u32, i8)> = wl
                    .particle
                    .iter()
                    .zip(&wl.side)
                    .filter(|(_, &s)| s != 0)
                    .map(|(&pi, &s)| (id[pi as usize], s))
                    .collect();
                v.sort_unstable();
                v
            })
            .collect();
        Carried {
            pairs,
            walls,
            sides,
        }
    }

    /// Builds the lists for particles `p` (binned in `grid`) and `walls` with skin `skin` (m),
    /// putting back the `carried` history and faces.
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &mut self,
        p: &Particles,
        walls: &[Wall],
        law: &ContactLaw,
        skin: f64,
        grid: &CellGrid,
        carried: Carried,
        friction: bool,
    ) {
        self.pairs = NeighborList::build(&p.pos, &p.radius, skin, grid);
        self.gamma = PairGamma::build(&self.pairs, &p.mass, law);
        self.history = if friction {
            history::restore_pairs(&carried.pairs, &self.pairs, &p.id)
        } else {
            Vec::new()
        };
        for (((wall, wl), saved), sides) in walls
            .iter()
            .zip(self.walls.iter_mut())
            .zip(&carried.walls)
            .zip(&carried.sides)
        {
            wl.particle.clear();
            wl.gamma.clear();
            wl.side.clear();
            wl.applied.clear();
            wl.applied_torque.clear();
            let two_sided = wall.is_two_sided();
            for i in 0..p.len() {
                let side = if sides.is_empty() {
                    0
                } else {
                    let id = p.id[i];
                    sides
                        .binary_search_by_key(&id, |e| e.0)
                        .map_or(0, |k| sides[k].1)
                };
                let (dist, _, _) = wall.contact(&p.pos[i], side);
                if dist - p.radius[i] < skin {
                    wl.particle.push(i as u32);
                    wl.gamma.push(law.gamma_n(p.mass[i]));
                    if two_sided {
                        wl.side.push(side);
                    }
                }
            }
            wl.hist = if friction {
                history::restore_wall(saved, &wl.particle, &p.id)
            } else {
                Vec::new()
            };
        }
        self.reference.clone_from(&p.pos);
        let n = p.len();
        self.bounds = (0..n).step_by(CHUNK).chain(std::iter::once(n)).collect();
        if self.bounds.len() == 1 {
            self.bounds.push(0);
        }
        self.valid = true;
    }

    /// Replaces the walls' lists with empty ones for `walls` walls (their history starts afresh).
    pub fn reset_walls(&mut self, walls: usize) {
        self.walls = vec![WallList::default(); walls];
        self.valid = false;
    }

    /// Whether the lists can take particle `k` of `p` at `x` by an edit: they are valid, were
    /// built with a skin, for these particles, and no two-sided wall is within a skin of `x`.
    pub fn can_edit(&self, p: &Particles, walls: &[Wall], k: usize, x: &Vec3) -> bool {
        let skin = self.pairs.skin;
        let rk = p.radius[k];
        self.valid
            && self.reference.len() == p.len()
            && skin.is_finite()
            && skin > 0.0
            && walls
                .iter()
                .all(|w| !w.is_two_sided() || w.contact(x, 0).0 - rk >= skin)
    }

    /// Puts particle `k`, now at `x`, into the lists in place of its old entries: its pairs by
    /// [`neighbor::partners_of`] at the reference positions, the per-slot arrays carried over
    /// (the new pairs start without history), and its wall entries by the build's own test, in
    /// storage order. `scratch`'s per-slot buffers follow the edit.
    #[allow(clippy::too_many_arguments)]
    pub fn reinsert(
        &mut self,
        p: &Particles,
        walls: &[Wall],
        law: &ContactLaw,
        friction: bool,
        scratch: &mut Scratch,
        k: usize,
        x: Vec3,
    ) {
        self.reference[k] = x;
        let skin = self.pairs.skin;
        let (lower, upper) = neighbor::partners_of(&self.reference, &p.radius, skin, k);
        let edit = self.pairs.replace_particle(k, &lower, &upper);
        if let PairGamma::PerSlot(g) = &mut self.gamma {
            let mut carried = edit.apply(g, 0.0);
            for s in edit.fresh_slots() {
                let (i, j) = (self.pairs.row[s] as usize, self.pairs.j[s] as usize);
                carried[s] = law.gamma_n(crate::material::reduced_mass(p.mass[i], p.mass[j]));
            }
            *g = carried;
        }
        if friction {
            self.history = edit.apply(&self.history, Vec3::zeros());
        }
        scratch.edit(&edit, friction);
        let (rk, mass) = (p.radius[k], p.mass[k]);
        for (wall, wl) in walls.iter().zip(self.walls.iter_mut()) {
            let near = wall.contact(&x, 0).0 - rk < skin;
            wl.reinsert(k as u32, near, law.gamma_n(mass));
        }
    }

    /// Drops particle `k`'s history from the lists and marks them stale, so that the rebuild
    /// (which carries history by id) gives the moved sphere none.
    pub fn forget(&mut self, k: usize, friction: bool) {
        if friction && self.valid {
            let l = &self.pairs;
            let own = l.start[k] as usize..l.start[k + 1] as usize;
            let incoming = &l.t_slot[l.t_start[k] as usize..l.t_start[k + 1] as usize];
            for s in own.chain(incoming.iter().map(|&s| s as usize)) {
                self.history[s] = Vec3::zeros();
            }
            for wl in &mut self.walls {
                if let Ok(e) = wl.particle.binary_search(&(k as u32)) {
                    wl.hist[e] = Vec3::zeros();
                }
            }
        }
        self.valid = false;
    }
}
