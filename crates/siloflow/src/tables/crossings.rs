//! The `crossings` table: one row per crossing of the outlet plane, downward or upward.

use std::sync::Arc;

use arrow::array::Int8Array;
use arrow::datatypes::{DataType, Float64Type, Int64Type, Schema, SchemaRef, UInt64Type};
use arrow::error::ArrowError;
use arrow::record_batch::RecordBatch;
use dem_sampling::Crossing;

use super::read::{required_values, values};
use super::{f64_col, f64_field, field, invalid, u32_col};

/// Schema of the `crossings` table: one row per crossing of the outlet plane z = z0, downward or
/// upward (docs/physics.md, sampling: "velocity"); the net count (down minus up) is the sum of `direction`.
///
/// | column | type | unit | meaning |
/// |---|---|---|---|
/// | `time` | f64 | s | crossing instant |
/// | `id` | u32 | 1 | particle id |
/// | `x`, `y` | f64 | m | position in the plane at the crossing instant |
/// | `r` | f64 | m | distance from the outlet axis |
/// | `vx`, `vy`, `vz` | f64 | m/s | velocity at the crossing instant (`vz` < 0 down, > 0 up) |
/// | `direction` | i8 | 1 | +1 downward crossing, −1 upward crossing |
pub fn crossings_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        f64_field("time", "s"),
        field("id", DataType::UInt32, "1"),
        f64_field("x", "m"),
        f64_field("y", "m"),
        f64_field("r", "m"),
        f64_field("vx", "m/s"),
        f64_field("vy", "m/s"),
        f64_field("vz", "m/s"),
        field("direction", DataType::Int8, "1"),
    ]))
}

/// Builds the `crossings` table ([`crossings_schema`]) from detected crossings.
///
/// Fails with [`ArrowError::InvalidArgumentError`] if a particle id does not fit in u32.
pub fn crossings_batch(crossings: &[Crossing]) -> Result<RecordBatch, ArrowError> {
    let ids = crossings
        .iter()
        .enumerate()
        .map(|(row, c)| {
            u32::try_from(c.id).map_err(|_| {
                invalid(format!(
                    "crossings: column `id` value {} (row {row}) does not fit in u32",
                    c.id
                ))
            })
        })
        .collect::<Result<Vec<u32>, ArrowError>>()?;
    let col = |f: fn(&Crossing) -> f64| f64_col(crossings.iter().map(f));
    RecordBatch::try_new(
        crossings_schema(),
        vec![
            col(|c| c.time),
            u32_col(ids),
            col(|c| c.x),
            col(|c| c.y),
            col(|c| c.r),
            col(|c| c.vx),
            col(|c| c.vy),
            col(|c| c.vz),
            Arc::new(Int8Array::from_iter_values(
                crossings.iter().map(|c| c.direction),
            )),
        ],
    )
}

/// Reads a `crossings` table ([`crossings_schema`]) back into crossings. A table without the
/// `direction` column (written before upward crossings were recorded) holds downward crossings
/// only, and reads as direction +1; any direction other than ±1 is an error naming the row.
pub fn crossings_from_batches(batches: &[RecordBatch]) -> Result<Vec<Crossing>, ArrowError> {
    let mut out = Vec::new();
    for b in batches {
        let f = |name: &str| required_values::<Float64Type>("crossings", b, name);
        let (time, x, y, r, vx, vy, vz) = (
            f("time")?,
            f("x")?,
            f("y")?,
            f("r")?,
            f("vx")?,
            f("vy")?,
            f("vz")?,
        );
        let id =
            values::<UInt64Type>("crossings", b, "id")?.unwrap_or_else(|| vec![0; b.num_rows()]);
        let direction = values::<Int64Type>("crossings", b, "direction")?
            .unwrap_or_else(|| vec![1; b.num_rows()]);
        for i in 0..b.num_rows() {
            let d = direction[i];
            if d != 1 && d != -1 {
                return Err(invalid(format!(
                    "crossings: column `direction` value {d} (row {}): allowed +1 (down) or -1 (up)",
                    out.len()
                )));
            }
            out.push(Crossing {
                time: time[i],
                id: id[i],
                x: x[i],
                y: y[i],
                r: r[i],
                vx: vx[i],
                vy: vy[i],
                vz: vz[i],
                direction: d as i8,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::tests::*;

    #[test]
    fn crossings_values() {
        let c = sample_crossings();
        let b = crossings_batch(&c).unwrap();
        assert_eq!(b.schema(), crossings_schema());
        assert_eq!(b.num_rows(), 3);
        assert_eq!(u32s(&b, "id"), vec![10, 11, 12]);
        assert_eq!(f64s(&b, "time"), vec![1.0, 1.5, 2.0]);
        assert_eq!(f64s(&b, "vz")[2], -3.0);
        let dirs = b
            .column_by_name("direction")
            .unwrap()
            .as_any()
            .downcast_ref::<Int8Array>()
            .unwrap()
            .values()
            .to_vec();
        assert_eq!(dirs, vec![1, -1, 1]);
        assert_eq!(unit(&b.schema(), "direction"), "1");
        assert_eq!(f64s(&b, "y")[1], -0.002);
        assert_eq!(unit(&b.schema(), "vz"), "m/s");
        assert_eq!(unit(&b.schema(), "time"), "s");
        assert_eq!(crossings_batch(&[]).unwrap().num_rows(), 0);
    }

    #[test]
    fn crossings_rejects_large_id() {
        let mut c = sample_crossings();
        c[1].id = u64::from(u32::MAX) + 1;
        let m = err_msg(crossings_batch(&c));
        assert!(m.contains("`id`") && m.contains("row 1"), "{m}");
        c[1].id = u64::from(u32::MAX);
        assert_eq!(u32s(&crossings_batch(&c).unwrap(), "id")[1], u32::MAX);
    }
}
