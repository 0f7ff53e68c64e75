//! Arrow schemas and `RecordBatch` builders for every table siloflow produces.
//!
//! These schemas are the one contract for the Parquet files in a run's output directory *and* for
//! the Python bindings, which hand the very same `RecordBatch`es to pyarrow. Every table has
//!
//! - a `<name>_schema()` function returning its [`SchemaRef`]; every field carries the metadata key
//!   [`UNIT_KEY`] (`"unit"`) with its SI unit (`"s"`, `"m"`, `"m/s"`, `"kg/s"`, `"N"`, `"rad/s"`,
//!   or `"1"` for dimensionless quantities, counts and indices);
//! - a `<name>_batch(…)` builder taking plain Rust slices or structs and producing the batch
//!   column-wise (one allocation per column, none per row). Builders validate their input and
//!   return [`ArrowError::InvalidArgumentError`] naming the offending column (and snapshot or row
//!   where relevant) instead of panicking.
//!
//! All columns are non-nullable; "no value" is NaN where a float can be missing (e.g. φ of a radial
//! bin that contains no prism column). [`schema_markdown`] renders a schema as a Markdown table for
//! the README.
//!
//! Units: SI throughout. Vertical velocities are as measured (z up, so negative downwards).
//!
//! One file per table, named after it (schema, builder and, where the Python side or `report`
//! reads the table back, its reader): [`crossings`], [`packing`], [`flow`], [`profiles`],
//! [`particles`] (with the particle snapshots) and [`contacts`]; [`markdown`] renders the schemas
//! for the README, and `read` holds the typed column access the readers share.

use std::sync::Arc;

use arrow::array::{ArrayRef, Float64Array, UInt32Array, UInt64Array};
use arrow::datatypes::{DataType, Field};
use arrow::error::ArrowError;

pub mod contacts;
pub mod crossings;
pub mod flow;
pub mod markdown;
pub mod packing;
pub mod particles;
pub mod profiles;
mod read;
#[cfg(test)]
pub(crate) mod tests;

pub use contacts::{
    contacts_batch, contacts_schema, ContactColumns, CONTACT_CYLINDER, CONTACT_PLANE, CONTACT_PLATE,
};
pub use crossings::{crossings_batch, crossings_from_batches, crossings_schema};
pub use flow::{flow_batch, flow_schema};
pub use markdown::{all_schemas, schema_markdown};
pub use packing::{packing_batch, packing_from_batches, packing_schema, PackingSnapshot};
pub use particles::{
    particle_snapshot_batch, particle_snapshot_schema, particles_batch, particles_schema,
    particles_schema_with_orientation, ParticleColumns,
};
pub use profiles::{profiles_batch, profiles_schema, Profiles};

/// Field-metadata key holding the SI unit of a column.
pub const UNIT_KEY: &str = "unit";

// ---------------------------------------------------------------------------------------------
// Helpers shared by the tables' builders
// ---------------------------------------------------------------------------------------------

/// A non-nullable field with its unit.
fn field(name: &str, data_type: DataType, unit: &str) -> Field {
    Field::new(name, data_type, false).with_metadata([(UNIT_KEY, unit)])
}

fn f64_field(name: &str, unit: &str) -> Field {
    field(name, DataType::Float64, unit)
}

fn invalid(msg: String) -> ArrowError {
    ArrowError::InvalidArgumentError(msg)
}

/// Checks that column `column` of table `table` has `len` entries (`expected`).
fn check_len(table: &str, column: &str, len: usize, expected: usize) -> Result<(), ArrowError> {
    if len == expected {
        Ok(())
    } else {
        Err(invalid(format!(
            "{table}: column `{column}` has {len} entries, expected {expected}"
        )))
    }
}

/// Bin edges must have at least two entries and be strictly increasing (no NaN).
fn check_edges(context: &str, edges: &[f64]) -> Result<(), ArrowError> {
    if edges.len() < 2 {
        return Err(invalid(format!(
            "{context}: column `edges` has {} entries, expected at least 2 (nbins + 1)",
            edges.len()
        )));
    }
    if let Some(k) = edges
        .windows(2)
        .position(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
    {
        return Err(invalid(format!(
            "{context}: column `edges` is not strictly increasing at entry {} ({} then {})",
            k + 1,
            edges[k],
            edges[k + 1]
        )));
    }
    Ok(())
}

fn u32_index(table: &str, column: &str, k: usize) -> Result<u32, ArrowError> {
    u32::try_from(k).map_err(|_| {
        invalid(format!(
            "{table}: column `{column}` value {k} does not fit in u32"
        ))
    })
}

fn f64_col(values: impl Iterator<Item = f64>) -> ArrayRef {
    Arc::new(Float64Array::from_iter_values(values))
}

fn u32_col(values: Vec<u32>) -> ArrayRef {
    Arc::new(UInt32Array::from(values))
}

fn u64_col(values: Vec<u64>) -> ArrayRef {
    Arc::new(UInt64Array::from(values))
}

/// Lower edge, upper edge and arithmetic midpoint columns from bin edges (nbins + 1 entries).
fn edge_cols(edges: &[f64]) -> [ArrayRef; 3] {
    let w = edges.windows(2);
    [
        f64_col(w.clone().map(|e| e[0])),
        f64_col(w.clone().map(|e| e[1])),
        f64_col(w.map(|e| 0.5 * (e[0] + e[1]))),
    ]
}
