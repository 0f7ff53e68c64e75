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

use std::sync::Arc;

use arrow::array::{
    ArrayRef, Float64Array, Int64Array, Int8Array, PrimitiveArray, UInt32Array, UInt64Array,
};
use arrow::datatypes::{
    ArrowPrimitiveType, DataType, Field, Float64Type, Int64Type, Schema, SchemaRef, UInt32Type,
    UInt64Type,
};
use arrow::error::ArrowError;
use arrow::record_batch::RecordBatch;
use dem_sampling::{Crossing, FlowInterval};

/// Field-metadata key holding the SI unit of a column.
pub const UNIT_KEY: &str = "unit";

/// `contacts.j` value for a contact with a plane wall (the silo bottom).
pub const CONTACT_PLANE: i64 = -1;
/// `contacts.j` value for a contact with a cylinder wall (the silo side).
pub const CONTACT_CYLINDER: i64 = -2;
/// `contacts.j` value for a contact with the plate (the outlet plate).
pub const CONTACT_PLATE: i64 = -3;

// ---------------------------------------------------------------------------------------------
// Helpers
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

// ---------------------------------------------------------------------------------------------
// crossings
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// packing
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// flow
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// profiles
// ---------------------------------------------------------------------------------------------

/// Radial profiles v(r) and φ(r) over the sampling window, with their standard errors.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Profiles {
    /// Radial bin edges (m), strictly increasing, nbins + 1 entries.
    pub edges: Vec<f64>,
    /// Direction-weighted mean vertical velocity per bin (m/s; negative downwards, as measured),
    /// nbins entries.
    pub v_mean: Vec<f64>,
    /// Standard error of `v_mean` (m/s), nbins entries.
    pub v_se: Vec<f64>,
    /// Net crossings per bin (down minus up), nbins entries.
    pub v_count: Vec<i64>,
    /// Mean volume fraction per bin (1), nbins entries.
    pub phi_mean: Vec<f64>,
    /// Standard error of `phi_mean` (1), nbins entries.
    pub phi_se: Vec<f64>,
    /// Snapshots averaged per bin, nbins entries.
    pub phi_snapshots: Vec<u64>,
    /// Mean volume fraction per bin in the paper's prism (z ∈ [0, h]) and its standard error
    /// (1), nbins entries (from the same snapshots as `phi_mean`).
    pub phi_paper_mean: Vec<f64>,
    pub phi_paper_se: Vec<f64>,
    /// The same in the prism centred on the outlet plane (z ∈ [−h/2, h/2]).
    pub phi_centred_mean: Vec<f64>,
    pub phi_centred_se: Vec<f64>,
    /// cov(φ, v_z) over the flux decomposition's intervals (m/s; v negative downwards), nbins
    /// entries (NaN without the decomposition).
    pub phi_v_cov: Vec<f64>,
}

/// Schema of the `profiles` table: one row per radial bin.
///
/// | column | type | unit | meaning |
/// |---|---|---|---|
/// | `bin` | u32 | 1 | radial bin index |
/// | `r_lo`, `r_hi` | f64 | m | bin edges |
/// | `r_mid` | f64 | m | bin midpoint (r_lo + r_hi) / 2 |
/// | `v_mean` | f64 | m/s | mean vertical velocity, each crossing weighted by its direction (negative downwards, as measured) |
/// | `v_se` | f64 | m/s | standard error of `v_mean` |
/// | `v_count` | i64 | 1 | net crossings in the bin: down minus up |
/// | `phi_mean` | f64 | 1 | mean volume fraction |
/// | `phi_se` | f64 | 1 | standard error of `phi_mean` |
/// | `phi_snapshots` | u64 | 1 | snapshots averaged |
/// | `phi_paper_mean`, `phi_paper_se` | f64 | 1 | the same in the paper's prism, z ∈ [0, h] |
/// | `phi_centred_mean`, `phi_centred_se` | f64 | 1 | the same in the prism centred on the plane, z ∈ [−h/2, h/2] |
/// | `phi_v_cov` | f64 | m/s | cov(φ, v_z) of the centred prism's φ and the volume-weighted v_z, over the flux decomposition's intervals (NaN without them) |
pub fn profiles_schema() -> SchemaRef {
    Arc::new(Schema::new(vec![
        field("bin", DataType::UInt32, "1"),
        f64_field("r_lo", "m"),
        f64_field("r_hi", "m"),
        f64_field("r_mid", "m"),
        f64_field("v_mean", "m/s"),
        f64_field("v_se", "m/s"),
        field("v_count", DataType::Int64, "1"),
        f64_field("phi_mean", "1"),
        f64_field("phi_se", "1"),
        field("phi_snapshots", DataType::UInt64, "1"),
        f64_field("phi_paper_mean", "1"),
        f64_field("phi_paper_se", "1"),
        f64_field("phi_centred_mean", "1"),
        f64_field("phi_centred_se", "1"),
        f64_field("phi_v_cov", "m/s"),
    ]))
}

/// Builds the `profiles` table ([`profiles_schema`]).
///
/// Fails if `edges` has fewer than 2 entries or is not strictly increasing, or if any other
/// column does not have `edges.len() - 1` entries.
pub fn profiles_batch(p: &Profiles) -> Result<RecordBatch, ArrowError> {
    if p.edges.is_empty() && p.v_mean.is_empty() && p.phi_mean.is_empty() {
        // No outlet: no bins, an empty table with the documented schema.
        return Ok(RecordBatch::new_empty(profiles_schema()));
    }
    check_edges("profiles", &p.edges)?;
    let nbins = p.edges.len() - 1;
    check_len("profiles", "v_mean", p.v_mean.len(), nbins)?;
    check_len("profiles", "v_se", p.v_se.len(), nbins)?;
    check_len("profiles", "v_count", p.v_count.len(), nbins)?;
    check_len("profiles", "phi_mean", p.phi_mean.len(), nbins)?;
    check_len("profiles", "phi_se", p.phi_se.len(), nbins)?;
    check_len("profiles", "phi_snapshots", p.phi_snapshots.len(), nbins)?;
    check_len("profiles", "phi_paper_mean", p.phi_paper_mean.len(), nbins)?;
    check_len("profiles", "phi_paper_se", p.phi_paper_se.len(), nbins)?;
    check_len(
        "profiles",
        "phi_centred_mean",
        p.phi_centred_mean.len(),
        nbins,
    )?;
    check_len("profiles", "phi_centred_se", p.phi_centred_se.len(), nbins)?;
    check_len("profiles", "phi_v_cov", p.phi_v_cov.len(), nbins)?;
    let last = u32_index("profiles", "bin", nbins - 1)?;
    let [r_lo, r_hi, r_mid] = edge_cols(&p.edges);
    RecordBatch::try_new(
        profiles_schema(),
        vec![
            u32_col((0..=last).collect()),
            r_lo,
            r_hi,
            r_mid,
            Arc::new(Float64Array::from(p.v_mean.clone())),
            Arc::new(Float64Array::from(p.v_se.clone())),
            Arc::new(Int64Array::from(p.v_count.clone())),
            Arc::new(Float64Array::from(p.phi_mean.clone())),
            Arc::new(Float64Array::from(p.phi_se.clone())),
            u64_col(p.phi_snapshots.clone()),
            Arc::new(Float64Array::from(p.phi_paper_mean.clone())),
            Arc::new(Float64Array::from(p.phi_paper_se.clone())),
            Arc::new(Float64Array::from(p.phi_centred_mean.clone())),
            Arc::new(Float64Array::from(p.phi_centred_se.clone())),
            Arc::new(Float64Array::from(p.phi_v_cov.clone())),
        ],
    )
}

// ---------------------------------------------------------------------------------------------
// particles
// ---------------------------------------------------------------------------------------------

/// Column views of a particle state, one entry per particle (all slices the same length).
#[derive(Debug, Clone, Copy)]
pub struct ParticleColumns<'a> {
    /// Particle ids.
    pub id: &'a [u32],
    /// Centre positions (m).
    pub pos: &'a [[f64; 3]],
    /// Translational velocities (m/s).
    pub vel: &'a [[f64; 3]],
    /// Angular velocities (rad/s).
    pub omega: &'a [[f64; 3]],
    /// Radii (m).
    pub radius: &'a [f64],
    /// Orientation quaternions in (w, x, y, z) order (1), when tracked.
    pub orientation: Option<&'a [[f64; 4]]>,
}

fn particles_fields() -> Vec<Field> {
    vec![
        field("id", DataType::UInt32, "1"),
        f64_field("x", "m"),
        f64_field("y", "m"),
        f64_field("z", "m"),
        f64_field("vx", "m/s"),
        f64_field("vy", "m/s"),
        f64_field("vz", "m/s"),
        f64_field("wx", "rad/s"),
        f64_field("wy", "rad/s"),
        f64_field("wz", "rad/s"),
        f64_field("radius", "m"),
    ]
}

/// Schema of the `particles` table without orientation: one row per particle.
///
/// | column | type | unit | meaning |
/// |---|---|---|---|
/// | `id` | u32 | 1 | particle id |
/// | `x`, `y`, `z` | f64 | m | centre position |
/// | `vx`, `vy`, `vz` | f64 | m/s | translational velocity |
/// | `wx`, `wy`, `wz` | f64 | rad/s | angular velocity |
/// | `radius` | f64 | m | radius |
///
/// See [`particles_schema_with_orientation`] for the variant with quaternion columns.
pub fn particles_schema() -> SchemaRef {
    Arc::new(Schema::new(particles_fields()))
}

/// Schema of the `particles` table with orientation: the columns of [`particles_schema`]
/// followed by the unit quaternion `qw`, `qx`, `qy`, `qz` (f64, unit 1).
pub fn particles_schema_with_orientation() -> SchemaRef {
    let mut fields = particles_fields();
    fields.extend(["qw", "qx", "qy", "qz"].map(|q| f64_field(q, "1")));
    Arc::new(Schema::new(fields))
}

/// Builds the `particles` table: [`particles_schema`], or
/// [`particles_schema_with_orientation`] when `p.orientation` is given.
///
/// Fails if any slice does not have `p.id.len()` entries.
pub fn particles_batch(p: &ParticleColumns<'_>) -> Result<RecordBatch, ArrowError> {
    let n = p.id.len();
    check_len("particles", "pos", p.pos.len(), n)?;
    check_len("particles", "vel", p.vel.len(), n)?;
    check_len("particles", "omega", p.omega.len(), n)?;
    check_len("particles", "radius", p.radius.len(), n)?;
    if let Some(q) = p.orientation {
        check_len("particles", "orientation", q.len(), n)?;
    }
    let xyz =
        |v: &[[f64; 3]]| -> [ArrayRef; 3] { [0, 1, 2].map(|k| f64_col(v.iter().map(|e| e[k]))) };
    let mut columns: Vec<ArrayRef> = Vec::with_capacity(15);
    columns.push(Arc::new(UInt32Array::from(p.id.to_vec())));
    columns.extend(xyz(p.pos));
    columns.extend(xyz(p.vel));
    columns.extend(xyz(p.omega));
    columns.push(Arc::new(Float64Array::from(p.radius.to_vec())));
    let schema = match p.orientation {
        Some(q) => {
            columns.extend([0, 1, 2, 3].map(|k| f64_col(q.iter().map(|e| e[k]))));
            particles_schema_with_orientation()
        }
        None => particles_schema(),
    };
    RecordBatch::try_new(schema, columns)
}

/// Schema of a particle snapshot (`particles_NNNNN.parquet`, `settled.parquet`): the columns of
/// [`particles_schema`] followed by `time` (f64, s), the simulated time of the snapshot (the
/// same in every row).
pub fn particle_snapshot_schema() -> SchemaRef {
    let mut fields = particles_fields();
    fields.push(f64_field("time", "s"));
    Arc::new(Schema::new(fields))
}

/// Builds a particle snapshot at simulated time `time` (s): [`particle_snapshot_schema`].
pub fn particle_snapshot_batch(
    p: &ParticleColumns<'_>,
    time: f64,
) -> Result<RecordBatch, ArrowError> {
    if p.orientation.is_some() {
        return Err(invalid(
            "particle snapshot: orientations are not part of a snapshot".into(),
        ));
    }
    let base = particles_batch(p)?;
    let mut columns = base.columns().to_vec();
    columns.push(f64_col(std::iter::repeat_n(time, base.num_rows())));
    RecordBatch::try_new(particle_snapshot_schema(), columns)
}

// ---------------------------------------------------------------------------------------------
// contacts
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// Documentation
// ---------------------------------------------------------------------------------------------

/// Short, pyarrow-style name of an Arrow type (`float64`, `uint32`, …).
fn type_name(data_type: &DataType) -> String {
    match data_type {
        DataType::Float64 => "float64".into(),
        DataType::Float32 => "float32".into(),
        DataType::UInt32 => "uint32".into(),
        DataType::UInt64 => "uint64".into(),
        DataType::Int32 => "int32".into(),
        DataType::Int64 => "int64".into(),
        DataType::Boolean => "bool".into(),
        DataType::Utf8 => "string".into(),
        other => other.to_string(),
    }
}

/// Renders `schema` as a Markdown table with the columns `column | type | unit`, one row per
/// field, for the README. A field without unit metadata shows an empty unit.
pub fn schema_markdown(schema: &Schema) -> String {
    let mut out = String::from("| column | type | unit |\n|---|---|---|\n");
    for f in schema.fields() {
        let unit = f.metadata().get(UNIT_KEY).map(String::as_str).unwrap_or("");
        out.push_str(&format!(
            "| `{}` | {} | {} |\n",
            f.name(),
            type_name(f.data_type()),
            unit
        ));
    }
    out
}

/// All table schemas by table name, e.g. for generating the README (`particles` is shown with its
/// optional orientation columns `qw`…`qz`).
pub fn all_schemas() -> Vec<(&'static str, SchemaRef)> {
    vec![
        ("crossings", crossings_schema()),
        ("packing", packing_schema()),
        ("flow", flow_schema()),
        ("profiles", profiles_schema()),
        ("particles", particles_schema_with_orientation()),
        ("contacts", contacts_schema()),
    ]
}

// ---------------------------------------------------------------------------------------------
// Reading back
// ---------------------------------------------------------------------------------------------

/// Column `name` of `batch` as f64 (any numeric type is cast), or an error naming the table and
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

/// The values of column `name` of `batch`, cast to `T` ([`column_as`]); None when the table
/// lacks it.
fn values<T: ArrowPrimitiveType>(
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
fn required_values<T: ArrowPrimitiveType>(
    table: &str,
    batch: &RecordBatch,
    name: &str,
) -> Result<Vec<T::Native>, ArrowError> {
    values::<T>(table, batch, name)?
        .ok_or_else(|| invalid(format!("{table}: missing column `{name}`")))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use arrow::array::Array;

    fn f64s(b: &RecordBatch, name: &str) -> Vec<f64> {
        b.column_by_name(name)
            .unwrap_or_else(|| panic!("no column {name}"))
            .as_any()
            .downcast_ref::<Float64Array>()
            .unwrap_or_else(|| panic!("column {name} is not f64"))
            .values()
            .to_vec()
    }
    fn u32s(b: &RecordBatch, name: &str) -> Vec<u32> {
        b.column_by_name(name)
            .unwrap()
            .as_any()
            .downcast_ref::<UInt32Array>()
            .unwrap()
            .values()
            .to_vec()
    }
    fn i64s(b: &RecordBatch, name: &str) -> Vec<i64> {
        b.column_by_name(name)
            .unwrap()
            .as_any()
            .downcast_ref::<Int64Array>()
            .unwrap_or_else(|| panic!("column {name} is not i64"))
            .values()
            .to_vec()
    }
    fn u64s(b: &RecordBatch, name: &str) -> Vec<u64> {
        b.column_by_name(name)
            .unwrap()
            .as_any()
            .downcast_ref::<UInt64Array>()
            .unwrap()
            .values()
            .to_vec()
    }
    fn unit(schema: &Schema, name: &str) -> String {
        schema
            .field_with_name(name)
            .unwrap()
            .metadata()
            .get(UNIT_KEY)
            .unwrap()
            .clone()
    }
    fn err_msg(r: Result<RecordBatch, ArrowError>) -> String {
        match r {
            Err(ArrowError::InvalidArgumentError(m)) => m,
            Err(e) => panic!("unexpected error kind: {e}"),
            Ok(_) => panic!("expected an error"),
        }
    }

    pub(crate) fn sample_crossings() -> Vec<Crossing> {
        (0..3u64)
            .map(|k| Crossing {
                time: 1.0 + k as f64 * 0.5,
                id: 10 + k,
                x: 0.001 * k as f64,
                y: -0.002 * k as f64,
                r: 0.003 * k as f64,
                vx: 0.1,
                vy: -0.1,
                vz: if k == 1 { 0.5 } else { -1.0 - k as f64 },
                direction: if k == 1 { -1 } else { 1 },
            })
            .collect()
    }

    #[test]
    fn every_field_has_a_unit() {
        for (name, schema) in all_schemas()
            .into_iter()
            .chain([("particles", particles_schema())])
        {
            assert!(!schema.fields().is_empty());
            for f in schema.fields() {
                let u = f.metadata().get(UNIT_KEY);
                assert!(
                    u.is_some_and(|u| !u.is_empty()),
                    "{name}.{} has no unit",
                    f.name()
                );
                assert!(!f.is_nullable(), "{name}.{} is nullable", f.name());
            }
        }
    }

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

    pub(crate) fn sample_snapshots() -> Vec<PackingSnapshot> {
        vec![
            PackingSnapshot {
                snapshot: 0,
                time: 0.1,
                edges: vec![0.0, 0.5, 1.0],
                phi: vec![0.6, f64::NAN],
                columns: vec![4, 0],
            },
            PackingSnapshot {
                snapshot: 1,
                time: 0.2,
                edges: vec![0.0, 0.25, 0.5, 1.0],
                phi: vec![0.55, 0.5, 0.4],
                columns: vec![1, 3, 5],
            },
        ]
    }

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

    pub(crate) fn sample_flow() -> Vec<FlowInterval> {
        vec![
            FlowInterval {
                t_start: 2.0,
                t_end: 2.5,
                count: 120,
                w: 0.0125,
            },
            FlowInterval {
                t_start: 2.5,
                t_end: 3.0,
                count: -1,
                w: -0.0001,
            },
        ]
    }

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

    pub(crate) fn sample_profiles() -> Profiles {
        Profiles {
            edges: vec![0.0, 0.1, 0.2, 0.4],
            v_mean: vec![-1.0, -0.9, -0.5],
            v_se: vec![0.01, 0.02, 0.03],
            v_count: vec![100, 200, 300],
            phi_mean: vec![0.5, 0.52, 0.45],
            phi_se: vec![0.001, 0.002, 0.003],
            phi_snapshots: vec![20, 20, 21],
            phi_paper_mean: vec![0.55, 0.56, 0.5],
            phi_paper_se: vec![0.002, 0.002, 0.004],
            phi_centred_mean: vec![0.5, 0.52, 0.45],
            phi_centred_se: vec![0.001, 0.002, 0.003],
            phi_v_cov: vec![0.001, f64::NAN, -0.002],
        }
    }

    #[test]
    fn profiles_values() {
        let b = profiles_batch(&sample_profiles()).unwrap();
        assert_eq!(b.schema(), profiles_schema());
        assert_eq!(b.num_rows(), 3);
        assert_eq!(u32s(&b, "bin"), vec![0, 1, 2]);
        assert_eq!(f64s(&b, "r_lo"), vec![0.0, 0.1, 0.2]);
        assert_eq!(f64s(&b, "r_hi"), vec![0.1, 0.2, 0.4]);
        assert!((f64s(&b, "r_mid")[2] - 0.3).abs() < 1e-15);
        assert_eq!(f64s(&b, "v_mean"), vec![-1.0, -0.9, -0.5]);
        assert_eq!(i64s(&b, "v_count"), vec![100, 200, 300]);
        assert_eq!(f64s(&b, "phi_se")[1], 0.002);
        assert_eq!(u64s(&b, "phi_snapshots"), vec![20, 20, 21]);
        assert_eq!(unit(&b.schema(), "v_se"), "m/s");
        assert_eq!(f64s(&b, "phi_paper_mean"), vec![0.55, 0.56, 0.5]);
        assert_eq!(f64s(&b, "phi_centred_se")[2], 0.003);
        assert_eq!(f64s(&b, "phi_v_cov")[2], -0.002);
        assert_eq!(unit(&b.schema(), "phi_v_cov"), "m/s");
    }

    #[test]
    fn profiles_rejects_bad_lengths() {
        type Spoil = fn(&mut Profiles);
        let cases: [(&str, Spoil); 11] = [
            ("phi_paper_mean", |p| p.phi_paper_mean.push(0.0)),
            ("phi_paper_se", |p| p.phi_paper_se.clear()),
            ("phi_centred_mean", |p| {
                p.phi_centred_mean.pop();
            }),
            ("phi_centred_se", |p| p.phi_centred_se.push(0.0)),
            ("phi_v_cov", |p| p.phi_v_cov.clear()),
            ("v_mean", |p| p.v_mean.push(0.0)),
            ("v_se", |p| {
                p.v_se.pop();
            }),
            ("v_count", |p| p.v_count.clear()),
            ("phi_mean", |p| p.phi_mean.push(0.0)),
            ("phi_se", |p| {
                p.phi_se.pop();
            }),
            ("phi_snapshots", |p| p.phi_snapshots.push(1)),
        ];
        for (column, spoil) in cases {
            let mut p = sample_profiles();
            spoil(&mut p);
            let m = err_msg(profiles_batch(&p));
            assert!(m.contains(&format!("`{column}`")), "{column}: {m}");
        }
        // No bins at all (a scene without an outlet): an empty table with the schema.
        let empty = profiles_batch(&Profiles::default()).unwrap();
        assert_eq!(empty.num_rows(), 0);
        assert_eq!(empty.schema(), profiles_schema());
        // Values without bin edges are an error.
        let p = Profiles {
            v_mean: vec![1.0],
            ..Profiles::default()
        };
        assert!(err_msg(profiles_batch(&p)).contains("`edges`"));
    }

    pub(crate) struct ParticleData {
        pub id: Vec<u32>,
        pub pos: Vec<[f64; 3]>,
        pub vel: Vec<[f64; 3]>,
        pub omega: Vec<[f64; 3]>,
        pub radius: Vec<f64>,
        pub q: Vec<[f64; 4]>,
    }

    impl ParticleData {
        pub fn new() -> Self {
            Self {
                id: vec![0, 1],
                pos: vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]],
                vel: vec![[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]],
                omega: vec![[7.0, 8.0, 9.0], [10.0, 11.0, 12.0]],
                radius: vec![0.0005, 0.0006],
                q: vec![[1.0, 0.0, 0.0, 0.0], [0.5, 0.5, 0.5, 0.5]],
            }
        }
        pub fn columns(&self, oriented: bool) -> ParticleColumns<'_> {
            ParticleColumns {
                id: &self.id,
                pos: &self.pos,
                vel: &self.vel,
                omega: &self.omega,
                radius: &self.radius,
                orientation: oriented.then_some(&self.q[..]),
            }
        }
    }

    #[test]
    fn particles_values() {
        let d = ParticleData::new();
        let b = particles_batch(&d.columns(false)).unwrap();
        assert_eq!(b.schema(), particles_schema());
        assert_eq!(b.num_columns(), 11);
        assert_eq!(b.num_rows(), 2);
        assert!(b.column_by_name("qw").is_none());
        assert_eq!(u32s(&b, "id"), vec![0, 1]);
        assert_eq!(f64s(&b, "z"), vec![3.0, 6.0]);
        assert_eq!(f64s(&b, "vy"), vec![0.2, 0.5]);
        assert_eq!(f64s(&b, "wx"), vec![7.0, 10.0]);
        assert_eq!(f64s(&b, "radius"), vec![0.0005, 0.0006]);
        assert_eq!(unit(&b.schema(), "wz"), "rad/s");

        let b = particles_batch(&d.columns(true)).unwrap();
        assert_eq!(b.schema(), particles_schema_with_orientation());
        assert_eq!(b.num_columns(), 15);
        assert_eq!(f64s(&b, "qw"), vec![1.0, 0.5]);
        assert_eq!(f64s(&b, "qz"), vec![0.0, 0.5]);
        assert_eq!(f64s(&b, "x"), vec![1.0, 4.0]);
    }

    #[test]
    fn particles_rejects_bad_lengths() {
        let d = ParticleData::new();
        let short3 = [[0.0; 3]];
        let short4 = [[0.0; 4]];
        let base = d.columns(true);
        let cases = [
            (
                "pos",
                ParticleColumns {
                    pos: &short3,
                    ..base
                },
            ),
            (
                "vel",
                ParticleColumns {
                    vel: &short3,
                    ..base
                },
            ),
            (
                "omega",
                ParticleColumns {
                    omega: &short3,
                    ..base
                },
            ),
            (
                "radius",
                ParticleColumns {
                    radius: &[1.0],
                    ..base
                },
            ),
            (
                "orientation",
                ParticleColumns {
                    orientation: Some(&short4),
                    ..base
                },
            ),
        ];
        for (column, cols) in cases {
            let m = err_msg(particles_batch(&cols));
            assert!(m.contains(&format!("`{column}`")), "{column}: {m}");
        }
    }

    pub(crate) struct ContactData {
        pub i: Vec<u32>,
        pub j: Vec<i64>,
        pub overlap: Vec<f64>,
        pub fn_mag: Vec<f64>,
        pub ft_mag: Vec<f64>,
    }

    impl ContactData {
        pub fn new() -> Self {
            Self {
                i: vec![0, 0, 1, 2],
                j: vec![1, CONTACT_PLANE, CONTACT_CYLINDER, CONTACT_PLATE],
                overlap: vec![1e-6, 2e-6, 3e-6, 4e-6],
                fn_mag: vec![0.1, 0.2, 0.3, 0.4],
                ft_mag: vec![0.01, 0.02, 0.03, 0.04],
            }
        }
        pub fn columns(&self) -> ContactColumns<'_> {
            ContactColumns {
                i: &self.i,
                j: &self.j,
                overlap: &self.overlap,
                fn_mag: &self.fn_mag,
                ft_mag: &self.ft_mag,
            }
        }
    }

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

    #[test]
    fn markdown_table() {
        let md = schema_markdown(&flow_schema());
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines[0], "| column | type | unit |");
        assert_eq!(lines[1], "|---|---|---|");
        assert_eq!(lines[2], "| `t_start` | float64 | s |");
        assert_eq!(lines[4], "| `count` | int64 | 1 |");
        assert_eq!(lines[5], "| `w` | float64 | kg/s |");
        assert_eq!(lines.len(), 6);
        let md = schema_markdown(&contacts_schema());
        assert!(md.contains("| `j` | int64 | 1 |"));
        assert!(md.contains("| `i` | uint32 | 1 |"));
        let bare = Schema::new(vec![Field::new("a", DataType::Float64, false)]);
        assert!(schema_markdown(&bare).contains("| `a` | float64 |  |"));
    }
}
