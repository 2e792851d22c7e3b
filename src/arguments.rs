//! The arguments of a call from another language (the Python package, `python/`), checked
//! here, where a Rust test reaches them (`tests/fuzz.rs` throws hostile values at each).
//!
//! A setting arrives as a value (a float, an integer of any size, a name) and is read by the
//! command line's parser for its flag ([`crate::parse`]) from its text: an integer's decimal
//! digits, a float's [`number_text`] (short and exact, so the parser reads the very same
//! number). A refusal is the line the command line prints for that text, without its
//! `error: ` prefix and its hint (`invalid value '0' for '--steps <T>': must be at least 1,
//! got 0`), with control characters escaped as the command line escapes them
//! ([`crate::cli::printable`]). After the parsers come the library's own checks, the ones the
//! command line makes too: [`Scenario::validate`], [`TrialSettings::validate`], the design
//! files' limit and [`Design::from_raw`] / [`Design::from_theta`].

use crate::cli::printable;
use crate::limits::{WorldField, MAX_DESIGNS};
use crate::model::design::{Design, N_PARAMS};
use crate::model::DesignFileProblem;
use crate::optimize::{FinalDesign, OptimizerKind, TrialSettings, TrialSpec};
use crate::parse;
use crate::sim::{Controller, Engine, Model, Scenario};
use std::fmt;

/// A refused argument (or any failure of a call): its one line, control characters escaped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArgumentError(String);

impl ArgumentError {
    /// The error whose message is `message` (any layer's one-line message), escaped as the
    /// command line prints it.
    pub fn new(message: impl fmt::Display) -> Self {
        Self(printable(&message.to_string()))
    }

    /// The message.
    pub fn message(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for ArgumentError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ArgumentError {}

/// The text a float given as a value is read from: short and exact ([`crate::number::short`];
/// `0.002`, `1e-300`, `NaN`), the text a user would type for it.
pub fn number_text(x: f64) -> String {
    crate::number::short(x).to_string()
}

/// The message the command line prints for a bad value `text` of `flag` (the text shown up to
/// [`crate::number::MAX_SHOWN`] characters, as the core's messages show a user's text).
fn invalid(text: &str, flag: &str, why: impl fmt::Display) -> ArgumentError {
    ArgumentError::new(format!("invalid value '{}' for '{flag}': {why}", crate::number::shown(text)))
}

/// `name` read by `parse`, a name no longer than [`crate::number::MAX_SHOWN`] characters given
/// as it is, a longer one (no name of anything) as it is shown: the engine's and the model's
/// messages write the name they were given in full.
fn name_parser<T, E>(parse: impl Fn(&str) -> Result<T, E>) -> impl Fn(&str) -> Result<T, E> {
    move |name| parse(&crate::number::shown(name).to_string())
}

/// `text` read by `flag`'s parser, with the command line's message.
fn setting<T, E: fmt::Display>(text: &str, flag: &str, parser: impl Fn(&str) -> Result<T, E>) -> Result<T, ArgumentError> {
    parser(text).map_err(|why| invalid(text, flag, why))
}

/// A gravity: an environment name, or a number's text (m/s²), as `--gravity` reads it.
pub fn gravity(text: &str) -> Result<f64, ArgumentError> {
    setting(text, "--gravity <G>", parse::gravity)
}

/// A force cap's text (N/kg), as `--force-cap` reads it.
pub fn force_cap(text: &str) -> Result<f64, ArgumentError> {
    setting(text, "--force-cap <A>", parse::force_cap)
}

/// Control steps `T`, as `--steps` reads them.
pub fn steps(text: &str) -> Result<usize, ArgumentError> {
    setting(text, "--steps <T>", parse::steps)
}

/// Iterations `K`, as `--iters` reads them.
pub fn iters(text: &str) -> Result<usize, ArgumentError> {
    setting(text, "--iters <K>", parse::iters)
}

/// A seed index, as `--seed` reads it.
pub fn seed(text: &str) -> Result<u64, ArgumentError> {
    setting(text, "--seed <N>", parse::seed)
}

/// A study seed, as `--study-seed` reads it.
pub fn study_seed(text: &str) -> Result<u64, ArgumentError> {
    setting(text, "--study-seed <S>", parse::study_seed)
}

/// A friction time's text (s), as `--friction-time` reads it; `None`: SPEC's.
pub fn friction_time(text: Option<&str>) -> Result<f64, ArgumentError> {
    match text {
        None => Ok(crate::model::constants::FRICTION_TIME),
        Some(t) => setting(t, "--friction-time <TAU>", parse::friction_time),
    }
}

/// A budget's text (forward-pass equivalents), as `--budget` reads it.
pub fn budget(text: &str) -> Result<f64, ArgumentError> {
    setting(text, "--budget <FPE>", parse::budget)
}

/// A gradient-norm clip's text, as `--grad-clip` reads it.
pub fn grad_clip(text: &str) -> Result<f64, ArgumentError> {
    setting(text, "--grad-clip <C>", parse::grad_clip)
}

/// An engine's name, as `--engine` reads it.
pub fn engine(name: &str) -> Result<Engine, ArgumentError> {
    setting(name, "--engine <ENGINE>", name_parser(str::parse::<Engine>))
}

/// A model's name, as `--model` reads it.
pub fn model(name: &str) -> Result<Model, ArgumentError> {
    setting(name, "--model <MODEL>", name_parser(str::parse::<Model>))
}

/// A controller's name, as `--controller` reads it.
pub fn controller(name: &str) -> Result<Controller, ArgumentError> {
    setting(name, "--controller <CONTROLLER>", name_parser(str::parse::<Controller>))
}

/// An optimisation method's name, as `--optimizer` reads it.
pub fn optimizer(name: &str) -> Result<OptimizerKind, ArgumentError> {
    setting(name, "--optimizer <NAME>", str::parse::<OptimizerKind>)
}

/// Which iterate a trial returns, as `--final-design` reads it.
pub fn final_design(name: &str) -> Result<FinalDesign, ArgumentError> {
    setting(name, "--final-design <WHICH>", str::parse::<FinalDesign>)
}

/// The world's fields of a call, as texts, each given under its Python keyword
/// ([`WorldField::keyword`]: `slope`, `mu`, `total_mass`, ...); a field not given is SPEC's.
#[derive(Debug, Clone, Default)]
pub struct WorldArguments<'a> {
    given: Vec<(WorldField, &'a str)>,
    bounds: Vec<&'a str>,
}

impl<'a> WorldArguments<'a> {
    /// The fields given as `(keyword, text)`; an unknown keyword is refused with the keywords
    /// there are.
    pub fn by_keyword(pairs: impl IntoIterator<Item = (&'a str, &'a str)>) -> Result<Self, ArgumentError> {
        let mut given = Vec::new();
        for (keyword, text) in pairs {
            let Some(field) = WorldField::of_keyword(keyword) else {
                let known: Vec<&str> = WorldField::ALL.iter().map(|f| f.keyword()).collect();
                return Err(ArgumentError::new(format!(
                    "unknown world keyword '{}' (the world's keywords are {})",
                    crate::number::shown(keyword),
                    known.join(", ")
                )));
            };
            given.push((field, text));
        }
        Ok(Self { given, bounds: Vec::new() })
    }

    /// These arguments with the bounds of parameters given too, each as `--bound` reads it
    /// (`r_b=0.1,0.3`).
    pub fn with_bounds(self, bounds: impl IntoIterator<Item = &'a str>) -> Self {
        Self { bounds: bounds.into_iter().collect(), ..self }
    }

    /// The bounds given over SPEC's, each read as `--bound` reads it (the last of a parameter
    /// given twice).
    pub fn bounds(&self) -> Result<crate::model::Bounds, ArgumentError> {
        let mut bounds = crate::model::Bounds::SPEC;
        for &text in &self.bounds {
            let (j, interval) = setting(text, "--bound <NAME=LO,HI>", parse::bound)?;
            bounds = bounds.with(j, interval);
        }
        Ok(bounds)
    }

    /// The fields given, each read as its flag reads it, in the order of [`WorldField::ALL`].
    pub fn read(&self) -> Result<Vec<(WorldField, f64)>, ArgumentError> {
        let mut out = Vec::new();
        for field in WorldField::ALL {
            for &(_, text) in self.given.iter().filter(|(f, _)| *f == field) {
                out.push((field, setting(text, field.flag(), |t| parse::world(field, t))?));
            }
        }
        Ok(out)
    }
}

/// The scenario of `simulate` and `loss_and_grad` in SPEC's world ([`scenario_in`]).
pub fn scenario(
    gravity: &str,
    force_cap: &str,
    steps: &str,
    friction_time: Option<&str>,
    model: &str,
    controller: &str,
) -> Result<Scenario, ArgumentError> {
    scenario_in(gravity, force_cap, steps, friction_time, model, controller, &WorldArguments::default())
}

/// The scenario of `simulate` and `loss_and_grad`: each setting read as its flag is, in this
/// order, the world's last, then checked as `spheropod simulate` checks it.
pub fn scenario_in(
    gravity: &str,
    force_cap: &str,
    steps: &str,
    friction_time: Option<&str>,
    model: &str,
    controller: &str,
    world: &WorldArguments<'_>,
) -> Result<Scenario, ArgumentError> {
    let gravity = self::gravity(gravity)?;
    let force_cap = self::force_cap(force_cap)?;
    let steps = self::steps(steps)?;
    let friction_time = self::friction_time(friction_time)?;
    let model = self::model(model)?;
    let controller = self::controller(controller)?;
    let (bounds, world) = (world.bounds()?, world.read()?);
    let scenario =
        Scenario::with_steps(gravity, force_cap, steps).with_friction_time(friction_time).with_model(model).with_controller(controller);
    let scenario = world.into_iter().fold(scenario, |s, (f, v)| s.with_world(f, v)).with_bounds(bounds);
    scenario.validate().map_err(ArgumentError::new)?;
    Ok(scenario)
}

/// The arguments of one trial (`spheropod optimize`'s flags), as texts; `None`: the flag's
/// default.
#[derive(Debug, Clone, Copy)]
pub struct TrialArguments<'a> {
    /// `--gravity`: a name or a number's text.
    pub gravity: &'a str,
    /// `--force-cap`.
    pub force_cap: &'a str,
    /// `--seed`.
    pub seed: &'a str,
    /// `--optimizer`.
    pub method: &'a str,
    /// `--iters` (default: the method's).
    pub iters: Option<&'a str>,
    /// `--steps`.
    pub steps: &'a str,
    /// `--budget` (default: none).
    pub budget: Option<&'a str>,
    /// `--final-design`.
    pub final_design: &'a str,
    /// `--grad-clip` (default: none).
    pub grad_clip: Option<&'a str>,
    /// `--study-seed`.
    pub study_seed: &'a str,
    /// `--friction-time` (default: SPEC's).
    pub friction_time: Option<&'a str>,
    /// `--engine`.
    pub engine: &'a str,
    /// `--model`.
    pub model: &'a str,
    /// `--controller`.
    pub controller: &'a str,
}

/// A trial ready to run: what [`trial`] makes of its arguments.
#[derive(Debug, Clone)]
pub struct Trial {
    /// The trial's environment, force cap and seed.
    pub spec: TrialSpec,
    /// Its settings, checked.
    pub settings: TrialSettings,
    /// The engine that runs it.
    pub engine: Engine,
}

/// A trial from its arguments in SPEC's world ([`trial_in`]).
pub fn trial(a: &TrialArguments<'_>) -> Result<Trial, ArgumentError> {
    trial_in(a, &WorldArguments::default())
}

/// A trial from its arguments: each read as its flag is, the world's last, then the settings
/// and the scenario checked as `spheropod optimize` checks them, before any work.
pub fn trial_in(a: &TrialArguments<'_>, world: &WorldArguments<'_>) -> Result<Trial, ArgumentError> {
    let gravity = self::gravity(a.gravity)?;
    let force_cap = self::force_cap(a.force_cap)?;
    let seed = self::seed(a.seed)?;
    let optimizer = self::optimizer(a.method)?;
    let budget = a.budget.map(self::budget).transpose()?;
    let final_design = self::final_design(a.final_design)?;
    let iters = match a.iters {
        Some(k) => self::iters(k)?,
        None => optimizer.default_iters(),
    };
    let steps = self::steps(a.steps)?;
    let grad_clip = a.grad_clip.map(self::grad_clip).transpose()?;
    let study_seed = self::study_seed(a.study_seed)?;
    let friction_time = self::friction_time(a.friction_time)?;
    let engine = self::engine(a.engine)?;
    let model = self::model(a.model)?;
    let controller = self::controller(a.controller)?;
    let (bounds, world) = (world.bounds()?, world.read()?);
    let settings = TrialSettings {
        controller,
        iters,
        steps,
        grad_clip,
        study_seed,
        friction_time,
        budget,
        final_design,
        ..TrialSettings::for_model(optimizer, model)
    };
    let settings = TrialSettings { bounds, ..world.into_iter().fold(settings, |s, (f, v)| s.with_world(f, v)) };
    settings.validate().map_err(ArgumentError::new)?;
    let spec = TrialSpec { environment: crate::study::config::environment_name_for(gravity), gravity, force_cap, seed };
    spec.scenario(&settings).validate().map_err(ArgumentError::new)?;
    Ok(Trial { spec, settings, engine })
}

/// What the vectors of a design array are: raw `u` or physical values `theta` (the design
/// files' two fields).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Vectors {
    /// Raw vectors `u`.
    Raw,
    /// Physical values `theta`.
    Theta,
}

impl Vectors {
    /// The design files' field: `raw` or `theta`.
    pub fn field(self) -> &'static str {
        match self {
            Vectors::Raw => "raw",
            Vectors::Theta => "theta",
        }
    }
}

/// A design array's shape, checked: how many designs, and whether it is one design given
/// alone (shape `(11,)`, as a design file with one object; its errors then name no row).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Batch {
    /// Designs (rows).
    pub count: usize,
    /// A 1-D array.
    pub single: bool,
}

/// A design array of `shape`: `(n, 11)` or `(11,)`, `n` from 1 to the design files' limit,
/// with the design files' messages. Checked before any number is copied.
pub fn batch(shape: &[usize], vectors: Vectors) -> Result<Batch, ArgumentError> {
    let field = vectors.field();
    let single = shape.len() == 1;
    let (count, width) = match *shape {
        [m] => (1, m),
        [n, m] => (n, m),
        _ => {
            return Err(ArgumentError::new(format!(
                "expected an array of shape (n, {N_PARAMS}) or ({N_PARAMS},) of {field} vectors, found shape {shape:?}"
            )))
        }
    };
    if width != N_PARAMS {
        let e = DesignFileProblem::WrongLength { field, found: width };
        return Err(ArgumentError::new(if single || count == 0 {
            e
        } else {
            DesignFileProblem::InDesign { index: 0, problem: Box::new(e) }
        }));
    }
    if count == 0 {
        return Err(ArgumentError::new(DesignFileProblem::Empty));
    }
    if count > MAX_DESIGNS {
        return Err(ArgumentError::new(DesignFileProblem::TooMany { count, limit: MAX_DESIGNS }));
    }
    Ok(Batch { count, single })
}

/// The rows of a checked batch's numbers (row-major: `count` rows of 11).
fn rows(batch: Batch, values: &[f64]) -> Result<Vec<[f64; N_PARAMS]>, ArgumentError> {
    if values.len() != batch.count * N_PARAMS {
        return Err(ArgumentError::new(format!(
            "the array holds {} numbers, not the {} of its shape ({} × {N_PARAMS})",
            values.len(),
            batch.count * N_PARAMS,
            batch.count
        )));
    }
    Ok(values.chunks_exact(N_PARAMS).map(|c| std::array::from_fn(|j| c[j])).collect())
}

/// The designs of a checked batch's numbers, each checked as a design file's (`design k: ` before
/// the problem of row `k`, unless the array is one design alone); physical rows are within
/// `bounds`.
pub fn designs(batch: Batch, values: &[f64], vectors: Vectors, bounds: &crate::model::Bounds) -> Result<Vec<Design>, ArgumentError> {
    rows(batch, values)?
        .into_iter()
        .enumerate()
        .map(|(index, row)| {
            let design = match vectors {
                Vectors::Raw => Design::from_raw(row),
                Vectors::Theta => Design::from_theta(row, bounds),
            };
            design.map_err(|e| {
                let problem = DesignFileProblem::Invalid(e);
                ArgumentError::new(if batch.single { problem } else { DesignFileProblem::InDesign { index, problem: Box::new(problem) } })
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refusal_is_the_command_lines_line() {
        assert_eq!(steps("0").unwrap_err().message(), "invalid value '0' for '--steps <T>': must be at least 1, got 0");
        assert_eq!(
            force_cap(&number_text(-30.0)).unwrap_err().message(),
            "invalid value '-30' for '--force-cap <A>': force cap must be a positive finite number of N/kg, got -30"
        );
        assert_eq!(
            optimizer("lbfgs").unwrap_err().message(),
            "invalid value 'lbfgs' for '--optimizer <NAME>': unknown optimizer 'lbfgs' (use adam, sgd, random, cmaes or multistart)"
        );
        assert!(gravity("\u{1b}[2J").unwrap_err().message().starts_with("invalid value '\\u{1b}[2J' for '--gravity <G>'"));
        assert_eq!(friction_time(None), Ok(crate::model::constants::FRICTION_TIME));
    }

    #[test]
    fn a_long_text_is_shown_by_its_beginning_and_length() {
        let long = "x".repeat(100_000);
        let shown = format!("{}… (100000 characters)", "x".repeat(64));
        for e in [model(&long).unwrap_err(), engine(&long).unwrap_err(), optimizer(&long).unwrap_err(), gravity(&long).unwrap_err()] {
            assert!(e.message().starts_with(&format!("invalid value '{shown}' for '--")) && e.message().chars().count() < 400, "{e}");
        }
        assert_eq!(model("rigid"), Ok(Model::Rigid));
    }

    #[test]
    fn a_float_is_read_back_exactly() {
        for x in [0.1 + 0.2, 1e-300, 5e-324, 99.99999999999999, 1.62] {
            assert_eq!(gravity(&number_text(x)), Ok(x));
        }
        assert_eq!(
            friction_time(Some(&number_text(1e-300))).unwrap_err().message(),
            "invalid value '1e-300' for '--friction-time <TAU>': friction time must be at least h/2 = 0.00026041666666666666 s \
             (below it the explicit friction step is unstable), got 1e-300"
        );
    }

    #[test]
    fn a_trial_is_checked_before_any_work() {
        let a = TrialArguments {
            gravity: "moon",
            force_cap: "30",
            seed: "0",
            method: "adam",
            iters: None,
            steps: "1",
            budget: Some("455000"),
            final_design: "last",
            grad_clip: None,
            study_seed: "0",
            friction_time: None,
            engine: "lanes",
            model: "spec",
            controller: "cpg",
        };
        let e = trial(&a).unwrap_err();
        assert!(e.message().starts_with("budget 455000 buys adam 101111 iterations"), "{e}");
        let t = trial(&TrialArguments { budget: None, ..a }).unwrap();
        assert_eq!((t.spec.environment.as_str(), t.settings.iters, t.settings.steps, t.engine), ("Moon", 300, 1, Engine::Lanes));
    }

    #[test]
    fn the_world_is_read_as_its_flags_and_checked() {
        let at = |pairs: &[(&str, &str)]| {
            scenario_in("mars", "60", "5", None, "spec", "cpg", &WorldArguments::by_keyword(pairs.iter().copied())?)
        };
        let s = at(&[("slope", "0"), ("mu", "0.6"), ("total_mass", "20"), ("density_ratio", "2")]).unwrap();
        assert_eq!((s.slope_deg, s.mu, s.total_mass, s.density_ratio), (0.0, 0.6, 20.0, 2.0));
        assert!(at(&[]).unwrap().has_spec_world());
        assert_eq!(
            at(&[("slope", "90")]).unwrap_err().message(),
            "invalid value '90' for '--slope <DEG>': slope must be a finite angle in degrees strictly between -90 and 90, got 90"
        );
        assert_eq!(
            at(&[("mu", "NaN")]).unwrap_err().message(),
            "invalid value 'NaN' for '--mu <MU>': friction coefficient mu must be a finite number from 0 to 10, got NaN"
        );
        assert!(at(&[("total_mass", "-1")]).unwrap_err().message().contains("'--total-mass <KG>'"));
        assert!(at(&[("density_ratio", "x")]).unwrap_err().message().ends_with("density ratio must be a number, got 'x'"));
        assert!(at(&[("slope_deg", "10")])
            .unwrap_err()
            .message()
            .starts_with("unknown world keyword 'slope_deg' (the world's keywords are slope, mu,"));
        let a = TrialArguments {
            gravity: "moon",
            force_cap: "30",
            seed: "0",
            method: "adam",
            iters: Some("1"),
            steps: "1",
            budget: None,
            final_design: "last",
            grad_clip: None,
            study_seed: "0",
            friction_time: None,
            engine: "lanes",
            model: "rigid",
            controller: "cpg",
        };
        let t = trial_in(&a, &WorldArguments::by_keyword([("slope", "-10"), ("mu", "1.5")]).unwrap()).unwrap();
        assert_eq!((t.settings.slope_deg, t.settings.mu, t.settings.total_mass), (-10.0, 1.5, 12.0));
        assert_eq!(t.spec.scenario(&t.settings).slope_deg, -10.0);
    }

    #[test]
    fn tiny_positive_masses_ratios_and_bounds_are_refused_as_their_flags_are() {
        // Issue 35: Python's `density_ratio=1e-300`, `total_mass=5e-324` and a bound of
        // `(1e-300, 1e-299)` passed the checks and gave NaN for every number.
        let at = |pairs: &[(&str, &str)], bounds: &[&str]| {
            let world = WorldArguments::by_keyword(pairs.iter().copied())?.with_bounds(bounds.iter().copied());
            scenario_in("mars", "60", "5", None, "spec", "cpg", &world)
        };
        assert_eq!(
            at(&[("density_ratio", "1e-300")], &[]).unwrap_err().message(),
            "invalid value '1e-300' for '--density-ratio <R>': density ratio must be a finite number from 0.001 to 1000, got 1e-300"
        );
        assert_eq!(
            at(&[("total_mass", "5e-324")], &[]).unwrap_err().message(),
            "invalid value '5e-324' for '--total-mass <KG>': total mass must be a finite number of kg from 0.001 to 1000, got 5e-324"
        );
        let e = at(&[], &["r_b=1e-300,1e-299"]).unwrap_err().message().to_string();
        assert!(e.starts_with("invalid value 'r_b=1e-300,1e-299' for '--bound <NAME=LO,HI>'") && e.contains("at least 0.001 m"), "{e}");
        // At the least values every number is finite.
        let s = at(&[("density_ratio", "0.001"), ("total_mass", "0.001")], &["r_FL=0.001,0.002"]).unwrap();
        let e = s.evaluate(&crate::model::Design::centre());
        assert!(e.loss.is_finite() && e.masses.iter().all(|m| m.is_finite() && *m > 0.0), "{e:?}");
    }

    #[test]
    fn a_design_array_is_checked_as_a_design_file() {
        let message = |shape: &[usize]| batch(shape, Vectors::Raw).unwrap_err().to_string();
        assert_eq!(message(&[2, 3, 11]), "expected an array of shape (n, 11) or (11,) of raw vectors, found shape [2, 3, 11]");
        assert_eq!(message(&[]), "expected an array of shape (n, 11) or (11,) of raw vectors, found shape []");
        assert_eq!(message(&[3]), "field raw: expected 11 numbers, found 3");
        assert_eq!(message(&[2, 5]), "design 0: field raw: expected 11 numbers, found 5");
        assert_eq!(message(&[0, 5]), "field raw: expected 11 numbers, found 5");
        assert_eq!(message(&[0, 11]), "the design array is empty");
        assert_eq!(message(&[100_001, 11]), "100001 designs, more than the limit of 100000");
        assert_eq!(message(&[usize::MAX, 11]), format!("{} designs, more than the limit of 100000", usize::MAX));

        let one = batch(&[11], Vectors::Raw).unwrap();
        let two = batch(&[2, 11], Vectors::Raw).unwrap();
        let mut values = vec![0.0; 22];
        values[14] = f64::NAN;
        assert_eq!(
            designs(two, &values, Vectors::Raw, &crate::model::Bounds::SPEC).unwrap_err().message(),
            "design 1: raw[3] = NaN is not a finite number"
        );
        assert_eq!(designs(one, &values[..11], Vectors::Raw, &crate::model::Bounds::SPEC).unwrap().len(), 1);
        assert_eq!(
            designs(one, &[0.5; 11], Vectors::Theta, &crate::model::Bounds::SPEC).unwrap_err().message(),
            "theta[0] (r_FL) = 0.5 is outside the open interval (0.03, 0.22)"
        );
        assert!(rows(two, &values[..11]).is_err());
    }
}
