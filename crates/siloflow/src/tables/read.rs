//! Typed access to a table's columns when reading it back: any numeric column is cast to the
//! type asked for, and a missing column, a null value or a failed cast is an error that names the
//! table and the column.

use arrow::array::{ArrayRef, PrimitiveArray};
use arrow::datatypes::{ArrowPrimitiveType, DataType};
use arrow::error::ArrowError;
use arrow::record_batch::RecordBatch;

use super::invalid;

/// Column `name` of `batch` cast to `to` (any numeric type casts), or an error naming the table and
/// the column.
fn column_as(
    table: &str,
    batch: &RecordBatch,
    name: &str,
    to: &DataType,
) -> Result<Option<ArrayRef>, ArrowError> {
    let Some(col) = batch.column_by_name(name) else {
        return Ok(None);
    };
    if col.null_count() > 0 {
        return Err(invalid(format!(
            "{table}: column `{name}` has {} null values: allowed none",
            col.null_count()
        )));
    }
    arrow::compute::cast(col, to).map(Some).map_err(|e| {
        invalid(format!(
            "{table}: column `{name}` ({}): {e}",
            col.data_type()
        ))
    })
}

/// The values of column `name` of `batch`, cast to `T` ([`column_as`]); None when the table
/// lacks it.
pub(super) fn values<T: ArrowPrimitiveType>(
    table: &str,
    batch: &RecordBatch,
    name: &str,
) -> Result<Option<Vec<T::Native>>, ArrowError> {
    Ok(column_as(table, batch, name, &T::DATA_TYPE)?.map(|c| {
        c.as_any()
            .downcast_ref::<PrimitiveArray<T>>()
            .map(|a| a.values().to_vec())
            .unwrap_or_default()
    }))
}

/// [`values`] of a column the table must have.
pub(super) fn required_values<T: ArrowPrimitiveType>(
    table: &str,
    batch: &RecordBatch,
    name: &str,
) -> Result<Vec<T::Native>, ArrowError> {
    values::<T>(table, batch, name)?
        .ok_or_else(|| invalid(format!("{table}: missing column `{name}`")))
}
