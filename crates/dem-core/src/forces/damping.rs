//! γ_n of the listed pairs: the normal dashpot's coefficient, which depends on the pair's reduced
//! mass only ([`crate::material::ContactLaw::gamma_n`]).

use crate::material::ContactLaw;
use crate::neighbor::NeighborList;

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
