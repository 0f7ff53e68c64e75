//! The `particles` table (one state) and the `particle_snapshots` table (many states, with their time).

use std::sync::Arc;

use arrow::array::{ArrayRef, Float64Array, UInt32Array};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};
use arrow::error::ArrowError;
use arrow::record_batch::RecordBatch;

use super::{check_len, f64_col, f64_field, field, invalid};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::tests::*;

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
}
