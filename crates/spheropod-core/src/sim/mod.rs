//! The differentiable simulators: SPEC's five point masses (SPEC 4–8) and the rigid model
//! (docs/RIGID.md), behind one [`Simulator`] interface over batches.
//!
//! - [`spec`]: SPEC's model, written once over the lanes: substep, rollout, the hand-written
//!   reverse pass; the scalar engine is its one-lane case.
//! - [`rigid`]: the rigid-body model and its reverse pass.
//! - [`batch`]: the [`Simulator`] interface, the [`Engine`]s, and batches split by model.
//! - [`loss`], [`metrics`], [`output`], [`trajectory`]: what a rollout of either model
//!   reports.
//! - [`mod@world`]: the gradient with respect to the world (gravity, slope, `mu`).

pub mod batch;
mod lane_batch;
pub mod loss;
pub mod metrics;
pub mod output;
pub mod rigid;
pub mod spec;
pub mod trajectory;
pub mod world;

pub use batch::{lane_width, Case, Engine, Simulator};
pub use loss::{LossTerms, LossWeights};
pub use metrics::{Metrics, SurvivorCriteria, Verdict};
pub use output::{Evaluation, Gradient};
pub use world::{world_gradient, WorldGradient};

use serde::{Deserialize, Serialize};

/// The conditions a design is simulated in: gravity, force cap and horizon, the friction
/// regularisation time (SPEC's `tau_f` unless changed on purpose), and the world, the robot's
/// mass budget, its gains and the loss's weights (slope, friction coefficient, total mass,
/// density ratio, `Kp`, `Kd`, `h_ref`, the ground's contact stiffness and damping, the CPG's
/// frequency, the four weights: SPEC's unless changed, and then absent from the JSON).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// Gravity magnitude `g`, m/s².
    pub gravity: f64,
    /// Force cap `a_max`, N/kg.
    pub force_cap: f64,
    /// Control steps `T` (each of 4 substeps).
    pub steps: usize,
    /// Friction regularisation time `tau_f`, s: SPEC's 0.002 by default. Not SPEC's model when
    /// changed; see [`Scenario::with_friction_time`].
    #[serde(default = "spec_friction_time")]
    pub friction_time: f64,
    /// Which model simulates: SPEC's point-mass model (the default, absent from the JSON) or
    /// the rigid model of docs/RIGID.md.
    #[serde(default, skip_serializing_if = "Model::is_spec")]
    pub model: Model,
    /// What drives the legs: SPEC's open-loop CPG (the default, absent from the JSON) or, under
    /// the rigid model, the CPG with posture control (docs/RIGID.md §14).
    #[serde(default, skip_serializing_if = "Controller::is_cpg")]
    pub controller: Controller,
    /// The bounds of the morphology parameters, through which a raw design `u` maps to its
    /// physical `theta` (SPEC 3's by default, and then absent from the JSON).
    #[serde(default, skip_serializing_if = "crate::model::Bounds::is_spec")]
    pub bounds: crate::model::Bounds,
    /// Slope angle `alpha`, degrees: SPEC's 25 by default (0 is flat ground, a negative angle
    /// a descent), strictly between -90 and 90.
    #[serde(default = "spec_slope_deg", skip_serializing_if = "is_spec_slope_deg")]
    pub slope_deg: f64,
    /// Friction coefficient `mu` of the ground: SPEC's 0.9 by default.
    #[serde(default = "spec_mu", skip_serializing_if = "is_spec_mu")]
    pub mu: f64,
    /// Total robot mass `M`, kg, the mass model's budget: SPEC's 12 by default.
    #[serde(default = "spec_total_mass", skip_serializing_if = "is_spec_total_mass")]
    pub total_mass: f64,
    /// Body-to-leg density ratio `rho_b / rho_l` of the mass model: SPEC's 4.5 by default.
    #[serde(default = "spec_density_ratio", skip_serializing_if = "is_spec_density_ratio")]
    pub density_ratio: f64,
    /// The legs' PD position gain `Kp`, N/m: SPEC's 1500 by default.
    #[serde(default = "spec_kp", skip_serializing_if = "is_spec_kp")]
    pub kp: f64,
    /// The legs' PD velocity gain `Kd`, N·s/m: SPEC's 120 by default.
    #[serde(default = "spec_kd", skip_serializing_if = "is_spec_kd")]
    pub kd: f64,
    /// The reference height `h_ref`, m: SPEC's 0.34 by default.
    #[serde(default = "spec_h_ref", skip_serializing_if = "is_spec_h_ref")]
    pub h_ref: f64,
    /// The ground's contact stiffness per unit mass `K_c`, 1/s²: SPEC's `omega_c²` by default.
    #[serde(default = "spec_contact_stiffness", skip_serializing_if = "is_spec_contact_stiffness")]
    pub contact_stiffness: f64,
    /// The ground's contact damping per unit mass and depth `D_c`, 1/(s·m): SPEC's
    /// `2·omega_c / 0.002 m` by default.
    #[serde(default = "spec_contact_damping", skip_serializing_if = "is_spec_contact_damping")]
    pub contact_damping: f64,
    /// The CPG's frequency `f`, Hz: SPEC's 1.5 by default.
    #[serde(default = "spec_cpg_frequency", skip_serializing_if = "is_spec_cpg_frequency")]
    pub cpg_frequency: f64,
    /// The loss's weight `lambda_h` of the mean centre-of-mass height: SPEC's 0.3 by default.
    #[serde(default = "spec_weight_height", skip_serializing_if = "is_spec_weight_height")]
    pub weight_height: f64,
    /// The loss's weight `lambda_u` of the posture term: SPEC's 0.4 by default.
    #[serde(default = "spec_weight_posture", skip_serializing_if = "is_spec_weight_posture")]
    pub weight_posture: f64,
    /// The loss's weight `lambda_v` of the vertical body speed: SPEC's 0.10 by default.
    #[serde(default = "spec_weight_bounce", skip_serializing_if = "is_spec_weight_bounce")]
    pub weight_bounce: f64,
    /// The loss's weight `lambda_E` of the actuator power proxy: SPEC's 0.005 by default.
    #[serde(default = "spec_weight_energy", skip_serializing_if = "is_spec_weight_energy")]
    pub weight_energy: f64,
}

macro_rules! spec_field {
    ($default:ident, $is:ident, $field:ident, $what:literal) => {
        #[doc = concat!("SPEC's ", $what, ": the serde default of the field of a scenario and of the trial settings.")]
        pub fn $default() -> f64 {
            crate::limits::WorldField::$field.spec()
        }
        #[doc = concat!("Whether `x` is SPEC's ", $what, " (for `skip_serializing_if`).")]
        pub fn $is(x: &f64) -> bool {
            *x == $default()
        }
    };
}

spec_field!(spec_slope_deg, is_spec_slope_deg, Slope, "slope angle in degrees");
spec_field!(spec_mu, is_spec_mu, Mu, "friction coefficient");
spec_field!(spec_total_mass, is_spec_total_mass, TotalMass, "total mass");
spec_field!(spec_density_ratio, is_spec_density_ratio, DensityRatio, "density ratio");
spec_field!(spec_kp, is_spec_kp, Kp, "position gain");
spec_field!(spec_kd, is_spec_kd, Kd, "velocity gain");
spec_field!(spec_h_ref, is_spec_h_ref, HRef, "reference height");
spec_field!(spec_contact_stiffness, is_spec_contact_stiffness, ContactStiffness, "contact stiffness");
spec_field!(spec_contact_damping, is_spec_contact_damping, ContactDamping, "contact damping");
spec_field!(spec_cpg_frequency, is_spec_cpg_frequency, CpgFrequency, "CPG frequency");
spec_field!(spec_weight_height, is_spec_weight_height, WeightHeight, "height weight");
spec_field!(spec_weight_posture, is_spec_weight_posture, WeightPosture, "posture weight");
spec_field!(spec_weight_bounce, is_spec_weight_bounce, WeightBounce, "bounce weight");
spec_field!(spec_weight_energy, is_spec_weight_energy, WeightEnergy, "energy weight");

/// What drives the legs of a [`Scenario`]: SPEC's open-loop CPG (the default everywhere) or the
/// rigid model's posture controller (docs/RIGID.md §14), which adds a levelling reflex to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Controller {
    /// SPEC 5.1's open-loop CPG: body-frame foot paths, nothing fed back.
    #[default]
    Cpg,
    /// The CPG plus a levelling reflex that raises the foot targets of the hips that rose
    /// (docs/RIGID.md §14); the rigid model's only.
    Posture,
    /// A traction-aware virtual-model controller: a duty-factor gait clock, a virtual
    /// spring–damper on the body distributed over the loaded feet, each foot's force kept
    /// inside the friction cone (docs/RIGID.md §16); the rigid model's only.
    Traction,
}

impl Controller {
    /// Whether this is SPEC's open-loop CPG (for `skip_serializing_if`).
    pub fn is_cpg(&self) -> bool {
        *self == Controller::Cpg
    }
    /// Whether it can drive `model`'s robot: the CPG any, the posture controller only the
    /// rigid model's (SPEC's point-mass body has no orientation to level). The one owner of
    /// the rule that a scenario's and a trial's checks apply.
    pub fn drives(self, model: Model) -> bool {
        self == Controller::Cpg || model == Model::Rigid
    }
    /// The controller's name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Controller::Cpg => "cpg",
            Controller::Posture => "posture",
            Controller::Traction => "traction",
        }
    }
}

impl std::fmt::Display for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Controller {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "cpg" => Ok(Controller::Cpg),
            "posture" => Ok(Controller::Posture),
            "traction" => Ok(Controller::Traction),
            _ => Err(format!(
                "unknown controller \"{}\" (expected cpg, posture or traction)",
                crate::number::shown(&s.escape_debug().to_string())
            )),
        }
    }
}

/// Which simulator a [`Scenario`] runs: SPEC's point-mass model or the rigid model
/// ([`rigid`], docs/RIGID.md). SPEC's is the default everywhere.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    /// SPEC's five point masses (docs/MODEL.md).
    #[default]
    Spec,
    /// The rigid model (docs/RIGID.md): rotating body, sphere–sphere contact, friction that holds.
    Rigid,
}

impl Model {
    /// Whether this is SPEC's model (for `skip_serializing_if`).
    pub fn is_spec(&self) -> bool {
        *self == Model::Spec
    }
    /// The model's name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Model::Spec => "spec",
            Model::Rigid => "rigid",
        }
    }
}

impl std::fmt::Display for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Model {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "spec" => Ok(Model::Spec),
            "rigid" => Ok(Model::Rigid),
            _ => Err(format!("unknown model \"{}\" (expected spec or rigid)", crate::number::shown(&s.escape_debug().to_string()))),
        }
    }
}

/// SPEC's friction regularisation time (the serde default of every `friction_time`).
pub fn spec_friction_time() -> f64 {
    crate::model::constants::FRICTION_TIME
}

/// Whether `t` is SPEC's friction time (for `skip_serializing_if`).
pub fn is_spec_friction_time(t: &f64) -> bool {
    *t == spec_friction_time()
}

/// Check a friction regularisation time: finite and at least `h/2`, below which the explicit
/// friction step is unstable. The error reads after the name of the field that holds it.
pub fn check_friction_time(friction_time: f64) -> Result<(), FrictionTimeError> {
    let h = crate::model::constants::H;
    if friction_time.is_finite() && friction_time >= h / 2.0 {
        Ok(())
    } else {
        Err(FrictionTimeError { value: friction_time, min: h / 2.0 })
    }
}

/// A friction regularisation time below `h/2` (or not finite). The message reads after the
/// name of the field that holds it ("friction_time must be at least ...").
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("must be at least h/2 = {} s (below it the explicit friction step is unstable), got {}", crate::number::short(*.min), crate::number::short(*.value))]
pub struct FrictionTimeError {
    /// The value given, s.
    pub value: f64,
    /// The least value, `h/2`, s.
    pub min: f64,
}

/// Why a scenario cannot be simulated: the simulator layer's error type.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// Gravity not positive and finite.
    #[error("gravity must be positive and finite, got {}", crate::number::short(*.0))]
    Gravity(f64),
    /// Force cap not positive and finite.
    #[error("force cap must be positive and finite, got {}", crate::number::short(*.0))]
    ForceCap(f64),
    /// An empty horizon.
    #[error("steps must be at least 1")]
    NoSteps,
    /// A friction time the explicit step cannot take.
    #[error("friction time {0}")]
    FrictionTime(#[from] FrictionTimeError),
    /// A feedback controller (posture, traction) under SPEC's model, whose point-mass body has
    /// no orientation to feed back.
    #[error("the {} controller needs the rigid model (--model rigid): SPEC's point-mass body has no orientation to level", .0.name())]
    ControllerNeedsRigid(Controller),
    /// A slope, friction coefficient, total mass or density ratio out of its range.
    #[error("{} {}", .0.field.words(), .0)]
    World(#[from] crate::limits::WorldError),
    /// Bounds of the morphology parameters that are refused.
    #[error("{0}")]
    Bounds(#[from] crate::model::BoundsError),
}

impl Scenario {
    /// A scenario at the full horizon `T = 2000`.
    pub fn new(gravity: f64, force_cap: f64) -> Self {
        Self::with_steps(gravity, force_cap, crate::model::constants::STEPS)
    }
    /// A scenario of `steps` control steps, with SPEC's friction.
    pub fn with_steps(gravity: f64, force_cap: f64, steps: usize) -> Self {
        Self {
            gravity,
            force_cap,
            steps,
            friction_time: spec_friction_time(),
            model: Model::Spec,
            controller: Controller::Cpg,
            bounds: crate::model::Bounds::SPEC,
            slope_deg: spec_slope_deg(),
            mu: spec_mu(),
            total_mass: spec_total_mass(),
            density_ratio: spec_density_ratio(),
            kp: spec_kp(),
            kd: spec_kd(),
            h_ref: spec_h_ref(),
            contact_stiffness: spec_contact_stiffness(),
            contact_damping: spec_contact_damping(),
            cpg_frequency: spec_cpg_frequency(),
            weight_height: spec_weight_height(),
            weight_posture: spec_weight_posture(),
            weight_bounce: spec_weight_bounce(),
            weight_energy: spec_weight_energy(),
        }
    }
    /// The same scenario under another model.
    pub fn with_model(self, model: Model) -> Self {
        Self { model, ..self }
    }
    /// The same scenario with another controller.
    pub fn with_controller(self, controller: Controller) -> Self {
        Self { controller, ..self }
    }
    /// The same scenario with other bounds of the morphology parameters (not checked: see
    /// [`Scenario::validate`]).
    pub fn with_bounds(self, bounds: crate::model::Bounds) -> Self {
        Self { bounds, ..self }
    }
    /// The same scenario with another friction regularisation time.
    ///
    /// SPEC 6's friction is viscous below the Coulomb limit, `ft = -vt·m_j/tau_f`: its grip
    /// scales with the sphere's mass, not with its load, so a robot cannot stand on the slope
    /// (although `mu = 0.9 > tan 25°`): it creeps downhill at `M·g·sin(alpha)·tau_f / sum m_legs`,
    /// faster the higher the gravity and the lighter the legs (0.19 m over the horizon for the
    /// centre design on Earth). A smaller `tau_f` shrinks the creep in proportion; the explicit
    /// step stays stable down to `tau_f = h/2` and does not overshoot down to `tau_f = h`
    /// (`spheropod ... --friction-time 0.000520833`, i.e. h = 1/1920 s). Do not use a value
    /// other than SPEC's to compare with SPEC-exact results.
    pub fn with_friction_time(self, friction_time: f64) -> Self {
        Self { friction_time, ..self }
    }
    crate::limits::world_field_accessors!();
    /// Whether every field of the world is SPEC's (every [`crate::limits::WorldField`]; the
    /// friction time is [`Scenario::has_spec_friction`]).
    pub fn has_spec_world(&self) -> bool {
        crate::limits::WorldField::ALL.iter().all(|&f| self.world(f) == f.spec())
    }
    /// The slope angle `alpha` in radians.
    pub fn slope_angle(&self) -> f64 {
        crate::model::constants::slope_angle(self.slope_deg)
    }
    /// The mass model's budget: total mass and density ratio.
    pub fn budget(&self) -> crate::model::mass::MassBudget {
        crate::model::mass::MassBudget { total_mass: self.total_mass, density_ratio: self.density_ratio }
    }
    /// The robot's PD gains, reference height and CPG frequency.
    pub fn gains(&self) -> crate::model::constants::Gains {
        crate::model::constants::Gains { kp: self.kp, kd: self.kd, h_ref: self.h_ref, cpg_frequency: self.cpg_frequency }
    }
    /// The loss's weights.
    pub fn loss_weights(&self) -> LossWeights {
        LossWeights { height: self.weight_height, posture: self.weight_posture, bounce: self.weight_bounce, energy: self.weight_energy }
    }
    /// The world's fields as bits, equal for two scenarios whose worlds are the same: the
    /// lanes of one batch share their world, so the engines split a batch where this changes.
    pub(crate) fn world_bits(&self) -> [u64; crate::limits::WorldField::ALL.len()] {
        crate::limits::WorldField::ALL.map(|f| self.world(f).to_bits())
    }
    /// The bounds as bits, `lo` then `hi` of each parameter, equal for two scenarios whose
    /// bounds are the same: the engines split a batch where this changes, as at
    /// [`Scenario::world_bits`].
    pub(crate) fn bounds_bits(&self) -> [u64; 2 * crate::model::design::N_MORPHOLOGY] {
        std::array::from_fn(|i| {
            let interval = self.bounds.0[i / 2];
            if i % 2 == 0 { interval.lo } else { interval.hi }.to_bits()
        })
    }
    /// Whether this is SPEC's friction.
    pub fn has_spec_friction(&self) -> bool {
        is_spec_friction_time(&self.friction_time)
    }
    /// The number of substeps `S = 4·T`.
    pub fn substeps(&self) -> usize {
        self.steps * crate::model::constants::SUBSTEPS_PER_STEP
    }
    /// Check that gravity and force cap are positive and finite, the horizon is non-empty, the
    /// controller can drive the model, the friction time is stable, the bounds are
    /// ([`crate::model::Bounds::check`]) and each of the world's fields is in its range
    /// ([`crate::limits::WorldField::check`]).
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if !(self.gravity.is_finite() && self.gravity > 0.0) {
            return Err(ScenarioError::Gravity(self.gravity));
        }
        if !(self.force_cap.is_finite() && self.force_cap > 0.0) {
            return Err(ScenarioError::ForceCap(self.force_cap));
        }
        if self.steps == 0 {
            return Err(ScenarioError::NoSteps);
        }
        if !self.controller.drives(self.model) {
            return Err(ScenarioError::ControllerNeedsRigid(self.controller));
        }
        check_friction_time(self.friction_time)?;
        self.bounds.check()?;
        for field in crate::limits::WorldField::ALL {
            field.check(self.world(field))?;
        }
        Ok(())
    }
}

/// Ask the CPU to bring `value` into its cache: the reverse pass reads the stored states
/// backwards, beyond the caches, and without this its first load of each state waited for
/// memory (`perf annotate`: 5% of the rigid gradient's time on that one load), so the rigid
/// reverse pass fetches the state before the one it works on. (SPEC's states, a fifth of the
/// size and read by a shorter substep, showed no gain.) A hint only: it changes no number.
#[inline(always)]
pub(crate) fn prefetch<T>(value: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let start = (value as *const T).cast::<i8>();
        for offset in (0..std::mem::size_of::<T>()).step_by(64) {
            // SAFETY: a prefetch never faults and reads nothing into the program; the address
            // is inside `value`. SSE, which the instruction needs, is part of x86_64.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(start.wrapping_add(offset)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = value;
}
