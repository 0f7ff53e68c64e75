//! Force evaluation (the narrow phase) over the Verlet list and the walls' lists.
//!
//! First, per particle, the half kicks F Δt/(2m) and T Δt/(2I) of the previous evaluation, which
//! extrapolate the half-step velocities to the evaluation time for the dashpots
//! ([`crate::contact::normal`]). Then pairs, per chunk of [`CHUNK`] particles (rows):
//! 1. *detect*: walk the chunk's slots and compact the ones in contact into a list (branch-free),
//!    zeroing the results and dropping the history of pairs that have just separated;
//! 2. *kernel*: evaluate the contact law four contacts at a time in SIMD lanes, writing the force
//!    on i, n × F_t and the updated history per slot;
//! 3. *closing*: for each pair that touched at the previous evaluation and is now apart, the
//!    closing step of the normal law (the part of the last cell after the release), if the straight
//!    drift x − vΔt says the pair did overlap before it. The decision reads positions and velocities
//!    only (the flag of the previous evaluation merely preselects; after a rebuild every slot is a
//!    candidate), so a run restored from a checkpoint, whose lists are rebuilt, makes the same ones.
//!
//! Then, per particle k, *gather* in a fixed order: its own slots (as i) in list order, then its
//! incoming slots (as j) in ascending partner order, then m g; walls are added afterwards in scene
//! order. Every particle's sum therefore has the same operands in the same order whatever the number
//! of threads, so results are bit-identical for any thread count.

use crate::contact::lanes::V3;
use crate::contact::{self, ContactOutput};
use crate::material::ContactLaw;
use crate::neighbor::NeighborList;
use crate::particles::Vec3;
use crate::walls::Wall;
use rayon::prelude::*;
use wide::f64x4 as Lanes;

/// SIMD width of the pair kernel.
const L: usize = 4;

/// log2 of the number of particles per work chunk. Chunks are aligned to multiples of
/// [`CHUNK`], so the chunk of particle i is `i >> CHUNK_SHIFT`.
pub(crate) const CHUNK_SHIFT: u32 = 10;
/// Particles per work chunk.
pub(crate) const CHUNK: usize = 1 << CHUNK_SHIFT;

/// Read-only inputs of the pair pass.
pub(crate) struct PairInputs<'a> {
    pub pos: &'a [Vec3],
    pub vel: &'a [Vec3],
    pub omega: &'a [Vec3],
    pub radius: &'a [f64],
    pub list: &'a NeighborList,
    pub gamma: &'a PairGamma,
    pub law: &'a ContactLaw,
    pub dt: f64,
    pub inv_mass: &'a [f64],
    pub inv_inertia: &'a [f64],
    /// Whether this evaluation follows a drift (the opening and closing steps are resolved, and
    /// the velocities are extrapolated); false for an evaluation of the state as it is (the
    /// first one, or after the state was changed from outside), where `vel` and `omega` are taken
    /// to be those of the evaluation time.
    pub resolve: bool,
}

/// γ_n of the listed pairs (kg/s), which depends on the pair's reduced mass only.
#[derive(Debug, Clone)]
pub(crate) enum PairGamma {
    /// Every particle has the same mass (a monodisperse scene): one value serves every pair, and
    /// no per-slot array is stored or read.
    Uniform(f64),
    /// One value per slot of the neighbour list.
    PerSlot(Vec<f64>),
}

impl Default for PairGamma {
    fn default() -> Self {
        PairGamma::PerSlot(Vec::new())
    }
}

impl PairGamma {
    /// γ_n for every slot of `list`, from the particle masses: [`PairGamma::Uniform`] when all
    /// masses are bitwise equal (the same value each slot would get).
    pub fn build(list: &NeighborList, mass: &[f64], law: &ContactLaw) -> Self {
        let pair = |mi: f64, mj: f64| law.gamma_n(crate::material::reduced_mass(mi, mj));
        match mass.first() {
            None => PairGamma::Uniform(0.0),
            Some(&m0) if mass.iter().all(|m| m.to_bits() == m0.to_bits()) => {
                PairGamma::Uniform(pair(m0, m0))
            }
            Some(_) => {
                let mut g = Vec::with_capacity(list.len());
                for (i, slots) in list.rows() {
                    g.extend(
                        list.j[slots]
                            .iter()
                            .map(|&j| pair(mass[i], mass[j as usize])),
                    );
                }
                PairGamma::PerSlot(g)
            }
        }
    }

    /// γ_n of slot `s`.
    #[inline(always)]
    pub fn get(&self, s: usize) -> f64 {
        match self {
            PairGamma::Uniform(g) => *g,
            PairGamma::PerSlot(v) => v[s],
        }
    }

    /// Bytes allocated.
    pub fn bytes(&self) -> usize {
        match self {
            PairGamma::Uniform(_) => 0,
            PairGamma::PerSlot(v) => v.capacity() * std::mem::size_of::<f64>(),
        }
    }
}

/// Per-particle half kicks of the previous evaluation, F Δt/(2m) and T Δt/(2I) (m/s, rad/s):
/// v̂ = v_{n−½} + dv and ω̂ = ω_{n−½} + dw extrapolate the velocities of the drift to the
/// evaluation time (zero when the evaluation does not follow a drift).
#[derive(Debug, Default, Clone)]
pub(crate) struct HalfKicks {
    pub dv: Vec<Vec3>,
    pub dw: Vec<Vec3>,
    /// Set when the integrator's kick–drift has just stored them (the same products F·(Δt/2m)
    /// and T·(Δt/2I) it applies), so that the pair pass need not compute them again in a
    /// parallel loop of its own; cleared by every pass and by every storage permutation.
    pub fresh: bool,
}

impl HalfKicks {
    #[allow(clippy::too_many_arguments)]
    fn update<const FRICTION: bool>(
        &mut self,
        force: &[Vec3],
        torque: &[Vec3],
        inv_mass: &[f64],
        inv_inertia: &[f64],
        dt: f64,
        resolve: bool,
        parallel: bool,
    ) {
        let n = force.len();
        if resolve && self.fresh && self.dv.len() == n && (!FRICTION || self.dw.len() == n) {
            self.fresh = false;
            return;
        }
        self.fresh = false;
        self.dv.resize(n, Vec3::zeros());
        if FRICTION {
            self.dw.resize(n, Vec3::zeros());
        }
        if !resolve {
            self.dv.fill(Vec3::zeros());
            self.dw.fill(Vec3::zeros());
            return;
        }
        let half = 0.5 * dt;
        let kick = |out: &mut [Vec3], f: &[Vec3], inv: &[f64]| {
            for ((o, f), im) in out.iter_mut().zip(f).zip(inv) {
                *o = f * (im * half);
            }
        };
        if parallel {
            self.dv
                .par_chunks_mut(CHUNK)
                .zip(force.par_chunks(CHUNK).zip(inv_mass.par_chunks(CHUNK)))
                .for_each(|(o, (f, im))| kick(o, f, im));
        } else {
            kick(&mut self.dv, force, inv_mass);
        }
        if FRICTION {
            if parallel {
                self.dw
                    .par_chunks_mut(CHUNK)
                    .zip(torque.par_chunks(CHUNK).zip(inv_inertia.par_chunks(CHUNK)))
                    .for_each(|(o, (t, ii))| kick(o, t, ii));
            } else {
                kick(&mut self.dw, torque, inv_inertia);
            }
        }
    }
}

/// Per-slot contact state of the last pass.
const APART: u8 = 0;
/// The pair touched at the last pass (or the list was just rebuilt).
const TOUCHING: u8 = 1;
/// The pair is apart and its slot holds the closing step's force (to be cleared at the next pass).
const CLOSED: u8 = 2;

/// Scratch buffers of the pair pass, laid out by slot: chunk c owns the slot range
/// `start[bounds[c]]..start[bounds[c+1]]` of every buffer. Kept between steps to avoid
/// allocation; [`Scratch::reset`] after each rebuild.
#[derive(Debug, Default, Clone)]
pub(crate) struct Scratch {
    /// Slots in contact of the chunk being evaluated (serial pass; each worker of the parallel
    /// pass has its own), packed at the front; sized to the chunk.
    contact_slots: Vec<u32>,
    /// Force on the row particle i per slot (zero when apart), N.
    force: Vec<Vec3>,
    /// n × F_t per slot (zero when apart), N.
    nxft: Vec<Vec3>,
    /// State of each slot at the last pass: [`APART`], [`TOUCHING`] or [`CLOSED`] (history is
    /// dropped when a pair separates).
    touching: Vec<u8>,
    /// Per-particle incoming force and torque sums of one chunk (serial gather).
    incoming: Vec<(Vec3, Vec3)>,
    /// Half kicks of the previous evaluation (the walls read them too).
    kicks: HalfKicks,
}

impl Scratch {
    /// Sizes the buffers for `nslots` slots after a neighbour-list rebuild. Every slot is marked
    /// as possibly touching, so that the first pass drops the history of pairs found apart (and
    /// checks each of them for a closing step).
    pub fn reset(&mut self, nslots: usize, friction: bool) {
        self.force.resize(nslots, Vec3::zeros());
        if friction {
            self.nxft.resize(nslots, Vec3::zeros());
        }
        self.touching.clear();
        self.touching.resize(nslots, TOUCHING);
    }

    /// Follows an edit of the neighbour list ([`crate::neighbor::NeighborList::replace_particle`]):
    /// the per-slot forces move with their pairs (new pairs: zero), so that the contacts reported
    /// before the next pass stay those applied, and every slot is marked as possibly touching, as
    /// after a rebuild (a restored checkpoint, which rebuilds, then sees the same states).
    pub fn edit(&mut self, edit: &crate::neighbor::SlotEdit, friction: bool) {
        self.force = edit.apply(&self.force, Vec3::zeros());
        if friction {
            self.nxft = edit.apply(&self.nxft, Vec3::zeros());
        }
        self.touching.clear();
        self.touching.resize(edit.len(), TOUCHING);
    }

    /// Buffers for the kick–drift to store this step's half kicks in (dw empty without
    /// friction), marked fresh for the coming pair pass.
    pub fn half_kicks_for_drift(&mut self, n: usize, friction: bool) -> (&mut [Vec3], &mut [Vec3]) {
        let k = &mut self.kicks;
        k.dv.resize(n, Vec3::zeros());
        if friction {
            k.dw.resize(n, Vec3::zeros());
        }
        k.fresh = true;
        (
            &mut k.dv[..],
            if friction { &mut k.dw[..] } else { &mut [] },
        )
    }

    /// The stored half kicks no longer match the particle storage (it was permuted).
    pub fn stale_half_kicks(&mut self) {
        self.kicks.fresh = false;
    }

    /// Force on the row particle i of each slot at the last pass, N (zero for a pair apart,
    /// except in its closing step).
    pub fn slot_force(&self) -> &[Vec3] {
        &self.force
    }

    /// The half kicks (dv, dw) of the last pass, per particle (dw is empty without friction).
    pub fn half_kicks(&self) -> (&[Vec3], &[Vec3]) {
        (&self.kicks.dv, &self.kicks.dw)
    }

    /// Bytes allocated.
    pub fn bytes(&self) -> usize {
        self.contact_slots.capacity() * 4
            + self.touching.capacity()
            + (self.force.capacity()
                + self.nxft.capacity()
                + self.kicks.dv.capacity()
                + self.kicks.dw.capacity())
                * std::mem::size_of::<Vec3>()
    }
}

/// Outputs of the pair pass.
pub(crate) struct PairOutputs<'a> {
    pub force: &'a mut [Vec3],
    pub torque: &'a mut [Vec3],
    pub hist: &'a mut [Vec3],
    pub mass: &'a [f64],
    pub gravity: Vec3,
}

/// Loads `a[idx[l]]` into lane l. Callers guarantee every index is in bounds.
#[inline(always)]
fn lane3(a: &[Vec3], idx: &[usize; L]) -> V3<Lanes> {
    debug_assert!(idx.iter().all(|&k| k < a.len()));
    // SAFETY: indices come from the neighbour list and contact list built for these arrays.
    let p: [&Vec3; L] = std::array::from_fn(|l| unsafe { a.get_unchecked(idx[l]) });
    V3::new(
        Lanes::new(std::array::from_fn(|l| p[l].x)),
        Lanes::new(std::array::from_fn(|l| p[l].y)),
        Lanes::new(std::array::from_fn(|l| p[l].z)),
    )
}

/// Loads `a[idx[l]]` into lane l. Callers guarantee every index is in bounds.
#[inline(always)]
fn lane1(a: &[f64], idx: &[usize; L]) -> Lanes {
    debug_assert!(idx.iter().all(|&k| k < a.len()));
    // SAFETY: as in `lane3`.
    Lanes::new(std::array::from_fn(|l| unsafe { *a.get_unchecked(idx[l]) }))
}

#[inline(always)]
fn unlane(v: &V3<Lanes>) -> [Vec3; L] {
    let (x, y, z) = (v.x.to_array(), v.y.to_array(), v.z.to_array());
    std::array::from_fn(|l| Vec3::new(x[l], y[l], z[l]))
}

/// Mutable views of one chunk's part of the slot buffers.
struct ChunkBuffers<'a> {
    hist: &'a mut [Vec3],
    touching: &'a mut [u8],
    contact_slots: &'a mut [u32],
    force: &'a mut [Vec3],
    nxft: &'a mut [Vec3],
}

/// One chunk's slot buffers for a worker of the parallel pass: (chunk, history, n × F_t, touching,
/// force).
type ChunkTask<'a> = (
    usize,
    &'a mut [Vec3],
    &'a mut [Vec3],
    &'a mut [u8],
    &'a mut [Vec3],
);

/// The first `len` entries of a contact-slot buffer, grown when a chunk needs more.
fn chunk_slots(buf: &mut Vec<u32>, len: usize) -> &mut [u32] {
    if buf.len() < len {
        buf.resize(len, 0);
    }
    &mut buf[..len]
}

/// Detects and evaluates the contacts of rows `rows`, whose slots start at `slot_base`.
fn chunk_pass<const FRICTION: bool>(
    inp: &PairInputs<'_>,
    kicks: &HalfKicks,
    rows: std::ops::Range<usize>,
    slot_base: usize,
    mut b: ChunkBuffers<'_>,
) {
    let list = inp.list;
    let (pos, rad) = (inp.pos, inp.radius);
    let slots = list.start[rows.start] as usize..list.start[rows.end] as usize;
    debug_assert_eq!(slots.start, slot_base);
    debug_assert!(list
        .j
        .iter()
        .chain(&list.row)
        .all(|&j| (j as usize) < pos.len() && (j as usize) < rad.len()));
    // One flat loop over the chunk's slots (no per-row inner loop whose variable trip count would
    // cost a mispredicted exit per particle). Contacts are packed at the front of
    // `contact_slots`, candidates for a closing step at its back (together at most one per slot).
    let last = b.contact_slots.len().wrapping_sub(1);
    let mut n = 0usize;
    let mut closing = 0usize;
    let pairs = list.row[slots.clone()].iter().zip(&list.j[slots]);
    for (local, ((&i, &j), t)) in pairs.zip(b.touching.iter_mut()).enumerate() {
        // SAFETY: the list was built for these particle arrays, so i, j < pos.len() = rad.len().
        let (pi, pj, ri, rj) = unsafe {
            (
                pos.get_unchecked(i as usize),
                pos.get_unchecked(j as usize),
                *rad.get_unchecked(i as usize),
                *rad.get_unchecked(j as usize),
            )
        };
        let rs = ri + rj;
        let touching = (pi - pj).norm_squared() < rs * rs;
        // SAFETY: n counts the contacts among the slots before this one, so n <= local, and
        // local < touching.len() = contact_slots.len().
        unsafe { *b.contact_slots.get_unchecked_mut(n) = local as u32 };
        n += touching as usize;
        let was = std::mem::replace(t, touching as u8);
        if !touching & (was != APART) {
            // The pair separated (or the list was rebuilt, or its closing step is over): its force
            // and history end.
            b.force[local] = Vec3::zeros();
            if FRICTION {
                b.nxft[local] = Vec3::zeros();
                b.hist[local] = Vec3::zeros();
            }
            if (was == TOUCHING) & inp.resolve {
                // n + closing <= local (each earlier slot is one or the other, or neither), so
                // this lands at or after position n and before every earlier candidate.
                b.contact_slots[last - closing] = local as u32;
                closing += 1;
            }
        }
    }
    kernel::<FRICTION>(inp, kicks, slot_base, n, &mut b);
    for c in 0..closing {
        let local = b.contact_slots[last - c] as usize;
        if let Some(f) = pair_closing(inp, kicks, slot_base + local) {
            b.force[local] = f;
            b.touching[local] = CLOSED;
        }
    }
}

/// The closing step of slot `s`, whose pair is apart now: the force on i, if the pair overlapped
/// before the drift. The overlap then, δ_{n−1}, is computed from the positions before the drift,
/// x − vΔt (as the integrator moved them), and must exceed a round-off margin η: the positions
/// recovered differ from the true ones by about an ulp, and with the margin an overlap found here
/// is one the previous pass saw (so the decision does not depend on whether the list was rebuilt
/// in between). A closing missed for lying within η of the surface costs at most η/|v|Δt of the
/// correction.
#[inline(never)]
fn pair_closing(inp: &PairInputs<'_>, kicks: &HalfKicks, s: usize) -> Option<Vec3> {
    let (i, j) = (inp.list.row[s] as usize, inp.list.j[s] as usize);
    let (pi, pj) = (inp.pos[i], inp.pos[j]);
    let (vi, vj) = (inp.vel[i], inp.vel[j]);
    let rs = inp.radius[i] + inp.radius[j];
    let dt = inp.dt;
    let prev = (pi - vi * dt) - (pj - vj * dt);
    let eta = 16.0 * f64::EPSILON * (pi.amax() + pj.amax() + rs);
    let reach = rs - eta;
    if !(reach > 0.0 && prev.norm_squared() < reach * reach) {
        return None;
    }
    let d = pi - pj;
    let dist = d.norm();
    let (delta, delta_prev) = (rs - dist, rs - prev.norm());
    if !(dist > 0.0 && delta_prev > delta) {
        return None;
    }
    let n = d / dist;
    let vn_hat = ((vi + kicks.dv[i]) - (vj + kicks.dv[j])).dot(&n);
    let w = contact::normal::closing_weight(delta, delta_prev);
    Some(n * contact::normal::closing(inp.law, vn_hat, inp.gamma.get(s), w))
}

/// Evaluates the `n` contacts packed at the front of `b.contact_slots`, [`L`] at a time.
#[inline(never)]
fn kernel<const FRICTION: bool>(
    inp: &PairInputs<'_>,
    kicks: &HalfKicks,
    slot_base: usize,
    n: usize,
    b: &mut ChunkBuffers<'_>,
) {
    let list = inp.list;
    let law = inp.law;
    let zero = Lanes::splat(0.0);
    let one = Lanes::splat(1.0);
    let mut k = 0;
    while k < n {
        let valid = (n - k).min(L);
        let hl: [usize; L] =
            std::array::from_fn(|l| b.contact_slots[k + l.min(valid - 1)] as usize);
        let sl: [usize; L] = std::array::from_fn(|l| hl[l] + slot_base);
        let ii: [usize; L] = std::array::from_fn(|l| list.row[sl[l]] as usize);
        let jj: [usize; L] = std::array::from_fn(|l| list.j[sl[l]] as usize);
        let d = lane3(inp.pos, &ii) - lane3(inp.pos, &jj);
        let ri = lane1(inp.radius, &ii);
        let rj = lane1(inp.radius, &jj);
        let dist = d.norm2().sqrt();
        let nonzero = dist.simd_gt(zero);
        let inv = nonzero.select(one / nonzero.select(dist, one), zero);
        let n_hat = V3::select(nonzero, &d.scale(inv), &V3::new(zero, zero, one));
        let (vi, vj) = (lane3(inp.vel, &ii), lane3(inp.vel, &jj));
        let mut vrel = vi - vj;
        let mut vrel_hat = (vi + lane3(&kicks.dv, &ii)) - (vj + lane3(&kicks.dv, &jj));
        let mut h = V3::zero();
        if FRICTION {
            let (oi, oj) = (lane3(inp.omega, &ii), lane3(inp.omega, &jj));
            let w = oi.scale(ri) + oj.scale(rj);
            vrel = vrel - w.cross(&n_hat);
            let w_hat =
                (oi + lane3(&kicks.dw, &ii)).scale(ri) + (oj + lane3(&kicks.dw, &jj)).scale(rj);
            vrel_hat = vrel_hat - w_hat.cross(&n_hat);
            h = lane3(b.hist, &hl);
        }
        let gamma = match inp.gamma {
            PairGamma::Uniform(g) => Lanes::splat(*g),
            PairGamma::PerSlot(g) => lane1(g, &sl),
        };
        let ContactOutput {
            force, n_cross_ft, ..
        } = contact::evaluate::<Lanes, FRICTION>(
            law,
            &n_hat,
            ri + rj - dist,
            &vrel,
            &vrel_hat,
            gamma,
            &mut h,
            inp.dt,
            inp.resolve,
        );
        let f = unlane(&force);
        let t = unlane(&n_cross_ft);
        let hv = unlane(&h);
        for l in 0..valid {
            b.force[hl[l]] = f[l];
            if FRICTION {
                b.nxft[hl[l]] = t[l];
                b.hist[hl[l]] = hv[l];
            }
        }
        k += L;
    }
}

/// Sums the pair forces of particles `range`: force = (Σ own slots in list order) +
/// (Σ incoming slots in ascending partner order) + m g, and likewise for the torque. Both sums are
/// flat loops over slots (no per-particle inner loop), accumulated in `force`/`torque` and in the
/// caller's `incoming` buffers.
#[allow(clippy::too_many_arguments)]
fn gather<const FRICTION: bool>(
    list: &NeighborList,
    scratch: &Scratch,
    range: std::ops::Range<usize>,
    force: &mut [Vec3],
    torque: &mut [Vec3],
    incoming: &mut [(Vec3, Vec3)],
    radius: &[f64],
    mass: &[f64],
    gravity: Vec3,
) {
    let base = range.start;
    let (cf, ct) = (&scratch.force, &scratch.nxft);
    force.fill(Vec3::zeros());
    if FRICTION {
        torque.fill(Vec3::zeros());
    }
    incoming.fill((Vec3::zeros(), Vec3::zeros()));
    let own = list.start[range.start] as usize..list.start[range.end] as usize;
    for (s, &i) in own.clone().zip(&list.row[own]) {
        let k = i as usize - base;
        force[k] += cf[s];
        if FRICTION {
            torque[k] += ct[s];
        }
    }
    let inc = list.t_start[range.start] as usize..list.t_start[range.end] as usize;
    for (&s, &col) in list.t_slot[inc.clone()].iter().zip(&list.t_col[inc]) {
        let k = col as usize - base;
        debug_assert!((s as usize) < cf.len());
        // SAFETY: t_slot holds slot indices of this list, and the buffers have one entry per slot.
        unsafe {
            incoming[k].0 -= cf.get_unchecked(s as usize);
            if FRICTION {
                incoming[k].1 += ct.get_unchecked(s as usize);
            }
        }
    }
    for (k, inc) in incoming.iter().enumerate() {
        force[k] = (force[k] + inc.0) + gravity * mass[base + k];
        if FRICTION {
            torque[k] = (torque[k] + inc.1) * (-radius[base + k]);
        }
    }
}

/// Splits `v` into consecutive pieces at `bounds` (bounds[0] = 0, last = v.len()).
pub(crate) fn split_at_bounds<'a, T>(mut v: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (a, b) = std::mem::take(&mut v).split_at_mut(w[1] - w[0]);
        out.push(a);
        v = b;
    }
    out
}

/// The pair pass: writes force = Σ pairs + m g and torque = Σ pairs for every particle.
/// `bounds` are the particle chunk limits (multiples of [`CHUNK`]); `parallel` runs the chunks on
/// the current rayon pool. `scratch` must have been [`Scratch::reset`] for this list.
///
/// Serially, each chunk is gathered right after its own contacts are evaluated: all the slots a
/// particle gathers belong to rows at or below its own, so they are complete, and still in cache.
/// In parallel, all chunks are evaluated first and gathered afterwards. The sums are the same.
pub(crate) fn pairs<const FRICTION: bool>(
    inp: &PairInputs<'_>,
    out: PairOutputs<'_>,
    scratch: &mut Scratch,
    bounds: &[usize],
    parallel: bool,
) {
    let list = inp.list;
    let slot_bounds: Vec<usize> = bounds.iter().map(|&b| list.start[b] as usize).collect();
    let nchunks = bounds.len() - 1;
    let (mass, gravity) = (out.mass, out.gravity);
    // The forces and torques still hold the previous evaluation's.
    scratch.kicks.update::<FRICTION>(
        out.force,
        out.torque,
        inp.inv_mass,
        inp.inv_inertia,
        inp.dt,
        inp.resolve,
        parallel,
    );
    if !parallel {
        for c in 0..nchunks {
            let (sa, sb) = (slot_bounds[c], slot_bounds[c + 1]);
            let (hist, nxft): (&mut [Vec3], &mut [Vec3]) = if FRICTION {
                (&mut out.hist[sa..sb], &mut scratch.nxft[sa..sb])
            } else {
                (&mut [], &mut [])
            };
            let b = ChunkBuffers {
                hist,
                touching: &mut scratch.touching[sa..sb],
                contact_slots: chunk_slots(&mut scratch.contact_slots, sb - sa),
                force: &mut scratch.force[sa..sb],
                nxft,
            };
            chunk_pass::<FRICTION>(inp, &scratch.kicks, bounds[c]..bounds[c + 1], sa, b);
            let (pa, pb) = (bounds[c], bounds[c + 1]);
            let torque: &mut [Vec3] = if FRICTION {
                &mut out.torque[pa..pb]
            } else {
                &mut []
            };
            scratch.incoming.resize(pb - pa, Default::default());
            let mut incoming = std::mem::take(&mut scratch.incoming);
            gather::<FRICTION>(
                list,
                scratch,
                pa..pb,
                &mut out.force[pa..pb],
                torque,
                &mut incoming,
                inp.radius,
                mass,
                gravity,
            );
            scratch.incoming = incoming;
        }
        return;
    }
    {
        let fb: &[usize] = if FRICTION { &slot_bounds } else { &[0, 0] };
        let mut hist = split_at_bounds(&mut out.hist[..], fb).into_iter();
        let mut nxft = split_at_bounds(&mut scratch.nxft[..], fb).into_iter();
        let tc = split_at_bounds(&mut scratch.touching[..], &slot_bounds);
        let cf = split_at_bounds(&mut scratch.force[..], &slot_bounds);
        let tasks: Vec<_> = tc
            .into_iter()
            .zip(cf)
            .enumerate()
            .map(|(c, (touching, force))| {
                let (hist, nxft) = if FRICTION {
                    (hist.next().unwrap(), nxft.next().unwrap())
                } else {
                    (&mut [][..], &mut [][..])
                };
                (c, hist, nxft, touching, force)
            })
            .collect();
        let kicks = &scratch.kicks;
        let run = |buf: &mut Vec<u32>, (c, hist, nxft, touching, force): ChunkTask<'_>| {
            let b = ChunkBuffers {
                contact_slots: chunk_slots(buf, touching.len()),
                hist,
                touching,
                force,
                nxft,
            };
            chunk_pass::<FRICTION>(inp, kicks, bounds[c]..bounds[c + 1], slot_bounds[c], b)
        };
        tasks.into_par_iter().for_each_init(Vec::new, run);
    }
    let scratch = &*scratch;
    let forces = split_at_bounds(&mut out.force[..], bounds);
    let mut torques =
        split_at_bounds(&mut out.torque[..], if FRICTION { bounds } else { &[0, 0] }).into_iter();
    let tasks: Vec<_> = forces
        .into_iter()
        .enumerate()
        .map(|(c, f)| {
            (
                c,
                f,
                if FRICTION {
                    torques.next().unwrap()
                } else {
                    &mut [][..]
                },
            )
        })
        .collect();
    tasks.into_par_iter().for_each(|(c, f, t)| {
        let mut incoming = vec![Default::default(); f.len()];
        gather::<FRICTION>(
            list,
            scratch,
            bounds[c]..bounds[c + 1],
            f,
            t,
            &mut incoming,
            inp.radius,
            mass,
            gravity,
        )
    });
}

/// One wall's neighbour list: the particles within the skin of it, with their history.
#[derive(Debug, Clone, Default)]
pub struct WallList {
    /// Storage index of each listed particle.
    pub particle: Vec<u32>,
    /// γ_n of each entry (wall contact: m_eff = m), kg/s.
    pub gamma: Vec<f64>,
    /// Tangential history of each entry (empty without friction), m.
    pub hist: Vec<Vec3>,
    /// For a two-sided wall (the orifice plate), the face each entry is touching: +1 above,
    /// −1 below, 0 not in face contact (see [`crate::walls::orifice_plate`]); empty for one-sided
    /// walls.
    pub side: Vec<i8>,
    /// Force the wall applied on each entry at the last evaluation (zero when apart, except in
    /// the closing step after a release), N: what [`crate::Simulation::contacts`] reports.
    pub applied: Vec<Vec3>,
    /// r_i n × F_t of each entry at the last evaluation (subtracted from the particle's torque;
    /// empty without friction), N m.
    pub applied_torque: Vec<Vec3>,
}

impl WallList {
    /// Re-inserts particle `k` (storage index), just moved: its entry, if any, starts afresh (no
    /// history, no applied force, no remembered face) when it is `near` the wall (within a skin),
    /// and goes when it is not; a particle newly near gets an entry, in storage order, with
    /// damping coefficient `gamma`. What a rebuild at the new position gives this wall's list.
    pub(crate) fn reinsert(&mut self, k: u32, near: bool, gamma: f64) {
        let len = self.particle.len();
        match (self.particle.binary_search(&k), near) {
            (Ok(e), true) => {
                for v in [&mut self.hist, &mut self.applied, &mut self.applied_torque] {
                    if v.len() == len {
                        v[e] = Vec3::zeros();
                    }
                }
                if self.side.len() == len {
                    self.side[e] = 0;
                }
            }
            (Ok(e), false) => {
                self.particle.remove(e);
                self.gamma.remove(e);
                for v in [&mut self.hist, &mut self.applied, &mut self.applied_torque] {
                    if v.len() == len {
                        v.remove(e);
                    }
                }
                if self.side.len() == len {
                    self.side.remove(e);
                }
            }
            (Err(e), true) => {
                self.particle.insert(e, k);
                self.gamma.insert(e, gamma);
                for v in [&mut self.hist, &mut self.applied, &mut self.applied_torque] {
                    if v.len() == len {
                        v.insert(e, Vec3::zeros());
                    }
                }
                if self.side.len() == len {
                    self.side.insert(e, 0);
                }
            }
            (Err(_), false) => {}
        }
    }
}

/// Read-only inputs of a wall pass.
pub(crate) struct WallInputs<'a> {
    pub pos: &'a [Vec3],
    pub vel: &'a [Vec3],
    pub omega: &'a [Vec3],
    pub radius: &'a [f64],
    pub law: &'a ContactLaw,
    pub dt: f64,
    /// The half kicks of the previous evaluation ([`Scratch::half_kicks`]).
    pub kicks: (&'a [Vec3], &'a [Vec3]),
    /// As in [`PairInputs`].
    pub resolve: bool,
}

/// Wall entries per parallel task.
const WALL_CHUNK: usize = 256;

/// Adds the contact forces of one wall to the particles it lists: each entry's force (and
/// torque) is evaluated on its own, in parallel when `parallel`, and then added to its particle in
/// entry order, so the sums are the same for any thread count (a particle appears at most once in
/// a wall's list).
///
/// A listed particle apart from the wall gets the closing step of the normal law when it
/// overlapped the wall before the drift, δ_{n−1} = δ_n + (v·n)Δt > 0 (exact for a plane and the
/// plate's faces, to O(v_t²Δt²/R) on the cylinder and the rim): like the opening, the decision
/// reads the state only.
pub(crate) fn wall_pass<const FRICTION: bool>(
    wall: &Wall,
    wl: &mut WallList,
    inp: &WallInputs<'_>,
    force: &mut [Vec3],
    torque: &mut [Vec3],
    parallel: bool,
) {
    let m = wl.particle.len();
    wl.applied.clear();
    wl.applied.resize(m, Vec3::zeros());
    wl.applied_torque.clear();
    if FRICTION {
        wl.applied_torque.resize(m, Vec3::zeros());
    }
    let sided = !wl.side.is_empty();
    let run = |particle: &[u32],
               gamma: &[f64],
               side: &mut [i8],
               hist: &mut [Vec3],
               applied: &mut [Vec3],
               applied_torque: &mut [Vec3]| {
        for k in 0..particle.len() {
            let side = if sided { Some(&mut side[k]) } else { None };
            let hist = if FRICTION { Some(&mut hist[k]) } else { None };
            let (f, t) =
                wall_entry::<FRICTION>(wall, particle[k] as usize, gamma[k], side, hist, inp);
            applied[k] = f;
            if FRICTION {
                applied_torque[k] = t;
            }
        }
    };
    let WallList {
        particle,
        gamma,
        hist,
        side,
        applied,
        applied_torque,
    } = wl;
    if parallel && m > WALL_CHUNK {
        let bounds: Vec<usize> = (0..m)
            .step_by(WALL_CHUNK)
            .chain(std::iter::once(m))
            .collect();
        let side_b: &[usize] = if sided { &bounds } else { &[0, 0] };
        let fric_b: &[usize] = if FRICTION { &bounds } else { &[0, 0] };
        let mut sides = split_at_bounds(&mut side[..], side_b).into_iter();
        let mut hists = split_at_bounds(&mut hist[..], fric_b).into_iter();
        let mut torques = split_at_bounds(&mut applied_torque[..], fric_b).into_iter();
        let tasks: Vec<_> = split_at_bounds(&mut applied[..], &bounds)
            .into_iter()
            .enumerate()
            .map(|(c, a)| {
                (
                    &particle[bounds[c]..bounds[c + 1]],
                    &gamma[bounds[c]..bounds[c + 1]],
                    if sided {
                        sides.next().unwrap()
                    } else {
                        &mut [][..]
                    },
                    if FRICTION {
                        hists.next().unwrap()
                    } else {
                        &mut [][..]
                    },
                    a,
                    if FRICTION {
                        torques.next().unwrap()
                    } else {
                        &mut [][..]
                    },
                )
            })
            .collect();
        tasks
            .into_par_iter()
            .for_each(|(p, g, s, h, a, t)| run(p, g, s, h, a, t));
    } else {
        run(particle, gamma, side, hist, applied, applied_torque);
    }
    for (e, &pi) in particle.iter().enumerate() {
        let i = pi as usize;
        force[i] += applied[e];
        if FRICTION {
            torque[i] -= applied_torque[e];
        }
    }
}

/// The force on one listed particle `i` from the wall (N) and, with friction, r_i n × F_t (N m,
/// subtracted from its torque), updating the entry's face `side` (two-sided walls) and history.
#[inline]
fn wall_entry<const FRICTION: bool>(
    wall: &Wall,
    i: usize,
    gamma: f64,
    side: Option<&mut i8>,
    hist: Option<&mut Vec3>,
    inp: &WallInputs<'_>,
) -> (Vec3, Vec3) {
    let (pos, vel, omega, law, dt) = (inp.pos, inp.vel, inp.omega, inp.law, inp.dt);
    let (dv, dw) = inp.kicks;
    let ri = inp.radius[i];
    let (dist, n) = match side {
        Some(s) => {
            let (dist, n, face) = wall.contact(&pos[i], *s);
            *s = if dist < ri { face } else { 0 };
            (dist, n)
        }
        None => wall.distance(&pos[i]),
    };
    if dist >= ri {
        if let Some(h) = hist {
            if *h != Vec3::zeros() {
                *h = Vec3::zeros();
            }
        }
        if inp.resolve {
            let delta = ri - dist;
            let delta_prev = delta + vel[i].dot(&n) * dt;
            if delta_prev > 0.0 {
                let vn_hat = (vel[i] + dv[i]).dot(&n);
                let w = contact::normal::closing_weight(delta, delta_prev);
                return (
                    n * contact::normal::closing(law, vn_hat, gamma, w),
                    Vec3::zeros(),
                );
            }
        }
        return (Vec3::zeros(), Vec3::zeros());
    }
    let mut vrel = vel[i];
    let mut vrel_hat = vel[i] + dv[i];
    if FRICTION {
        vrel -= (omega[i] * ri).cross(&n);
        vrel_hat -= ((omega[i] + dw[i]) * ri).cross(&n);
    }
    let mut h: V3<f64> = match &hist {
        Some(h) if FRICTION => (**h).into(),
        _ => V3::zero(),
    };
    let out = contact::evaluate::<f64, FRICTION>(
        law,
        &n.into(),
        ri - dist,
        &vrel.into(),
        &vrel_hat.into(),
        gamma,
        &mut h,
        dt,
        inp.resolve,
    );
    let mut t = Vec3::zeros();
    if FRICTION {
        if let Some(hs) = hist {
            *hs = h.into();
        }
        t = Vec3::from(out.n_cross_ft) * ri;
    }
    (Vec3::from(out.force), t)
}
