//! The `packing` table: φ in radial bins of the prism columns, one block of rows per snapshot.

use std::sync::Arc;

use arrow::array::Float64Array;
use arrow::datatypes::{DataType, Float64Type, Schema, SchemaRef, UInt32Type};
use arrow::error::ArrowError;
use arrow::record_batch::RecordBatch;

use super::read::required_values;
use super::{check_edges, check_len, f64_field, field, u32_col, u32_index};

/// One volume-fraction snapshot: φ in radial bins of the prism columns (docs/physics.md, sampling;
/// "volume fraction").
#[derive(Debug, Clone, PartialEq)]
pub struct PackingSnapshot {
    /// Snapshot index.
    pub snapshot: u32,
    /// Snapshot time (s).
    pub time: f64,
    /// Radial bin edges (m), strictly increasing, nbins + 1 entries.
    pub edges: Vec<f64>,
    /// Volume fraction per bin (1), nbins entries; NaN where the bin has no column.
    pub phi: Vec<f64>,
    /// Number of prism columns whose centre falls in each bin, nbins entries.
    pub columns: Vec<u32>,
}

/// Schema of the `packing` table: one row per (snapshot, radial bin).
///
/// | column | type | unit | meaning |
/// |---|---|---|---|
/// | `snapshot` | u32 | 1 | snapshot index |
/// | `time` | f64 | s | snapshot time |
/// | `bin` | u32 | 1 | radial bin index |
/// | `r_lo`, `r_hi` | f64 | m | bin edges |
/// | `r_mid` | f64 | m | bin midpoint (r_lo + r_hi) / 2 |
/// | `phi` | f64 | 1 | volume fraction in the bin (NaN when the bin has no column) |
/// | `columns` | u32 | 1 | number of prism columns in the bin |
pub fn packing_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        field("snapshot", DataType::UInt32, "1"),
        f64_field("time", "s"),
        field("bin", DataType::UInt32, "1"),
        f64_field("r_lo", "m"),
        f64_field("r_hi", "m"),
        f64_field("r_mid", "m"),
        f64_field("phi", "1"),
        field("columns", DataType::UInt32, "1"),
    ]))
}

/// Builds the `packing` table ([`packing_schema`]): the snapshots' bins, one after the other.
///
/// Fails if a snapshot's `edges` has fewer than 2 entries or is not strictly increasing, or if its
/// `phi` or `columns` does not have `edges.len() - 1` entries.
pub fn packing_batch(snapshots: &[PackingSnapshot]) -> Result<RecordBatch, ArrowError> {
    let mut rows = 0usize;
    for s in snapshots {
        let context = format!("packing: snapshot {}", s.snapshot);
        check_edges(&context, &s.edges)?;
        let nbins = s.edges.len() - 1;
        check_len(&context, "phi", s.phi.len(), nbins)?;
        check_len(&context, "columns", s.columns.len(), nbins)?;
        u32_index("packing", "bin", nbins - 1)?;
        rows += nbins;
    }
    let mut snapshot = Vec::with_capacity(rows);
    let mut time = Vec::with_capacity(rows);
    let mut bin = Vec::with_capacity(rows);
    let mut r_lo = Vec::with_capacity(rows);
    let mut r_hi = Vec::with_capacity(rows);
    let mut r_mid = Vec::with_capacity(rows);
    let mut phi = Vec::with_capacity(rows);
    let mut columns = Vec::with_capacity(rows);
    for s in snapshots {
        for (k, e) in s.edges.windows(2).enumerate() {
            snapshot.push(s.snapshot);
            time.push(s.time);
            // Checked above: the largest bin index fits in u32.
            bin.push(k as u32);
            r_lo.push(e[0]);
            r_hi.push(e[1]);
            r_mid.push(0.5 * (e[0] + e[1]));
        }
        phi.extend_from_slice(&s.phi);
        columns.extend_from_slice(&s.columns);
    }
    RecordBatch::try_new(
        packing_schema(),
        vec![
            u32_col(snapshot),
            Arc::new(Float64Array::from(time)),
            u32_col(bin),
            Arc::new(Float64Array::from(r_lo)),
            Arc::new(Float64Array::from(r_hi)),
            Arc::new(Float64Array::from(r_mid)),
            Arc::new(Float64Array::from(phi)),
            u32_col(columns),
        ],
    )
}

/// Reads a `packing` table ([`packing_schema`]) back as (snapshot, time, bin, φ) rows.
pub fn packing_from_batches(
    batches: &[RecordBatch],
) -> Result<Vec<(u32, f64, u32, f64)>, ArrowError> {
    let mut out = Vec::new();
    for b in batches {
        let u = |name: &str| required_values::<UInt32Type>("packing", b, name);
        let f = |name: &str| required_values::<Float64Type>("packing", b, name);
        let (snapshot, time, bin, phi) = (u("snapshot")?, f("time")?, u("bin")?, f("phi")?);
        for i in 0..b.num_rows() {
            out.push((snapshot[i], time[i], bin[i], phi[i]));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::tests::*;

    #[test]
    fn packing_values() {
        let b = packing_batch(&sample_snapshots()).unwrap();
        assert_eq!(b.schema(), packing_schema());
        assert_eq!(b.num_rows(), 5);
        assert_eq!(u32s(&b, "snapshot"), vec![0, 0, 1, 1, 1]);
        assert_eq!(u32s(&b, "bin"), vec![0, 1, 0, 1, 2]);
        assert_eq!(f64s(&b, "time"), vec![0.1, 0.1, 0.2, 0.2, 0.2]);
        assert_eq!(f64s(&b, "r_lo"), vec![0.0, 0.5, 0.0, 0.25, 0.5]);
        assert_eq!(f64s(&b, "r_hi"), vec![0.5, 1.0, 0.25, 0.5, 1.0]);
        assert_eq!(f64s(&b, "r_mid"), vec![0.25, 0.75, 0.125, 0.375, 0.75]);
        let phi = f64s(&b, "phi");
        assert!(phi[1].is_nan());
        assert_eq!(phi[4], 0.4);
        assert_eq!(u32s(&b, "columns"), vec![4, 0, 1, 3, 5]);
        assert_eq!(b.column_by_name("phi").unwrap().null_count(), 0);
        assert_eq!(unit(&b.schema(), "phi"), "1");
        assert_eq!(packing_batch(&[]).unwrap().num_rows(), 0);
    }

    #[test]
    fn packing_rejects_bad_lengths() {
        let mut s = sample_snapshots();
        s[1].phi.pop();
        let m = err_msg(packing_batch(&s));
        assert!(m.contains("`phi`") && m.contains("snapshot 1"), "{m}");

        let mut s = sample_snapshots();
        s[0].columns.push(7);
        let m = err_msg(packing_batch(&s));
        assert!(m.contains("`columns`") && m.contains("snapshot 0"), "{m}");

        let mut s = sample_snapshots();
        s[0].edges = vec![0.0];
        assert!(err_msg(packing_batch(&s)).contains("`edges`"));

        let mut s = sample_snapshots();
        s[0].edges = vec![0.0, 0.5, 0.5];
        assert!(err_msg(packing_batch(&s)).contains("`edges`"));

        let mut s = sample_snapshots();
        s[0].edges = vec![0.0, f64::NAN, 1.0];
        assert!(err_msg(packing_batch(&s)).contains("`edges`"));
    }
}
