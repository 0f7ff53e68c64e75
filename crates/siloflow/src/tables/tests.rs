//! What the tables' tests share: typed column access, error-message extraction and one small
//! input per table (also used by the Parquet tests in `files.rs`).

use arrow::array::{Array, Float64Array, Int64Array, UInt32Array, UInt64Array};
use arrow::datatypes::Schema;
use arrow::error::ArrowError;
use arrow::record_batch::RecordBatch;
use dem_sampling::{Crossing, FlowInterval};

use super::*;

pub(crate) fn f64s(b: &RecordBatch, name: &str) -> Vec<f64> {
    b.column_by_name(name)
        .unwrap_or_else(|| panic!("no column {name}"))
        .as_any()
        .downcast_ref::<Float64Array>()
        .unwrap_or_else(|| panic!("column {name} is not f64"))
        .values()
        .to_vec()
}
pub(crate) fn u32s(b: &RecordBatch, name: &str) -> Vec<u32> {
    b.column_by_name(name)
        .unwrap()
        .as_any()
        .downcast_ref::<UInt32Array>()
        .unwrap()
        .values()
        .to_vec()
}
pub(crate) fn i64s(b: &RecordBatch, name: &str) -> Vec<i64> {
    b.column_by_name(name)
        .unwrap()
        .as_any()
        .downcast_ref::<Int64Array>()
        .unwrap_or_else(|| panic!("column {name} is not i64"))
        .values()
        .to_vec()
}
pub(crate) fn u64s(b: &RecordBatch, name: &str) -> Vec<u64> {
    b.column_by_name(name)
        .unwrap()
        .as_any()
        .downcast_ref::<UInt64Array>()
        .unwrap()
        .values()
        .to_vec()
}
pub(crate) fn unit(schema: &Schema, name: &str) -> String {
    schema
        .field_with_name(name)
        .unwrap()
        .metadata()
        .get(UNIT_KEY)
        .unwrap()
        .clone()
}
pub(crate) fn err_msg(r: Result<RecordBatch, ArrowError>) -> String {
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
