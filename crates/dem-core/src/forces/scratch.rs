//! The pair pass's buffers, kept between steps and laid out by slot of the neighbour list.

use super::half_kicks::HalfKicks;
use crate::particles::Vec3;
use crate::precision::Precision;

/// A 3-vector of f32: the per-slot buffers of the mixed-precision kernel.
pub(crate) type Vec3f = nalgebra::Vector3<f32>;

/// A per-slot value of the pair pass (the force on i, n × F_t), in the kernel's precision: `Vec3`
/// (f64) or [`Vec3f`] (mixed, [`crate::precision`]).
pub(crate) trait SlotValue: Copy + Send + Sync + 'static {
    /// The zero vector.
    fn zero() -> Self;
    /// As f64 (exact).
    fn widen(&self) -> Vec3;
    /// From f64 (rounded to nearest).
    fn narrow(v: Vec3) -> Self;
    /// The scratch buffers of this precision.
    fn buffers(s: &mut Scratch) -> &mut SlotBuffers<Self>;
}

impl SlotValue for Vec3 {
    #[inline(always)]
    fn zero() -> Self {
        Vec3::zeros()
    }
    #[inline(always)]
    fn widen(&self) -> Vec3 {
        *self
    }
    #[inline(always)]
    fn narrow(v: Vec3) -> Self {
        v
    }
    fn buffers(s: &mut Scratch) -> &mut SlotBuffers<Self> {
        &mut s.f64_slots
    }
}

impl SlotValue for Vec3f {
    #[inline(always)]
    fn zero() -> Self {
        Vec3f::zeros()
    }
    #[inline(always)]
    fn widen(&self) -> Vec3 {
        self.cast::<f64>()
    }
    #[inline(always)]
    fn narrow(v: Vec3) -> Self {
        v.cast::<f32>()
    }
    fn buffers(s: &mut Scratch) -> &mut SlotBuffers<Self> {
        &mut s.f32_slots
    }
}

/// The law's results per slot, in one precision.
#[derive(Debug, Clone)]
pub(crate) struct SlotBuffers<S> {
    /// Force on the row particle i per slot (zero when apart), N.
    pub(super) force: Vec<S>,
    /// n × F_t per slot (zero when apart), N.
    pub(super) nxft: Vec<S>,
}

impl<S> Default for SlotBuffers<S> {
    fn default() -> Self {
        SlotBuffers {
            force: Vec::new(),
            nxft: Vec::new(),
        }
    }
}

impl<S: SlotValue> SlotBuffers<S> {
    fn reset(&mut self, nslots: usize, friction: bool) {
        self.force.resize(nslots, S::zero());
        if friction {
            self.nxft.resize(nslots, S::zero());
        }
    }

    fn edit(&mut self, edit: &crate::neighbor::SlotEdit, friction: bool) {
        self.force = edit.apply(&self.force, S::zero());
        if friction {
            self.nxft = edit.apply(&self.nxft, S::zero());
        }
    }

    fn convert<T: SlotValue>(&mut self) -> SlotBuffers<T> {
        let conv = |v: &mut Vec<S>| {
            std::mem::take(v)
                .iter()
                .map(|x| T::narrow(x.widen()))
                .collect()
        };
        SlotBuffers {
            force: conv(&mut self.force),
            nxft: conv(&mut self.nxft),
        }
    }

    fn bytes(&self) -> usize {
        (self.force.capacity() + self.nxft.capacity()) * std::mem::size_of::<S>()
    }
}

/// Per-slot contact state of the last pass.
pub(super) const APART: u8 = 0;
/// The pair touched at the last pass (or the list was just rebuilt).
pub(super) const TOUCHING: u8 = 1;
/// The pair is apart and its slot holds the closing step's force (to be cleared at the next pass).
pub(super) const CLOSED: u8 = 2;

/// Scratch buffers of the pair pass, laid out by slot: chunk c owns the slot range
/// `start[bounds[c]]..start[bounds[c+1]]` of every buffer. Kept between steps to avoid
/// allocation; [`Scratch::reset`] after each rebuild.
#[derive(Debug, Default, Clone)]
pub(crate) struct Scratch {
    /// Slots in contact of the chunk being evaluated (serial pass; each worker of the parallel
    /// pass has its own), packed at the front; sized to the chunk.
    pub(super) contact_slots: Vec<u32>,
    /// The law's results per slot, f64 path (empty in mixed precision).
    pub(super) f64_slots: SlotBuffers<Vec3>,
    /// The law's results per slot, mixed precision (empty in f64).
    pub(super) f32_slots: SlotBuffers<Vec3f>,
    /// The kernel's arithmetic.
    pub(super) precision: Precision,
    /// State of each slot at the last pass: [`APART`], [`TOUCHING`] or [`CLOSED`] (history is
    /// dropped when a pair separates).
    pub(super) touching: Vec<u8>,
    /// Per-particle incoming force and torque sums of one chunk (serial gather).
    pub(super) incoming: Vec<(Vec3, Vec3)>,
    /// Half kicks of the previous evaluation (the walls read them too).
    pub(super) kicks: HalfKicks,
}

impl Scratch {
    /// Sizes the buffers for `nslots` slots after a neighbour-list rebuild. Every slot is marked
    /// as possibly touching, so that the first pass drops the history of pairs found apart (and
    /// checks each of them for a closing step).
    pub fn reset(&mut self, nslots: usize, friction: bool) {
        match self.precision {
            Precision::F64 => self.f64_slots.reset(nslots, friction),
            Precision::Mixed => self.f32_slots.reset(nslots, friction),
        }
        self.touching.clear();
        self.touching.resize(nslots, TOUCHING);
    }

    /// Follows an edit of the neighbour list ([`crate::neighbor::NeighborList::replace_particle`]):
    /// the per-slot forces move with their pairs (new pairs: zero), so that the contacts reported
    /// before the next pass stay those applied, and every slot is marked as possibly touching, as
    /// after a rebuild (a restored checkpoint, which rebuilds, then sees the same states).
    pub fn edit(&mut self, edit: &crate::neighbor::SlotEdit, friction: bool) {
        match self.precision {
            Precision::F64 => self.f64_slots.edit(edit, friction),
            Precision::Mixed => self.f32_slots.edit(edit, friction),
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

    /// Switches the kernel's arithmetic, converting the per-slot results held (rounded to f32, or
    /// exactly to f64), so that the contacts reported before the next pass stay those applied.
    pub fn set_precision(&mut self, precision: Precision) {
        if precision == self.precision {
            return;
        }
        match precision {
            Precision::F64 => self.f64_slots = self.f32_slots.convert(),
            Precision::Mixed => self.f32_slots = self.f64_slots.convert(),
        }
        self.precision = precision;
    }

    /// The kernel's arithmetic.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Force on the row particle i of slot `s` at the last pass, N (zero for a pair apart,
    /// except in its closing step).
    pub fn slot_force(&self, s: usize) -> Vec3 {
        match self.precision {
            Precision::F64 => self.f64_slots.force[s],
            Precision::Mixed => self.f32_slots.force[s].widen(),
        }
    }

    /// The half kicks (dv, dw) of the last pass, per particle (dw is empty without friction).
    pub fn half_kicks(&self) -> (&[Vec3], &[Vec3]) {
        (&self.kicks.dv, &self.kicks.dw)
    }

    /// Bytes allocated.
    pub fn bytes(&self) -> usize {
        self.contact_slots.capacity() * 4
            + self.touching.capacity()
            + self.f64_slots.bytes()
            + self.f32_slots.bytes()
            + (self.kicks.dv.capacity() + self.kicks.dw.capacity()) * std::mem::size_of::<Vec3>()
    }
}
