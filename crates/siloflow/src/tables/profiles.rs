//! The `profiles` table: v(r), φ(r) for both prism positions and the φ–v covariance per radial bin.

use std::sync::Arc;

use arrow::array::{Float64Array, Int64Array};
use arrow::datatypes::{DataType, Schema, SchemaRef};
use arrow::error::ArrowError;
use arrow::record_batch::RecordBatch;

use super::{check_edges, check_len, edge_cols, f64_field, field, u32_col, u32_index, u64_col};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::tests::*;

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
}
