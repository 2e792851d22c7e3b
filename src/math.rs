//! The numeric types every layer shares: the scalar the simulator is generic over, and a
//! three-vector in the slope-aligned world frame of SPEC 1.
//!
//! The simulator is written once, generic over [`Scalar`]. With `f64` it is the production
//! forward pass; with [`num_dual`] dual numbers it is the forward-mode oracle that checks the
//! hand-written reverse pass (`sim::adjoint`).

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

impl<T: Scalar> Vec3<T> {
    /// The zero vector.
    #[inline]
    pub fn zero() -> Self {
        let z = T::constant(0.0);
        Self::new(z, z, z)
    }
    /// A vector of constants.
    #[inline]
    pub fn constant(v: Vec3f) -> Self {
        Self::new(T::constant(v.x), T::constant(v.y), T::constant(v.z))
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
        let sq = self.dot(self);
        if sq.value() > 0.0 {
            sq.sqrt()
        } else {
            T::constant(0.0)
        }
    }
    /// The real parts.
    #[inline]
    pub fn value(self) -> Vec3f {
        Vec3::new(self.x.value(), self.y.value(), self.z.value())
    }
}

impl<T: Scalar> Add for Vec3<T> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl<T: Scalar> Sub for Vec3<T> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl<T: Scalar> Neg for Vec3<T> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y, -self.z)
    }
}
impl<T: Scalar> AddAssign for Vec3<T> {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<T: Scalar> SubAssign for Vec3<T> {
    #[inline]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl<T: Scalar> Mul<T> for Vec3<T> {
    type Output = Self;
    #[inline]
    fn mul(self, k: T) -> Self {
        Self::new(self.x * k, self.y * k, self.z * k)
    }
}
impl<T: Scalar> Div<T> for Vec3<T> {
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
