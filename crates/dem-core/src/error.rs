//! Errors of the engine. Every message is one line that names the offending field, its value and
//! the allowed range, so a scene author can fix the input without reading the source.

use std::fmt;

/// An error raised by the engine.
#[derive(Debug, Clone, PartialEq)]
pub enum DemError {
    /// An input value outside its allowed range (or not finite).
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
    UnstableTimeStep {
        /// The time step that was asked for, s.
        dt: f64,
        /// The largest time step that is accepted, s.
        dt_max: f64,
        /// Which contact type limits it and why.
        reason: String,
    },
    /// A non-finite number appeared in the state during a run.
    NonFinite {
        /// Step counter at which it was detected.
        step: u64,
        /// Stable particle id.
        id: u32,
        /// Which quantity.
        quantity: String,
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

impl fmt::Display for DemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DemError::InvalidInput {
                field,
                value,
                allowed,
            } => {
                write!(f, "invalid {field} = {value}: allowed {allowed}")
            }
            DemError::UnstableTimeStep { dt, dt_max, reason } => write!(
                f,
                "time step dt = {dt:e} s is too large: allowed dt <= {dt_max:e} s ({reason})"
            ),
            DemError::NonFinite { step, id, quantity } => {
                write!(
                    f,
                    "non-finite {quantity} of particle id {id} at step {step}"
                )
            }
        }
    }
}

impl std::error::Error for DemError {}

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
