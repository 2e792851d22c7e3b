//! The text of every setting a user types, read and checked once: the command line's value
//! parsers are these functions, and the Python package passes its arguments through them as
//! text, so both refuse the same values with the same words. Each checks its value with the
//! check of [`crate::limits`] that the study configuration and the trial settings use too.
//!
//! A message names no flag: the command line puts the flag before it (`invalid value '0' for
//! '--steps <T>': must be at least 1, got 0`).

use crate::limits::{
    check_budget, check_count, check_force_cap, check_grad_clip, check_study_seed, BudgetError, CountError, ForceCapError, PositiveError,
    SeedError, MAX_BUDGET, MAX_ITERS, MAX_JOBS, MAX_RESAMPLES, MAX_SEEDS, MAX_STEPS, MAX_STUDY_SEED,
};
use crate::limits::{WorldError, WorldField};
use crate::model::ModelError;
use crate::sim::FrictionTimeError;

/// Why a setting's text is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParseError {
    /// A count: control steps, iterations, seeds, jobs, a stride.
    #[error("{0}")]
    Count(#[from] CountError),
    /// A seed index or a study seed.
    #[error("{0}")]
    Seed(#[from] SeedError),
    /// A gravity: neither an environment nor a number in range.
    #[error("{0}")]
    Gravity(#[from] ModelError),
    /// A force cap.
    #[error("force cap {0}")]
    ForceCap(#[from] ForceCapError),
    /// A budget.
    #[error("budget {0}")]
    Budget(#[from] BudgetError),
    /// A gradient-norm clip.
    #[error("gradient-norm clip {0}")]
    GradClip(#[from] PositiveError),
    /// A friction time the explicit step cannot take.
    #[error("friction time {0}")]
    FrictionTime(#[from] FrictionTimeError),
    /// A friction time that is not a number.
    #[error("friction time must be a number of seconds, got '{}'", crate::number::shown(.text))]
    FrictionTimeText {
        /// The text given.
        text: String,
    },
    /// A slope, friction coefficient, total mass or density ratio out of its range.
    #[error("{} {}", .0.field.words(), .0)]
    World(#[from] WorldError),
    /// A slope, friction coefficient, total mass or density ratio that is not a number.
    #[error("{} must be a number, got '{}'", .field.words(), crate::number::shown(.text))]
    WorldText {
        /// The field.
        field: WorldField,
        /// The text given.
        text: String,
    },
    /// A parameter's bounds that are refused ([`crate::model::Bounds::check`]).
    #[error("{0}")]
    Bounds(#[from] crate::model::BoundsError),
    /// A `--bound` that does not read as `NAME=LO,HI`.
    #[error(
        "expected NAME=LO,HI with NAME one of {} and LO, HI numbers of m, got '{}'",
        crate::model::PARAM_NAMES[..crate::model::design::N_MORPHOLOGY].join(", "),
        crate::number::shown(.text)
    )]
    BoundText {
        /// The text given.
        text: String,
    },
    /// A time that is not a number of seconds >= 0.
    #[error("must be a time in seconds, at least 0, got '{}'", crate::number::shown(.text))]
    Time {
        /// The text given.
        text: String,
    },
}

/// A whole number from 1 to `max`. Text beyond every integer type is still "at most `max`",
/// and a negative number "at least 1".
pub fn count_at_most(text: &str, max: usize) -> Result<usize, CountError> {
    let t = text.trim();
    let digits = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit());
    match t.parse::<u128>() {
        Ok(n) => check_count(usize::try_from(n).unwrap_or(usize::MAX), max).map_err(|e| match e {
            CountError::TooLarge { max, .. } => CountError::TooLarge { max, value: n.to_string() },
            other => other,
        }),
        Err(_) if t.strip_prefix('-').is_some_and(digits) => Err(CountError::TooSmall { value: t.to_string() }),
        Err(_) if digits(t) => Err(CountError::TooLarge { max, value: t.to_string() }),
        Err(_) => Err(CountError::NotWhole { text: text.to_string() }),
    }
}

/// Control steps `T`: 1 to [`MAX_STEPS`].
pub fn steps(text: &str) -> Result<usize, ParseError> {
    Ok(count_at_most(text, MAX_STEPS)?)
}

/// Iterations `K`: 1 to [`MAX_ITERS`].
pub fn iters(text: &str) -> Result<usize, ParseError> {
    Ok(count_at_most(text, MAX_ITERS)?)
}

/// Seeds per environment and force cap: 1 to [`MAX_SEEDS`].
pub fn seeds(text: &str) -> Result<usize, ParseError> {
    Ok(count_at_most(text, MAX_SEEDS)?)
}

/// Bootstrap replicates: 1 to [`MAX_RESAMPLES`].
pub fn resamples(text: &str) -> Result<usize, ParseError> {
    Ok(count_at_most(text, MAX_RESAMPLES)?)
}

/// Worker threads: 1 to [`MAX_JOBS`].
pub fn jobs(text: &str) -> Result<usize, ParseError> {
    Ok(count_at_most(text, MAX_JOBS)?)
}

/// A trajectory's stride in substeps: 1 to the substeps of the longest rollout.
pub fn stride(text: &str) -> Result<usize, ParseError> {
    Ok(count_at_most(text, 4 * MAX_STEPS)?)
}

/// A seed index: a whole number from 0 to `u64::MAX`. Digits beyond it are "at most
/// `u64::MAX`", not "not a whole number".
pub fn seed(text: &str) -> Result<u64, ParseError> {
    let t = text.trim();
    let digits = t.strip_prefix('+').unwrap_or(t);
    match t.parse::<u64>() {
        Ok(n) => Ok(n),
        Err(_) if !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit()) => {
            Err(SeedError::TooLarge { value: digits.to_string(), max: u64::MAX }.into())
        }
        Err(_) => Err(SeedError::NotWhole { text: text.to_string() }.into()),
    }
}

/// A study seed: a whole number from 0 to [`crate::limits::MAX_STUDY_SEED`].
pub fn study_seed(text: &str) -> Result<u64, ParseError> {
    match seed(text) {
        Ok(s) => Ok(check_study_seed(s)?),
        Err(ParseError::Seed(SeedError::TooLarge { value, .. })) => Err(SeedError::TooLarge { value, max: MAX_STUDY_SEED }.into()),
        Err(e) => Err(e),
    }
}

/// A gravity: a positive finite number in m/s², at most [`crate::limits::MAX_GRAVITY`], or
/// an environment name of SPEC 10 (any case).
pub fn gravity(text: &str) -> Result<f64, ParseError> {
    Ok(crate::model::environment::parse_gravity(text)?)
}

/// A force cap: a positive finite number of N/kg, at most [`crate::limits::MAX_FORCE_CAP`].
pub fn force_cap(text: &str) -> Result<f64, ParseError> {
    let a = text.trim().parse::<f64>().map_err(|_| ForceCapError::NotANumber { text: text.to_string() })?;
    Ok(check_force_cap(a)?)
}

/// A budget: 1 to [`MAX_BUDGET`] forward-pass equivalents.
pub fn budget(text: &str) -> Result<f64, ParseError> {
    let b = text.trim().parse::<f64>().map_err(|_| BudgetError::NotANumber { text: text.to_string(), max: MAX_BUDGET })?;
    Ok(check_budget(b)?)
}

/// A gradient-norm clip: a positive finite number.
pub fn grad_clip(text: &str) -> Result<f64, ParseError> {
    let c = text.trim().parse::<f64>().map_err(|_| PositiveError::NotANumber { text: text.to_string() })?;
    Ok(check_grad_clip(c)?)
}

/// A friction regularisation time, s: at least `h/2` (the explicit step's stability).
pub fn friction_time(text: &str) -> Result<f64, ParseError> {
    let t = text.trim().parse::<f64>().map_err(|_| ParseError::FrictionTimeText { text: text.to_string() })?;
    crate::sim::check_friction_time(t)?;
    Ok(t)
}

/// A value of one of the world's fields, checked by [`WorldField::check`].
pub fn world(field: WorldField, text: &str) -> Result<f64, ParseError> {
    let x = text.trim().parse::<f64>().map_err(|_| ParseError::WorldText { field, text: text.to_string() })?;
    Ok(field.check(x)?)
}

/// A slope angle in degrees, strictly between -90 and 90 (`--slope`).
pub fn slope(text: &str) -> Result<f64, ParseError> {
    world(WorldField::Slope, text)
}

/// A friction coefficient `mu` from 0 to [`crate::limits::MAX_MU`] (`--mu`).
pub fn mu(text: &str) -> Result<f64, ParseError> {
    world(WorldField::Mu, text)
}

/// A total robot mass, kg: positive, at most [`crate::limits::MAX_TOTAL_MASS`] (`--total-mass`).
pub fn total_mass(text: &str) -> Result<f64, ParseError> {
    world(WorldField::TotalMass, text)
}

/// A body-to-leg density ratio: positive, at most [`crate::limits::MAX_DENSITY_RATIO`]
/// (`--density-ratio`).
pub fn density_ratio(text: &str) -> Result<f64, ParseError> {
    world(WorldField::DensityRatio, text)
}

/// The legs' PD position gain `Kp`, N/m: positive, at most [`crate::limits::MAX_KP`] (`--kp`).
pub fn kp(text: &str) -> Result<f64, ParseError> {
    world(WorldField::Kp, text)
}

/// The legs' PD velocity gain `Kd`, N·s/m: from 0 to [`crate::limits::MAX_KD`] (`--kd`).
pub fn kd(text: &str) -> Result<f64, ParseError> {
    world(WorldField::Kd, text)
}

/// The reference height `h_ref`, m: positive, at most [`crate::limits::MAX_H_REF`] (`--h-ref`).
pub fn h_ref(text: &str) -> Result<f64, ParseError> {
    world(WorldField::HRef, text)
}

/// The ground's contact stiffness per unit mass `K_c`, 1/s²: positive, at most
/// [`crate::limits::MAX_CONTACT_STIFFNESS`] (`--contact-stiffness`).
pub fn contact_stiffness(text: &str) -> Result<f64, ParseError> {
    world(WorldField::ContactStiffness, text)
}

/// The ground's contact damping per unit mass and depth `D_c`, 1/(s·m): from 0 to
/// [`crate::limits::MAX_CONTACT_DAMPING`] (`--contact-damping`).
pub fn contact_damping(text: &str) -> Result<f64, ParseError> {
    world(WorldField::ContactDamping, text)
}

/// The CPG's frequency `f`, Hz: positive, at most [`crate::limits::MAX_CPG_FREQUENCY`]
/// (`--cpg-frequency`).
pub fn cpg_frequency(text: &str) -> Result<f64, ParseError> {
    world(WorldField::CpgFrequency, text)
}

/// The loss's weight `lambda_h`: from 0 to [`crate::limits::MAX_LOSS_WEIGHT`] (`--weight-height`).
pub fn weight_height(text: &str) -> Result<f64, ParseError> {
    world(WorldField::WeightHeight, text)
}

/// The loss's weight `lambda_u`: from 0 to [`crate::limits::MAX_LOSS_WEIGHT`] (`--weight-posture`).
pub fn weight_posture(text: &str) -> Result<f64, ParseError> {
    world(WorldField::WeightPosture, text)
}

/// The loss's weight `lambda_v`: from 0 to [`crate::limits::MAX_LOSS_WEIGHT`] (`--weight-bounce`).
pub fn weight_bounce(text: &str) -> Result<f64, ParseError> {
    world(WorldField::WeightBounce, text)
}

/// The loss's weight `lambda_E`: from 0 to [`crate::limits::MAX_LOSS_WEIGHT`] (`--weight-energy`).
pub fn weight_energy(text: &str) -> Result<f64, ParseError> {
    world(WorldField::WeightEnergy, text)
}

/// One parameter's bounds, `NAME=LO,HI` (`--bound r_b=0.10,0.30`): the parameter's index in
/// the design vector and its interval, checked as [`crate::model::Bounds::check`] checks it.
pub fn bound(text: &str) -> Result<(usize, crate::model::Interval), ParseError> {
    use crate::model::{Bounds, Interval};
    let bad = || ParseError::BoundText { text: text.escape_debug().to_string() };
    let (name, ends) = text.split_once('=').ok_or_else(bad)?;
    let j = Bounds::index(name.trim()).ok_or_else(bad)?;
    let (lo, hi) = ends.split_once(',').ok_or_else(bad)?;
    let number = |t: &str| t.trim().parse::<f64>().map_err(|_| bad());
    let interval = Interval { lo: number(lo)?, hi: number(hi)? };
    Bounds::SPEC.with(j, interval).check()?;
    Ok((j, interval))
}

/// A time, s: a finite number >= 0.
pub fn seconds(text: &str) -> Result<f64, ParseError> {
    match text.trim().parse::<f64>() {
        Ok(t) if t.is_finite() && t >= 0.0 => Ok(t),
        _ => Err(ParseError::Time { text: text.to_string() }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_say_which_bound_whatever_the_text() {
        assert_eq!(steps(" 2000 "), Ok(2000));
        let message = |r: Result<usize, ParseError>| r.unwrap_err().to_string();
        assert_eq!(message(steps("0")), "must be at least 1, got 0");
        assert_eq!(message(steps("-5")), "must be at least 1, got -5");
        assert_eq!(message(steps("100001")), "must be at most 100000, got 100001");
        assert_eq!(message(steps("4611686018427387904")), "must be at most 100000, got 4611686018427387904");
        assert_eq!(
            message(stride("99999999999999999999999999999999999999999")),
            "must be at most 400000, got 99999999999999999999999999999999999999999"
        );
        assert_eq!(message(iters("many")), "must be a whole number, got 'many'");
        assert_eq!(message(jobs("4097")), "must be at most 4096, got 4097");
        assert_eq!(seeds("20"), Ok(20));
    }

    #[test]
    fn numbers_name_what_they_are() {
        assert_eq!(force_cap("60"), Ok(60.0));
        assert_eq!(force_cap("-30").unwrap_err().to_string(), "force cap must be a positive finite number of N/kg, got -30");
        assert_eq!(force_cap("x").unwrap_err().to_string(), "force cap must be a number of N/kg, got 'x'");
        assert!(force_cap("1e9").unwrap_err().to_string().starts_with("force cap must be at most 10000 N/kg"));
        assert_eq!(budget("1350"), Ok(1350.0));
        assert_eq!(budget("2000000").unwrap_err().to_string(), "budget must be a number of forward passes from 1 to 1000000, got 2000000");
        assert_eq!(budget("lots").unwrap_err().to_string(), "budget must be a number of forward passes from 1 to 1000000, got 'lots'");
        assert_eq!(grad_clip("0").unwrap_err().to_string(), "gradient-norm clip must be a positive finite number, got 0");
        assert_eq!(seed("-1").unwrap_err().to_string(), "must be a whole number >= 0, got '-1'");
        assert_eq!(seed("18446744073709551615"), Ok(u64::MAX));
        assert_eq!(seed("18446744073709551616").unwrap_err().to_string(), "must be at most 18446744073709551615, got 18446744073709551616");
        assert_eq!(
            study_seed("99999999999999999999").unwrap_err().to_string(),
            "must be at most 9223372036854775807, got 99999999999999999999"
        );
        assert!(study_seed("9223372036854775808").unwrap_err().to_string().starts_with("must be at most 9223372036854775807"));
        assert_eq!(gravity("Mars"), Ok(3.71));
        assert!(friction_time("0.000001").unwrap_err().to_string().starts_with("friction time must be at least h/2"));
        assert_eq!(seconds("-1").unwrap_err().to_string(), "must be a time in seconds, at least 0, got '-1'");
        assert_eq!(slope(" -12.5 "), Ok(-12.5));
        assert_eq!(slope("90").unwrap_err().to_string(), "slope must be a finite angle in degrees strictly between -90 and 90, got 90");
        assert_eq!(slope("NaN").unwrap_err().to_string(), "slope must be a finite angle in degrees strictly between -90 and 90, got NaN");
        assert_eq!(mu("steep").unwrap_err().to_string(), "friction coefficient mu must be a number, got 'steep'");
        assert_eq!(mu("-0.1").unwrap_err().to_string(), "friction coefficient mu must be a finite number from 0 to 10, got -0.1");
        assert_eq!(total_mass("0").unwrap_err().to_string(), "total mass must be a finite number of kg from 0.001 to 1000, got 0");
        assert_eq!(density_ratio("inf").unwrap_err().to_string(), "density ratio must be a finite number from 0.001 to 1000, got inf");
        assert_eq!((mu("0"), total_mass("20"), density_ratio("1")), (Ok(0.0), Ok(20.0), Ok(1.0)));
    }

    #[test]
    fn tiny_and_huge_numbers_are_written_short_and_exact() {
        let message = |r: Result<f64, ParseError>| r.unwrap_err().to_string();
        assert_eq!(
            message(friction_time("1e-300")),
            "friction time must be at least h/2 = 0.00026041666666666666 s (below it the explicit friction step is unstable), got 1e-300"
        );
        assert_eq!(message(budget("1e-300")), "budget must be a number of forward passes from 1 to 1000000, got 1e-300");
        assert_eq!(message(force_cap("-5e-324")), "force cap must be a positive finite number of N/kg, got -5e-324");
        assert_eq!(message(force_cap("20000")), "force cap must be at most 10000 N/kg, got 20000");
        assert_eq!(message(grad_clip("-1e-310")), "gradient-norm clip must be a positive finite number, got -1e-310");
        assert_eq!(
            message(gravity("-1.7976931348623157e308")),
            "gravity must be a positive finite number of m/s², got -1.7976931348623157e308"
        );
    }

    #[test]
    fn a_long_text_is_shown_by_its_beginning_and_length() {
        let nines = "9".repeat(400);
        let shown = format!("{}… (400 characters)", "9".repeat(64));
        assert_eq!(steps(&nines).unwrap_err().to_string(), format!("must be at most 100000, got {shown}"));
        assert_eq!(
            steps(&format!("-{nines}")).unwrap_err().to_string(),
            format!("must be at least 1, got -{}… (401 characters)", "9".repeat(63))
        );
        assert!(gravity(&nines).unwrap_err().to_string().ends_with(&format!("got {shown}")));
        assert!(gravity(&"x".repeat(100_000)).unwrap_err().to_string().len() < 300);
        assert!(force_cap(&"x".repeat(100_000)).unwrap_err().to_string().len() < 300);
        assert!(study_seed(&"y".repeat(100_000)).unwrap_err().to_string().len() < 300);
    }

    #[test]
    fn bounds_read_by_name_and_are_checked() {
        use crate::model::Interval;
        assert_eq!(bound("r_b=0.10,0.30").unwrap(), (4, Interval { lo: 0.1, hi: 0.3 }));
        assert_eq!(bound(" A = 0, 0.5").unwrap(), (7, Interval { lo: 0.0, hi: 0.5 }));
        assert_eq!(bound("r_b=0.3,0.2").unwrap_err().to_string(), "bounds.r_b: lo must be below hi, got 0.3 and 0.2");
        assert_eq!(bound("s_y=0.1,20").unwrap_err().to_string(), "bounds.s_y: hi must be at most 10 m, got 20");
        for text in ["r_b", "r_b=0.1", "phi_FR=0,1", "r_b=a,0.3", "=0.1,0.2", "r_b=0.1;0.2"] {
            let e = bound(text).unwrap_err().to_string();
            assert!(e.starts_with("expected NAME=LO,HI with NAME one of r_FL, r_FR, r_BL, r_BR, r_b, s_x, s_y, A"), "{text}: {e}");
        }
        assert!(!bound("r_b\n=1").unwrap_err().to_string().contains('\n'), "one line");
    }
}
