//! The pair pass over the Verlet list: per chunk of rows, *detect* the slots in contact,
//! evaluate the contact law in SIMD lanes (*kernel*: four at a time in f64, eight in the mixed
//! precision of [`crate::precision`]), resolve the *closing* steps of pairs just apart, and
//! *gather* each particle's sum in a fixed order (see [`super`]).

use super::half_kicks::HalfKicks;
use super::scratch::{Scratch, SlotBuffers, SlotValue, Vec3f, APART, CLOSED, TOUCHING};
use super::{split_at_bounds, PairGamma, L};
use crate::contact::lanes::V3;
use crate::contact::tangential::HistoryChange;
use crate::contact::{self, ContactOutput};
use crate::material::ContactLaw;
use crate::neighbor::NeighborList;
use crate::particles::Vec3;
use crate::precision::Precision;
use rayon::prelude::*;
use wide::f32x8 as Lanes32;
use wide::f64x4 as Lanes;

/// SIMD width of the mixed-precision kernel.
const L32: usize = 8;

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

/// One group of `W` contacts of a chunk, lanes past `valid` repeating the last: the chunk-local
/// slots `hl`, the list slots `sl`, and the pair's particles `ii` (the row) and `jj`.
struct Group<const W: usize> {
    hl: [usize; W],
    sl: [usize; W],
    ii: [usize; W],
    jj: [usize; W],
}

/// The group of contacts `k .. k + valid` of `contact_slots` (`1 <= valid <= W`). The caller
/// guarantees `k + valid <= contact_slots.len()`, that each of those entries is a chunk-local slot
/// below the chunk's slot count, and that `slot_base` plus that count is within the list (as
/// [`chunk_pass`] makes them). The loads are unchecked: with bounds checks the index set-up of
/// a group took more instructions than its arithmetic.
#[inline(always)]
fn group<const W: usize>(
    list: &NeighborList,
    contact_slots: &[u32],
    slot_base: usize,
    k: usize,
    valid: usize,
) -> Group<W> {
    debug_assert!((1..=W).contains(&valid) && k + valid <= contact_slots.len());
    // SAFETY: k + l.min(valid − 1) < k + valid <= contact_slots.len() (caller).
    let hl: [usize; W] =
        std::array::from_fn(
            |l| unsafe { *contact_slots.get_unchecked(k + l.min(valid - 1)) } as usize,
        );
    let sl: [usize; W] = std::array::from_fn(|l| hl[l] + slot_base);
    debug_assert!(sl.iter().all(|&s| s < list.row.len() && s < list.j.len()));
    // SAFETY: every sl[l] is a slot of this list (caller).
    let ii: [usize; W] =
        std::array::from_fn(|l| unsafe { *list.row.get_unchecked(sl[l]) } as usize);
    let jj: [usize; W] = std::array::from_fn(|l| unsafe { *list.j.get_unchecked(sl[l]) } as usize);
    Group { hl, sl, ii, jj }
}

/// `buf[hl[l]] = v[l]` for the group's first `valid` lanes. `hl` comes from [`group`], so every
/// index is a slot of the chunk, and `buf` is one of the chunk's per-slot buffers.
#[inline(always)]
fn store<T: Copy, const W: usize>(buf: &mut [T], hl: &[usize; W], v: &[T; W], valid: usize) {
    debug_assert!(hl[..valid].iter().all(|&h| h < buf.len()));
    for l in 0..valid {
        // SAFETY: as above.
        unsafe { *buf.get_unchecked_mut(hl[l]) = v[l] };
    }
}

/// Mutable views of one chunk's part of the slot buffers.
struct ChunkBuffers<'a, S> {
    hist: &'a mut [Vec3],
    touching: &'a mut [u8],
    contact_slots: &'a mut [u32],
    force: &'a mut [S],
    nxft: &'a mut [S],
}

/// One chunk's slot buffers for a worker of the parallel pass: (chunk, history, n × F_t, touching,
/// force).
type ChunkTask<'a, S> = (
    usize,
    &'a mut [Vec3],
    &'a mut [S],
    &'a mut [u8],
    &'a mut [S],
);

/// A kernel of one precision: evaluates the `n` contacts packed at the front of
/// `b.contact_slots`, writing the force on i, n × F_t and the history per slot.
trait Kernel: SlotValue {
    fn kernel<const FRICTION: bool>(
        inp: &PairInputs<'_>,
        kicks: &HalfKicks,
        slot_base: usize,
        n: usize,
        b: &mut ChunkBuffers<'_, Self>,
    );
}

impl Kernel for Vec3 {
    #[inline(always)]
    fn kernel<const FRICTION: bool>(
        inp: &PairInputs<'_>,
        kicks: &HalfKicks,
        slot_base: usize,
        n: usize,
        b: &mut ChunkBuffers<'_, Self>,
    ) {
        kernel::<FRICTION>(inp, kicks, slot_base, n, b)
    }
}

impl Kernel for Vec3f {
    #[inline(always)]
    fn kernel<const FRICTION: bool>(
        inp: &PairInputs<'_>,
        kicks: &HalfKicks,
        slot_base: usize,
        n: usize,
        b: &mut ChunkBuffers<'_, Self>,
    ) {
        kernel_mixed::<FRICTION>(inp, kicks, slot_base, n, b)
    }
}

/// The first `len` entries of a contact-slot buffer, grown when a chunk needs more.
fn chunk_slots(buf: &mut Vec<u32>, len: usize) -> &mut [u32] {
    if buf.len() < len {
        buf.resize(len, 0);
    }
    &mut buf[..len]
}

/// Detects and evaluates the contacts of rows `rows`, whose slots start at `slot_base`.
fn chunk_pass<const FRICTION: bool, S: Kernel>(
    inp: &PairInputs<'_>,
    kicks: &HalfKicks,
    rows: std::ops::Range<usize>,
    slot_base: usize,
    mut b: ChunkBuffers<'_, S>,
) {
    let list = inp.list;
    let (pos, rad) = (inp.pos, inp.radius);
    let slots = list.start[rows.start] as usize..list.start[rows.end] as usize;
    debug_assert_eq!(slots.start, slot_base);
    // The kernels' unchecked loads rely on these (see `group`).
    debug_assert!(slots.end <= list.row.len() && slots.end <= list.j.len());
    debug_assert_eq!(b.touching.len(), slots.len());
    debug_assert_eq!(b.force.len(), slots.len());
    debug_assert!(!FRICTION || (b.hist.len() == slots.len() && b.nxft.len() == slots.len()));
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
            b.force[local] = S::zero();
            if FRICTION {
                b.nxft[local] = S::zero();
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
    S::kernel::<FRICTION>(inp, kicks, slot_base, n, &mut b);
    for c in 0..closing {
        let local = b.contact_slots[last - c] as usize;
        if let Some(f) = pair_closing(inp, kicks, slot_base + local) {
            b.force[local] = S::narrow(f);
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

/// Evaluates the `n` contacts packed at the front of `b.contact_slots`, [`L`] at a time, in f64.
#[inline(never)]
fn kernel<const FRICTION: bool>(
    inp: &PairInputs<'_>,
    kicks: &HalfKicks,
    slot_base: usize,
    n: usize,
    b: &mut ChunkBuffers<'_, Vec3>,
) {
    let list = inp.list;
    let law = inp.law;
    let zero = Lanes::splat(0.0);
    let one = Lanes::splat(1.0);
    let mut k = 0;
    while k < n {
        let valid = (n - k).min(L);
        let Group { hl, sl, ii, jj } = group::<L>(list, b.contact_slots, slot_base, k, valid);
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
            None,
        );
        store(b.force, &hl, &unlane(&force), valid);
        if FRICTION {
            store(b.nxft, &hl, &unlane(&n_cross_ft), valid);
            store(b.hist, &hl, &unlane(&h), valid);
        }
        k += L;
    }
}

/// Two groups of four f64 lanes rounded into one group of eight f32 lanes.
#[inline(always)]
fn narrow2(a: Lanes, b: Lanes) -> Lanes32 {
    let (a, b) = (a.to_array(), b.to_array());
    Lanes32::new([
        a[0] as f32,
        a[1] as f32,
        a[2] as f32,
        a[3] as f32,
        b[0] as f32,
        b[1] as f32,
        b[2] as f32,
        b[3] as f32,
    ])
}

/// [`narrow2`] per component.
#[inline(always)]
fn narrow2v(a: &V3<Lanes>, b: &V3<Lanes>) -> V3<Lanes32> {
    V3::new(narrow2(a.x, b.x), narrow2(a.y, b.y), narrow2(a.z, b.z))
}

/// Lanes 4h..4h + 4 of an index group of eight.
#[inline(always)]
fn half(idx: &[usize; L32], h: usize) -> [usize; L] {
    std::array::from_fn(|l| idx[L * h + l])
}

#[inline(always)]
fn unlane32(v: &V3<Lanes32>) -> [Vec3f; L32] {
    let (x, y, z) = (v.x.to_array(), v.y.to_array(), v.z.to_array());
    std::array::from_fn(|l| Vec3f::new(x[l], y[l], z[l]))
}

/// The pair-relative quantities of four contacts, in f64: separation d, its length, the overlap
/// δ, and the relative velocities of the drift and extrapolated (translation only).
struct Relative {
    d: V3<Lanes>,
    dist: Lanes,
    delta: Lanes,
    vrel: V3<Lanes>,
    vrel_hat: V3<Lanes>,
}

#[inline(always)]
fn relative(inp: &PairInputs<'_>, kicks: &HalfKicks, ii: &[usize; L], jj: &[usize; L]) -> Relative {
    let d = lane3(inp.pos, ii) - lane3(inp.pos, jj);
    let dist = d.norm2().sqrt();
    let delta = (lane1(inp.radius, ii) + lane1(inp.radius, jj)) - dist;
    let (vi, vj) = (lane3(inp.vel, ii), lane3(inp.vel, jj));
    let vrel = vi - vj;
    let vrel_hat = (vi + lane3(&kicks.dv, ii)) - (vj + lane3(&kicks.dv, jj));
    Relative {
        d,
        dist,
        delta,
        vrel,
        vrel_hat,
    }
}

/// Evaluates the `n` contacts packed at the front of `b.contact_slots`, [`L32`] at a time, in
/// mixed precision ([`crate::precision`]): the separation, its length, the overlap and the
/// translational relative velocities are formed in f64 (two groups of four lanes) and rounded;
/// the law runs in f32 on eight lanes.
#[inline(never)]
fn kernel_mixed<const FRICTION: bool>(
    inp: &PairInputs<'_>,
    kicks: &HalfKicks,
    slot_base: usize,
    n: usize,
    b: &mut ChunkBuffers<'_, Vec3f>,
) {
    let list = inp.list;
    let law = inp.law;
    let zero = Lanes32::splat(0.0);
    let one = Lanes32::splat(1.0);
    let mut k = 0;
    while k < n {
        let valid = (n - k).min(L32);
        let Group { hl, sl, ii, jj } = group::<L32>(list, b.contact_slots, slot_base, k, valid);
        let (i0, i1, j0, j1) = (half(&ii, 0), half(&ii, 1), half(&jj, 0), half(&jj, 1));
        // The pair-relative quantities in f64, rounded once.
        let (r0, r1) = (
            relative(inp, kicks, &i0, &j0),
            relative(inp, kicks, &i1, &j1),
        );
        let d = narrow2v(&r0.d, &r1.d);
        let dist = narrow2(r0.dist, r1.dist);
        let delta = narrow2(r0.delta, r1.delta);
        let mut vrel = narrow2v(&r0.vrel, &r1.vrel);
        let mut vrel_hat = narrow2v(&r0.vrel_hat, &r1.vrel_hat);
        // The law, in f32.
        let nonzero = dist.simd_gt(zero);
        let inv = nonzero.select(one / nonzero.select(dist, one), zero);
        let n_hat = V3::select(nonzero, &d.scale(inv), &V3::new(zero, zero, one));
        let mut h = V3::zero();
        if FRICTION {
            let ri = narrow2(lane1(inp.radius, &i0), lane1(inp.radius, &i1));
            let rj = narrow2(lane1(inp.radius, &j0), lane1(inp.radius, &j1));
            // ω is loaded once per half; ω̂ = ω + Δω is formed from it in f64, then rounded.
            let (wi0, wi1) = (lane3(inp.omega, &i0), lane3(inp.omega, &i1));
            let (wj0, wj1) = (lane3(inp.omega, &j0), lane3(inp.omega, &j1));
            let (oi, oj) = (narrow2v(&wi0, &wi1), narrow2v(&wj0, &wj1));
            let w = oi.scale(ri) + oj.scale(rj);
            vrel = vrel - w.cross(&n_hat);
            let hat = |w: V3<Lanes>, idx: &[usize; L]| w + lane3(&kicks.dw, idx);
            let oi_hat = narrow2v(&hat(wi0, &i0), &hat(wi1, &i1));
            let oj_hat = narrow2v(&hat(wj0, &j0), &hat(wj1, &j1));
            let w_hat = oi_hat.scale(ri) + oj_hat.scale(rj);
            vrel_hat = vrel_hat - w_hat.cross(&n_hat);
            h = narrow2v(&lane3(b.hist, &half(&hl, 0)), &lane3(b.hist, &half(&hl, 1)));
        }
        let gamma = match inp.gamma {
            PairGamma::Uniform(g) => Lanes32::splat(*g as f32),
            PairGamma::PerSlot(g) => narrow2(lane1(g, &half(&sl, 0)), lane1(g, &half(&sl, 1))),
        };
        let mut change = HistoryChange {
            delta: V3::zero(),
            reset: zero,
        };
        let ContactOutput {
            force, n_cross_ft, ..
        } = contact::evaluate::<Lanes32, FRICTION>(
            law,
            &n_hat,
            delta,
            &vrel,
            &vrel_hat,
            gamma,
            &mut h,
            inp.dt,
            inp.resolve,
            Some(&mut change),
        );
        store(b.force, &hl, &unlane32(&force), valid);
        if FRICTION {
            store(b.nxft, &hl, &unlane32(&n_cross_ft), valid);
            // The history accumulates in f64: ξ + Δξ, with the step's change Δξ from the law
            // (formed in f32, so rounded relative to itself, not to ξ); the law's own value where
            // it reset ξ to the Coulomb limit.
            let hv = unlane32(&h);
            let dv = unlane32(&change.delta);
            let reset = change.reset.to_bitmask();
            debug_assert!(hl[..valid].iter().all(|&h| h < b.hist.len()));
            for l in 0..valid {
                // SAFETY: hl comes from `group`, so each index is a slot of the chunk.
                let s = unsafe { b.hist.get_unchecked_mut(hl[l]) };
                *s = if (reset >> l) & 1 != 0 {
                    hv[l].widen()
                } else {
                    *s + dv[l].widen()
                };
            }
        }
        k += L32;
    }
}

/// Sums the pair forces of particles `range`: force = (Σ own slots in list order) +
/// (Σ incoming slots in ascending partner order) + m g, and likewise for the torque. Both sums are
/// flat loops over slots (no per-particle inner loop), accumulated in `force`/`torque` and in the
/// caller's `incoming` buffers.
#[allow(clippy::too_many_arguments)]
fn gather<const FRICTION: bool, S: SlotValue>(
    list: &NeighborList,
    slots: &SlotBuffers<S>,
    range: std::ops::Range<usize>,
    force: &mut [Vec3],
    torque: &mut [Vec3],
    incoming: &mut [(Vec3, Vec3)],
    radius: &[f64],
    mass: &[f64],
    gravity: Vec3,
) {
    let base = range.start;
    let (cf, ct) = (&slots.force, &slots.nxft);
    let len = range.len();
    assert!(force.len() == len && incoming.len() == len && (!FRICTION || torque.len() == len));
    force.fill(Vec3::zeros());
    if FRICTION {
        torque.fill(Vec3::zeros());
    }
    incoming.fill((Vec3::zeros(), Vec3::zeros()));
    // The loads below are unchecked: the list is built row by row, so the rows of the chunk's own
    // slots and the columns of its incoming slots are the chunk's particles (base <= i < base +
    // len), and every slot index is below the buffers' one entry per slot.
    let own = list.start[range.start] as usize..list.start[range.end] as usize;
    debug_assert!(own.end <= cf.len() && (!FRICTION || own.end <= ct.len()));
    for (s, &i) in own.clone().zip(&list.row[own]) {
        let k = i as usize - base;
        debug_assert!(k < len);
        // SAFETY: as above.
        unsafe {
            *force.get_unchecked_mut(k) += cf.get_unchecked(s).widen();
            if FRICTION {
                *torque.get_unchecked_mut(k) += ct.get_unchecked(s).widen();
            }
        }
    }
    let inc = list.t_start[range.start] as usize..list.t_start[range.end] as usize;
    for (&s, &col) in list.t_slot[inc.clone()].iter().zip(&list.t_col[inc]) {
        let k = col as usize - base;
        debug_assert!(k < len && (s as usize) < cf.len() && (!FRICTION || (s as usize) < ct.len()));
        // SAFETY: as above.
        unsafe {
            let acc = incoming.get_unchecked_mut(k);
            acc.0 -= cf.get_unchecked(s as usize).widen();
            if FRICTION {
                acc.1 += ct.get_unchecked(s as usize).widen();
            }
        }
    }
    let (mass, radius) = (&mass[range.clone()], &radius[range]);
    for (k, (inc, m)) in incoming.iter().zip(mass).enumerate() {
        force[k] = (force[k] + inc.0) + gravity * *m;
        if FRICTION {
            torque[k] = (torque[k] + inc.1) * (-radius[k]);
        }
    }
}

/// The pair pass: writes force = Σ pairs + m g and torque = Σ pairs for every particle.
/// `bounds` are the particle chunk limits (multiples of [`super::CHUNK`]); `parallel` runs the chunks on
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
    match scratch.precision() {
        Precision::F64 => pairs_in::<FRICTION, Vec3>(inp, out, scratch, bounds, parallel),
        Precision::Mixed => pairs_in::<FRICTION, Vec3f>(inp, out, scratch, bounds, parallel),
    }
}

/// [`pairs`] with the kernel and slot buffers of one precision.
fn pairs_in<const FRICTION: bool, S: Kernel>(
    inp: &PairInputs<'_>,
    out: PairOutputs<'_>,
    scratch: &mut Scratch,
    bounds: &[usize],
    parallel: bool,
) {
    // The slot buffers are taken out of the scratch for the pass (and put back), so that they
    // and the scratch's other buffers can be borrowed apart.
    let mut slots = std::mem::take(S::buffers(scratch));
    pass::<FRICTION, S>(inp, out, scratch, &mut slots, bounds, parallel);
    *S::buffers(scratch) = slots;
}

fn pass<const FRICTION: bool, S: Kernel>(
    inp: &PairInputs<'_>,
    out: PairOutputs<'_>,
    scratch: &mut Scratch,
    slots: &mut SlotBuffers<S>,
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
            let (hist, nxft): (&mut [Vec3], &mut [S]) = if FRICTION {
                (&mut out.hist[sa..sb], &mut slots.nxft[sa..sb])
            } else {
                (&mut [], &mut [])
            };
            let b = ChunkBuffers {
                hist,
                touching: &mut scratch.touching[sa..sb],
                contact_slots: chunk_slots(&mut scratch.contact_slots, sb - sa),
                force: &mut slots.force[sa..sb],
                nxft,
            };
            chunk_pass::<FRICTION, S>(inp, &scratch.kicks, bounds[c]..bounds[c + 1], sa, b);
            let (pa, pb) = (bounds[c], bounds[c + 1]);
            let torque: &mut [Vec3] = if FRICTION {
                &mut out.torque[pa..pb]
            } else {
                &mut []
            };
            scratch.incoming.resize(pb - pa, Default::default());
            let mut incoming = std::mem::take(&mut scratch.incoming);
            gather::<FRICTION, S>(
                list,
                slots,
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
        let mut nxft = split_at_bounds(&mut slots.nxft[..], fb).into_iter();
        let tc = split_at_bounds(&mut scratch.touching[..], &slot_bounds);
        let cf = split_at_bounds(&mut slots.force[..], &slot_bounds);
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
        let run = |buf: &mut Vec<u32>, (c, hist, nxft, touching, force): ChunkTask<'_, S>| {
            let b = ChunkBuffers {
                contact_slots: chunk_slots(buf, touching.len()),
                hist,
                touching,
                force,
                nxft,
            };
            chunk_pass::<FRICTION, S>(inp, kicks, bounds[c]..bounds[c + 1], slot_bounds[c], b)
        };
        tasks.into_par_iter().for_each_init(Vec::new, run);
    }
    let slots = &*slots;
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
        gather::<FRICTION, S>(
            list,
            slots,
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
