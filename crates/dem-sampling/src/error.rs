//! The error type of every fallible function in this crate.
//!
//! Bad input is never clamped or allowed to panic: it comes back as a [`SamplingError`] whose
//! message names the offending field, the value it had and the range that is allowed, e.g.
//! `dt = -1e-6 is out of range (allowed: finite and > 0, in s)`.

/// Why an input was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SamplingError {
    /// A scalar parameter outside its allowed range (NaN, infinite, non-positive size, empty range…).
    #[error("{field} = {value} is out of range (allowed: {allowed})")]
    OutOfRange {
        /// Name of the parameter, as in the function signature.
        field: &'static str,
        /// The value that was passed.
        value: f64,
        /// Human-readable allowed range, with units.
        allowed: String,
    },
    /// One element of an input slice outside its allowed range.
    #[error("{field}[{index}]{} = {value} is out of range (allowed: {allowed})", component_suffix(*component))]
    ElementOutOfRange {
        /// Name of the slice, as in the function signature.
        field: &'static str,
        /// Index into the slice.
        index: usize,
        /// Component of a `[f64; 3]` element (0 = x, 1 = y, 2 = z), if the element is a vector.
        component: Option<usize>,
        /// The value that was found.
        value: f64,
        /// Human-readable allowed range, with units.
        allowed: String,
    },
    /// An integer parameter (bin count, block count, …) outside its allowed range.
    #[error("{field} = {value} is out of range (allowed: {allowed})")]
    CountOutOfRange {
        /// Name of the parameter.
        field: &'static str,
        /// The value that was passed.
        value: usize,
        /// Human-readable allowed range.
        allowed: String,
    },
    /// A slice whose length must match another one (or a grid) does not.
    #[error("{field} has length {len}, out of range (allowed: exactly {expected}, the length of {reference})")]
    LengthMismatch {
        /// Name of the slice with the wrong length.
        field: &'static str,
        /// Its length.
        len: usize,
        /// The required length.
        expected: usize,
        /// Where the required length comes from.
        reference: &'static str,
    },
}

/// `[c]` for the component of a vector element, nothing for a scalar one.
fn component_suffix(component: Option<usize>) -> String {
    component.map(|c| format!("[{c}]")).unwrap_or_default()
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, SamplingError>;

pub(crate) fn out_of_range(
    field: &'static str,
    value: f64,
    allowed: impl Into<String>,
) -> SamplingError {
    SamplingError::OutOfRange {
        field,
        value,
        allowed: allowed.into(),
    }
}

/// `value` must be finite. `unit` is appended to the message.
pub(crate) fn check_finite(field: &'static str, value: f64, unit: &str) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(out_of_range(field, value, format!("finite, in {unit}")))
    }
}

/// `value` must be finite and strictly positive.
pub(crate) fn check_positive(field: &'static str, value: f64, unit: &str) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(out_of_range(
            field,
            value,
            format!("finite and > 0, in {unit}"),
        ))
    }
}

/// `value` must be finite and strictly greater than `lower` (named `lower_field`).
pub(crate) fn check_greater(
    field: &'static str,
    value: f64,
    lower_field: &str,
    lower: f64,
    unit: &str,
) -> Result<f64> {
    if value.is_finite() && value > lower {
        Ok(value)
    } else {
        Err(out_of_range(
            field,
            value,
            format!("finite and > {lower_field} = {lower}, in {unit}"),
        ))
    }
}

/// `len` must equal `expected`.
pub(crate) fn check_len(
    field: &'static str,
    len: usize,
    expected: usize,
    reference: &'static str,
) -> Result<()> {
    if len == expected {
        Ok(())
    } else {
        Err(SamplingError::LengthMismatch {
            field,
            len,
            expected,
            reference,
        })
    }
}

/// Every element of `values` must be finite.
pub(crate) fn check_all_finite(field: &'static str, values: &[f64], unit: &str) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(SamplingError::ElementOutOfRange {
            field,
            index: i,
            component: None,
            value: values[i],
            allowed: format!("finite, in {unit}"),
        }),
    }
}

/// Each named field of element `index` of a slice of records must be finite: the first that is
/// not is an [`SamplingError::ElementOutOfRange`] naming it.
pub(crate) fn check_fields_finite<const N: usize>(
    index: usize,
    fields: [(&'static str, f64); N],
) -> Result<()> {
    match fields.into_iter().find(|(_, v)| !v.is_finite()) {
        None => Ok(()),
        Some((field, value)) => Err(SamplingError::ElementOutOfRange {
            field,
            index,
            component: None,
            value,
            allowed: "finite".into(),
        }),
    }
}

/// Every component of every element of `values` must be finite.
pub(crate) fn check_all_finite3(
    field: &'static str,
    values: &[[f64; 3]],
    unit: &str,
) -> Result<()> {
    for (i, v) in values.iter().enumerate() {
        for (c, x) in v.iter().enumerate() {
            if !x.is_finite() {
                return Err(element_error3(field, i, c, *x, unit));
            }
        }
    }
    Ok(())
}

pub(crate) fn element_error3(
    field: &'static str,
    index: usize,
    component: usize,
    value: f64,
    unit: &str,
) -> SamplingError {
    SamplingError::ElementOutOfRange {
        field,
        index,
        component: Some(component),
        value,
        allowed: format!("finite, in {unit}"),
    }
}

/// A time window [t0, t1): both finite (s) and t1 > t0.
pub(crate) fn check_window(t0: f64, t1: f64) -> Result<()> {
    check_finite("t0", t0, "s")?;
    check_finite("t1", t1, "s")?;
    if t1 <= t0 {
        return Err(SamplingError::OutOfRange {
            field: "t1",
            value: t1,
            allowed: format!("> t0 = {t0}, in s"),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_field_value_and_range() {
        let e = check_positive("dt", -1e-6, "s").unwrap_err();
        assert_eq!(
            e.to_string(),
            "dt = -0.000001 is out of range (allowed: finite and > 0, in s)"
        );
        let e = check_greater("t1", 1.0, "t0", 2.0, "s").unwrap_err();
        assert!(e.to_string().contains("t1 = 1"));
        assert!(e.to_string().contains("> t0 = 2"));
        let e = check_all_finite3("positions", &[[0.0; 3], [0.0, f64::NAN, 0.0]], "m").unwrap_err();
        assert_eq!(
            e.to_string(),
            "positions[1][1] = NaN is out of range (allowed: finite, in m)"
        );
        let e = check_len("radii", 2, 3, "centres").unwrap_err();
        assert!(e.to_string().contains("radii has length 2"));
    }
}
