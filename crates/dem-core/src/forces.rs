//! Force evaluation: the narrow phase over the Verlet list and the walls' lists.
//!
//! Determinism: the force on particle k is always summed in the same order,
//! `(Σ own slots in list order + Σ incoming slots in ascending partner order) + m g`, then each
//! wall in scene order. With one thread the incoming part is scattered while the rows are walked
//! (rows ascend, so each particle's incoming sum is complete when its own row starts); with several
//! threads every slot's force is written to a per-slot buffer in parallel and then gathered through
//! the transposed list. Both paths perform the same floating-point operations in the same order, so
//! results are bit-identical for any thread count.

use crate::contact::{self, ContactOutput};
use crate::material::ContactLaw;
use crate::neighbor::NeighborList;
use crate::particles::Vec3;
use crate::walls::Wall;
use rayon::prelude::*;

/// Read-only inputs of the pair pass.
pub(crate) struct PairInputs<'a> {
    pub pos: &'a [Vec3],
    pub vel: &'a [Vec3],
    pub omega: &'a [Vec3],
    pub radius: &'a [f64],
    pub list: &'a NeighborList,
    pub gamma: &'a [f64],
    pub law: &'a ContactLaw,
    pub dt: f64,
}

/// Where a row's per-slot results go.
trait SlotSink {
    fn contact(&mut self, slot: usize, j: usize, f: &Vec3, tj: &Vec3);
    fn miss(&mut self, slot: usize);
}

/// Evaluates row i (slots `base..end`), returning (Σ F on i, Σ torque on i). `hist` is the
/// row's history slice (empty without friction).
#[inline(always)]
fn row<const FRICTION: bool, S: SlotSink>(
    inp: &PairInputs<'_>,
    i: usize,
    hist: &mut [Vec3],
    base: usize,
    sink: &mut S,
) -> (Vec3, Vec3) {
    let end = inp.list.start[i + 1] as usize;
    let xi = inp.pos[i];
    let vi = inp.vel[i];
    let ri = inp.radius[i];
    let wi = if FRICTION {
        inp.omega[i] * ri
    } else {
        Vec3::zeros()
    };
    let mut fi = Vec3::zeros();
    let mut ti = Vec3::zeros();
    for s in base..end {
        let j = inp.list.j[s] as usize;
        let d = xi - inp.pos[j];
        let rj = inp.radius[j];
        let rs = ri + rj;
        let dist2 = d.norm_squared();
        if dist2 >= rs * rs {
            if FRICTION {
                let h = &mut hist[s - base];
                if *h != Vec3::zeros() {
                    *h = Vec3::zeros();
                }
            }
            sink.miss(s);
            continue;
        }
        let dist = dist2.sqrt();
        let n = if dist > 0.0 { d * (1.0 / dist) } else { Vec3::z() };
        let mut vrel = vi - inp.vel[j];
        if FRICTION {
            vrel -= (wi + inp.omega[j] * rj).cross(&n);
        }
        let mut dummy = Vec3::zeros();
        let h = if FRICTION {
            &mut hist[s - base]
        } else {
            &mut dummy
        };
        let ContactOutput {
            force, n_cross_ft, ..
        } = contact::evaluate::<FRICTION>(inp.law, &n, rs - dist, &vrel, inp.gamma[s], h, inp.dt);
        fi += force;
        let tj = if FRICTION {
            ti -= n_cross_ft * ri;
            -(n_cross_ft * rj)
        } else {
            Vec3::zeros()
        };
        sink.contact(s, j, &force, &tj);
    }
    (fi, ti)
}

struct ScatterSink<'a> {
    t_force: &'a mut [Vec3],
    t_torque: &'a mut [Vec3],
    friction: bool,
}

impl SlotSink for ScatterSink<'_> {
    #[inline(always)]
    fn contact(&mut self, _slot: usize, j: usize, f: &Vec3, tj: &Vec3) {
        self.t_force[j] -= f;
        if self.friction {
            self.t_torque[j] += tj;
        }
    }
    #[inline(always)]
    fn miss(&mut self, _slot: usize) {}
}

struct BufferSink<'a> {
    base: usize,
    slot_force: &'a mut [Vec3],
    slot_torque: &'a mut [Vec3],
    friction: bool,
}

impl SlotSink for BufferSink<'_> {
    #[inline(always)]
    fn contact(&mut self, slot: usize, _j: usize, f: &Vec3, tj: &Vec3) {
        self.slot_force[slot - self.base] = *f;
        if self.friction {
            self.slot_torque[slot - self.base] = *tj;
        }
    }
    #[inline(always)]
    fn miss(&mut self, slot: usize) {
        self.slot_force[slot - self.base] = Vec3::zeros();
        if self.friction {
            self.slot_torque[slot - self.base] = Vec3::zeros();
        }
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

/// Scratch buffers of the force passes (kept between steps to avoid allocation).
#[derive(Debug, Default, Clone)]
pub(crate) struct Scratch {
    pub t_force: Vec<Vec3>,
    pub t_torque: Vec<Vec3>,
    pub slot_force: Vec<Vec3>,
    pub slot_torque: Vec<Vec3>,
}

/// Serial pair pass: writes force = Σ pairs + m g and torque = Σ pairs for every particle.
pub(crate) fn pairs_serial<const FRICTION: bool>(
    inp: &PairInputs<'_>,
    out: PairOutputs<'_>,
    scratch: &mut Scratch,
) {
    let n = inp.pos.len();
    scratch.t_force.clear();
    scratch.t_force.resize(n, Vec3::zeros());
    if FRICTION {
        scratch.t_torque.clear();
        scratch.t_torque.resize(n, Vec3::zeros());
    }
    let mut sink = ScatterSink {
        t_force: &mut scratch.t_force,
        t_torque: &mut scratch.t_torque,
        friction: FRICTION,
    };
    for i in 0..n {
        let base = inp.list.start[i] as usize;
        let hist: &mut [Vec3] = if FRICTION {
            &mut out.hist[base..inp.list.start[i + 1] as usize]
        } else {
            &mut []
        };
        let (fi, ti) = row::<FRICTION, _>(inp, i, hist, base, &mut sink);
        out.force[i] = (fi + sink.t_force[i]) + out.gravity * out.mass[i];
        if FRICTION {
            out.torque[i] = ti + sink.t_torque[i];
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

/// Parallel pair pass (same arithmetic as [`pairs_serial`]). `bounds`: particle chunk limits.
#[allow(clippy::needless_range_loop)] // index k addresses several arrays and the transposed list
pub(crate) fn pairs_parallel<const FRICTION: bool>(
    inp: &PairInputs<'_>,
    out: PairOutputs<'_>,
    scratch: &mut Scratch,
    bounds: &[usize],
) {
    let nslot = inp.list.len();
    scratch.slot_force.resize(nslot, Vec3::zeros());
    if FRICTION {
        scratch.slot_torque.resize(nslot, Vec3::zeros());
    }
    let slot_bounds: Vec<usize> = bounds.iter().map(|&b| inp.list.start[b] as usize).collect();
    {
        let forces = split_at_bounds(&mut out.force[..], bounds);
        let torques = split_at_bounds(&mut out.torque[..], if FRICTION { bounds } else { &[0, 0] });
        let hists = split_at_bounds(
            &mut out.hist[..],
            if FRICTION { &slot_bounds } else { &[0, 0] },
        );
        let sf = split_at_bounds(&mut scratch.slot_force[..], &slot_bounds);
        let st = split_at_bounds(
            &mut scratch.slot_torque[..],
            if FRICTION { &slot_bounds } else { &[0, 0] },
        );
        let mut torques = torques.into_iter();
        let mut hists = hists.into_iter();
        let mut st = st.into_iter();
        let tasks: Vec<_> = forces
            .into_iter()
            .zip(sf)
            .enumerate()
            .map(|(c, (f, sf))| {
                let (t, h, st) = if FRICTION {
                    (
                        torques.next().unwrap(),
                        hists.next().unwrap(),
                        st.next().unwrap(),
                    )
                } else {
                    (&mut [][..], &mut [][..], &mut [][..])
                };
                (c, f, t, h, sf, st)
            })
            .collect();
        tasks.into_par_iter().for_each(|(c, f, t, h, sf, st)| {
            let sbase = slot_bounds[c];
            let mut sink = BufferSink {
                base: sbase,
                slot_force: sf,
                slot_torque: st,
                friction: FRICTION,
            };
            for i in bounds[c]..bounds[c + 1] {
                let base = inp.list.start[i] as usize;
                let end = inp.list.start[i + 1] as usize;
                let hist: &mut [Vec3] = if FRICTION {
                    &mut h[base - sbase..end - sbase]
                } else {
                    &mut []
                };
                let (fi, ti) = row::<FRICTION, _>(inp, i, hist, base, &mut sink);
                f[i - bounds[c]] = fi;
                if FRICTION {
                    t[i - bounds[c]] = ti;
                }
            }
        });
    }
    // Gather incoming slots in ascending partner order.
    let slot_force = &scratch.slot_force;
    let slot_torque = &scratch.slot_torque;
    let list = inp.list;
    let gravity = out.gravity;
    let mass = out.mass;
    let forces = split_at_bounds(&mut out.force[..], bounds);
    let torques: Vec<&mut [Vec3]> = if FRICTION {
        split_at_bounds(&mut out.torque[..], bounds)
    } else {
        Vec::new()
    };
    let mut torques = torques.into_iter();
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
        for k in bounds[c]..bounds[c + 1] {
            let a = list.t_start[k] as usize;
            let b = list.t_start[k + 1] as usize;
            let mut acc = Vec3::zeros();
            let mut acc_t = Vec3::zeros();
            for &s in &list.t_slot[a..b] {
                acc -= slot_force[s as usize];
                if FRICTION {
                    acc_t += slot_torque[s as usize];
                }
            }
            let kk = k - bounds[c];
            f[kk] = (f[kk] + acc) + gravity * mass[k];
            if FRICTION {
                t[kk] += acc_t;
            }
        }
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
}

/// Adds the contact forces of one wall to the particles it lists.
#[allow(clippy::too_many_arguments)]
pub(crate) fn wall_pass<const FRICTION: bool>(
    wall: &Wall,
    wl: &mut WallList,
    pos: &[Vec3],
    vel: &[Vec3],
    omega: &[Vec3],
    radius: &[f64],
    force: &mut [Vec3],
    torque: &mut [Vec3],
    law: &ContactLaw,
    dt: f64,
) {
    for e in 0..wl.particle.len() {
        let i = wl.particle[e] as usize;
        let (dist, n) = wall.distance(&pos[i]);
        let ri = radius[i];
        if dist >= ri {
            if FRICTION && wl.hist[e] != Vec3::zeros() {
                wl.hist[e] = Vec3::zeros();
            }
            continue;
        }
        let mut vrel = vel[i];
        if FRICTION {
            vrel -= (omega[i] * ri).cross(&n);
        }
        let mut dummy = Vec3::zeros();
        let h = if FRICTION {
            &mut wl.hist[e]
        } else {
            &mut dummy
        };
        let out = contact::evaluate::<FRICTION>(law, &n, ri - dist, &vrel, wl.gamma[e], h, dt);
        force[i] += out.force;
        if FRICTION {
            torque[i] -= out.n_cross_ft * ri;
        }
    }
}
