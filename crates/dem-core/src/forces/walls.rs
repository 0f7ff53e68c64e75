//! The walls' neighbour lists and their force pass: each listed particle's contact with the wall,
//! evaluated on its own and added in entry order.

use super::split_at_bounds;
use crate::contact;
use crate::contact::lanes::V3;
use crate::material::ContactLaw;
use crate::particles::Vec3;
use crate::walls::Wall;
use rayon::prelude::*;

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
    /// The half kicks of the previous evaluation ([`super::Scratch::half_kicks`]).
    pub kicks: (&'a [Vec3], &'a [Vec3]),
    /// As in [`super::PairInputs`].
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
        None,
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
