//! Numbers the contact law is written over: a plain `f64` (walls, diagnostics) or four contacts
//! at once in SIMD lanes (`wide::f64x4`, the pair kernel), and their single-precision twins, `f32`
//! and eight contacts in `wide::f32x8`, for the mixed-precision pair kernel
//! ([`crate::precision`]). Only IEEE-exact operations are used (+, −, ×, ÷, √, compare, mask and,
//! select — no fused multiply–add), so a lane computes bit for bit what the scalar code of its
//! width computes, on any CPU.

use std::ops::{Add, Div, Mul, Neg, Sub};
use wide::{f32x8, f64x4};

/// A scalar or a SIMD vector of f64.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Per-lane boolean.
    type Mask: Copy;
    /// All lanes equal to `x` (rounded to nearest for a single-precision type).
    fn splat(x: f64) -> Self;
    /// The machine epsilon of the lanes' type (2⁻⁵² for f64, 2⁻²³ for f32), in every lane.
    fn epsilon() -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Lanes where `self > other`.
    fn gt(self, other: Self) -> Self::Mask;
    /// Lanes where `self <= other`.
    fn le(self, other: Self) -> Self::Mask;
    /// `if m { a } else { b }` per lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Whether any lane is set.
    fn any(m: Self::Mask) -> bool;
    /// Lanes set in both masks.
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// max(self, 0), with 0 for NaN (as `f64::max`).
    #[inline(always)]
    fn positive_part(self) -> Self {
        Self::select(self.gt(Self::splat(0.0)), self, Self::splat(0.0))
    }
}

/// `Real` for a scalar float type `$t` (its mask is a `bool`).
macro_rules! real_scalar {
    ($t:ty) => {
        impl Real for $t {
            type Mask = bool;
            #[inline(always)]
            fn splat(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn epsilon() -> Self {
                <$t>::EPSILON
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn gt(self, other: Self) -> bool {
                self > other
            }
            #[inline(always)]
            fn le(self, other: Self) -> bool {
                self <= other
            }
            #[inline(always)]
            fn select(m: bool, a: Self, b: Self) -> Self {
                if m {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn any(m: bool) -> bool {
                m
            }
            #[inline(always)]
            fn and(a: bool, b: bool) -> bool {
                a & b
            }
        }
    };
}

/// `Real` for a `wide` SIMD type `$v` of lanes of `$t` (its mask is itself: all bits set per
/// lane where true).
macro_rules! real_simd {
    ($v:ty, $t:ty) => {
        impl Real for $v {
            type Mask = $v;
            #[inline(always)]
            fn splat(x: f64) -> Self {
                <$v>::splat(x as $t)
            }
            #[inline(always)]
            fn epsilon() -> Self {
                <$v>::splat(<$t>::EPSILON)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$v>::sqrt(self)
            }
            #[inline(always)]
            fn gt(self, other: Self) -> $v {
                self.simd_gt(other)
            }
            #[inline(always)]
            fn le(self, other: Self) -> $v {
                self.simd_le(other)
            }
            #[inline(always)]
            fn select(m: $v, a: Self, b: Self) -> Self {
                m.select(a, b)
            }
            #[inline(always)]
            fn any(m: $v) -> bool {
                m.any()
            }
            #[inline(always)]
            fn and(a: $v, b: $v) -> $v {
                a & b
            }
        }
    };
}

real_scalar!(f64);
real_scalar!(f32);
real_simd!(f64x4, f64);
real_simd!(f32x8, f32);

/// A 3-vector over [`Real`] lanes (structure of arrays across lanes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct V3<T> {
    /// x component.
    pub x: T,
    /// y component.
    pub y: T,
    /// z component.
    pub z: T,
}

impl<T: Real> V3<T> {
    /// (x, y, z).
    #[inline(always)]
    pub fn new(x: T, y: T, z: T) -> Self {
        V3 { x, y, z }
    }
    /// The zero vector.
    #[inline(always)]
    pub fn zero() -> Self {
        V3::new(T::splat(0.0), T::splat(0.0), T::splat(0.0))
    }
    /// Dot product.
    #[inline(always)]
    pub fn dot(&self, o: &Self) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Squared length.
    #[inline(always)]
    pub fn norm2(&self) -> T {
        self.dot(self)
    }
    /// Cross product.
    #[inline(always)]
    pub fn cross(&self, o: &Self) -> Self {
        V3::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    /// Every component times `s`.
    #[inline(always)]
    pub fn scale(&self, s: T) -> Self {
        V3::new(self.x * s, self.y * s, self.z * s)
    }
    /// Per-lane select of whole vectors.
    #[inline(always)]
    pub fn select(m: T::Mask, a: &Self, b: &Self) -> Self {
        V3::new(
            T::select(m, a.x, b.x),
            T::select(m, a.y, b.y),
            T::select(m, a.z, b.z),
        )
    }
}

impl<T: Real> Add for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl<T: Real> Sub for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl<T: Real> Neg for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        V3::new(-self.x, -self.y, -self.z)
    }
}

impl From<crate::particles::Vec3> for V3<f64> {
    #[inline(always)]
    fn from(v: crate::particles::Vec3) -> Self {
        V3::new(v.x, v.y, v.z)
    }
}

impl From<V3<f64>> for crate::particles::Vec3 {
    #[inline(always)]
    fn from(v: V3<f64>) -> Self {
        crate::particles::Vec3::new(v.x, v.y, v.z)
    }
}
