//! The numeric types every layer shares: the one lane type the simulators are written over,
//! and a three-vector in the slope-aligned world frame of SPEC 1.
//!
//! # One trait family
//!
//! Each simulator is written once, generic over [`Lanes`]: `L::WIDTH` float64 numbers that
//! every operation treats lane by lane, in lockstep, with a [`Lanes::Mask`] and
//! [`Lanes::select`] in place of a branch (as rapier's `SimdReal`). Two refinements add what
//! only one lane can do:
//!
//! | trait | adds | implemented by |
//! |---|---|---|
//! | [`Lanes`] | `+ - * /`, `sqrt`, `sin`, `cos`, comparisons as masks, `select`, `any` | `f64` (one lane, `Mask = bool`, `select` an `if`), [`num_dual`] dual numbers, the taped `Var` of the rigid reverse pass, and the SIMD lanes of [`crate::simd`] (`F64s<W>`, pulp's registers) |
//! | [`Real`] | the real part (one lane: `Mask = bool`) | `f64`, dual numbers, `Var` |
//! | [`Scalar`] | everything of [`num_dual::DualNum`] (`tanh`, …) | `f64`, dual numbers |
//!
//! With `f64` a simulator is the scalar engine; with SIMD lanes it is the lane engine, the
//! same operations in the same order, so each lane's numbers equal the scalar engine's bit
//! for bit; with dual numbers it is the forward-mode oracle of the hand-written reverse pass.
//! Every lane type performs exactly the IEEE-754 operation `f64` does (no fused
//! multiply-add is ever called), and a select computes both sides and keeps, per lane, the
//! one its mask picks, so a lane holding a NaN or an extreme design changes no other lane.

use num_dual::DualNum;
use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// Float64 lanes in lockstep: arithmetic, square root, comparisons giving a mask, and the
/// select that replaces a branch.
pub trait Lanes:
    Copy
    + Debug
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + AddAssign
    + SubAssign
{
    /// The number of lanes.
    const WIDTH: usize;
    /// Whether the model's largest per-substep functions (the traction controller and its
    /// adjoint) must be inlined into their caller: true where the lanes' operations are
    /// instructions only the caller's `pulp` context enables (`Wide`). Elsewhere they are
    /// called, so the compiler optimises one copy of each per lane type instead of one per
    /// caller, which keeps the release test build's time in bounds. Inlined or called, every
    /// operation is the same IEEE-754 one: the bits do not depend on it.
    const INLINE_LARGE: bool = false;
    /// A per-lane condition.
    type Mask: Copy + Debug;
    /// The same number in every lane.
    fn splat(x: f64) -> Self;
    /// Lanes from a function of the lane index.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// The real number in lane `k`.
    fn lane(self, k: usize) -> f64;
    /// `sqrt` in every lane.
    fn sqrt(self) -> Self;
    /// `f64::max` in every lane: a NaN loses to a number.
    fn max(self, o: Self) -> Self;
    /// `self <= o` (false where either is NaN).
    fn le(self, o: Self) -> Self::Mask;
    /// `self > o` (false where either is NaN).
    fn gt(self, o: Self) -> Self::Mask;
    /// `self == o`.
    fn eq_lanes(self, o: Self) -> Self::Mask;
    /// Per lane, `a` where `mask` holds and `b` elsewhere.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
    /// Both conditions.
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Either condition.
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// The opposite condition.
    fn not(m: Self::Mask) -> Self::Mask;
    /// Whether `m` holds in any lane. Work whose result every lane would discard can be
    /// skipped where this is false, without changing a bit (with one lane it is the branch).
    fn any(m: Self::Mask) -> bool;
    /// `sqrt(sq)` where `sq > 0`, else `0` (SPEC 8: the length of a zero vector has gradient
    /// zero, never NaN). With one lane the root is a branch: a dual number or a taped real
    /// must never take `sqrt(0)`, whose infinite derivative would reach the adjoint even
    /// unselected. The SIMD lanes take every root and select.
    #[inline(always)]
    fn sqrt_or_zero(sq: Self) -> Self {
        let positive = sq.gt(Self::splat(0.0));
        if Self::any(positive) {
            Self::select(positive, sq.sqrt(), Self::splat(0.0))
        } else {
            Self::splat(0.0)
        }
    }
    /// `sin` in every lane: `f64::sin` lane by lane (no SIMD instruction computes it; a
    /// per-lane call is what keeps each lane equal to the scalar engine bit for bit).
    #[inline(always)]
    fn sin(self) -> Self {
        Self::from_fn(|k| self.lane(k).sin())
    }
    /// `cos` in every lane, as [`Lanes::sin`].
    #[inline(always)]
    fn cos(self) -> Self {
        Self::from_fn(|k| self.lane(k).cos())
    }
    /// 1 where `m` holds, 0 elsewhere (for counting).
    #[inline(always)]
    fn indicator(m: Self::Mask) -> Self {
        Self::select(m, Self::splat(1.0), Self::splat(0.0))
    }
}

/// One lane that is a real number (`Mask = bool`), whose real part can be read: `f64`, the
/// dual numbers and the rigid model's taped `Var`.
pub trait Real: Lanes<Mask = bool> {
    /// The real (primal) part.
    fn value(&self) -> f64;
}

/// A real number that forward-mode differentiation can run on: `f64`, or a [`num_dual`] dual
/// number over `f64` (the oracle of every reverse pass). It has all of [`DualNum`] (`tanh`
/// for the reparameterisation of SPEC 3).
pub trait Scalar: Real + DualNum<Primitive = f64> {}
impl<T: DualNum<Primitive = f64> + Copy> Scalar for T {}

/// `f64` and the dual numbers are one lane each: comparisons on the real part, `select` an
/// `if`.
impl<T: DualNum<Primitive = f64> + Copy> Lanes for T {
    const WIDTH: usize = 1;
    type Mask = bool;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self::from(x)
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        Self::from(f(0))
    }
    #[inline(always)]
    fn lane(self, _: usize) -> f64 {
        self.re()
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        DualNum::sqrt(&self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        // f64::max on the real parts (a NaN loses to a number), which returns one of them.
        if self.re().max(o.re()).to_bits() == self.re().to_bits() {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self.re() <= o.re()
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self.re() > o.re()
    }
    #[inline(always)]
    fn eq_lanes(self, o: Self) -> bool {
        self.re() == o.re()
    }
    #[inline(always)]
    fn select(mask: bool, a: Self, b: Self) -> Self {
        if mask {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn and(a: bool, b: bool) -> bool {
        a & b
    }
    #[inline(always)]
    fn or(a: bool, b: bool) -> bool {
        a | b
    }
    #[inline(always)]
    fn not(m: bool) -> bool {
        !m
    }
    #[inline(always)]
    fn any(m: bool) -> bool {
        m
    }
    #[inline(always)]
    fn sin(self) -> Self {
        DualNum::sin(&self)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        DualNum::cos(&self)
    }
}

impl<T: DualNum<Primitive = f64> + Copy> Real for T {
    #[inline(always)]
    fn value(&self) -> f64 {
        self.re()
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
    #[inline(always)]
    pub const fn new(x: T, y: T, z: T) -> Self {
        Self { x, y, z }
    }
}

impl<T: Lanes> Vec3<T> {
    /// The zero vector.
    #[inline(always)]
    pub fn zero() -> Self {
        let z = T::splat(0.0);
        Self::new(z, z, z)
    }
    /// A vector of constants.
    #[inline(always)]
    pub fn constant(v: Vec3f) -> Self {
        Self::new(T::splat(v.x), T::splat(v.y), T::splat(v.z))
    }
    /// The dot product `a·b`.
    #[inline(always)]
    pub fn dot(self, other: Self) -> T {
        self.x * other.x + self.y * other.y + self.z * other.z
    }
    /// Scaling by a plain number.
    #[inline(always)]
    pub fn scale(self, k: f64) -> Self {
        Self::new(self.x * k, self.y * k, self.z * k)
    }
    /// The Euclidean length `|a|`, whose derivative at the zero vector is taken as zero
    /// (SPEC 8: "the length of a zero vector has gradient zero, never NaN").
    #[inline(always)]
    pub fn norm(self) -> T {
        T::sqrt_or_zero(self.dot(self))
    }
    /// Per lane, `self` where `mask` holds and `otherwise` elsewhere.
    #[inline(always)]
    pub fn select(self, mask: T::Mask, otherwise: Self) -> Self {
        Self::new(T::select(mask, self.x, otherwise.x), T::select(mask, self.y, otherwise.y), T::select(mask, self.z, otherwise.z))
    }
    /// The vector in lane `k`.
    #[inline(always)]
    pub fn lane(self, k: usize) -> Vec3f {
        Vec3::new(self.x.lane(k), self.y.lane(k), self.z.lane(k))
    }
    /// Lanes from one vector per lane.
    #[inline(always)]
    pub fn from_fn(f: impl Fn(usize) -> Vec3f) -> Self {
        Self::new(T::from_fn(|k| f(k).x), T::from_fn(|k| f(k).y), T::from_fn(|k| f(k).z))
    }
}

impl<T: Real> Vec3<T> {
    /// The real parts.
    #[inline(always)]
    pub fn value(self) -> Vec3f {
        Vec3::new(self.x.value(), self.y.value(), self.z.value())
    }
}

impl<T: Lanes> Add for Vec3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl<T: Lanes> Sub for Vec3<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl<T: Lanes> Neg for Vec3<T> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y, -self.z)
    }
}
impl<T: Lanes> AddAssign for Vec3<T> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<T: Lanes> SubAssign for Vec3<T> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl<T: Lanes> Mul<T> for Vec3<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, k: T) -> Self {
        Self::new(self.x * k, self.y * k, self.z * k)
    }
}
impl<T: Lanes> Div<T> for Vec3<T> {
    type Output = Self;
    #[inline(always)]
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
