//! The `flow` table: the net mass flow rate W per interval of the sampling window.

use std::sync::Arc;

use arrow::array::Int64Array;
use arrow::datatypes::{DataType, Schema, SchemaRef};
use arrow::error::ArrowError;
use arrow::record_batch::RecordBatch;
use dem_sampling::FlowInterval;

use super::{f64_col, f64_field, field};

/// Schema of the `flow` table: the mass flow rate W per interval of the sampling window.
///
/// | column | type | unit | meaning |
/// |---|---|---|---|
/// | `t_start` | f64 | s | interval start |
/// | `t_end` | f64 | s | interval end (excluded) |
/// | `count` | i64 | 1 | net crossings in [t_start, t_end): down minus up |
/// | `w` | f64 | kg/s | net mass flow rate over the interval |
pub fn flow_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        f64_field("t_start", "s"),
        f64_field("t_end", "s"),
        field("count", DataType::Int64, "1"),
        f64_field("w", "kg/s"),
    ]))
}

/// Builds the `flow` table ([`flow_schema`]) from a flow series.
pub fn flow_batch(intervals: &[FlowInterval]) -> Result<RecordBatch, ArrowError> {
    RecordBatch::try_new(
        flow_schema(),
        vec![
            f64_col(intervals.iter().map(|f| f.t_start)),
            f64_col(intervals.iter().map(|f| f.t_end)),
            Arc::new(Int64Array::from_iter_values(
                intervals.iter().map(|f| f.count),
            )),
            f64_col(intervals.iter().map(|f| f.w)),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::tests::*;

    #[test]
    fn flow_values() {
        let b = flow_batch(&sample_flow()).unwrap();
        assert_eq!(b.schema(), flow_schema());
        assert_eq!(b.num_rows(), 2);
        assert_eq!(i64s(&b, "count"), vec![120, -1]);
        assert_eq!(f64s(&b, "t_end"), vec![2.5, 3.0]);
        assert_eq!(f64s(&b, "w")[1], -0.0001);
        assert_eq!(unit(&b.schema(), "w"), "kg/s");
    }
}
