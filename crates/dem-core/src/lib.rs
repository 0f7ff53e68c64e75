//! # dem-core
//!
//! A soft-sphere Discrete Element Method engine: Cundall–Strack linear spring–dashpot contacts
//! with tangential history and Coulomb friction, velocity-Verlet translation and Fincham leap-frog
//! rotation, a cell-list/Verlet-skin broad phase and analytic walls (plane, cylinder, plate with a
//! circular hole). f64 and SI units throughout.
//!
//! One physical idea per module:
//! * [`material`]: parameters, restitution → damping, contact times, the time-step check;
//! * [`contact`]: the contact law ([`contact::normal`], [`contact::tangential`]);
//! * [`walls`]: wall geometry;
//! * [`neighbor`]: cell list and Verlet list;
//! * [`overlap`]: overlaps from positions alone (checking added spheres, relaxing a packing);
//! * [`integrator`] (private): velocity Verlet and Fincham leap-frog;
//! * [`observer`]: what an observer of the step loop sees (the watched plane's candidates) and
//!   may ask for (relocations);
//! * [`simulation`]: the step pipeline and the public API;
//! * [`timing`]: where a step's wall time goes.

pub mod contact;
mod contact_lists;
pub mod error;
mod forces;
mod history;
mod integrator;
pub mod material;
pub mod neighbor;
pub mod observer;
pub mod overlap;
pub mod particles;
pub mod precision;
pub mod simulation;
pub mod state;
pub mod timing;
pub mod walls;

pub use error::{DemError, Result};
pub use forces::WallList;
pub use material::{ContactTimes, Material};
pub use overlap::{OverlapPolicy, RelaxReport};
pub use particles::{Particles, Vec3};
pub use precision::Precision;
pub use simulation::{
    BroadPhaseStats, ContactRecord, Energy, Health, NonFiniteValue, ParticleInit, PlaneCandidate,
    PlaneWatch, Relocation, Safeguards, SceneConfig, Simulation, StepObserver,
};
pub use state::EngineState;
pub use timing::StepTimings;
pub use walls::Wall;
