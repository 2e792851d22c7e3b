//! The numeric types every layer shares: the scalar the simulator is generic over, and a
//! three-vector in the slope-aligned world frame of SPEC 1.
//!
//! The simulator is written once, generic over [`Scalar`]. With `f64` it is the production
//! forward pass; with [`num_dual`] dual numbers it is the forward-mode oracle that checks the
//! hand-written reverse pass (`sim::adjoint`). [`Vec3`]'s arithmetic needs only [`Arith`],
//! which the lanes of [`crate::simd::F64s`] also have, so the lane engine (`sim::lanes`) uses
//! the same vector type.

use num_dual::DualNum;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// A real number the simulator can run on: `f64`, or a `num_dual` dual number over `f64`.
pub trait Scalar: DualNum<Primitive = f64> + Copy {
    /// The real (primal) part.
    #[inline]
    fn value(&self) -> f64 {
        self.re()
    }
    /// A constant.
    #[inline]
    fn constant(x: f64) -> Self {
        Self::from(x)
    }
}
impl<T: DualNum<Primitive = f64> + Copy> Scalar for T {}

/// The arithmetic [`Vec3`] needs: the field operations, scaling by a plain `f64`, constants,
/// and a square root that is zero (with zero derivative) at zero. Every [`Scalar`] has it, and
/// so do SIMD lanes ([`crate::simd::F64s`]), lane by lane.
pub trait Arith:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self> + Mul<f64, Output = Self>
{
    /// A constant.
    fn splat(x: f64) -> Self;
    /// `sqrt(sq)` where `sq > 0`, else `0` (SPEC 8: the length of a zero vector has gradient
    /// zero, never NaN).
    fn sqrt_or_zero(sq: Self) -> Self;
}

impl<T: Scalar> Arith for T {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self::from(x)
    }
    #[inline(always)]
    fn sqrt_or_zero(sq: Self) -> Self {
        if sq.value() > 0.0 {
            sq.sqrt()
        } else {
            T::constant(0.0)
        }
    }
}

/// A vector in the slope-aligned frame: `x` uphill, `y` lateral (left positive), `z` slope normal.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Vec3<T> {
    /// Uphill component.
    pub x: T,
    /// Lateral component.
    pub y: T,
    /// Slope-normal component.
    pub z: T,
}

/// An `f64` three-vector.
pub type Vec3f = Vec3<f64>;

impl<T> Vec3<T> {
    /// A vector from its components.
    #[inline]
    pub const fn new(x: T, y: T, z: T) -> Self {
        Self { x, y, z }
    }
}

impl<T: Arith> Vec3<T> {
    /// The zero vector.
    #[inline]
    pub fn zero() -> Self {
        let z = T::splat(0.0);
        Self::new(z, z, z)
    }
    /// A vector of constants.
    #[inline]
    pub fn constant(v: Vec3f) -> Self {
        Self::new(T::splat(v.x), T::splat(v.y), T::splat(v.z))
    }
    /// The dot product `a·b`.
    #[inline]
    pub fn dot(self, other: Self) -> T {
        self.x * other.x + self.y * other.y + self.z * other.z
    }
    /// Scaling by a plain number.
    #[inline]
    pub fn scale(self, k: f64) -> Self {
        Self::new(self.x * k, self.y * k, self.z * k)
    }
    /// The Euclidean length `|a|`, whose derivative at the zero vector is taken as zero
    /// (SPEC 8: "the length of a zero vector has gradient zero, never NaN").
    #[inline]
    pub fn norm(self) -> T {
        T::sqrt_or_zero(self.dot(self))
    }
}

impl<T: Scalar> Vec3<T> {
    /// The real parts.
    #[inline]
    pub fn value(self) -> Vec3f {
        Vec3::new(self.x.value(), self.y.value(), self.z.value())
    }
}

impl<T: Arith> Add for Vec3<T> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl<T: Arith> Sub for Vec3<T> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl<T: Arith> Neg for Vec3<T> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y, -self.z)
    }
}
impl<T: Arith> AddAssign for Vec3<T> {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<T: Arith> SubAssign for Vec3<T> {
    #[inline]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl<T: Arith> Mul<T> for Vec3<T> {
    type Output = Self;
    #[inline]
    fn mul(self, k: T) -> Self {
        Self::new(self.x * k, self.y * k, self.z * k)
    }
}
impl<T: Arith> Div<T> for Vec3<T> {
    type Output = Self;
    #[inline]
    fn div(self, k: T) -> Self {
        Self::new(self.x / k, self.y / k, self.z / k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::Dual64;

    #[test]
    fn norm_of_zero_vector_has_zero_derivative_not_nan() {
        let v = Vec3::new(Dual64::new(0.0, 1.0), Dual64::new(0.0, 1.0), Dual64::new(0.0, 0.0));
        let n = v.norm();
        assert_eq!(n.re, 0.0);
        assert_eq!(n.eps, 0.0);
    }

    #[test]
    fn norm_derivative_is_unit_vector() {
        let v = Vec3::new(Dual64::new(3.0, 1.0), Dual64::new(4.0, 0.0), Dual64::new(0.0, 0.0));
        let n = v.norm();
        assert_eq!(n.re, 5.0);
        assert!((n.eps - 0.6).abs() < 1e-15);
    }
}
