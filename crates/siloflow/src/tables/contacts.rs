//! The `contacts` table: one row per pair or wall contact with the applied normal and tangential force.

use std::sync::Arc;

use arrow::array::{Float64Array, Int64Array, UInt32Array};
use arrow::datatypes::{DataType, Schema, SchemaRef};
use arrow::error::ArrowError;
use arrow::record_batch::RecordBatch;

use super::{check_len, f64_field, field, invalid};

/// `contacts.j` value for a contact with a plane wall (the silo bottom).
pub const CONTACT_PLANE: i64 = -1;
/// `contacts.j` value for a contact with a cylinder wall (the silo side).
pub const CONTACT_CYLINDER: i64 = -2;
/// `contacts.j` value for a contact with the plate (the outlet plate).
pub const CONTACT_PLATE: i64 = -3;

/// Column views of the active contacts, one entry per contact (all slices the same length).
#[derive(Debug, Clone, Copy)]
pub struct ContactColumns<'a> {
    /// Id of the first particle.
    pub i: &'a [u32],
    /// Partner: a particle id (≥ 0), or [`CONTACT_PLANE`] (−1), [`CONTACT_CYLINDER`] (−2),
    /// [`CONTACT_PLATE`] (−3).
    pub j: &'a [i64],
    /// Overlap (m).
    pub overlap: &'a [f64],
    /// Magnitude of the normal force (N).
    pub fn_mag: &'a [f64],
    /// Magnitude of the tangential force (N).
    pub ft_mag: &'a [f64],
}

/// Schema of the `contacts` table: one row per active contact.
///
/// | column | type | unit | meaning |
/// |---|---|---|---|
/// | `i` | u32 | 1 | particle id |
/// | `j` | i64 | 1 | partner particle id, or −1 plane, −2 cylinder, −3 plate |
/// | `overlap` | f64 | m | overlap |
/// | `fn` | f64 | N | normal force magnitude |
/// | `ft` | f64 | N | tangential force magnitude |
pub fn contacts_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        field("i", DataType::UInt32, "1"),
        field("j", DataType::Int64, "1"),
        f64_field("overlap", "m"),
        f64_field("fn", "N"),
        f64_field("ft", "N"),
    ]))
}

/// Builds the `contacts` table ([`contacts_schema`]).
///
/// Fails if any slice does not have `c.i.len()` entries, or if a `j` is below
/// [`CONTACT_PLATE`] (−3).
pub fn contacts_batch(c: &ContactColumns<'_>) -> Result<RecordBatch, ArrowError> {
    let n = c.i.len();
    check_len("contacts", "j", c.j.len(), n)?;
    check_len("contacts", "overlap", c.overlap.len(), n)?;
    check_len("contacts", "fn", c.fn_mag.len(), n)?;
    check_len("contacts", "ft", c.ft_mag.len(), n)?;
    if let Some(row) = c.j.iter().position(|&j| j < CONTACT_PLATE) {
        return Err(invalid(format!(
            "contacts: column `j` value {} (row {row}) is neither a particle id nor a wall code (-1, -2, -3)",
            c.j[row]
        )));
    }
    RecordBatch::try_new(
        contacts_schema(),
        vec![
            Arc::new(UInt32Array::from(c.i.to_vec())),
            Arc::new(Int64Array::from(c.j.to_vec())),
            Arc::new(Float64Array::from(c.overlap.to_vec())),
            Arc::new(Float64Array::from(c.fn_mag.to_vec())),
            Arc::new(Float64Array::from(c.ft_mag.to_vec())),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::tests::*;

    #[test]
    fn contacts_values() {
        let d = ContactData::new();
        let b = contacts_batch(&d.columns()).unwrap();
        assert_eq!(b.schema(), contacts_schema());
        assert_eq!(b.num_rows(), 4);
        let j = b
            .column_by_name("j")
            .unwrap()
            .as_any()
            .downcast_ref::<Int64Array>()
            .unwrap()
            .values()
            .to_vec();
        assert_eq!(j, vec![1, -1, -2, -3]);
        assert_eq!(u32s(&b, "i"), vec![0, 0, 1, 2]);
        assert_eq!(f64s(&b, "fn")[2], 0.3);
        assert_eq!(f64s(&b, "ft")[3], 0.04);
        assert_eq!(unit(&b.schema(), "fn"), "N");
        assert_eq!(unit(&b.schema(), "overlap"), "m");
    }

    #[test]
    fn contacts_rejects_bad_input() {
        let d = ContactData::new();
        let base = d.columns();
        let cases = [
            ("j", ContactColumns { j: &[1], ..base }),
            (
                "overlap",
                ContactColumns {
                    overlap: &[],
                    ..base
                },
            ),
            (
                "fn",
                ContactColumns {
                    fn_mag: &[0.0; 5],
                    ..base
                },
            ),
            (
                "ft",
                ContactColumns {
                    ft_mag: &[0.0; 3],
                    ..base
                },
            ),
            (
                "j",
                ContactColumns {
                    j: &[1, -1, -4, 2],
                    ..base
                },
            ),
        ];
        for (column, cols) in cases {
            let m = err_msg(contacts_batch(&cols));
            assert!(m.contains(&format!("`{column}`")), "{column}: {m}");
        }
    }
}
