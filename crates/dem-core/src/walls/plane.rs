//! Infinite plane: dist = (x − p)·n̂, contact normal n̂ (one-sided: a centre behind the plane has
//! dist < 0 and is pushed back out).

use crate::particles::Vec3;

/// Signed distance from `x` to the plane through `point` with unit normal `normal`.
#[inline]
pub fn distance(point: &Vec3, normal: &Vec3, x: &Vec3) -> (f64, Vec3) {
    ((x - point).dot(normal), *normal)
}
