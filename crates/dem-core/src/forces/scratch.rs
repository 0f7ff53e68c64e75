//! The pair pass's buffers, kept between steps and laid out by slot of the neighbour list.

use super::half_kicks::HalfKicks;
use crate::particles::Vec3;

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
    /// Force on the row particle i per slot (zero when apart), N.
    pub(super) force: Vec<Vec3>,
    /// n × F_t per slot (zero when apart), N.
    pub(super) nxft: Vec<Vec3>,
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
