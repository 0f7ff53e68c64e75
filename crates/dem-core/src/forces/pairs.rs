//! The pair pass over the Verlet list: per chunk of rows, *detect* the slots in contact,
//! evaluate the contact law four at a time in SIMD lanes (*kernel*), resolve the *closing* steps
//! of pairs just apart, and *gather* each particle's sum in a fixed order (see [`super`]).

use super::half_kicks::HalfKicks;
use super::scratch::{Scratch, APART, CLOSED, TOUCHING};
use super::{split_at_bounds, PairGamma, L};
use crate::contact::lanes::V3;
use crate::contact::{self, ContactOutput};
use crate::material::ContactLaw;
use crate::neighbor::NeighborList;
use crate::particles::Vec3;
use rayon::prelude::*;
use wide::f64x4 as Lanes;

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
