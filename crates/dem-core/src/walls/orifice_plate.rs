//! Horizontal plate of zero thickness at height z₀ with a circular hole of radius R centred on
//! (c_x, c_y). The closest point of the plate to a centre x at axial distance ρ and height z is:
//!
//! * on the face (ρ ≥ R): directly below/above, dist = |z − z₀|, n = ±ẑ (two-sided plate);
//! * on the rim circle (ρ < R): q = c + R (x − c)_xy/ρ at z₀, dist = |x − q|, n = (x − q)/|x − q|.
//!
//! The two cases join continuously at ρ = R, so a sphere sliding over the edge keeps one contact
//! (and one tangential history). On the axis (ρ = 0) every rim point is equally close; the
//! resultant of the symmetric ring contact is vertical, so n = ±ẑ with dist = √(R² + (z − z₀)²).

use crate::particles::Vec3;

/// Distance from `x` to the plate (≥ 0) and the unit normal pointing from the plate to `x`.
#[inline]
pub fn distance(z0: f64, cx: f64, cy: f64, hole_radius: f64, x: &Vec3) -> (f64, Vec3) {
    let dz = x.z - z0;
    let up = if dz >= 0.0 { 1.0 } else { -1.0 };
    let dx = x.x - cx;
    let dy = x.y - cy;
    let rho2 = dx * dx + dy * dy;
    if rho2 >= hole_radius * hole_radius {
        return (dz.abs(), Vec3::new(0.0, 0.0, up));
    }
    let rho = rho2.sqrt();
    if rho == 0.0 {
        return (
            (hole_radius * hole_radius + dz * dz).sqrt(),
            Vec3::new(0.0, 0.0, up),
        );
    }
    // Vector from the closest rim point q to x.
    let s = 1.0 - hole_radius / rho; // (ρ − R)/ρ < 0
    let d = Vec3::new(dx * s, dy * s, dz);
    let dist = d.norm();
    (dist, d / dist)
}
