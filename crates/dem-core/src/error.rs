//! Errors of the engine. Every message is one line that names the offending field, its value and
//! the allowed range, so a scene author can fix the input without reading the source.

use std::fmt;

/// An error raised by the engine.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DemError {
    /// An input value outside its allowed range (or not finite).
    #[error("invalid {field} = {value}: allowed {allowed}")]
    InvalidInput {
        /// Name of the field, e.g. `material.restitution` or `particles[3].position`.
        field: String,
        /// The value as given.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
    /// The time step does not resolve the contact (explicit integration would be inaccurate or
    /// unstable).
    #[error("time step dt = {dt:e} s is too large: allowed dt <= {dt_max:e} s ({reason})")]
    UnstableTimeStep {
        /// The time step that was asked for, s.
        dt: f64,
        /// The largest time step that is accepted, s.
        dt_max: f64,
        /// Which contact type limits it and why.
        reason: String,
    },
    /// A non-finite number appeared in the state during a run.
    #[error("non-finite {quantity} of particle id {id} at step {step}")]
    NonFinite {
        /// Step counter at which it was detected.
        step: u64,
        /// Stable particle id.
        id: u32,
        /// Which quantity.
        quantity: String,
    },
    /// A sphere being added overlaps another sphere or a wall by more than
    /// `Safeguards::max_initial_overlap` of the smaller radius.
    #[error(
        "{first} overlaps {second}: overlap = {ratio:.4} of the smaller radius, allowed <= {max_ratio} (Safeguards::max_initial_overlap){}; place the spheres apart, or add them with OverlapPolicy::Allow and call Simulation::relax_overlaps before stepping",
        more_overlaps(*more)
    )]
    InitialOverlap {
        /// The sphere being added, e.g. `particles[3]` (index in the batch).
        first: String,
        /// What it overlaps: `particles[7]`, `particle id 12 (already in the scene)` or
        /// `wall 0 (plane)`.
        second: String,
        /// The overlap as a fraction of the smaller radius (of the sphere for a wall).
        ratio: f64,
        /// The largest fraction accepted.
        max_ratio: f64,
        /// How many other overlaps of the batch are over the limit too.
        more: usize,
    },
    /// `Simulation::relax_overlaps` did not bring every overlap down to the requested fraction.
    #[error(
        "relax_overlaps did not converge: the largest overlap is {max_overlap_ratio:.4} of the smaller radius after {iterations} iterations, allowed <= {target}; allow more iterations, or give the spheres more room (the packing may be too dense to relax)"
    )]
    RelaxNotConverged {
        /// Sweeps done.
        iterations: usize,
        /// Largest overlap left, as a fraction of the smaller radius.
        max_overlap_ratio: f64,
        /// The fraction that was asked for.
        target: f64,
    },
}

impl DemError {
    /// Shorthand for [`DemError::InvalidInput`].
    pub fn invalid(
        field: impl Into<String>,
        value: impl fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        DemError::InvalidInput {
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

/// The clause of [`DemError::InitialOverlap`] about the batch's other overlaps.
fn more_overlaps(more: usize) -> String {
    if more > 0 {
        format!("; {more} more overlaps of the batch exceed it")
    } else {
        String::new()
    }
}

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, DemError>;

/// Checks that `value` is finite and lies in `[lo, hi]` (either bound may be infinite).
pub(crate) fn check_range(field: &str, value: f64, lo: f64, hi: f64, allowed: &str) -> Result<()> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(DemError::invalid(field, value, allowed))
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn check_positive(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(DemError::invalid(field, value, "a finite number > 0"))
    }
}
