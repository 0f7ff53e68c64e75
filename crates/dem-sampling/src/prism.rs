//! Solid volume fraction in a rectangular prism whose base lies in the outlet plane
//! (docs/physics.md, sampling; "volume fraction"; Maza et al. 2013: "the overlap volume between each
//! particle and a rectangular prism of height h = 2 r_p … discretized with Δx = Δy = r_p/26").
//!
//! The prism [x_min, x_max) × [y_min, y_max) × [z_lo, z_hi] is cut into square columns of width
//! `dx`. Column (i, j) is the half-open square [x_min + i dx, x_min + (i+1) dx) ×
//! [y_min + j dx, y_min + (j+1) dx) with centre (x_c, y_c). A sphere of centre c and radius r
//! contributes to it
//!
//! ```text
//!     ΔV = dx² · L(ρ),   ρ² = (x_c − c_x)² + (y_c − c_y)²,
//!     L(ρ) = max(0, min(c_z + h, z_hi) − max(c_z − h, z_lo)),   h = √(r² − ρ²)  (ρ < r),
//! ```
//!
//! the chord of the sphere along z through the column centre, clipped to the prism: exact in z,
//! a midpoint rule in x and y, so the only error is the column width (see the tests for a
//! rigorous bound, O(dx^{3/2}) relative, dominated by the columns that straddle the sphere's rim).
//! The column volume fraction is φ_col = V_col / (dx² (z_hi − z_lo)).
//!
//! Because a sphere's contribution is evaluated at column centres, a vertical face of the prism
//! (a column boundary) cuts a sphere exactly between columns: a sphere centred on a face
//! contributes the half on the prism side, up to the column-width error. Only the columns whose
//! centre lies in the sphere's footprint (ρ < r) are visited, so the cost per sphere is
//! proportional to its footprint, not to the grid.
//!
//! Columns are stored row-major, x fastest: index k = j·nx + i.
//!
//! Units: SI throughout (m, m³).

use crate::error::{
    check_all_finite, check_finite, check_len, check_positive, out_of_range, Result, SamplingError,
};

/// A prism over the outlet plane divided into square columns. Construct with [`PrismGrid::new`]
/// or [`PrismGrid::around_outlet`]; fields are read through accessors so a grid is always valid.
#[derive(Debug, Clone, PartialEq)]
pub struct PrismGrid {
    /// Lower x edge of the prism (m).
    x_min: f64,
    /// Upper x edge (m), = x_min + nx·dx.
    x_max: f64,
    /// Lower y edge (m).
    y_min: f64,
    /// Upper y edge (m), = y_min + ny·dx.
    y_max: f64,
    /// Bottom face (m).
    z_lo: f64,
    /// Top face (m), > z_lo.
    z_hi: f64,
    /// Column width (m), > 0.
    dx: f64,
    /// Number of columns along x.
    nx: usize,
    /// Number of columns along y.
    ny: usize,
}

/// Relative tolerance used to decide that a length is a whole number of column widths.
const WHOLE_TOL: f64 = 1e-9;

fn whole_columns(field: &'static str, lo_field: &str, lo: f64, hi: f64, dx: f64) -> Result<usize> {
    let n = ((hi - lo) / dx).round();
    if hi > lo && n >= 1.0 && (n * dx - (hi - lo)).abs() <= WHOLE_TOL * (hi - lo) && n < 1e9 {
        Ok(n as usize)
    } else {
        Err(out_of_range(
            field,
            hi,
            format!("{lo_field} + n·dx for a whole n >= 1 ({lo_field} = {lo}, dx = {dx}), in m"),
        ))
    }
}

impl PrismGrid {
    /// Prism [x_min, x_max) × [y_min, y_max) × [z_lo, z_hi] with square columns of width `dx`
    /// (all in m). x_max − x_min and y_max − y_min must be whole multiples of dx (relative
    /// tolerance 1e-9; the stored upper edges are then exactly x_min + nx·dx, y_min + ny·dx), and
    /// z_hi > z_lo.
    pub fn new(
        x_min: f64,
        x_max: f64,
        y_min: f64,
        y_max: f64,
        z_lo: f64,
        z_hi: f64,
        dx: f64,
    ) -> Result<Self> {
        check_finite("x_min", x_min, "m")?;
        check_finite("x_max", x_max, "m")?;
        check_finite("y_min", y_min, "m")?;
        check_finite("y_max", y_max, "m")?;
        check_finite("z_lo", z_lo, "m")?;
        crate::error::check_greater("z_hi", z_hi, "z_lo", z_lo, "m")?;
        check_positive("dx", dx, "m")?;
        let nx = whole_columns("x_max", "x_min", x_min, x_max, dx)?;
        let ny = whole_columns("y_max", "y_min", y_min, y_max, dx)?;
        Ok(Self {
            x_min,
            x_max: x_min + nx as f64 * dx,
            y_min,
            y_max: y_min + ny as f64 * dx,
            z_lo,
            z_hi,
            dx,
            nx,
            ny,
        })
    }

    /// The paper's prism: a square of side 2n·dx centred on the outlet axis (`center_x`,
    /// `center_y`), with n = ⌈R/dx⌉ (R = `outlet_radius`; a relative tolerance of 1e-9 makes
    /// R = 182 dx give n = 182), so whole columns cover the disk of radius R; the axis lies on a
    /// column corner. Heights: z ∈ [`z_lo`, `z_lo + height`]. Paper defaults: z_lo = 0 (the
    /// plate), height = 2 r_p, dx = r_p/26. All lengths in m.
    pub fn around_outlet(
        center_x: f64,
        center_y: f64,
        outlet_radius: f64,
        z_lo: f64,
        height: f64,
        dx: f64,
    ) -> Result<Self> {
        check_finite("center_x", center_x, "m")?;
        check_finite("center_y", center_y, "m")?;
        check_positive("outlet_radius", outlet_radius, "m")?;
        check_finite("z_lo", z_lo, "m")?;
        check_positive("height", height, "m")?;
        check_positive("dx", dx, "m")?;
        let n = (outlet_radius / dx * (1.0 - WHOLE_TOL)).ceil().max(1.0);
        if n >= 1e9 {
            return Err(out_of_range(
                "dx",
                dx,
                format!("> outlet_radius / 1e9 = {}, in m", outlet_radius / 1e9),
            ));
        }
        let half = n * dx;
        Self::new(
            center_x - half,
            center_x + half,
            center_y - half,
            center_y + half,
            z_lo,
            z_lo + height,
            dx,
        )
    }

    /// Lower x edge (m).
    pub fn x_min(&self) -> f64 {
        self.x_min
    }
    /// Upper x edge (m).
    pub fn x_max(&self) -> f64 {
        self.x_max
    }
    /// Lower y edge (m).
    pub fn y_min(&self) -> f64 {
        self.y_min
    }
    /// Upper y edge (m).
    pub fn y_max(&self) -> f64 {
        self.y_max
    }
    /// Bottom face (m).
    pub fn z_lo(&self) -> f64 {
        self.z_lo
    }
    /// Top face (m).
    pub fn z_hi(&self) -> f64 {
        self.z_hi
    }
    /// Column width (m).
    pub fn dx(&self) -> f64 {
        self.dx
    }
    /// Columns along x.
    pub fn nx(&self) -> usize {
        self.nx
    }
    /// Columns along y.
    pub fn ny(&self) -> usize {
        self.ny
    }
    /// Total number of columns, nx·ny.
    pub fn n_columns(&self) -> usize {
        self.nx * self.ny
    }
    /// Volume of one column, dx²·(z_hi − z_lo) (m³).
    pub fn column_volume(&self) -> f64 {
        self.dx * self.dx * (self.z_hi - self.z_lo)
    }
    /// Centre (x_c, y_c) of column `k` = j·nx + i (m). `k` must be < n_columns.
    pub fn column_centre(&self, k: usize) -> Result<[f64; 2]> {
        if k >= self.n_columns() {
            return Err(SamplingError::CountOutOfRange {
                field: "k",
                value: k,
                allowed: format!("< n_columns = {}", self.n_columns()),
            });
        }
        let (i, j) = (k % self.nx, k / self.nx);
        Ok([
            self.x_min + (i as f64 + 0.5) * self.dx,
            self.y_min + (j as f64 + 0.5) * self.dx,
        ])
    }
    /// Index of the column whose half-open square contains (x, y), or `None` outside the prism's
    /// footprint (x_max and y_max are outside).
    pub fn column_of(&self, x: f64, y: f64) -> Option<usize> {
        let u = ((x - self.x_min) / self.dx).floor();
        let w = ((y - self.y_min) / self.dx).floor();
        if u >= 0.0 && w >= 0.0 && u < self.nx as f64 && w < self.ny as f64 {
            Some(w as usize * self.nx + u as usize)
        } else {
            None
        }
    }
    /// A zeroed buffer of one f64 per column.
    pub fn zeroed_columns(&self) -> Vec<f64> {
        vec![0.0; self.n_columns()]
    }
}

/// Inclusive range of integer indices i with |lo + (i + ½)·dx − c| < w, clipped to [0, n).
/// Returns None if empty.
#[inline(always)]
fn index_range(lo: f64, dx: f64, c: f64, w: f64, n: usize) -> Option<(usize, usize)> {
    let u = (c - lo) / dx - 0.5;
    let half = w / dx;
    // One index of slack each side; the exact test is done per column by the caller.
    let a = (u - half).floor().max(0.0);
    let b = (u + half).ceil().min(n as f64 - 1.0);
    if a > b {
        None
    } else {
        Some((a as usize, b as usize))
    }
}

/// Adds to `out[k]` the solid volume (m³) of the spheres (`centres` in m, `radii` in m) inside
/// column k of `grid`, for every column; `out` must have `grid.n_columns()` entries and is *not*
/// zeroed first (so snapshots can be summed). Errors, before touching `out`, on length
/// mismatches, non-finite centres or radii that are not finite and > 0.
pub fn solid_volume_per_column(
    grid: &PrismGrid,
    centres: &[[f64; 3]],
    radii: &[f64],
    out: &mut [f64],
) -> Result<()> {
    check_len("radii", radii.len(), centres.len(), "centres")?;
    check_len(
        "out",
        out.len(),
        grid.n_columns(),
        "the grid's columns (nx·ny)",
    )?;
    crate::error::check_all_finite3("centres", centres, "m")?;
    if let Some(i) = radii.iter().position(|r| !(r.is_finite() && *r > 0.0)) {
        return Err(SamplingError::ElementOutOfRange {
            field: "radii",
            index: i,
            component: None,
            value: radii[i],
            allowed: "finite and > 0, in m".into(),
        });
    }
    let g = grid;
    let area = g.dx * g.dx;
    for (c, &r) in centres.iter().zip(radii) {
        if c[2] - r >= g.z_hi || c[2] + r <= g.z_lo {
            continue;
        }
        let r2 = r * r;
        let Some((j0, j1)) = index_range(g.y_min, g.dx, c[1], r, g.ny) else {
            continue;
        };
        for j in j0..=j1 {
            let dy = g.y_min + (j as f64 + 0.5) * g.dx - c[1];
            let w2 = r2 - dy * dy;
            if w2 <= 0.0 {
                continue;
            }
            let Some((i0, i1)) = index_range(g.x_min, g.dx, c[0], w2.sqrt(), g.nx) else {
                continue;
            };
            let row = &mut out[j * g.nx..(j + 1) * g.nx];
            for (i, slot) in row.iter_mut().enumerate().take(i1 + 1).skip(i0) {
                let dxc = g.x_min + (i as f64 + 0.5) * g.dx - c[0];
                let h2 = w2 - dxc * dxc;
                if h2 <= 0.0 {
                    continue;
                }
                let h = h2.sqrt();
                let top = (c[2] + h).min(g.z_hi);
                let bot = (c[2] - h).max(g.z_lo);
                if top > bot {
                    *slot += (top - bot) * area;
                }
            }
        }
    }
    Ok(())
}

/// Writes the column volume fractions φ_k = `volumes[k]` / (dx² (z_hi − z_lo)) into `out`.
/// Both slices must have `grid.n_columns()` entries; volumes must be finite (m³).
pub fn column_fractions(grid: &PrismGrid, volumes: &[f64], out: &mut [f64]) -> Result<()> {
    check_len(
        "volumes",
        volumes.len(),
        grid.n_columns(),
        "the grid's columns (nx·ny)",
    )?;
    check_len(
        "out",
        out.len(),
        grid.n_columns(),
        "the grid's columns (nx·ny)",
    )?;
    check_all_finite("volumes", volumes, "m³")?;
    let inv = 1.0 / grid.column_volume();
    for (o, v) in out.iter_mut().zip(volumes) {
        *o = v * inv;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    /// Clipped chord L(ρ) of a sphere (centre height cz, radius r) in [z_lo, z_hi].
    fn chord(rho: f64, r: f64, cz: f64, z_lo: f64, z_hi: f64) -> f64 {
        if rho >= r {
            return 0.0;
        }
        let h = (r * r - rho * rho).sqrt();
        ((cz + h).min(z_hi) - (cz - h).max(z_lo)).max(0.0)
    }

    /// Rigorous bound on |Σ_k dx² L(ρ_k) − ∫ L dA| over the columns of `grid` (the integral taken
    /// over the grid's footprint), for a sphere with centre `c` and radius `r`.
    ///
    /// Derivation, per column of width d = dx and half-diagonal a = d/√2: the column lies in the
    /// disk of radius a about its centre, so ρ ∈ [ρ_c − a, ρ_c + a] on it; L is radial and
    /// non-increasing in ρ (the chord intervals are nested), so both the column mean of L and
    /// L(ρ_c) lie in [L(ρ_c + a), L(ρ_c − a)] and the column error is at most
    ///   e₀ = d² (L(ρ_c − a) − L(ρ_c + a))                              (oscillation bound).
    /// Where L is C² on the column (no kink radius in [ρ_c − a, ρ_c + a]: kinks at the rim ρ = r
    /// and where a chord end meets a face, h = |z_face − c_z|), the midpoint rule's linear term
    /// integrates to zero and Taylor's remainder gives |error| ≤ ½ max‖H‖ ∫|p|² = ‖H‖ d⁴/12. There
    /// L = const + n·h with n ∈ {0, 1, 2} free chord ends, and the Hessian of h(ρ) = √(r² − ρ²)
    /// has eigenvalues h'' = −r²/h³ and h'/ρ = −1/h, so ‖H‖ ≤ n r²/h³ with h taken at ρ_c + a:
    ///   e₂ = n r² d⁴ / (12 h(ρ_c + a)³).
    /// The bound is Σ min(e₀, e₂) (e₀ alone where L is not smooth). It is tighter than the "rim
    /// strip × max chord" estimate: rim columns contribute at most d² · 2√(r² − (r − 2a)²) ≈
    /// 4 d² √(a r) instead of d² · 2r, so the total is O((dx/r)^{3/2}) relative to the volume.
    fn midpoint_bound(grid: &PrismGrid, c: [f64; 3], r: f64) -> f64 {
        let (z_lo, z_hi, d) = (grid.z_lo(), grid.z_hi(), grid.dx());
        let a = d / 2f64.sqrt();
        let kink_h = [(z_hi - c[2]).abs(), (c[2] - z_lo).abs()];
        let mut kinks = vec![r];
        for h in kink_h {
            if h < r {
                kinks.push((r * r - h * h).sqrt());
            }
        }
        let mut total = 0.0;
        for k in 0..grid.n_columns() {
            let [x, y] = grid.column_centre(k).unwrap();
            let rho = (x - c[0]).hypot(y - c[1]);
            if rho - a >= r {
                continue;
            }
            let (lo, hi) = ((rho - a).max(0.0), rho + a);
            let e0 = d * d * (chord(lo, r, c[2], z_lo, z_hi) - chord(hi, r, c[2], z_lo, z_hi));
            let smooth = hi < r && !kinks.iter().any(|&q| q >= lo && q <= hi);
            let e = if smooth {
                let h = (r * r - rho * rho).sqrt();
                let len = chord(rho, r, c[2], z_lo, z_hi);
                let n = if len > 0.0 {
                    ((c[2] + h) < z_hi) as u32 + ((c[2] - h) > z_lo) as u32
                } else {
                    0
                };
                let hmin = (r * r - hi * hi).sqrt();
                let e2 = n as f64 * r * r * d.powi(4) / (12.0 * hmin.powi(3));
                e0.min(e2)
            } else {
                e0
            };
            total += e;
        }
        total
    }

    fn volume_in(grid: &PrismGrid, c: [f64; 3], r: f64) -> f64 {
        let mut out = grid.zeroed_columns();
        solid_volume_per_column(grid, &[c], &[r], &mut out).unwrap();
        out.iter().sum()
    }

    const RP: f64 = 1.0 / 64.0;

    #[test]
    fn whole_sphere_inside() {
        let dx = RP / 26.0;
        let grid = PrismGrid::around_outlet(0.0, 0.0, 7.0 * RP, 0.0, 2.0 * RP, dx).unwrap();
        assert_eq!(grid.nx(), 2 * 182);
        let r = 0.9 * RP;
        let c = [0.0123, -0.0217, RP];
        let v = volume_in(&grid, c, r);
        let exact = 4.0 / 3.0 * PI * r.powi(3);
        let bound = midpoint_bound(&grid, c, r);
        let loose = 2.0 * PI * r * dx * 2f64.sqrt() / 2.0 * 2.0 * r;
        eprintln!(
            "sphere: rel err {:.2e}, derived bound {:.2e}, strip bound {:.2e}",
            (v - exact).abs() / exact,
            bound / exact,
            loose / exact
        );
        assert!((v - exact).abs() <= bound);
        assert!(bound < loose);
    }

    /// Refining the columns: every error stays within its bound, the bound falls monotonically,
    /// and the error averaged over 16 random sphere positions (which smooths the lattice-point
    /// fluctuations of a single position) falls monotonically too.
    #[test]
    fn error_and_bound_decrease_with_dx() {
        let r = RP;
        let height = 2.0 * RP + 0.1;
        let exact = 4.0 / 3.0 * PI * r.powi(3);
        let mut rng = crate::test_rng::SplitMix64::new(99);
        let centres: Vec<[f64; 3]> = (0..16)
            .map(|_| {
                [
                    r * (rng.next_f64() - 0.5),
                    r * (rng.next_f64() - 0.5),
                    0.5 * height,
                ]
            })
            .collect();
        let (mut last_bound, mut last_err) = (f64::INFINITY, f64::INFINITY);
        for n in [4usize, 8, 16, 32, 64] {
            let dx = r / n as f64;
            let grid = PrismGrid::around_outlet(0.0, 0.0, 2.0 * r, 0.0, height, dx).unwrap();
            let (mut err_sum, mut bound_max) = (0.0, 0.0f64);
            for &c in &centres {
                let e = (volume_in(&grid, c, r) - exact).abs();
                let b = midpoint_bound(&grid, c, r);
                assert!(e <= b);
                err_sum += e;
                bound_max = bound_max.max(b);
            }
            let err = err_sum / centres.len() as f64;
            eprintln!(
                "dx = r/{n}: mean err {:.3e}, max bound {:.3e}",
                err / exact,
                bound_max / exact
            );
            assert!(bound_max < last_bound);
            assert!(err < last_err);
            (last_bound, last_err) = (bound_max, err);
        }
    }

    #[test]
    fn cap_cut_by_bottom_face() {
        let dx = RP / 26.0;
        let grid = PrismGrid::around_outlet(0.0, 0.0, 7.0 * RP, 0.0, 2.0 * RP, dx).unwrap();
        let r = RP;
        // Centre below the plate: the part above z = 0 is a cap of height h = r − 0.4 r.
        let c = [0.001, 0.002, -0.4 * r];
        let h = r + c[2];
        let exact = PI * h * h * (3.0 * r - h) / 3.0;
        let v = volume_in(&grid, c, r);
        let b = midpoint_bound(&grid, c, r);
        eprintln!(
            "cap: rel err {:.2e} bound {:.2e}",
            (v - exact).abs() / exact,
            b / exact
        );
        assert!((v - exact).abs() <= b);
        // Centre above: volume above z = 0 is the sphere minus the lower cap.
        let c = [0.001, 0.002, 0.3 * r];
        let h = r - c[2];
        let exact = 4.0 / 3.0 * PI * r.powi(3) - PI * h * h * (3.0 * r - h) / 3.0;
        let v = volume_in(&grid, c, r);
        assert!((v - exact).abs() <= midpoint_bound(&grid, c, r));
    }

    #[test]
    fn slab_cut_by_both_faces() {
        let dx = RP / 26.0;
        // Prism height 1.2 r_p < sphere diameter 2 r_p.
        let grid = PrismGrid::around_outlet(0.0, 0.0, 7.0 * RP, 0.0, 1.2 * RP, dx).unwrap();
        let r = RP;
        let c = [-0.003, 0.0041, 0.5 * RP];
        // Slab between planes at heights p < q relative to the centre:
        // V = π [ r² (q − p) − (q³ − p³)/3 ].
        let (p, q) = (0.0 - c[2], 1.2 * RP - c[2]);
        let exact = PI * (r * r * (q - p) - (q.powi(3) - p.powi(3)) / 3.0);
        let v = volume_in(&grid, c, r);
        let b = midpoint_bound(&grid, c, r);
        eprintln!(
            "slab: rel err {:.2e} bound {:.2e}",
            (v - exact).abs() / exact,
            b / exact
        );
        assert!((v - exact).abs() <= b);
    }

    #[test]
    fn half_sphere_on_vertical_faces() {
        // 0.1 m is not a whole number of r_p/26: use 260 columns of 0.1/260 ≈ r_p/26.
        let grid = PrismGrid::new(0.0, 0.1, 0.0, 0.1, 0.0, 0.1, 0.1 / 260.0).unwrap();
        assert_eq!((grid.nx(), grid.ny()), (260, 260));
        let r = RP;
        let half = 2.0 / 3.0 * PI * r.powi(3);
        for c in [
            [0.0, 0.05, 0.05],
            [0.1, 0.05, 0.05],
            [0.05, 0.0, 0.05],
            [0.05, 0.1, 0.05],
        ] {
            let v = volume_in(&grid, c, r);
            let b = midpoint_bound(&grid, c, r);
            assert!((v - half).abs() <= b, "{c:?}: {v} vs {half} ± {b}");
        }
        // Corner: a quarter.
        let c = [0.0, 0.0, 0.05];
        let v = volume_in(&grid, c, r);
        assert!((v - half / 2.0).abs() <= midpoint_bound(&grid, c, r));
        // Half-open convention for points.
        assert_eq!(grid.column_of(0.0, 0.0), Some(0));
        assert_eq!(grid.column_of(0.1, 0.05), None);
        assert_eq!(grid.column_of(-1e-12, 0.05), None);
    }

    #[test]
    fn only_footprint_columns_touched_and_accumulates() {
        let dx = RP / 26.0;
        let grid = PrismGrid::around_outlet(0.0, 0.0, 7.0 * RP, 0.0, 2.0 * RP, dx).unwrap();
        let c = [0.01, 0.02, RP];
        let mut out = grid.zeroed_columns();
        solid_volume_per_column(&grid, &[c], &[RP], &mut out).unwrap();
        for (k, &v) in out.iter().enumerate() {
            let [x, y] = grid.column_centre(k).unwrap();
            if (x - c[0]).hypot(y - c[1]) >= RP {
                assert_eq!(v, 0.0);
            } else {
                assert!(v > 0.0);
            }
        }
        let once: f64 = out.iter().sum();
        solid_volume_per_column(&grid, &[c], &[RP], &mut out).unwrap();
        let twice: f64 = out.iter().sum();
        assert!((twice - 2.0 * once).abs() < 1e-15 * once);
        // Spheres entirely outside the prism contribute nothing.
        let mut z = grid.zeroed_columns();
        let far = [
            [1.0, 0.0, RP],
            [0.0, 0.0, 3.0 * RP + 1e-9],
            [0.0, 0.0, -RP - 1e-12],
        ];
        solid_volume_per_column(&grid, &far, &[RP; 3], &mut z).unwrap();
        assert!(z.iter().all(|&v| v == 0.0));
        // Fractions.
        let mut f = grid.zeroed_columns();
        column_fractions(&grid, &out, &mut f).unwrap();
        let s: f64 = f.iter().sum::<f64>() * grid.column_volume();
        assert!((s - twice).abs() < 1e-12 * twice);
    }

    #[test]
    fn bad_input_is_an_error() {
        let e = PrismGrid::new(0.0, 0.1, 0.0, 0.1, 0.0, 0.1, 0.03).unwrap_err();
        assert!(
            e.to_string().starts_with("x_max = 0.1 is out of range"),
            "{e}"
        );
        assert!(PrismGrid::new(0.0, 0.1, 0.0, 0.1, 0.1, 0.1, 0.01).is_err());
        assert!(PrismGrid::new(0.0, 0.1, 0.0, 0.1, 0.0, 0.1, -0.01).is_err());
        assert!(PrismGrid::around_outlet(0.0, 0.0, 0.0, 0.0, 0.1, 0.01).is_err());
        assert!(PrismGrid::around_outlet(0.0, 0.0, 0.1, 0.0, f64::NAN, 0.01).is_err());
        let grid = PrismGrid::around_outlet(0.0, 0.0, 0.1, 0.0, 0.1, 0.01).unwrap();
        let mut out = grid.zeroed_columns();
        let e = solid_volume_per_column(&grid, &[[0.0; 3]], &[-1.0], &mut out).unwrap_err();
        assert_eq!(
            e.to_string(),
            "radii[0] = -1 is out of range (allowed: finite and > 0, in m)"
        );
        assert!(solid_volume_per_column(&grid, &[[0.0; 3]], &[1.0, 2.0], &mut out).is_err());
        assert!(solid_volume_per_column(&grid, &[[f64::NAN, 0.0, 0.0]], &[1.0], &mut out).is_err());
        let mut short = vec![0.0; 3];
        assert!(solid_volume_per_column(&grid, &[[0.0; 3]], &[1.0], &mut short).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// A random sphere fully inside the prism: the summed column volume equals 4/3 π r³ within
        /// the derived bound for any column count, so two column counts agree within the sum of
        /// their bounds.
        #[test]
        fn sum_of_fractions_invariant(
            r in 0.005f64..0.02,
            n1 in 3usize..40,
            n2 in 3usize..40,
            fx in -0.5f64..0.5, fy in -0.5f64..0.5, fz in 0.0f64..1.0,
        ) {
            let half_side = 0.03;
            let height = 0.05;
            let c = [fx * (half_side - r) * 2.0 * 0.999, fy * (half_side - r) * 2.0 * 0.999,
                     r + fz * (height - 2.0 * r)];
            let exact = 4.0 / 3.0 * PI * r.powi(3);
            let mut got = Vec::new();
            for n in [n1, n2] {
                let dx = r / n as f64;
                let grid = PrismGrid::around_outlet(0.0, 0.0, half_side, 0.0, height, dx).unwrap();
                let mut vol = grid.zeroed_columns();
                solid_volume_per_column(&grid, &[c], &[r], &mut vol).unwrap();
                let mut f = grid.zeroed_columns();
                column_fractions(&grid, &vol, &mut f).unwrap();
                let v = f.iter().sum::<f64>() * grid.column_volume();
                let b = midpoint_bound(&grid, c, r);
                prop_assert!((v - exact).abs() <= b, "n = {}: {} vs {} ± {}", n, v, exact, b);
                got.push((v, b));
            }
            prop_assert!((got[0].0 - got[1].0).abs() <= got[0].1 + got[1].1);
        }
    }
}
