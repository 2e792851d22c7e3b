//! SIMD lanes: the wide implementations of [`Lanes`], and the run-time choice among them.
//!
//! - `Wide<S>`: one SIMD register of the [`pulp`] instruction set `S` (8 lanes with AVX-512,
//!   4 with AVX2), each operation one vector instruction (`vaddpd`, `vmulpd`, `vdivpd`,
//!   `vsqrtpd`, `vcmppd`, a masked blend). It is private to this crate: a value exists only
//!   inside code that `dispatch` or `at_width` runs after pulp checked that the CPU has
//!   `S`, so no safe function can execute an instruction the CPU lacks.
//! - [`F64s<W>`]: a plain array, the portable fallback (2 lanes on CPUs without AVX2), and the
//!   emulation of a width the CPU lacks in tests.
//!
//! Each lane performs exactly the IEEE-754 operation the scalar code does (see
//! [`crate::math`]), so a lane's numbers equal the scalar engine's bit for bit.
//!
//! The width is the CPU's widest unless a front end chose another ([`choose_lane_width`],
//! `--lanes`): the choice changes how many designs share a register, never a number.

use crate::math::Lanes;
use pulp::Simd;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The widest lane count any CPU gets.
pub const MAX_LANES: usize = 8;

/// Lanes on CPUs without AVX2: a two-entry array.
const FALLBACK_LANES: usize = 2;

/// Code generic over the lane type, run by [`dispatch`] or [`at_width`] on one of them.
pub(crate) trait WithLanes {
    /// What it returns.
    type Output;
    /// Run on the lane type `L`.
    fn with_lanes<L: Lanes>(self) -> Self::Output;
}

/// Adapts a [`WithLanes`] to pulp's dispatch: inlined into the code pulp compiles for `S`.
struct Pulp<Op>(Op);

impl<Op: WithLanes> pulp::WithSimd for Pulp<Op> {
    type Output = Op::Output;
    #[inline(always)]
    fn with_simd<S: Simd>(self, _: S) -> Op::Output {
        if S::F64_LANES >= 4 {
            self.0.with_lanes::<Wide<S>>()
        } else {
            self.0.with_lanes::<F64s<FALLBACK_LANES>>()
        }
    }
}

/// The lane width [`dispatch`] runs, where a front end chose one ([`choose_lane_width`]);
/// 0: the CPU's widest. Like the number of threads, a resource of the process, not a setting
/// of a run: every width gives the same numbers.
static CHOSEN_WIDTH: AtomicUsize = AtomicUsize::new(0);

/// Run `op` on the lanes of the chosen width ([`choose_lane_width`]), by default the widest
/// of this CPU: 8 with AVX-512, 4 with AVX2, else a two-entry array. pulp detects the
/// instruction set at run time (once) and compiles `op` for each.
#[inline(always)]
pub(crate) fn dispatch<Op: WithLanes>(op: Op) -> Op::Output {
    match CHOSEN_WIDTH.load(Ordering::Relaxed) {
        #[cfg(target_arch = "x86_64")]
        8 => Simd::vectorize(pulp::x86::V4::try_new().expect("a width is chosen only where the CPU runs it"), Pulp(op)),
        #[cfg(target_arch = "x86_64")]
        4 => Simd::vectorize(pulp::x86::V3::try_new().expect("a width is chosen only where the CPU runs it"), Pulp(op)),
        2 => op.with_lanes::<F64s<FALLBACK_LANES>>(),
        1 => op.with_lanes::<f64>(),
        _ => pulp::Arch::new().dispatch(Pulp(op)),
    }
}

/// The lane widths this CPU runs, widest first: 8 where it has AVX-512 (pulp's `V4`), 4 where
/// it has AVX2 and FMA (`V3`), and always 2 (an array) and 1 (`f64`, the scalar engine's).
pub fn native_lane_widths() -> Vec<usize> {
    let mut widths = Vec::with_capacity(4);
    #[cfg(target_arch = "x86_64")]
    {
        if pulp::x86::V4::try_new().is_some() {
            widths.push(8);
        }
        if pulp::x86::V3::try_new().is_some() {
            widths.push(4);
        }
    }
    widths.extend([FALLBACK_LANES, 1]);
    widths
}

/// A lane width this CPU does not run ([`choose_lane_width`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("this CPU runs lanes of {}, not {width}", widths_in_words(.available))]
pub struct UnavailableLaneWidth {
    /// The width asked for.
    pub width: usize,
    /// The widths this CPU runs ([`native_lane_widths`]).
    pub available: Vec<usize>,
}

/// `8, 4, 2 or 1`.
fn widths_in_words(widths: &[usize]) -> String {
    let text: Vec<String> = widths.iter().map(usize::to_string).collect();
    match text.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => text.join(""),
    }
}

/// Run the lanes of this process at `width` from now on (one of [`native_lane_widths`]), or at
/// the CPU's widest (`None`, the default); returns the choice it replaces, for a caller that
/// restores it. The numbers do not depend on it (every width is the scalar engine's, bit for
/// bit); the speed does (docs/PERFORMANCE.md, "The lane width").
pub fn choose_lane_width(width: Option<usize>) -> Result<Option<usize>, UnavailableLaneWidth> {
    if let Some(w) = width {
        let available = native_lane_widths();
        if !available.contains(&w) {
            return Err(UnavailableLaneWidth { width: w, available });
        }
    }
    let before = CHOSEN_WIDTH.swap(width.unwrap_or(0), Ordering::Relaxed);
    Ok((before != 0).then_some(before))
}

/// The lane count the lanes run: the chosen width ([`choose_lane_width`]), by default this
/// CPU's widest: 8 with AVX-512, 4 with AVX2, 2 otherwise.
pub fn lane_width() -> usize {
    struct Width;
    impl WithLanes for Width {
        type Output = usize;
        fn with_lanes<L: Lanes>(self) -> usize {
            L::WIDTH
        }
    }
    dispatch(Width)
}

/// The lane widths the tests run on every machine (`at_width`).
pub const WIDTHS: [usize; 4] = [8, 4, 2, 1];

/// Run `op` on lanes of exactly `width` (8, 4, 2 or 1): pulp's AVX-512 or AVX2 register where
/// the CPU has it, else an array of that width; 1 is `f64` itself. So every width's code runs
/// on every machine (tests compare them bit for bit). `None` for another width.
#[cfg(test)]
pub(crate) fn at_width<Op: WithLanes>(width: usize, op: Op) -> Option<Op::Output> {
    #[cfg(target_arch = "x86_64")]
    {
        if width == 8 {
            if let Some(simd) = pulp::x86::V4::try_new() {
                return Some(Simd::vectorize(simd, Pulp(op)));
            }
        }
        if width == 4 {
            if let Some(simd) = pulp::x86::V3::try_new() {
                return Some(Simd::vectorize(simd, Pulp(op)));
            }
        }
    }
    match width {
        8 => Some(op.with_lanes::<F64s<8>>()),
        4 => Some(op.with_lanes::<F64s<4>>()),
        2 => Some(op.with_lanes::<F64s<2>>()),
        1 => Some(op.with_lanes::<f64>()),
        _ => None,
    }
}

// ---------------------------------------------------------------------------------------------
// The portable fallback: an array.

/// `W` float64 lanes as a plain array (the fallback where no SIMD instruction set is found).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct F64s<const W: usize>(pub [f64; W]);

impl<const W: usize> F64s<W> {
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut out = self.0;
        for k in 0..W {
            out[k] = f(self.0[k], o.0[k]);
        }
        Self(out)
    }
    #[inline(always)]
    fn compare(self, o: Self, f: impl Fn(f64, f64) -> bool) -> [bool; W] {
        let mut out = [false; W];
        for k in 0..W {
            out[k] = f(self.0[k], o.0[k]);
        }
        out
    }
}

/// How many lane-wide divisions and square roots [`F64s`] has done on this thread (tests
/// only): the work of the divider unit, which bounds the lane engine (docs/PERFORMANCE.md).
/// Every [`Lanes`] type runs the same lane code, so these are the vector instructions
/// `vdivpd` and `vsqrtpd` that [`Wide`] executes on the same batch.
#[cfg(test)]
pub(crate) mod divider_count {
    use std::cell::Cell;

    thread_local! {
        static COUNTS: Cell<(u64, u64)> = const { Cell::new((0, 0)) };
    }

    /// Count one operation: `"/"` or `"sqrt"` (others are not the divider's).
    pub(crate) fn tick(op: &str) {
        COUNTS.with(|c| {
            let (d, s) = c.get();
            match op {
                "/" => c.set((d + 1, s)),
                "sqrt" => c.set((d, s + 1)),
                _ => {}
            }
        });
    }

    /// The counts `(divisions, square roots)` since the last call, and reset them.
    pub(crate) fn take() -> (u64, u64) {
        COUNTS.with(|c| c.replace((0, 0)))
    }
}

macro_rules! array_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const W: usize> $trait for F64s<W> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                #[cfg(test)]
                divider_count::tick(stringify!($op));
                self.zip(o, |a, b| a $op b)
            }
        }
        impl<const W: usize> $trait<f64> for F64s<W> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: f64) -> Self {
                #[cfg(test)]
                divider_count::tick(stringify!($op));
                self.zip(Self([o; W]), |a, b| a $op b)
            }
        }
    };
}
array_op!(Add, add, +);
array_op!(Sub, sub, -);
array_op!(Mul, mul, *);
array_op!(Div, div, /);

impl<const W: usize> Neg for F64s<W> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut out = self.0;
        for x in out.iter_mut() {
            *x = -*x;
        }
        Self(out)
    }
}
impl<const W: usize> AddAssign for F64s<W> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<const W: usize> SubAssign for F64s<W> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

impl<const W: usize> Lanes for F64s<W> {
    const WIDTH: usize = W;
    type Mask = [bool; W];
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self([x; W])
    }
    /// Without the default's test for a lane that needs the root: a lane's root is cheaper
    /// than the test, and no lane type here tapes the unused one.
    #[inline(always)]
    fn sqrt_or_zero(sq: Self) -> Self {
        Self::select(sq.gt(Self::splat(0.0)), sq.sqrt(), Self::splat(0.0))
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Self(std::array::from_fn(f))
    }
    #[inline(always)]
    fn lane(self, k: usize) -> f64 {
        self.0[k]
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        #[cfg(test)]
        divider_count::tick("sqrt");
        let mut out = self.0;
        for x in out.iter_mut() {
            *x = x.sqrt();
        }
        Self(out)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        self.zip(o, f64::max)
    }
    #[inline(always)]
    fn le(self, o: Self) -> [bool; W] {
        self.compare(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> [bool; W] {
        self.compare(o, |a, b| a > b)
    }
    #[inline(always)]
    fn eq_lanes(self, o: Self) -> [bool; W] {
        self.compare(o, |a, b| a == b)
    }
    #[inline(always)]
    fn select(mask: [bool; W], a: Self, b: Self) -> Self {
        let mut out = b.0;
        for k in 0..W {
            if mask[k] {
                out[k] = a.0[k];
            }
        }
        Self(out)
    }
    #[inline(always)]
    fn and(a: [bool; W], b: [bool; W]) -> [bool; W] {
        let mut out = a;
        for k in 0..W {
            out[k] &= b[k];
        }
        out
    }
    #[inline(always)]
    fn or(a: [bool; W], b: [bool; W]) -> [bool; W] {
        let mut out = a;
        for k in 0..W {
            out[k] |= b[k];
        }
        out
    }
    #[inline(always)]
    fn any(m: [bool; W]) -> bool {
        m.iter().any(|&b| b)
    }
    #[inline(always)]
    fn not(m: [bool; W]) -> [bool; W] {
        let mut out = m;
        for b in out.iter_mut() {
            *b = !*b;
        }
        out
    }
}

// ---------------------------------------------------------------------------------------------
// One SIMD register of a pulp instruction set.

/// One SIMD register of float64 lanes of the `pulp` instruction set `S`.
///
/// Private to the crate: values exist only inside code that [`dispatch`] or [`at_width`] ran
/// through pulp for `S` after checking that the CPU has it; that is what makes the token
/// `Wide::simd` conjures valid.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Wide<S: Simd>(S::f64s);

impl<S: Simd> Wide<S> {
    /// The instruction-set token. `pulp`'s tokens are zero-sized proofs that the CPU has the
    /// instruction set; a `Wide<S>` is only made where such a proof was checked at run time.
    #[inline(always)]
    fn simd() -> S {
        const { assert!(std::mem::size_of::<S>() == 0) };
        // SAFETY: `S` is zero-sized (checked above), so it has no bytes to be invalid, and a
        // `Wide<S>` is only ever created inside `pulp::Arch::dispatch` for `S`, which checked
        // that this CPU supports `S` (the only invariant the token stands for).
        unsafe { std::mem::zeroed() }
    }
}

macro_rules! wide_op {
    ($trait:ident, $method:ident, $simd:ident) => {
        impl<S: Simd> $trait for Wide<S> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                Self(Self::simd().$simd(self.0, o.0))
            }
        }
        impl<S: Simd> $trait<f64> for Wide<S> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: f64) -> Self {
                let s = Self::simd();
                Self(s.$simd(self.0, s.splat_f64s(o)))
            }
        }
    };
}
wide_op!(Add, add, add_f64s);
wide_op!(Sub, sub, sub_f64s);
wide_op!(Mul, mul, mul_f64s);
wide_op!(Div, div, div_f64s);

impl<S: Simd> Neg for Wide<S> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self(Self::simd().neg_f64s(self.0))
    }
}
impl<S: Simd> AddAssign for Wide<S> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<S: Simd> SubAssign for Wide<S> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

impl<S: Simd> Lanes for Wide<S> {
    const WIDTH: usize = S::F64_LANES;
    const INLINE_LARGE: bool = true;
    type Mask = S::m64s;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self(Self::simd().splat_f64s(x))
    }
    /// As [`F64s`]'s: one root for all lanes, no test.
    #[inline(always)]
    fn sqrt_or_zero(sq: Self) -> Self {
        Self::select(sq.gt(Self::splat(0.0)), sq.sqrt(), Self::splat(0.0))
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        let mut buf = [0.0f64; 16];
        for (k, x) in buf.iter_mut().take(Self::WIDTH).enumerate() {
            *x = f(k);
        }
        Self(Self::simd().partial_load_f64s(&buf[..Self::WIDTH]))
    }
    #[inline(always)]
    fn lane(self, k: usize) -> f64 {
        bytemuck::cast_slice::<S::f64s, f64>(std::slice::from_ref(&self.0))[k]
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Self(Self::simd().sqrt_f64s(self.0))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        // `f64::max`: the vector max where both are numbers, else whichever is not NaN.
        let s = Self::simd();
        let m = Self(s.max_f64s(self.0, o.0));
        let self_nan = Self::not(self.eq_lanes(self));
        let o_nan = Self::not(o.eq_lanes(o));
        Self::select(self_nan, o, Self::select(o_nan, self, m))
    }
    #[inline(always)]
    fn le(self, o: Self) -> S::m64s {
        Self::simd().less_than_or_equal_f64s(self.0, o.0)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> S::m64s {
        Self::simd().greater_than_f64s(self.0, o.0)
    }
    #[inline(always)]
    fn eq_lanes(self, o: Self) -> S::m64s {
        Self::simd().equal_f64s(self.0, o.0)
    }
    #[inline(always)]
    fn select(mask: S::m64s, a: Self, b: Self) -> Self {
        Self(Self::simd().select_f64s(mask, a.0, b.0))
    }
    #[inline(always)]
    fn and(a: S::m64s, b: S::m64s) -> S::m64s {
        Self::simd().and_m64s(a, b)
    }
    #[inline(always)]
    fn or(a: S::m64s, b: S::m64s) -> S::m64s {
        Self::simd().or_m64s(a, b)
    }
    #[inline(always)]
    fn any(m: S::m64s) -> bool {
        // An OR of the mask's bytes (a `vptest` with AVX2, a test of the mask register with
        // AVX-512): pulp's `first_true_m64s` finds the first true lane word by word, a loop
        // through memory (6% of the rigid lanes' time, `perf record`).
        match std::mem::size_of::<S::m64s>() {
            32 => {
                let w: [u64; 4] = bytemuck::cast(m);
                (w[0] | w[1]) | (w[2] | w[3]) != 0
            }
            1 => bytemuck::cast::<S::m64s, u8>(m) != 0,
            _ => Self::simd().first_true_m64s(m) < Self::WIDTH,
        }
    }
    #[inline(always)]
    fn not(m: S::m64s) -> S::m64s {
        Self::simd().not_m64s(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_widths_this_cpu_runs_are_named_and_others_refused() {
        let widths = native_lane_widths();
        assert!(widths.ends_with(&[2, 1]) && widths.windows(2).all(|w| w[0] > w[1]), "{widths:?}");
        assert_eq!(widths[0], lane_width().max(widths[0]), "the default is the widest");
        // Refused without a change to the choice (the other tests of this process run on).
        for bad in [0, 3, 16] {
            let e = choose_lane_width(Some(bad)).unwrap_err();
            assert_eq!(e, UnavailableLaneWidth { width: bad, available: widths.clone() });
        }
        assert_eq!(CHOSEN_WIDTH.load(Ordering::Relaxed), 0);
        assert_eq!(widths_in_words(&[8, 4, 2, 1]), "8, 4, 2 or 1");
        assert_eq!(widths_in_words(&[2, 1]), "2 or 1");
        assert_eq!(UnavailableLaneWidth { width: 8, available: vec![4, 2, 1] }.to_string(), "this CPU runs lanes of 4, 2 or 1, not 8");
    }

    fn check<L: Lanes>() {
        let a = L::from_fn(|k| [1.0, f64::NAN, -0.0, 1e308, 5.0, 6.0, 7.0, 8.0][k % 8]);
        let b = L::from_fn(|k| [3.0, 2.0, 0.0, 1e308, 5.0, -6.0, 7.5, 0.0][k % 8]);
        let s = a + b;
        assert_eq!(s.lane(0), 4.0);
        assert!((a / b).lane(0) == 1.0 / 3.0);
        let sel = L::select(a.le(b), a, b);
        assert_eq!(sel.lane(0), 1.0);
        if L::WIDTH >= 4 {
            assert!(s.lane(1).is_nan());
            assert_eq!(s.lane(2).to_bits(), 0.0f64.to_bits(), "-0 + 0 = +0 as in IEEE");
            assert!(s.lane(3).is_infinite());
            assert_eq!([sel.lane(0), sel.lane(1), sel.lane(2), sel.lane(3)], [1.0, 2.0, -0.0, 1e308]);
            let r = L::sqrt_or_zero(L::from_fn(|k| [4.0, 0.0, -0.0, 2.0][k % 4]));
            assert_eq!([r.lane(0), r.lane(1), r.lane(2), r.lane(3)], [2.0, 0.0, 0.0, 2f64.sqrt()]);
            assert_eq!(a.max(b).lane(1), 2.0, "NaN loses to a number, as f64::max");
            assert_eq!(b.max(a).lane(1), 2.0);
        }
        assert!(L::any(a.le(b)) && !L::any(L::splat(1.0).gt(L::splat(2.0))));
        assert!(L::any(L::from_fn(|k| if k + 1 == L::WIDTH { 3.0 } else { 0.0 }).gt(L::splat(2.0))), "the last lane counts");
        assert_eq!(L::indicator(L::and(a.gt(L::splat(0.5)), L::not(a.eq_lanes(L::splat(1.0))))).lane(0), 0.0);
        assert_eq!(L::sqrt_or_zero(L::splat(0.0)).lane(0), 0.0);
        assert_eq!(L::splat(f64::NAN).max(L::splat(1.0)).lane(0), 1.0);
    }

    struct Check;
    impl WithLanes for Check {
        type Output = usize;
        fn with_lanes<L: Lanes>(self) -> usize {
            check::<L>();
            L::WIDTH
        }
    }

    #[test]
    fn every_width_is_exact_lane_by_lane() {
        for width in WIDTHS {
            assert_eq!(at_width(width, Check), Some(width));
        }
        assert_eq!(at_width(3, Check), None);
        assert_eq!(dispatch(Check), lane_width());
        assert!(lane_width() >= 2);
    }
}
