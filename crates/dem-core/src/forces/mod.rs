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
//!
//! One file per concern: [`damping`] (γ_n per pair), [`half_kicks`] (the velocity
//! extrapolation), [`scratch`] (the per-slot buffers kept between steps), [`pairs`] (detect,
//! kernel, closing, gather) and [`walls`] (the walls' lists and their pass).

mod damping;
mod half_kicks;
mod pairs;
mod scratch;
mod walls;

pub(crate) use damping::PairGamma;
pub(crate) use pairs::{pairs, PairInputs, PairOutputs};
pub(crate) use scratch::Scratch;
pub use walls::WallList;
pub(crate) use walls::{wall_pass, WallInputs};

/// SIMD width of the pair kernel.
pub(crate) const L: usize = 4;

/// log2 of the number of particles per work chunk. Chunks are aligned to multiples of
/// [`CHUNK`], so the chunk of particle i is `i >> CHUNK_SHIFT`.
pub(crate) const CHUNK_SHIFT: u32 = 10;
/// Particles per work chunk.
pub(crate) const CHUNK: usize = 1 << CHUNK_SHIFT;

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
