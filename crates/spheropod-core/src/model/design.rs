//! The 11-entry design vector and its smooth box reparameterisation (SPEC 3).
//!
//! Optimisation runs over the unconstrained raw vector `u`; the physical design `theta` is
//!
//! ```text
//! theta_j = lo_j + 0.5·(tanh(u_j) + 1)·(hi_j - lo_j)     j = 0..7  (radii, stance, amplitude)
//! theta_j = u_j                                          j = 8..10 (phase offsets)
//! ```
//!
//! and back, strictly inside the bounds, `u_j = atanh(2·(theta_j - lo_j)/(hi_j - lo_j) - 1)`.
//!
//! See docs/MODEL.md §3.

use crate::math::Scalar;
use serde::{Deserialize, Serialize};

/// Number of design parameters.
pub const N_PARAMS: usize = 11;
/// Number of bounded (morphology) parameters, indices 0..8.
pub const N_MORPHOLOGY: usize = 8;

/// Parameter names in SPEC order.
pub const PARAM_NAMES: [&str; N_PARAMS] = ["r_FL", "r_FR", "r_BL", "r_BR", "r_b", "s_x", "s_y", "A", "phi_FR", "phi_BL", "phi_BR"];

/// Index of the first leg radius; leg `i` radius is at `LEG_RADIUS + i`.
pub const LEG_RADIUS: usize = 0;
/// Index of the body radius `r_b`.
pub const BODY_RADIUS: usize = 4;
/// Index of the stance half-length `s_x`.
pub const STANCE_HALF_LENGTH: usize = 5;
/// Index of the stance half-width `s_y`.
pub const STANCE_HALF_WIDTH: usize = 6;
/// Index of the stride amplitude `A`.
pub const STRIDE_AMPLITUDE: usize = 7;
/// Index of the first phase offset `phi_FR` (then `phi_BL`, `phi_BR`; `phi_FL = 0`).
pub const PHASE: usize = 8;

/// SPEC's lower and upper bounds `(lo, hi)` of the morphology parameters 0..8 (SPEC 3 table):
/// the entries of [`Bounds::SPEC`], the default of every scenario's and trial's bounds.
pub const BOUNDS: [(f64, f64); N_MORPHOLOGY] =
    [(0.03, 0.22), (0.03, 0.22), (0.03, 0.22), (0.03, 0.22), (0.10, 0.30), (0.15, 0.40), (0.10, 0.35), (0.02, 0.25)];

/// One parameter's bounds: the open interval `(lo, hi)` its physical value lies in. In files,
/// the array `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f64; 2]", into = "[f64; 2]")]
pub struct Interval {
    /// Lower bound, the value at `u -> -inf`.
    pub lo: f64,
    /// Upper bound, the value at `u -> +inf`.
    pub hi: f64,
}

impl From<[f64; 2]> for Interval {
    fn from([lo, hi]: [f64; 2]) -> Self {
        Self { lo, hi }
    }
}

impl From<Interval> for [f64; 2] {
    fn from(i: Interval) -> Self {
        [i.lo, i.hi]
    }
}

/// The bounds of the 8 morphology parameters `r_FL..r_BR, r_b, s_x, s_y, A`, indexed as the
/// design vector (SPEC 3's by default, [`Bounds::SPEC`]): a field of the scenario and of the
/// trial settings (issue 20), and the map from raw `u` to physical `theta` and its derivative.
///
/// In files, a table keyed by [`PARAM_NAMES`] with `[lo, hi]` arrays; a table may give any of
/// them, the others keep SPEC's; it is written whole.
///
/// ```
/// use spheropod_core::model::design::{Bounds, Interval, BODY_RADIUS};
///
/// let mut b = Bounds::SPEC;
/// b.0[BODY_RADIUS] = Interval { lo: 0.3, hi: 0.2 };
/// assert_eq!(b.check().unwrap_err().to_string(), "bounds.r_b: lo must be below hi, got 0.3 and 0.2");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds(pub [Interval; N_MORPHOLOGY]);

impl Default for Bounds {
    /// SPEC's.
    fn default() -> Self {
        Self::SPEC
    }
}

/// Why a [`Bounds`] is refused: the parameter and what is wrong, in one line
/// (`bounds.r_b: lo must be below hi, got 0.3 and 0.2`).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("bounds.{name}: {}", .problem.words(*.lo, *.hi))]
pub struct BoundsError {
    /// The parameter, `r_b` say.
    pub name: &'static str,
    /// What is wrong.
    pub problem: BoundsProblem,
    /// The lower bound given.
    pub lo: f64,
    /// The upper bound given.
    pub hi: f64,
}

/// What is wrong with one parameter's interval ([`Bounds::check`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundsProblem {
    /// An end is NaN or infinite.
    NotFinite,
    /// `lo >= hi`.
    Order,
    /// A radius's or half-width's `lo` below [`crate::limits::MIN_BOUND`] (0 and negative
    /// included).
    LoTooSmall,
    /// The amplitude's `lo < 0`.
    LoNegative,
    /// `hi > MAX_BOUND`.
    HiTooLarge,
}

impl BoundsProblem {
    /// The problem in words, with the values given.
    fn words(self, lo: f64, hi: f64) -> String {
        let short = crate::number::short;
        match self {
            BoundsProblem::NotFinite => format!("lo and hi must be finite numbers of m, got {} and {}", short(lo), short(hi)),
            BoundsProblem::Order => format!("lo must be below hi, got {} and {}", short(lo), short(hi)),
            BoundsProblem::LoTooSmall => format!("lo must be at least {} m, got {}", short(crate::limits::MIN_BOUND), short(lo)),
            BoundsProblem::LoNegative => format!("lo must be at least 0 m, got {}", short(lo)),
            BoundsProblem::HiTooLarge => format!("hi must be at most {} m, got {}", short(crate::limits::MAX_BOUND), short(hi)),
        }
    }
}

impl Bounds {
    /// SPEC 3's table ([`BOUNDS`]).
    pub const SPEC: Bounds = {
        let mut b = [Interval { lo: 0.0, hi: 0.0 }; N_MORPHOLOGY];
        let mut j = 0;
        while j < N_MORPHOLOGY {
            b[j] = Interval { lo: BOUNDS[j].0, hi: BOUNDS[j].1 };
            j += 1;
        }
        Bounds(b)
    };

    /// Whether these are SPEC's (for `skip_serializing_if`).
    pub fn is_spec(&self) -> bool {
        *self == Self::SPEC
    }

    /// The same bounds with parameter `j`'s changed (not checked: see [`Bounds::check`]).
    pub fn with(mut self, j: usize, interval: Interval) -> Self {
        self.0[j] = interval;
        self
    }

    /// The index of a morphology parameter by its name in [`PARAM_NAMES`] (`r_b` is 4).
    pub fn index(name: &str) -> Option<usize> {
        PARAM_NAMES[..N_MORPHOLOGY].iter().position(|&n| n == name)
    }

    /// Check every interval: both ends finite, `lo < hi`, `hi <= MAX_BOUND` m; the radii and
    /// the stance half-widths with `lo >= MIN_BOUND` (a sphere of radius 0 has no mass and no
    /// contact, and one of `1e-300` m a volume that underflows to 0; a stance of 0 puts the
    /// feet under the body's centre), the amplitude with `lo >= 0`.
    pub fn check(&self) -> Result<(), BoundsError> {
        use crate::limits::{MAX_BOUND, MIN_BOUND};
        for (j, &Interval { lo, hi }) in self.0.iter().enumerate() {
            let problem = if !(lo.is_finite() && hi.is_finite()) {
                Some(BoundsProblem::NotFinite)
            } else if lo >= hi {
                Some(BoundsProblem::Order)
            } else if j == STRIDE_AMPLITUDE && lo < 0.0 {
                Some(BoundsProblem::LoNegative)
            } else if j != STRIDE_AMPLITUDE && lo < MIN_BOUND {
                Some(BoundsProblem::LoTooSmall)
            } else if hi > MAX_BOUND {
                Some(BoundsProblem::HiTooLarge)
            } else {
                None
            };
            if let Some(problem) = problem {
                return Err(BoundsError { name: PARAM_NAMES[j], problem, lo, hi });
            }
        }
        Ok(())
    }

    /// The physical value of raw entry `j` (generic, so dual numbers differentiate it):
    /// `lo_j + 0.5·(tanh(u_j) + 1)·(hi_j - lo_j)` for the bounded entries, `u_j` for the phases.
    #[inline]
    fn theta_of_raw<T: Scalar>(&self, j: usize, u: T) -> T {
        if j < N_MORPHOLOGY {
            let Interval { lo, hi } = self.0[j];
            (u.tanh() + 1.0) * 0.5 * (hi - lo) + lo
        } else {
            u
        }
    }

    /// The physical design `theta` of a raw vector `u` within these bounds (SPEC 3).
    pub fn theta_of<T: Scalar>(&self, raw: &[T; N_PARAMS]) -> [T; N_PARAMS] {
        std::array::from_fn(|j| self.theta_of_raw(j, raw[j]))
    }

    /// `dtheta_j/du_j`: `0.5·(1 - tanh²(u_j))·(hi_j - lo_j)` for the bounded entries, 1 for
    /// phases (the chain rule of every gradient).
    pub fn dtheta_du(&self, raw: &[f64; N_PARAMS]) -> [f64; N_PARAMS] {
        std::array::from_fn(|j| {
            if j < N_MORPHOLOGY {
                let Interval { lo, hi } = self.0[j];
                let t = raw[j].tanh();
                0.5 * (1.0 - t * t) * (hi - lo)
            } else {
                1.0
            }
        })
    }
}

impl Serialize for Bounds {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(N_MORPHOLOGY))?;
        for (j, i) in self.0.iter().enumerate() {
            m.serialize_entry(PARAM_NAMES[j], i)?;
        }
        m.end()
    }
}

impl<'de> Deserialize<'de> for Bounds {
    /// Any of the parameters by name, over SPEC's; an unknown name is refused.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let given = std::collections::BTreeMap::<String, Interval>::deserialize(d)?;
        let mut b = Bounds::SPEC;
        for (name, interval) in given {
            let j = Bounds::index(&name).ok_or_else(|| {
                D::Error::custom(format!(
                    "unknown parameter \"{}\" in bounds (expected one of {})",
                    crate::number::shown(&name.escape_debug().to_string()),
                    PARAM_NAMES[..N_MORPHOLOGY].join(", ")
                ))
            })?;
            b.0[j] = interval;
        }
        Ok(b)
    }
}

/// Why a design is not acceptable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// An entry is NaN or infinite.
    #[error("{field} = {} is not a finite number", crate::number::short(*.value))]
    NotFinite {
        /// Field name, e.g. `raw[3]`.
        field: String,
        /// The offending value.
        value: f64,
    },
    /// A physical value lies on or outside its bounds.
    #[error("{field} ({name}) = {} is outside the open interval ({}, {})", crate::number::short(*.value), crate::number::short(*.lo), crate::number::short(*.hi))]
    OutOfBounds {
        /// Field name, e.g. `theta[2]`.
        field: String,
        /// Parameter name, e.g. `r_BL`.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
}

/// One design: the raw (unconstrained) vector `u` in SPEC order.
///
/// ```
/// use spheropod_core::Design;
///
/// let centre = Design::centre();
/// let theta = centre.theta_spec();
/// // A physical design reads back to the same raw vector, up to rounding.
/// let back = Design::from_theta_spec(theta).unwrap();
/// assert!(back.raw.iter().zip(&centre.raw).all(|(a, b)| (a - b).abs() < 1e-9));
/// // Raw entries must be finite.
/// assert!(Design::from_raw([f64::NAN; 11]).is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Design {
    /// The raw vector `u`.
    pub raw: [f64; N_PARAMS],
}

impl Design {
    /// A design from its raw vector; every entry must be finite.
    pub fn from_raw(raw: [f64; N_PARAMS]) -> Result<Self, DesignError> {
        for (j, &u) in raw.iter().enumerate() {
            if !u.is_finite() {
                return Err(DesignError::NotFinite { field: format!("raw[{j}]"), value: u });
            }
        }
        Ok(Self { raw })
    }

    /// A design from physical values, each bounded one strictly inside its interval of
    /// `bounds`: `u_j = atanh(2·(theta_j - lo_j)/(hi_j - lo_j) - 1)`.
    pub fn from_theta(theta: [f64; N_PARAMS], bounds: &Bounds) -> Result<Self, DesignError> {
        let mut raw = [0.0; N_PARAMS];
        for (j, &t) in theta.iter().enumerate() {
            if !t.is_finite() {
                return Err(DesignError::NotFinite { field: format!("theta[{j}]"), value: t });
            }
            if j < N_MORPHOLOGY {
                let Interval { lo, hi } = bounds.0[j];
                let u = (2.0 * (t - lo) / (hi - lo) - 1.0).atanh();
                if !(t > lo && t < hi) || !u.is_finite() {
                    return Err(DesignError::OutOfBounds { field: format!("theta[{j}]"), name: PARAM_NAMES[j], value: t, lo, hi });
                }
                raw[j] = u;
            } else {
                raw[j] = t;
            }
        }
        Ok(Self { raw })
    }

    /// [`Design::from_theta`] within SPEC's bounds, where no scenario is at hand.
    pub fn from_theta_spec(theta: [f64; N_PARAMS]) -> Result<Self, DesignError> {
        Self::from_theta(theta, &Bounds::SPEC)
    }

    /// The physical design `theta` within `bounds`.
    pub fn theta(&self, bounds: &Bounds) -> [f64; N_PARAMS] {
        bounds.theta_of(&self.raw)
    }

    /// The physical design `theta` within SPEC's bounds, where no scenario is at hand.
    pub fn theta_spec(&self) -> [f64; N_PARAMS] {
        self.theta(&Bounds::SPEC)
    }

    /// The SPEC-3 centre design: every bounded entry at its midpoint (`u = 0`), phases
    /// `(pi, pi, 0)` (a trot).
    pub fn centre() -> Self {
        let pi = std::f64::consts::PI;
        Self { raw: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, pi, pi, 0.0] }
    }

    /// `n` designs spread over the box without a random generator (a golden-ratio sequence per
    /// parameter; raw bounded entries in `[-1.5, 1.5]`, phases in `[0, 6]`): the fixed batch of
    /// the benchmarks and of the lanes' divider count (docs/PERFORMANCE.md).
    pub fn spread(n: usize) -> Vec<Self> {
        (0..n)
            .map(|k| {
                let t = k as f64 + 0.5;
                let raw = std::array::from_fn(|j| {
                    let x = ((t * (j as f64 + 1.0) * 0.618_033_988_7).fract() - 0.5) * 3.0;
                    if j < 8 {
                        x
                    } else {
                        (x + 1.5) * 2.0
                    }
                });
                Self { raw }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_zero_is_midpoint() {
        let t = Design::centre().theta_spec();
        assert_eq!(t[0], 0.125);
        assert_eq!(t[4], 0.2);
        assert_eq!(t[8], std::f64::consts::PI);
    }

    #[test]
    fn theta_round_trips_through_raw() {
        let theta = [0.05, 0.2, 0.1, 0.15, 0.25, 0.3, 0.2, 0.1, 1.0, -2.0, 7.0];
        let d = Design::from_theta_spec(theta).unwrap();
        for (a, b) in d.theta_spec().iter().zip(theta.iter()) {
            assert!((a - b).abs() < 1e-14, "{a} vs {b}");
        }
    }

    #[test]
    fn theta_on_the_bound_is_refused() {
        let mut theta = Design::centre().theta_spec();
        theta[5] = 0.40;
        let e = Design::from_theta_spec(theta).unwrap_err();
        assert!(matches!(e, DesignError::OutOfBounds { name: "s_x", .. }), "{e}");
        theta[5] = f64::NAN;
        assert!(matches!(Design::from_theta_spec(theta).unwrap_err(), DesignError::NotFinite { .. }));
    }

    #[test]
    fn non_finite_raw_is_refused() {
        let mut raw = [0.0; N_PARAMS];
        raw[3] = f64::INFINITY;
        assert!(Design::from_raw(raw).is_err());
    }

    #[test]
    fn dtheta_du_matches_central_difference() {
        let raw = [0.3, -1.2, 2.0, 0.0, 0.7, -0.4, 1.1, -2.2, 0.5, 1.5, 3.0];
        let b = Bounds::SPEC.with(BODY_RADIUS, Interval { lo: 0.5, hi: 2.0 }).with(STRIDE_AMPLITUDE, Interval { lo: 0.0, hi: 0.01 });
        let d = b.dtheta_du(&raw);
        for j in 0..N_PARAMS {
            let e = 1e-6;
            let mut a = raw;
            let mut bb = raw;
            a[j] += e;
            bb[j] -= e;
            let fd = (b.theta_of(&a)[j] - b.theta_of(&bb)[j]) / (2.0 * e);
            assert!((fd - d[j]).abs() < 1e-8, "{j}: {fd} vs {}", d[j]);
        }
    }

    #[test]
    fn spec_bounds_are_the_table() {
        for j in 0..N_MORPHOLOGY {
            assert_eq!((Bounds::SPEC.0[j].lo, Bounds::SPEC.0[j].hi), BOUNDS[j]);
        }
        assert!(Bounds::SPEC.check().is_ok());
        assert!(Bounds::default().is_spec());
    }

    #[test]
    fn theta_lies_within_other_bounds_and_round_trips() {
        let b = Bounds::SPEC.with(LEG_RADIUS + 2, Interval { lo: 0.01, hi: 0.05 }).with(STANCE_HALF_WIDTH, Interval { lo: 0.3, hi: 0.6 });
        for d in Design::spread(50) {
            let t = d.theta(&b);
            for j in 0..N_MORPHOLOGY {
                assert!(t[j] > b.0[j].lo && t[j] < b.0[j].hi, "{j}: {}", t[j]);
            }
            let back = Design::from_theta(t, &b).unwrap();
            assert!(back.raw.iter().zip(&d.raw).all(|(x, y)| (x - y).abs() < 1e-9));
        }
        let e = Design::from_theta(Design::centre().theta_spec(), &b).unwrap_err();
        assert!(matches!(e, DesignError::OutOfBounds { name: "r_BL", .. }), "{e}");
    }

    #[test]
    fn bad_bounds_are_refused_naming_the_parameter() {
        let bad = |j: usize, lo: f64, hi: f64| Bounds::SPEC.with(j, Interval { lo, hi }).check().unwrap_err().to_string();
        assert_eq!(bad(BODY_RADIUS, 0.3, 0.2), "bounds.r_b: lo must be below hi, got 0.3 and 0.2");
        assert_eq!(bad(BODY_RADIUS, 0.2, 0.2), "bounds.r_b: lo must be below hi, got 0.2 and 0.2");
        assert_eq!(bad(LEG_RADIUS, 0.0, 0.2), "bounds.r_FL: lo must be at least 0.001 m, got 0");
        assert_eq!(bad(STANCE_HALF_LENGTH, -0.1, 0.2), "bounds.s_x: lo must be at least 0.001 m, got -0.1");
        // Issue 35: a tiny positive bound had passed, and its volume r³ underflowed to NaN.
        assert_eq!(bad(BODY_RADIUS, 1e-300, 1e-299), "bounds.r_b: lo must be at least 0.001 m, got 1e-300");
        assert!(Bounds::SPEC.with(LEG_RADIUS, Interval { lo: crate::limits::MIN_BOUND, hi: 0.002 }).check().is_ok());
        assert_eq!(bad(STRIDE_AMPLITUDE, -0.01, 0.2), "bounds.A: lo must be at least 0 m, got -0.01");
        assert_eq!(bad(STANCE_HALF_WIDTH, 0.1, 11.0), "bounds.s_y: hi must be at most 10 m, got 11");
        assert!(bad(STANCE_HALF_WIDTH, 0.1, f64::NAN).starts_with("bounds.s_y: lo and hi must be finite"));
        assert!(Bounds::SPEC.with(STRIDE_AMPLITUDE, Interval { lo: 0.0, hi: 10.0 }).check().is_ok());
    }

    #[test]
    fn bounds_read_any_subset_by_name_and_write_whole() {
        let b: Bounds = serde_json::from_str(r#"{"r_b": [0.1, 0.5], "A": [0, 0.1]}"#).unwrap();
        assert_eq!(b, Bounds::SPEC.with(BODY_RADIUS, Interval { lo: 0.1, hi: 0.5 }).with(STRIDE_AMPLITUDE, Interval { lo: 0.0, hi: 0.1 }));
        let text = serde_json::to_string(&b).unwrap();
        assert!(text.starts_with(r#"{"r_FL":[0.03,0.22],"#), "{text}");
        assert_eq!(serde_json::from_str::<Bounds>(&text).unwrap(), b);
        let e = serde_json::from_str::<Bounds>(r#"{"phi_FR": [0, 1]}"#).unwrap_err().to_string();
        assert!(e.contains("unknown parameter \"phi_FR\" in bounds"), "{e}");
    }
}
