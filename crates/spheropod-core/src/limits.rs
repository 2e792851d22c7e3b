//! Bounds on every count, size and physical input, in one place. Each is far beyond what
//! SPEC's study needs and low enough that no value within it overflows, exhausts memory or
//! runs for days by a slip of the finger; a value outside is refused with one line naming the
//! flag or the configuration field.
//!
//! The checks of the values a user gives are here too, one for each setting, with typed
//! errors whose messages read after the flag's or the field's name (`steps must be at most
//! 100000, got 100001`): the command line's parsers ([`crate::parse`]), the trial settings
//! ([`crate::optimize::TrialSettings::validate`]), the study configuration and the Python
//! package all call them.

/// Control steps `T` of a rollout (SPEC: 2000). The forward pass keeps every substep's state
/// (240 bytes, 4 substeps a step, plus 160 bytes of PD forces in the scalar engine): 100 000
/// steps is 160 MB per running trial (77 MB a lane).
pub const MAX_STEPS: usize = 100_000;

/// Budget of a trial in forward-pass equivalents (the default study: 300 Adam iterations, about
/// 700): a million is an hour or more of one core per trial.
pub const MAX_BUDGET: f64 = 1e6;

/// Iterations `K` of a trial (SPEC: 300 with Adam, 1000 with SGD).
pub const MAX_ITERS: usize = 100_000;

/// Seeds per environment and force cap (SPEC: 20 or 50).
pub const MAX_SEEDS: usize = 100_000;

/// Bootstrap replicates of `spheropod compare` (1000 by default).
pub const MAX_RESAMPLES: usize = 1_000_000;

/// Environments in a study (SPEC: 9).
pub const MAX_ENVIRONMENTS: usize = 1_000;

/// Force caps in a study (SPEC: 3).
pub const MAX_FORCE_CAPS: usize = 100;

/// Trials in a study (SPEC: 900).
pub const MAX_TRIALS: usize = 1_000_000;

/// Worker threads.
pub const MAX_JOBS: usize = 4_096;

/// Shards of a study (`--shard K/N`).
pub const MAX_SHARDS: usize = 100_000;

/// Control steps times iterations times trials of a study: 100 times SPEC's full study
/// (5.4e8), about five hours on two cores. More is refused as a likely typo; run shards.
pub const MAX_WORK: f64 = 5.4e10;

/// Rows of one `--trajectory` file: substeps / stride + 1 (a row is about 1 kB of CSV, so
/// 200 000 rows is about 200 MB). SPEC's horizon at stride 1 is 8001 rows.
pub const MAX_TRAJECTORY_ROWS: usize = 200_000;

/// Designs in one design file.
pub const MAX_DESIGNS: usize = 100_000;

/// Characters of an environment name (they appear in file names, figures and tables).
pub const MAX_NAME_CHARS: usize = 64;

/// Gravity, m/s² (SPEC: 1.35 to 9.81; Jupiter's is 24.8). Beyond about 500 m/s² the
/// simulator's gradients stop being finite; 100 keeps a wide margin.
pub const MAX_GRAVITY: f64 = 100.0;

/// Force cap `a_max`, N/kg (SPEC: 30 to 120).
pub const MAX_FORCE_CAP: f64 = 10_000.0;

/// Friction coefficient `mu` of the ground (SPEC: 0.9): from 0 (ice) to this. Rubber on rock is
/// about 1; 10 is far beyond any ground.
pub const MAX_MU: f64 = 10.0;

/// Total robot mass `M`, kg (SPEC: 12).
pub const MAX_TOTAL_MASS: f64 = 1000.0;

/// The least total robot mass `M`, kg: one gram, a twelve-thousandth of SPEC's robot and far
/// below any legged robot of the study. A positive value far below it made masses that underflow
/// (`5e-324` kg gave every sphere a mass of 0 and NaN for every number, issue 35); at this
/// bound the lightest sphere the morphology bounds allow still weighs about 1e-18 kg, a normal
/// number.
pub const MIN_TOTAL_MASS: f64 = 0.001;

/// Body-to-leg density ratio `rho_b / rho_l` (SPEC: 4.5).
pub const MAX_DENSITY_RATIO: f64 = 1000.0;

/// The least body-to-leg density ratio: the body a thousandth as dense as the legs, the
/// reciprocal of [`MAX_DENSITY_RATIO`]. A ratio of `1e-300` left the body a mass of about
/// 1e-300 of the legs' and NaN for every number (issue 35).
pub const MIN_DENSITY_RATIO: f64 = 1.0 / MAX_DENSITY_RATIO;

/// The slope angle's bound in degrees, excluded on both sides: at ±90° the ground is a wall
/// and the slope frame's gravity has no normal component to stand on.
pub const MAX_SLOPE_DEG: f64 = 90.0;

/// The legs' position gain `Kp`, N/m (SPEC 5: 1500): positive, at most this.
pub const MAX_KP: f64 = 1.0e6;

/// The legs' velocity gain `Kd`, N·s/m (SPEC 5: 120): from 0, at most this.
pub const MAX_KD: f64 = 1.0e5;

/// The reference height `h_ref`, m (SPEC 5: 0.34): positive, at most this.
pub const MAX_H_REF: f64 = 10.0;

/// The ground's contact stiffness per unit mass `K_c`, 1/s² (SPEC 6: `omega_c² = (2·pi·30)²`,
/// about 35 531): positive, at most this. A sphere pressed into the ground oscillates at
/// `omega_c = sqrt(K_c)`, and the semi-implicit Euler step at `h = 1/1920 s` is stable only
/// for `omega_c·h < 2`; at this bound `omega_c·h = 1000/1920 ≈ 0.52`, well below (SPEC's is
/// 0.098), so a contact still takes a dozen substeps per oscillation.
pub const MAX_CONTACT_STIFFNESS: f64 = 1.0e6;

/// The ground's Hunt–Crossley damping per unit mass and depth `D_c`, 1/(s·m) (SPEC 6:
/// `2·omega_c / 0.002 m`, about 188 496): from 0 (a purely elastic ground), at most this.
/// At a depth `pen` the damping rate is `pen·D_c`, and the explicit step needs
/// `pen·D_c·h < 2`; at this bound a sphere 2 mm deep (SPEC's reference depth, ten times the
/// depth at rest on Earth) has `pen·D_c·h ≈ 1.0`, still below.
pub const MAX_CONTACT_DAMPING: f64 = 1.0e6;

/// The CPG's frequency `f`, Hz (SPEC 5: 1.5): positive, at most this. At 50 Hz a period is
/// 38.4 substeps (9.6 control steps), still resolved by the step; SPEC's is 1280.
pub const MAX_CPG_FREQUENCY: f64 = 50.0;

/// A weight of the loss (SPEC 8: `lambda_h = 0.3`, `lambda_u = 0.4`, `lambda_v = 0.10`,
/// `lambda_E = 0.005`): from 0 (the term left out) to this, a thousand times the distance's
/// weight of 1: beyond, the distance no longer counts.
pub const MAX_LOSS_WEIGHT: f64 = 1000.0;

/// The upper end of every morphology bound, m (SPEC 3: at most 0.40): a design's radii,
/// stance half-widths and stride amplitude are bounded by `[bounds]` intervals whose ends lie
/// within `[MIN_BOUND, MAX_BOUND]` (the amplitude's lower end may be 0). Ten metres is far
/// beyond any robot of the study, the same bound as `h_ref`'s, and keeps the mass model's
/// volumes `r³` and the contact forces far from overflow.
pub const MAX_BOUND: f64 = 10.0;

/// The least lower end of a radius's or a stance half-width's bound, m: one millimetre, a
/// thirtieth of SPEC's smallest leg radius (0.03 m). A sphere of `1e-300` m has the volume
/// `r³ = 0` and the mass model divided 0 by 0 (a bound of `1e-300,1e-299` gave NaN for every
/// number, issue 35); at this bound `r³ = 1e-9` m³ and the lightest sphere beside a body of
/// [`MAX_BOUND`] still has a normal mass.
pub const MIN_BOUND: f64 = 0.001;

/// A quantity of the world or of the robot that a scenario carries besides gravity and the
/// force cap (issue 20): the slope, the ground's friction coefficient, the mass model's
/// budget and density ratio, the legs' PD gains and reference height, the ground's contact
/// stiffness and damping, the CPG's frequency and the loss's weights. SPEC's values are the
/// defaults ([`WorldField::spec`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WorldField {
    /// Slope angle `alpha`, degrees (SPEC 1: 25).
    Slope,
    /// Friction coefficient `mu` (SPEC 6: 0.9).
    Mu,
    /// Total robot mass `M`, kg (SPEC 2: 12).
    TotalMass,
    /// Body-to-leg density ratio `rho_b / rho_l` (SPEC 2: 4.5).
    DensityRatio,
    /// The legs' PD position gain `Kp`, N/m (SPEC 5: 1500).
    Kp,
    /// The legs' PD velocity gain `Kd`, N·s/m (SPEC 5: 120).
    Kd,
    /// The reference height `h_ref`, m (SPEC 5: 0.34): the body's start height, the foot
    /// targets' depth below the hip and the posture loss's target.
    HRef,
    /// The ground's contact stiffness per unit mass `K_c`, 1/s² (SPEC 6: `omega_c²`).
    ContactStiffness,
    /// The ground's contact damping per unit mass and depth `D_c`, 1/(s·m) (SPEC 6:
    /// `2·omega_c / 0.002 m`).
    ContactDamping,
    /// The CPG's frequency `f`, Hz (SPEC 5: 1.5; `omega = 2·pi·f`).
    CpgFrequency,
    /// The loss's weight `lambda_h` of the mean centre-of-mass height (SPEC 8: 0.3).
    WeightHeight,
    /// The loss's weight `lambda_u` of the posture term (SPEC 8: 0.4).
    WeightPosture,
    /// The loss's weight `lambda_v` of the mean squared vertical body speed (SPEC 8: 0.10).
    WeightBounce,
    /// The loss's weight `lambda_E` of the actuator power proxy (SPEC 8: 0.005).
    WeightEnergy,
}

/// The one list that pairs each [`WorldField`] with its key, which is also the name of its
/// `f64` member in the structs that keep a world (the scenario and the trial settings), so a
/// new field is paired once. `world_field_accessors!()` makes such a struct's `world(field)`
/// and `with_world(field, value)`; `world_field_accessors!(key)` makes [`WorldField::key`].
macro_rules! world_field_accessors {
    ($($mode:ident)?) => {
        $crate::limits::world_field_accessors! { @ [$($mode)?]
            Slope slope_deg, Mu mu, TotalMass total_mass, DensityRatio density_ratio, Kp kp, Kd kd, HRef h_ref,
            ContactStiffness contact_stiffness, ContactDamping contact_damping, CpgFrequency cpg_frequency,
            WeightHeight weight_height, WeightPosture weight_posture, WeightBounce weight_bounce, WeightEnergy weight_energy
        }
    };
    (@ [key] $($variant:ident $member:ident),* $(,)?) => {
        /// The field's key in files (the scenario's JSON, the study configuration, a world
        /// file), which is also its member's name in the scenario and the trial settings.
        pub fn key(self) -> &'static str {
            match self {
                $(WorldField::$variant => stringify!($member),)*
            }
        }
    };
    (@ [] $($variant:ident $member:ident),* $(,)?) => {
        /// The value of one of the world's fields.
        pub fn world(&self, field: $crate::limits::WorldField) -> f64 {
            match field {
                $($crate::limits::WorldField::$variant => self.$member,)*
            }
        }
        /// The same with one of the world's fields changed (not checked: see `validate`).
        pub fn with_world(self, field: $crate::limits::WorldField, value: f64) -> Self {
            match field {
                $($crate::limits::WorldField::$variant => Self { $member: value, ..self },)*
            }
        }
    };
}
pub(crate) use world_field_accessors;

impl WorldField {
    /// Every field, in the order of the files and the flags.
    pub const ALL: [WorldField; 14] = [
        WorldField::Slope,
        WorldField::Mu,
        WorldField::TotalMass,
        WorldField::DensityRatio,
        WorldField::Kp,
        WorldField::Kd,
        WorldField::HRef,
        WorldField::ContactStiffness,
        WorldField::ContactDamping,
        WorldField::CpgFrequency,
        WorldField::WeightHeight,
        WorldField::WeightPosture,
        WorldField::WeightBounce,
        WorldField::WeightEnergy,
    ];

    world_field_accessors!(key);
    /// The field's flag as the command line's messages name it (`--slope <DEG>`): the flags of
    /// `WorldFlags` in the binary, which a test there holds to this.
    pub fn flag(self) -> &'static str {
        match self {
            WorldField::Slope => "--slope <DEG>",
            WorldField::Mu => "--mu <MU>",
            WorldField::TotalMass => "--total-mass <KG>",
            WorldField::DensityRatio => "--density-ratio <R>",
            WorldField::Kp => "--kp <N_PER_M>",
            WorldField::Kd => "--kd <NS_PER_M>",
            WorldField::HRef => "--h-ref <M>",
            WorldField::ContactStiffness => "--contact-stiffness <PER_S2>",
            WorldField::ContactDamping => "--contact-damping <PER_S_M>",
            WorldField::CpgFrequency => "--cpg-frequency <HZ>",
            WorldField::WeightHeight => "--weight-height <W>",
            WorldField::WeightPosture => "--weight-posture <W>",
            WorldField::WeightBounce => "--weight-bounce <W>",
            WorldField::WeightEnergy => "--weight-energy <W>",
        }
    }
    /// The field's keyword argument in Python: its key, without the unit for the slope
    /// (`slope`).
    pub fn keyword(self) -> &'static str {
        match self {
            WorldField::Slope => "slope",
            other => other.key(),
        }
    }
    /// The field named by its Python keyword ([`WorldField::keyword`]).
    pub fn of_keyword(keyword: &str) -> Option<WorldField> {
        WorldField::ALL.into_iter().find(|f| f.keyword() == keyword)
    }
    /// The field in words, as a message begins (`slope must be ...`).
    pub fn words(self) -> &'static str {
        match self {
            WorldField::Slope => "slope",
            WorldField::Mu => "friction coefficient mu",
            WorldField::TotalMass => "total mass",
            WorldField::DensityRatio => "density ratio",
            WorldField::Kp => "position gain kp",
            WorldField::Kd => "velocity gain kd",
            WorldField::HRef => "reference height h_ref",
            WorldField::ContactStiffness => "contact stiffness",
            WorldField::ContactDamping => "contact damping",
            WorldField::CpgFrequency => "CPG frequency",
            WorldField::WeightHeight => "height weight",
            WorldField::WeightPosture => "posture weight",
            WorldField::WeightBounce => "bounce weight",
            WorldField::WeightEnergy => "energy weight",
        }
    }
    /// SPEC's value, the default.
    pub fn spec(self) -> f64 {
        use crate::model::constants::{
            CONTACT_DAMPING, CONTACT_STIFFNESS, CPG_FREQUENCY, DENSITY_RATIO, FRICTION_COEFFICIENT, H_REF, KD, KP, SLOPE_ANGLE_DEG,
            TOTAL_MASS, WEIGHT_BOUNCE, WEIGHT_ENERGY, WEIGHT_HEIGHT, WEIGHT_POSTURE,
        };
        match self {
            WorldField::Slope => SLOPE_ANGLE_DEG,
            WorldField::Mu => FRICTION_COEFFICIENT,
            WorldField::TotalMass => TOTAL_MASS,
            WorldField::DensityRatio => DENSITY_RATIO,
            WorldField::Kp => KP,
            WorldField::Kd => KD,
            WorldField::HRef => H_REF,
            WorldField::ContactStiffness => CONTACT_STIFFNESS,
            WorldField::ContactDamping => CONTACT_DAMPING,
            WorldField::CpgFrequency => CPG_FREQUENCY,
            WorldField::WeightHeight => WEIGHT_HEIGHT,
            WorldField::WeightPosture => WEIGHT_POSTURE,
            WorldField::WeightBounce => WEIGHT_BOUNCE,
            WorldField::WeightEnergy => WEIGHT_ENERGY,
        }
    }
    /// The range a value must be in, in words.
    fn range(self) -> String {
        match self {
            WorldField::Slope => format!("a finite angle in degrees strictly between -{MAX_SLOPE_DEG} and {MAX_SLOPE_DEG}"),
            WorldField::Mu => format!("a finite number from 0 to {MAX_MU}"),
            WorldField::TotalMass => format!("a finite number of kg from {MIN_TOTAL_MASS} to {MAX_TOTAL_MASS}"),
            WorldField::DensityRatio => format!("a finite number from {MIN_DENSITY_RATIO} to {MAX_DENSITY_RATIO}"),
            WorldField::Kp => format!("a positive finite number of N/m, at most {}", crate::number::short(MAX_KP)),
            WorldField::Kd => format!("a finite number of N·s/m from 0 to {}", crate::number::short(MAX_KD)),
            WorldField::HRef => format!("a positive finite number of m, at most {MAX_H_REF}"),
            WorldField::ContactStiffness => {
                format!("a positive finite number of 1/s², at most {}", crate::number::short(MAX_CONTACT_STIFFNESS))
            }
            WorldField::ContactDamping => {
                format!("a finite number of 1/(s·m) from 0 to {}", crate::number::short(MAX_CONTACT_DAMPING))
            }
            WorldField::CpgFrequency => format!("a positive finite number of Hz, at most {MAX_CPG_FREQUENCY}"),
            WorldField::WeightHeight | WorldField::WeightPosture | WorldField::WeightBounce | WorldField::WeightEnergy => {
                format!("a finite number from 0 to {MAX_LOSS_WEIGHT}")
            }
        }
    }
    /// Check a value of this field: the one check the scenario, the trial settings, the
    /// command line's parsers, the study configuration and the Python package apply.
    pub fn check(self, value: f64) -> Result<f64, WorldError> {
        let ok = value.is_finite()
            && match self {
                WorldField::Slope => value.abs() < MAX_SLOPE_DEG,
                WorldField::Mu => (0.0..=MAX_MU).contains(&value),
                WorldField::TotalMass => (MIN_TOTAL_MASS..=MAX_TOTAL_MASS).contains(&value),
                WorldField::DensityRatio => (MIN_DENSITY_RATIO..=MAX_DENSITY_RATIO).contains(&value),
                WorldField::Kp => value > 0.0 && value <= MAX_KP,
                WorldField::Kd => (0.0..=MAX_KD).contains(&value),
                WorldField::HRef => value > 0.0 && value <= MAX_H_REF,
                WorldField::ContactStiffness => value > 0.0 && value <= MAX_CONTACT_STIFFNESS,
                WorldField::ContactDamping => (0.0..=MAX_CONTACT_DAMPING).contains(&value),
                WorldField::CpgFrequency => value > 0.0 && value <= MAX_CPG_FREQUENCY,
                WorldField::WeightHeight | WorldField::WeightPosture | WorldField::WeightBounce | WorldField::WeightEnergy => {
                    (0.0..=MAX_LOSS_WEIGHT).contains(&value)
                }
            };
        if ok {
            Ok(value)
        } else {
            Err(WorldError { field: self, value })
        }
    }
}

impl std::fmt::Display for WorldField {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

/// A value of a [`WorldField`] out of its range. The message reads after the field's name or
/// words (`slope_deg must be a finite angle in degrees strictly between -90 and 90, got 90`).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("must be {}, got {}", .field.range(), crate::number::short(*.value))]
pub struct WorldError {
    /// The field.
    pub field: WorldField,
    /// The value given.
    pub value: f64,
}

/// The study seed: the store keeps it as a signed 64-bit integer.
pub const MAX_STUDY_SEED: u64 = i64::MAX as u64;

/// Check a count (steps, iterations, seeds, jobs, a stride): from 1 to `max`.
pub fn check_count(n: usize, max: usize) -> Result<usize, CountError> {
    match n {
        0 => Err(CountError::TooSmall { value: "0".into() }),
        n if n > max => Err(CountError::TooLarge { max, value: n.to_string() }),
        n => Ok(n),
    }
}

/// A count outside `1..=max`, or text that is not a whole number. The value is kept as text:
/// it may be negative or beyond every integer type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CountError {
    /// Below 1.
    #[error("must be at least 1, got {}", crate::number::shown(.value))]
    TooSmall {
        /// The value given.
        value: String,
    },
    /// Above the bound.
    #[error("must be at most {max}, got {}", crate::number::shown(.value))]
    TooLarge {
        /// The bound.
        max: usize,
        /// The value given.
        value: String,
    },
    /// Not a whole number.
    #[error("must be a whole number, got '{}'", crate::number::shown(.text))]
    NotWhole {
        /// The text given.
        text: String,
    },
}

/// Check a gravity in m/s²: positive, finite, at most [`MAX_GRAVITY`] (infinity is too high).
/// A gravity typed by a user ([`crate::model::environment::parse_gravity`]), a study's
/// environment and a stored trial are held to it.
pub fn check_gravity(g: f64) -> Result<f64, GravityError> {
    if g.is_finite() && g > 0.0 && g <= MAX_GRAVITY {
        Ok(g)
    } else if g > MAX_GRAVITY {
        Err(GravityError::TooHigh { value: g, max: MAX_GRAVITY })
    } else {
        Err(GravityError::NotPositive { value: g })
    }
}

/// A gravity out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GravityError {
    /// Zero, negative or NaN.
    #[error("must be a positive finite number of m/s², got {value}")]
    NotPositive {
        /// The value given.
        value: f64,
    },
    /// Above [`MAX_GRAVITY`] (infinity included).
    #[error("must be at most {max} m/s² (the simulator has no finite result far beyond), got {value:?}")]
    TooHigh {
        /// The value given.
        value: f64,
        /// The bound.
        max: f64,
    },
}

/// Check a force cap: positive, finite, at most [`MAX_FORCE_CAP`].
pub fn check_force_cap(a: f64) -> Result<f64, ForceCapError> {
    if a.is_finite() && a > 0.0 && a <= MAX_FORCE_CAP {
        Ok(a)
    } else if a > MAX_FORCE_CAP {
        Err(ForceCapError::TooHigh { value: a, max: MAX_FORCE_CAP })
    } else {
        Err(ForceCapError::NotPositive { value: a })
    }
}

/// A force cap out of its range, or text that is not a number.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ForceCapError {
    /// Zero, negative or NaN.
    #[error("must be a positive finite number of N/kg, got {}", crate::number::short(*.value))]
    NotPositive {
        /// The value given.
        value: f64,
    },
    /// Above [`MAX_FORCE_CAP`] (infinity included).
    #[error("must be at most {} N/kg, got {}", crate::number::short(*.max), crate::number::short(*.value))]
    TooHigh {
        /// The value given.
        value: f64,
        /// The bound.
        max: f64,
    },
    /// Not a number.
    #[error("must be a number of N/kg, got '{}'", crate::number::shown(.text))]
    NotANumber {
        /// The text given.
        text: String,
    },
}

/// Check a budget: from 1 to [`MAX_BUDGET`] forward-pass equivalents.
pub fn check_budget(b: f64) -> Result<f64, BudgetError> {
    if b.is_finite() && (1.0..=MAX_BUDGET).contains(&b) {
        Ok(b)
    } else {
        Err(BudgetError::OutOfRange { value: b, max: MAX_BUDGET })
    }
}

/// A budget out of its range, or text that is not a number.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BudgetError {
    /// Below 1, above the bound, or not finite.
    #[error("must be a number of forward passes from 1 to {max:.0}, got {}", crate::number::short(*.value))]
    OutOfRange {
        /// The value given.
        value: f64,
        /// The bound.
        max: f64,
    },
    /// Not a number.
    #[error("must be a number of forward passes from 1 to {max:.0}, got '{}'", crate::number::shown(.text))]
    NotANumber {
        /// The text given.
        text: String,
        /// The bound.
        max: f64,
    },
}

/// Check a gradient-norm clip: positive and finite.
pub fn check_grad_clip(c: f64) -> Result<f64, PositiveError> {
    if c.is_finite() && c > 0.0 {
        Ok(c)
    } else {
        Err(PositiveError::NotPositive { value: c })
    }
}

/// A number that must be positive and finite (a gradient-norm clip), or text that is not one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PositiveError {
    /// Zero, negative or not finite.
    #[error("must be a positive finite number, got {}", crate::number::short(*.value))]
    NotPositive {
        /// The value given.
        value: f64,
    },
    /// Not a number.
    #[error("must be a positive finite number, got '{}'", crate::number::shown(.text))]
    NotANumber {
        /// The text given.
        text: String,
    },
}

/// Check a study seed: at most [`MAX_STUDY_SEED`].
pub fn check_study_seed(s: u64) -> Result<u64, SeedError> {
    if s <= MAX_STUDY_SEED {
        Ok(s)
    } else {
        Err(SeedError::TooLarge { value: s.to_string(), max: MAX_STUDY_SEED })
    }
}

/// A seed above its bound, or text that is not a whole number >= 0.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SeedError {
    /// Above the bound (a seed index beyond every `u64`, a study seed beyond `i64`).
    #[error("must be at most {max}, got {}", crate::number::shown(.value))]
    TooLarge {
        /// The value given, as text: it may be beyond every integer type.
        value: String,
        /// The bound.
        max: u64,
    },
    /// Not a whole number >= 0.
    #[error("must be a whole number >= 0, got '{}'", crate::number::shown(.text))]
    NotWhole {
        /// The text given.
        text: String,
    },
}

/// Check an environment name: not empty, at most [`MAX_NAME_CHARS`] characters, no control
/// character and no `/` (which separates `ENVIRONMENT/FORCE_CAP/SEED` in `--trial`). The name
/// is expected trimmed.
pub fn check_name(name: &str) -> Result<(), NameError> {
    if name.is_empty() {
        return Err(NameError::Empty);
    }
    if name.chars().count() > MAX_NAME_CHARS {
        return Err(NameError::TooLong { max: MAX_NAME_CHARS });
    }
    if name.chars().any(|c| c.is_control()) {
        return Err(NameError::ControlCharacter);
    }
    if name.contains('/') {
        return Err(NameError::Slash);
    }
    Ok(())
}

/// Why a name is refused. The message reads after the name's field (`environments[0].name is empty`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    /// The empty name.
    #[error("is empty")]
    Empty,
    /// Longer than the limit.
    #[error("is longer than {max} characters")]
    TooLong {
        /// The limit, characters.
        max: usize,
    },
    /// A control character (a line break, say).
    #[error("contains a control character")]
    ControlCharacter,
    /// A `/`.
    #[error("contains '/'")]
    Slash,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_from_one_to_their_bound() {
        assert_eq!(check_count(1, 5), Ok(1));
        assert_eq!(check_count(5, 5), Ok(5));
        assert_eq!(check_count(0, 5).unwrap_err().to_string(), "must be at least 1, got 0");
        assert_eq!(check_count(6, 5).unwrap_err().to_string(), "must be at most 5, got 6");
    }

    #[test]
    fn physical_values_name_their_unit_and_bound() {
        assert_eq!(check_gravity(9.81), Ok(9.81));
        assert_eq!(check_gravity(MAX_GRAVITY), Ok(MAX_GRAVITY));
        assert!(matches!(check_gravity(0.0), Err(GravityError::NotPositive { .. })));
        assert!(matches!(check_gravity(f64::NAN), Err(GravityError::NotPositive { .. })));
        assert!(matches!(check_gravity(f64::NEG_INFINITY), Err(GravityError::NotPositive { .. })));
        assert!(matches!(check_gravity(f64::INFINITY), Err(GravityError::TooHigh { .. })));
        assert_eq!(
            check_gravity(1e300).unwrap_err().to_string(),
            "must be at most 100 m/s² (the simulator has no finite result far beyond), got 1e300"
        );
        assert_eq!(check_force_cap(60.0), Ok(60.0));
        assert_eq!(check_force_cap(0.0).unwrap_err().to_string(), "must be a positive finite number of N/kg, got 0");
        assert_eq!(check_force_cap(f64::INFINITY).unwrap_err().to_string(), "must be at most 10000 N/kg, got inf");
        assert!(check_force_cap(f64::NAN).is_err());
        assert_eq!(check_budget(1.0), Ok(1.0));
        assert_eq!(check_budget(2e6).unwrap_err().to_string(), "must be a number of forward passes from 1 to 1000000, got 2000000");
        assert!(check_budget(0.5).is_err() && check_budget(f64::NAN).is_err());
        assert!(check_grad_clip(1.0).is_ok() && check_grad_clip(0.0).is_err() && check_grad_clip(f64::INFINITY).is_err());
        assert_eq!(check_study_seed(MAX_STUDY_SEED), Ok(MAX_STUDY_SEED));
    }

    #[test]
    fn world_fields_take_their_range_and_refuse_the_rest() {
        for f in WorldField::ALL {
            assert_eq!(f.check(f.spec()), Ok(f.spec()), "SPEC's {f} is in range");
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1.0e6, 1.0e7] {
                let e = f.check(bad).unwrap_err();
                assert_eq!(e.field, f);
                assert!(!e.to_string().contains('\n'));
            }
        }
        use WorldField::*;
        assert!(Slope.check(0.0).is_ok() && Slope.check(-89.9).is_ok() && Slope.check(89.9).is_ok());
        assert_eq!(Slope.check(90.0).unwrap_err().to_string(), "must be a finite angle in degrees strictly between -90 and 90, got 90");
        assert!(Slope.check(-90.0).is_err());
        assert!(Mu.check(0.0).is_ok() && Mu.check(MAX_MU).is_ok() && Mu.check(-1e-300).is_err() && Mu.check(10.5).is_err());
        assert_eq!(Mu.check(-0.1).unwrap_err().to_string(), "must be a finite number from 0 to 10, got -0.1");
        assert!(TotalMass.check(0.0).is_err() && TotalMass.check(1e-3).is_ok() && TotalMass.check(1000.0).is_ok());
        assert_eq!(TotalMass.check(0.0).unwrap_err().to_string(), "must be a finite number of kg from 0.001 to 1000, got 0");
        assert!(DensityRatio.check(-4.5).is_err() && DensityRatio.check(1.0).is_ok() && DensityRatio.check(1000.5).is_err());
        // Issue 35: tiny positive values had passed and given NaN for every number.
        assert_eq!(TotalMass.check(5e-324).unwrap_err().to_string(), "must be a finite number of kg from 0.001 to 1000, got 5e-324");
        assert_eq!(DensityRatio.check(1e-300).unwrap_err().to_string(), "must be a finite number from 0.001 to 1000, got 1e-300");
        assert!(TotalMass.check(MIN_TOTAL_MASS).is_ok() && DensityRatio.check(MIN_DENSITY_RATIO).is_ok());
        assert!(ContactStiffness.check(0.0).is_err() && ContactStiffness.check(1.0).is_ok() && ContactStiffness.check(1e6).is_ok());
        assert_eq!(
            ContactStiffness.check(2e6).unwrap_err().to_string(),
            "must be a positive finite number of 1/s², at most 1000000, got 2000000"
        );
        assert!(ContactDamping.check(0.0).is_ok() && ContactDamping.check(1e6).is_ok() && ContactDamping.check(-1.0).is_err());
        assert!(CpgFrequency.check(0.0).is_err() && CpgFrequency.check(50.0).is_ok() && CpgFrequency.check(50.5).is_err());
        assert_eq!(CpgFrequency.check(0.0).unwrap_err().to_string(), "must be a positive finite number of Hz, at most 50, got 0");
        for w in [WeightHeight, WeightPosture, WeightBounce, WeightEnergy] {
            assert!(w.check(0.0).is_ok() && w.check(1000.0).is_ok() && w.check(-1e-9).is_err() && w.check(1000.5).is_err());
        }
        assert_eq!(WeightEnergy.check(-1.0).unwrap_err().to_string(), "must be a finite number from 0 to 1000, got -1");
        // omega_c·h at the bounds (the reasons above).
        let h = crate::model::constants::H;
        assert!(MAX_CONTACT_STIFFNESS.sqrt() * h < 0.53 && 0.002 * MAX_CONTACT_DAMPING * h < 1.05);
        assert!(check_study_seed(MAX_STUDY_SEED + 1).is_err());
    }
}
