//! A small tape-based reverse-mode AD scalar, [`Var`], for the rigid model's reverse pass
//! (docs/RIGID.md §9).
//!
//! Why no crate: the rigid forward code is generic over [`super::Real`], a handful of
//! operations (`+ - * /`, negation, scaling by `f64`, `sqrt`, `sin`, `cos`), and the reverse
//! pass tapes **one substep at a time** (the forward pass keeps only the states, 37 numbers a
//! substep), so a tape of a few thousand nodes that is cleared and reused 8000 times is all
//! that is needed. The reverse-mode crates we looked at either record a whole program on a
//! global tape (hundreds of MB at the full horizon) or need their own scalar trait, and
//! adding a dependency to a crate that is about to move into a workspace was not worth 150
//! lines. The tape is thread-local, so rayon workers each have their own.
//!
//! Every node has at most two parents with their local partial derivatives; constants are not
//! taped (index [`NONE`]). [`backward`] sweeps the tape once in reverse.

use crate::math::{Lanes, Real};
use std::cell::UnsafeCell;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// The index of a value that is not on the tape (a constant).
pub const NONE: u32 = u32::MAX;

#[derive(Clone, Copy, Debug)]
struct Node {
    a: u32,
    b: u32,
    da: f64,
    db: f64,
}

/// This thread's tape and the adjoint buffer of its reverse sweep.
///
/// An `UnsafeCell` rather than a `RefCell`: a tape push is the innermost operation of the
/// reverse pass (a few thousand a substep, 8000 substeps), and the borrow flag's check, set
/// and reset were a third of the gradient's time. It is sound because no reference into the
/// cell outlives the function that takes it ([`push`], [`reset`], [`len`], [`backward`]), and
/// none of them calls code that could reach the cell again.
struct Tape {
    nodes: Vec<Node>,
    adj: Vec<f64>,
}

thread_local! {
    static TAPE: UnsafeCell<Tape> = const { UnsafeCell::new(Tape { nodes: Vec::new(), adj: Vec::new() }) };
}

/// A real number recorded on this thread's tape.
#[derive(Clone, Copy, Debug)]
pub struct Var {
    /// The value.
    pub v: f64,
    /// Its node on the tape, or [`NONE`] for a constant.
    pub i: u32,
}

#[inline(always)]
fn push(a: u32, da: f64, b: u32, db: f64) -> u32 {
    TAPE.with(|t| {
        // SAFETY: see `Tape`; this reference ends with the closure.
        let nodes = unsafe { &mut (*t.get()).nodes };
        let i = nodes.len() as u32;
        assert!(i < NONE, "rigid tape overflow");
        nodes.push(Node { a, b, da, db });
        i
    })
}

/// Empty this thread's tape (keeping its memory). Every [`Var`] made before is invalid after.
pub fn reset() {
    // SAFETY: see `Tape`.
    TAPE.with(|t| unsafe { (*t.get()).nodes.clear() });
}

/// The number of nodes on this thread's tape.
pub fn len() -> usize {
    // SAFETY: see `Tape`.
    TAPE.with(|t| unsafe { (*t.get()).nodes.len() })
}

impl Var {
    /// A constant (not taped).
    #[inline]
    pub fn constant(v: f64) -> Self {
        Self { v, i: NONE }
    }
    /// An independent variable: a new leaf on the tape.
    #[inline]
    pub fn leaf(v: f64) -> Self {
        Self { v, i: push(NONE, 0.0, NONE, 0.0) }
    }
    #[inline]
    fn unary(self, v: f64, d: f64) -> Self {
        if self.i == NONE {
            Self::constant(v)
        } else {
            Self { v, i: push(self.i, d, NONE, 0.0) }
        }
    }
    #[inline]
    fn binary(a: Self, b: Self, v: f64, da: f64, db: f64) -> Self {
        match (a.i == NONE, b.i == NONE) {
            (true, true) => Self::constant(v),
            (false, true) => Self { v, i: push(a.i, da, NONE, 0.0) },
            (true, false) => Self { v, i: push(b.i, db, NONE, 0.0) },
            (false, false) => Self { v, i: push(a.i, da, b.i, db) },
        }
    }
    /// `sqrt(x)` (the caller guarantees `x > 0`).
    #[inline]
    pub fn sqrt(self) -> Self {
        let r = self.v.sqrt();
        self.unary(r, 0.5 / r)
    }
    /// `sin(x)`.
    #[inline]
    pub fn sin(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.unary(s, c)
    }
    /// `cos(x)`.
    #[inline]
    pub fn cos(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.unary(c, -s)
    }
}

/// The adjoints of `leaves` given seeds `(output, dL/doutput)`: one reverse sweep over this
/// thread's tape, written to `out[k]` for `leaves[k]`. Seeds on constants are ignored.
pub fn backward(seeds: &[(Var, f64)], leaves: &[Var], out: &mut [f64]) {
    TAPE.with(|t| {
        // SAFETY: see `Tape`; these references end with the closure.
        let Tape { nodes, adj } = unsafe { &mut *t.get() };
        adj.clear();
        adj.resize(nodes.len(), 0.0);
        for &(v, s) in seeds {
            if v.i != NONE {
                adj[v.i as usize] += s;
            }
        }
        for k in (0..nodes.len()).rev() {
            let a = adj[k];
            if a == 0.0 {
                continue;
            }
            let n = nodes[k];
            if n.a != NONE {
                adj[n.a as usize] += a * n.da;
            }
            if n.b != NONE {
                adj[n.b as usize] += a * n.db;
            }
        }
        for (o, l) in out.iter_mut().zip(leaves) {
            *o = if l.i == NONE { 0.0 } else { adj[l.i as usize] };
        }
    })
}

impl Add for Var {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self::binary(self, o, self.v + o.v, 1.0, 1.0)
    }
}
impl Sub for Var {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Self::binary(self, o, self.v - o.v, 1.0, -1.0)
    }
}
impl Mul for Var {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        Self::binary(self, o, self.v * o.v, o.v, self.v)
    }
}
impl Div for Var {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.v;
        let q = self.v * inv;
        Self::binary(self, o, self.v / o.v, inv, -q * inv)
    }
}
impl Neg for Var {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        self.unary(-self.v, -1.0)
    }
}
impl Mul<f64> for Var {
    type Output = Self;
    #[inline]
    fn mul(self, k: f64) -> Self {
        self.unary(self.v * k, k)
    }
}

impl Add<f64> for Var {
    type Output = Self;
    #[inline]
    fn add(self, k: f64) -> Self {
        self.unary(self.v + k, 1.0)
    }
}
impl Sub<f64> for Var {
    type Output = Self;
    #[inline]
    fn sub(self, k: f64) -> Self {
        self.unary(self.v - k, 1.0)
    }
}
impl Div<f64> for Var {
    type Output = Self;
    #[inline]
    fn div(self, k: f64) -> Self {
        self.unary(self.v / k, 1.0 / k)
    }
}
impl AddAssign for Var {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl SubAssign for Var {
    #[inline]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

/// One lane: comparisons on the value, `select` an `if` (the branch the forward pass took).
impl Lanes for Var {
    const WIDTH: usize = 1;
    type Mask = bool;
    #[inline]
    fn splat(x: f64) -> Self {
        Self::constant(x)
    }
    #[inline]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        Self::constant(f(0))
    }
    #[inline]
    fn lane(self, _: usize) -> f64 {
        self.v
    }
    #[inline]
    fn sqrt(self) -> Self {
        Var::sqrt(self)
    }
    #[inline]
    fn max(self, o: Self) -> Self {
        if self.v.max(o.v).to_bits() == self.v.to_bits() {
            self
        } else {
            o
        }
    }
    #[inline]
    fn le(self, o: Self) -> bool {
        self.v <= o.v
    }
    #[inline]
    fn gt(self, o: Self) -> bool {
        self.v > o.v
    }
    #[inline]
    fn eq_lanes(self, o: Self) -> bool {
        self.v == o.v
    }
    #[inline]
    fn select(mask: bool, a: Self, b: Self) -> Self {
        if mask {
            a
        } else {
            b
        }
    }
    #[inline]
    fn and(a: bool, b: bool) -> bool {
        a & b
    }
    #[inline]
    fn or(a: bool, b: bool) -> bool {
        a | b
    }
    #[inline]
    fn not(m: bool) -> bool {
        !m
    }
    #[inline]
    fn any(m: bool) -> bool {
        m
    }
    #[inline]
    fn sin(self) -> Self {
        Var::sin(self)
    }
    #[inline]
    fn cos(self) -> Self {
        Var::cos(self)
    }
}

impl Real for Var {
    #[inline]
    fn value(&self) -> f64 {
        self.v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backward_gives_the_partial_derivatives() {
        reset();
        let x = Var::leaf(1.3);
        let y = Var::leaf(-0.7);
        // f = sin(x·y) + sqrt(x)/y - 3·cos(y)
        let f = (x * y).sin() + x.sqrt() / y - y.cos() * 3.0;
        let mut g = [0.0; 2];
        backward(&[(f, 1.0)], &[x, y], &mut g);
        let (xv, yv) = (1.3f64, -0.7f64);
        let dfdx = yv * (xv * yv).cos() + 0.5 / xv.sqrt() / yv;
        let dfdy = xv * (xv * yv).cos() - xv.sqrt() / (yv * yv) + 3.0 * yv.sin();
        assert!((g[0] - dfdx).abs() < 1e-14 && (g[1] - dfdy).abs() < 1e-14, "{g:?}");
        reset();
        assert_eq!(len(), 0);
    }

    #[test]
    fn constants_are_not_taped() {
        reset();
        let c = Var::constant(2.0) * Var::constant(3.0) + Var::constant(1.0);
        assert_eq!(c.i, NONE);
        assert_eq!(len(), 0);
    }
}
