//! Inside of a vertical cylinder of radius R_c about the axis through (c_x, c_y):
//! with ρ the distance of x from the axis, dist = R_c − ρ and the normal points to the axis,
//! n = −(x − c)_xy / ρ. A centre outside the cylinder has dist < 0 and is pushed back in.

use crate::particles::Vec3;

/// Signed distance from `x` to the cylinder surface and the inward normal.
#[inline]
pub fn distance(cx: f64, cy: f64, radius: f64, x: &Vec3) -> (f64, Vec3) {
    let dx = x.x - cx;
    let dy = x.y - cy;
    let rho = (dx * dx + dy * dy).sqrt();
    if rho > 0.0 {
        (radius - rho, Vec3::new(-dx / rho, -dy / rho, 0.0))
    } else {
        // On the axis every direction is equally far; pick +x (only reachable if R_c < r).
        (radius, Vec3::new(-1.0, 0.0, 0.0))
    }
}
