//! The rigid model: a second simulator beside SPEC's point-mass model (issue 12).
//!
//! Everything here is specified in docs/RIGID.md; a comment "RIGID n" refers to its §n.
//!
//! - The body is a solid sphere with an orientation (unit quaternion) and an angular velocity
//!   (RIGID 2, 6); the hips are fixed in the body frame at `(±s_x, ±s_y, 0)`, the CPG targets
//!   are taken in the body frame, and each actuator's reaction turns the body (RIGID 3).
//! - Every pair of spheres (six leg pairs, four leg–body pairs) has a continuous penalty
//!   contact (RIGID 4), so legs push each other apart.
//! - Ground friction is regularised Coulomb friction that follows the normal load, solved
//!   linearly implicitly together with the actuator's damping, so it holds (RIGID 5).
//! - The loss is SPEC's, with the posture term extended by the body's tilt (RIGID 7).
//!
//! The forward model is written once, generic over [`Lanes`] (RIGID 10): with `f64` it is the
//! scalar engine (and, through `substep_traced`, the replay of the hand-written reverse pass
//! [`adjoint`], RIGID 9), with SIMD lanes the lane engine, `W` designs in lockstep with a mask
//! and a select in place of each branch, bit-identical to the scalar engine; with `num_dual`
//! dual numbers it is the forward-mode oracle, and with the taped [`tape::Var`] the taped
//! reverse pass ([`gradient::reverse`]), the hand-written one's test oracle. The reverse pass
//! is written once over the lanes as well. It shares with SPEC's model (`sim::spec`) the mass
//! model, the initial positions, the loss and the metrics.

pub mod adjoint;
pub mod gradient;
pub mod tape;
pub mod traction;

use crate::math::{Lanes, Real, Scalar, Vec3, Vec3f};
use crate::model::constants::*;
use crate::model::design::{BODY_RADIUS, LEG_RADIUS, N_PARAMS, PHASE, STANCE_HALF_LENGTH, STANCE_HALF_WIDTH, STRIDE_AMPLITUDE};
use crate::model::mass::{masses, MassBudget};
use crate::model::Design;
use crate::sim::batch::{Case, Engine};
use crate::sim::lane_batch::{run, LaneBatch, Output, Want};
use crate::sim::loss::{LossTerms, LossWeights};
use crate::sim::metrics::MetricsAccumulator;
use crate::sim::output::{Evaluation, Gradient};
use crate::sim::spec::substep::{cpg_angle, cpg_clock, initial_positions};
use crate::sim::{Controller, Model, Scenario};
use traction::{TractionParams, TractionRobot, TractionTrace};

/// Regularisation speed `v_eps` of the ground friction, m/s (RIGID 5).
pub const FRICTION_SPEED: f64 = 1e-4;
/// Depth `delta` at which the sphere–sphere contact damping saturates, m (RIGID 4).
pub const PAIR_DAMPING_DEPTH: f64 = 0.002;
/// Centres closer than this have no contact normal and exert no contact force, m (RIGID 4).
pub const PAIR_DISTANCE_EPS: f64 = 1e-6;
/// Length `l_tilt` that turns the body's tilt into a posture error: the rigid `e_b2` adds
/// `l_tilt²·(1 - R_zz)` (RIGID 7), m.
pub const TILT_LENGTH: f64 = 1.0;
/// The posture controller's stiffness `k_h` (RIGID 14): a leg's foot target rises by `k_h`
/// times its hip's rise above the body centre, so a tilted body is pushed back with
/// `1 + k_h` times the open-loop CPG's rotational stiffness.
pub const POSTURE_STIFFNESS: f64 = 8.0;
/// The posture controller's damping time `k_d`, s (RIGID 14): the foot target also rises by
/// `k_d` times the hip's rising speed (0 by RIGID 14's rule: the sweep's least tilt at
/// `k_h = 8`; the damping stays in the law for sweeps, `examples/posture_sweep.rs`).
pub const POSTURE_DAMPING: f64 = 0.0;
/// Below this `y = (|omega|·h/2)²` the quaternion step uses its Taylor series (RIGID 6).
pub const EXP_SERIES_BELOW: f64 = 1e-6;

/// The sphere pairs that touch (RIGID 4): the six leg pairs, then each leg with the body.
pub const PAIRS: [(usize, usize); 10] = [(1, 2), (1, 3), (1, 4), (2, 3), (2, 4), (3, 4), (0, 1), (0, 2), (0, 3), (0, 4)];

#[inline(always)]
fn c<T: Lanes>(x: f64) -> T {
    T::splat(x)
}

/// A mask that holds in no lane.
#[inline(always)]
pub(crate) fn never<T: Lanes>() -> T::Mask {
    let zero = T::splat(0.0);
    zero.gt(zero)
}

/// `x + v` where `m` holds, `x` elsewhere: a sum the scalar code makes inside a branch.
#[inline(always)]
pub(crate) fn add_where<T: Lanes>(m: T::Mask, x: &mut T, v: T) {
    *x = T::select(m, *x + v, *x);
}

/// [`add_where`] for a vector.
#[inline(always)]
pub(crate) fn add_vec_where<T: Lanes>(m: T::Mask, x: &mut Vec3<T>, v: Vec3<T>) {
    *x = (*x + v).select(m, *x);
}

/// `a × b`.
#[inline(always)]
pub fn cross<T: Lanes>(a: Vec3<T>, b: Vec3<T>) -> Vec3<T> {
    Vec3::new(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x)
}

/// A unit quaternion `(w, x, y, z)` turning body-frame vectors into world-frame ones.
pub type Quat<T> = [T; 4];

/// `R(q)·v` for a unit quaternion `q` (RIGID 2).
#[inline(always)]
pub fn rotate<T: Lanes>(q: &Quat<T>, v: Vec3<T>) -> Vec3<T> {
    // v + 2·w·(u × v) + 2·u × (u × v), u = (x, y, z)
    let u = Vec3::new(q[1], q[2], q[3]);
    let t = cross(u, v) * c::<T>(2.0);
    v + t * q[0] + cross(u, t)
}

/// `R_zz = 1 - 2·(x² + y²)`, the world `z` component of the body's `z` axis.
#[inline(always)]
pub fn upright<T: Lanes>(q: &Quat<T>) -> T {
    c::<T>(1.0) - (q[1] * q[1] + q[2] * q[2]) * 2.0
}

/// The rigid robot a design describes (RIGID 2), in sphere order (body, FL, FR, BL, BR).
#[derive(Debug, Clone, Copy)]
pub struct RigidRobot<T> {
    /// Radii, m.
    pub radius: [T; N_SPHERES],
    /// Masses (SPEC 2), kg.
    pub mass: [T; N_SPHERES],
    /// The mass model's budget the masses share out (one for all the lanes).
    pub budget: MassBudget,
    /// The legs' PD gains and the reference height (one for all the lanes; a world's:
    /// [`RigidWorld::gains`]).
    pub gains: Gains,
    /// `1/m_j`.
    pub inv_mass: [T; N_SPHERES],
    /// The body's moment of inertia `I_b = 2/5·m_b·r_b²` (solid sphere), kg·m².
    pub inertia: T,
    /// `1/I_b`.
    pub inv_inertia: T,
    /// Per leg `beta_i = h·Kd/m_i`.
    pub beta: [T; N_LEGS],
    /// Stance half-length `s_x`, m.
    pub stance_half_length: T,
    /// Stance half-width `s_y`, m.
    pub stance_half_width: T,
    /// Stride amplitude `A`, m.
    pub stride_amplitude: T,
    /// `sin(phi_i)` (`phi_FL = 0`).
    pub sin_phase: [T; N_LEGS],
    /// `cos(phi_i)`.
    pub cos_phase: [T; N_LEGS],
    /// Per pair of [`PAIRS`], the distance `r_a + r_b` within which it touches.
    pub reach: [T; 10],
    /// Per pair of [`PAIRS`], a squared distance beyond which it cannot touch:
    /// `(r_a + r_b)²·(1 + 1e-9)`, rounded. With `R = r_a + r_b`, rounding leaves it above
    /// `R²·(1 + 5e-10)`, so `d2` at or beyond it has `sqrt(d2) > R·(1 + 2e-10)`, whose rounded
    /// root is at least `R`: the contact's `pen = R - dist` is not positive.
    pub reach_clear: [T; 10],
    /// Per pair of [`PAIRS`], the reduced mass `m_a·m_b/(m_a + m_b)`.
    pub reduced: [T; 10],
    /// Per leg, `1 + beta_i`.
    pub one_plus_beta: [T; N_LEGS],
    /// Per leg, the friction's mobility `(1/m_i)/(1 + beta_i)` (RIGID 5).
    pub mobility: [T; N_LEGS],
    /// Per leg, `kappa_i = Kd/(1 + beta_i)` (RIGID 6).
    pub kappa: [T; N_LEGS],
    /// The traction controller's constants (RIGID 16), where it drives the robot.
    pub traction: Option<TractionRobot<T>>,
}

impl<T: Lanes> RigidRobot<T> {
    /// The robot of a physical design `theta` (any values: tests use `A = 0` or `s_y = 0`)
    /// with SPEC's mass budget; in lanes, each lane's design.
    pub fn from_theta(theta: &[T; N_PARAMS]) -> Self {
        Self::from_theta_with(theta, &MassBudget::SPEC, &Gains::SPEC)
    }
    /// The robot of a physical design `theta` with the mass budget `budget` and the gains
    /// `gains` (a world's: [`RigidWorld::budget`], [`RigidWorld::gains`]).
    pub fn from_theta_with(theta: &[T; N_PARAMS], budget: &MassBudget, gains: &Gains) -> Self {
        let radius: [T; N_SPHERES] = std::array::from_fn(|j| if j == 0 { theta[BODY_RADIUS] } else { theta[LEG_RADIUS + j - 1] });
        // SPEC 2, the mass model.
        let mass = masses(&radius, budget);
        let inv_mass: [T; N_SPHERES] = std::array::from_fn(|j| c::<T>(1.0) / mass[j]);
        let inertia = mass[0] * radius[0] * radius[0] * 0.4;
        let zero = c::<T>(0.0);
        let phase: [T; N_LEGS] = std::array::from_fn(|i| if i == 0 { c::<T>(0.0) } else { theta[PHASE + i - 1] });
        let reach: [T; 10] = std::array::from_fn(|p| radius[PAIRS[p].0] + radius[PAIRS[p].1]);
        Self {
            radius,
            mass,
            budget: *budget,
            gains: *gains,
            inv_mass,
            inertia,
            inv_inertia: c::<T>(1.0) / inertia,
            beta: std::array::from_fn(|i| inv_mass[1 + i] * (H * gains.kd)),
            stance_half_length: theta[STANCE_HALF_LENGTH],
            stance_half_width: theta[STANCE_HALF_WIDTH],
            stride_amplitude: theta[STRIDE_AMPLITUDE],
            sin_phase: std::array::from_fn(|i| phase[i].sin()),
            cos_phase: std::array::from_fn(|i| phase[i].cos()),
            reach,
            reach_clear: reach.map(|r| r * r * (1.0 + 1e-9)),
            reduced: std::array::from_fn(|p| {
                let (a, b) = PAIRS[p];
                mass[a] * mass[b] / (mass[a] + mass[b])
            }),
            one_plus_beta: [zero; N_LEGS],
            mobility: [zero; N_LEGS],
            kappa: [zero; N_LEGS],
            traction: None,
        }
        .with_damping_terms()
    }

    /// The robot of a physical design `theta` in `world`: its mass budget and gains, and the
    /// traction controller's constants where the world's controller is that (RIGID 16).
    pub fn in_world<L: Lanes>(theta: &[T; N_PARAMS], world: &RigidWorld<L>) -> Self {
        let mut robot = Self::from_theta_with(theta, &world.budget, &world.gains());
        if let Some(params) = &world.traction {
            let phase: [T; N_LEGS] = std::array::from_fn(|i| if i == 0 { c::<T>(0.0) } else { theta[PHASE + i - 1] });
            robot.traction = Some(TractionRobot::new(&robot, params, &phase));
        }
        robot
    }

    /// The per-leg constants that follow from `beta_i` and `Kd`: `1 + beta_i`, the mobility and
    /// `kappa_i`. Constant over a rollout, so computed once rather than every substep: the same
    /// operations on the same operands, so the same bits as the substep's own would be.
    fn with_damping_terms(mut self) -> Self {
        for i in 0..N_LEGS {
            self.one_plus_beta[i] = self.beta[i] + c::<T>(1.0);
            self.mobility[i] = self.inv_mass[1 + i] / self.one_plus_beta[i];
            self.kappa[i] = c::<T>(self.gains.kd) / self.one_plus_beta[i];
        }
        self
    }
}

impl<T: Real> RigidRobot<T> {
    /// Real parts of the masses.
    pub fn mass_values(&self) -> [f64; N_SPHERES] {
        self.mass.map(|m| m.value())
    }
}

/// The rigid model's state (RIGID 2): the five centres and velocities (world frame), the
/// body's orientation and its angular velocity (world frame).
#[derive(Debug, Clone, Copy)]
pub struct RigidState<T> {
    /// Positions, m.
    pub pos: [Vec3<T>; N_SPHERES],
    /// Velocities, m/s.
    pub vel: [Vec3<T>; N_SPHERES],
    /// The body's orientation `q = (w, x, y, z)`, unit.
    pub quat: Quat<T>,
    /// The body's angular velocity `omega`, world frame, rad/s.
    pub omega: Vec3<T>,
}

/// The number of reals in a [`RigidState`].
pub const STATE_LEN: usize = 6 * N_SPHERES + 7;

impl<T: Lanes> RigidState<T> {
    /// The initial state (RIGID 8): SPEC 7's positions, every velocity zero, `q = (1, 0, 0, 0)`.
    #[inline(always)]
    pub fn initial(robot: &RigidRobot<T>) -> Self {
        let zero = c::<T>(0.0);
        let pos = initial_positions(robot.stance_half_length, robot.stance_half_width, &robot.radius, robot.gains.h_ref);
        Self { pos, vel: [Vec3::zero(); N_SPHERES], quat: [c(1.0), zero, zero, zero], omega: Vec3::zero() }
    }

    /// The centre of mass `sum_j m_j·p_j / M`.
    #[inline(always)]
    pub fn centre_of_mass(&self, robot: &RigidRobot<T>) -> Vec3<T> {
        let mut s = Vec3::zero();
        for j in 0..N_SPHERES {
            s += self.pos[j] * robot.mass[j];
        }
        s.scale(1.0 / robot.budget.total_mass)
    }

    /// The state as `STATE_LEN` reals: positions, velocities, quaternion, angular velocity.
    pub fn to_array(&self) -> [T; STATE_LEN] {
        let mut a = [c::<T>(0.0); STATE_LEN];
        for j in 0..N_SPHERES {
            a[3 * j] = self.pos[j].x;
            a[3 * j + 1] = self.pos[j].y;
            a[3 * j + 2] = self.pos[j].z;
            a[15 + 3 * j] = self.vel[j].x;
            a[15 + 3 * j + 1] = self.vel[j].y;
            a[15 + 3 * j + 2] = self.vel[j].z;
        }
        a[30..34].copy_from_slice(&self.quat);
        a[34] = self.omega.x;
        a[35] = self.omega.y;
        a[36] = self.omega.z;
        a
    }

    /// The inverse of [`RigidState::to_array`].
    pub fn from_array(a: &[T; STATE_LEN]) -> Self {
        Self {
            pos: std::array::from_fn(|j| Vec3::new(a[3 * j], a[3 * j + 1], a[3 * j + 2])),
            vel: std::array::from_fn(|j| Vec3::new(a[15 + 3 * j], a[15 + 3 * j + 1], a[15 + 3 * j + 2])),
            quat: [a[30], a[31], a[32], a[33]],
            omega: Vec3::new(a[34], a[35], a[36]),
        }
    }

    /// The state of lane `k`.
    pub fn lane(&self, k: usize) -> RigidState<f64> {
        RigidState::from_array(&self.to_array().map(|x| x.lane(k)))
    }
}

impl<T: Real> RigidState<T> {
    /// Real parts.
    pub fn value(&self) -> RigidState<f64> {
        RigidState {
            pos: self.pos.map(|p| p.value()),
            vel: self.vel.map(|v| v.value()),
            quat: self.quat.map(|x| x.value()),
            omega: self.omega.value(),
        }
    }
}

/// The world and the switches of the rigid model. [`RigidWorld::of`] gives the model of
/// docs/RIGID.md; tests switch parts off to show that each one matters. In lanes, each lane
/// has its own gravity and force cap ([`RigidWorld::gather`]); the rest is shared.
#[derive(Debug, Clone, Copy)]
pub struct RigidWorld<L = f64> {
    /// Gravity vector in the slope frame.
    pub gravity: Vec3<L>,
    /// Force cap `a_max`, N/kg.
    pub force_cap: L,
    /// `sin(alpha)` of the slope, which tilts the CPG's foot paths (RIGID 3); in lanes the same
    /// in every lane (a type of its own so that dual numbers differentiate it).
    pub sin_slope: L,
    /// `cos(alpha)`.
    pub cos_slope: L,
    /// The mass model's budget, with which the world's robots are built
    /// ([`RigidRobot::from_theta_with`]).
    pub budget: MassBudget,
    /// Actuator stiffness `Kp`, N/m.
    pub kp: f64,
    /// Actuator damping `Kd`, N·s/m (also in `beta_i`, which the robot holds: a test that sets
    /// it to zero builds its robot accordingly, see [`RigidRobot::without_damping`]).
    pub kd: f64,
    /// Reference height `h_ref`, m: the body's start height, the foot targets' depth and the
    /// posture loss's target (the robot holds it too: [`RigidWorld::gains`]).
    pub h_ref: f64,
    /// The CPG's frequency `f`, Hz (the robot holds it too: [`RigidWorld::gains`]).
    pub cpg_frequency: f64,
    /// The ground's contact stiffness per unit mass `K_c`, 1/s² (SPEC's [`CONTACT_STIFFNESS`]
    /// unless a scenario changes it).
    pub ground_stiffness: f64,
    /// The ground's Hunt–Crossley damping per unit mass and depth `D_c`, 1/(m·s) (SPEC's
    /// [`CONTACT_DAMPING`] unless a scenario changes it).
    pub ground_damping: f64,
    /// The Hunt–Crossley damping per unit mass and depth `D_c` of the sphere–sphere contacts,
    /// 1/(m·s): SPEC's [`CONTACT_DAMPING`] (their stiffness is SPEC's [`CONTACT_STIFFNESS`];
    /// no scenario changes either).
    pub pair_damping: f64,
    /// The loss's weights.
    pub weights: LossWeights,
    /// Friction coefficient `mu` (the same in every lane).
    pub friction: L,
    /// Whether the ground is there.
    pub ground: bool,
    /// Whether the spheres touch one another.
    pub sphere_contact: bool,
    /// The posture controller's gains (RIGID 14), or `None` for SPEC's open-loop CPG.
    pub posture: Option<PostureGains>,
    /// The traction controller's parameters (RIGID 16), or `None` for the CPG's foot paths
    /// (its robots carry its constants: [`RigidRobot::in_world`]).
    pub traction: Option<TractionParams>,
}

/// The gains of the posture controller (RIGID 14): leg `i`'s body-frame foot target rises by
/// `stiffness·h_i + damping·dh_i/dt`, with `h_i` its hip's height above the body centre
/// along the slope normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PostureGains {
    /// `k_h`, dimensionless ([`POSTURE_STIFFNESS`]).
    pub stiffness: f64,
    /// `k_d`, s ([`POSTURE_DAMPING`]).
    pub damping: f64,
}

impl PostureGains {
    /// The gains of docs/RIGID.md §14.
    pub const DEFAULT: PostureGains = PostureGains { stiffness: POSTURE_STIFFNESS, damping: POSTURE_DAMPING };
}

impl RigidWorld<f64> {
    /// The rigid model of a scenario: its gravity on its slope, its force cap, friction
    /// coefficient and mass budget (`friction_time` is SPEC's friction and does not apply).
    pub fn of(scenario: &Scenario) -> Self {
        let alpha = scenario.slope_angle();
        let mut world = Self::new(gravity_on_slope(scenario.gravity, alpha), scenario.force_cap);
        (world.sin_slope, world.cos_slope) = (alpha.sin(), alpha.cos());
        world.friction = scenario.mu;
        world.budget = scenario.budget();
        (world.kp, world.kd, world.h_ref, world.cpg_frequency) = (scenario.kp, scenario.kd, scenario.h_ref, scenario.cpg_frequency);
        (world.ground_stiffness, world.ground_damping) = (scenario.contact_stiffness, scenario.contact_damping);
        world.weights = scenario.loss_weights();
        match scenario.controller {
            Controller::Cpg => {}
            Controller::Posture => world.posture = Some(PostureGains::DEFAULT),
            Controller::Traction => world.traction = Some(TractionParams::DEFAULT),
        }
        world
    }
    /// The rigid model with any gravity vector, on SPEC's slope (for the foot paths) with
    /// SPEC's friction coefficient and mass budget.
    pub fn new(gravity: Vec3f, force_cap: f64) -> Self {
        Self {
            gravity,
            force_cap,
            sin_slope: SLOPE_ANGLE.sin(),
            cos_slope: SLOPE_ANGLE.cos(),
            budget: MassBudget::SPEC,
            kp: KP,
            kd: KD,
            h_ref: H_REF,
            cpg_frequency: CPG_FREQUENCY,
            ground_stiffness: CONTACT_STIFFNESS,
            ground_damping: CONTACT_DAMPING,
            pair_damping: CONTACT_DAMPING,
            weights: LossWeights::SPEC,
            friction: FRICTION_COEFFICIENT,
            ground: true,
            sphere_contact: true,
            posture: None,
            traction: None,
        }
    }

    /// The same world in every lane of `L`.
    pub fn splat<L: Lanes>(&self) -> RigidWorld<L> {
        RigidWorld::gather(&vec![*self; L::WIDTH])
    }
}

impl<L: Lanes> RigidWorld<L> {
    /// The gains, reference height and CPG frequency its robots are built with: its `kp`,
    /// `kd`, `h_ref` and `cpg_frequency`.
    pub fn gains(&self) -> Gains {
        Gains { kp: self.kp, kd: self.kd, h_ref: self.h_ref, cpg_frequency: self.cpg_frequency }
    }
    /// Lane `k` holds `worlds[k]`'s gravity and force cap (`L::WIDTH` worlds, which agree in
    /// everything else).
    ///
    /// # Panics
    /// If the worlds differ in anything but gravity and force cap.
    pub fn gather(worlds: &[RigidWorld<f64>]) -> Self {
        assert_eq!(worlds.len(), L::WIDTH, "one world per lane");
        let w = worlds[0];
        for o in worlds {
            assert!(
                (o.kp, o.kd, o.h_ref, o.cpg_frequency, o.pair_damping, o.friction, o.ground, o.sphere_contact, o.posture, o.traction)
                    == (
                        w.kp,
                        w.kd,
                        w.h_ref,
                        w.cpg_frequency,
                        w.pair_damping,
                        w.friction,
                        w.ground,
                        w.sphere_contact,
                        w.posture,
                        w.traction
                    )
                    && (o.ground_stiffness, o.ground_damping, o.weights) == (w.ground_stiffness, w.ground_damping, w.weights)
                    && (o.sin_slope, o.cos_slope, o.budget) == (w.sin_slope, w.cos_slope, w.budget),
                "the lanes of one batch share everything but gravity and force cap"
            );
        }
        Self {
            gravity: Vec3::from_fn(|k| worlds[k].gravity),
            force_cap: L::from_fn(|k| worlds[k].force_cap),
            sin_slope: L::splat(w.sin_slope),
            cos_slope: L::splat(w.cos_slope),
            budget: w.budget,
            kp: w.kp,
            kd: w.kd,
            h_ref: w.h_ref,
            cpg_frequency: w.cpg_frequency,
            ground_stiffness: w.ground_stiffness,
            ground_damping: w.ground_damping,
            pair_damping: w.pair_damping,
            weights: w.weights,
            friction: L::splat(w.friction),
            ground: w.ground,
            sphere_contact: w.sphere_contact,
            posture: w.posture,
            traction: w.traction,
        }
    }
}

impl<T: Lanes> RigidRobot<T> {
    /// The same robot with `beta_i = 0` (for a world with `kd = 0`, energy tests).
    pub fn without_damping(mut self) -> Self {
        self.beta = [c(0.0); N_LEGS];
        self.gains.kd = 0.0;
        self.with_damping_terms()
    }
}

/// What one substep computed besides the new state (for the loss, metrics and tests).
#[derive(Debug, Clone, Copy)]
pub struct RigidRecord<T: Lanes> {
    /// Ground normal force of each sphere (0 when not in contact), N.
    pub ground_normal: [T; N_SPHERES],
    /// Ground friction force of each sphere (tangential), N.
    pub ground_friction: [Vec3<T>; N_SPHERES],
    /// Whether each sphere touched the ground (normal force > 0).
    pub in_contact: [T::Mask; N_SPHERES],
    /// The sum of the sphere–sphere contact forces on each sphere, N.
    pub pair_force: [Vec3<T>; N_SPHERES],
    /// The actuator force `F_i` on each leg (after the cap), N.
    pub actuator: [Vec3<T>; N_LEGS],
    /// `|F_i|`.
    pub actuator_norm: [T; N_LEGS],
    /// `|v_i|` at the start of the substep.
    pub leg_speed: [T; N_LEGS],
    /// The torque on the body about its centre, N·m.
    pub torque: Vec3<T>,
}

impl<T: Lanes> RigidRecord<T> {
    /// A record before its substep (no force, no contact).
    #[inline(always)]
    pub(crate) fn empty() -> Self {
        let z = c::<T>(0.0);
        Self {
            ground_normal: [z; N_SPHERES],
            ground_friction: [Vec3::zero(); N_SPHERES],
            in_contact: [never::<T>(); N_SPHERES],
            pair_force: [Vec3::zero(); N_SPHERES],
            actuator: [Vec3::zero(); N_LEGS],
            actuator_norm: [z; N_LEGS],
            leg_speed: [z; N_LEGS],
            torque: Vec3::zero(),
        }
    }
    /// `sum_i |F_i|·|v_i|` (SPEC 8's `E` integrand).
    #[inline(always)]
    pub fn power(&self) -> T {
        let mut p = c::<T>(0.0);
        for i in 0..N_LEGS {
            p += self.actuator_norm[i] * self.leg_speed[i];
        }
        p
    }
}

/// SPEC 6's normal force `fn = m·pen·(K_c - D_c·vz)` of a sphere on the ground (0 unless
/// `pen > 0` and `fn > 0`), and where it touches.
#[inline(always)]
fn ground_normal<T: Lanes>(world: &RigidWorld<T>, m: T, r: T, p: Vec3<T>, v: Vec3<T>) -> (T, T::Mask) {
    let zero = c::<T>(0.0);
    if !world.ground {
        return (zero, never::<T>());
    }
    let pen = r - p.z;
    let below = T::not(pen.le(zero));
    if !T::any(below) {
        return (zero, below);
    }
    let f = m * pen * (c::<T>(world.ground_stiffness) - v.z * world.ground_damping);
    let touching = T::and(below, T::not(f.le(zero)));
    (T::select(touching, f, zero), touching)
}

/// Linearly implicit regularised Coulomb friction (RIGID 5). `vt` is the contact point's
/// tangential velocity, `push` the tangential acceleration of the contact point from every
/// other force, `mobility` the tangential acceleration per newton of friction. Returns the
/// friction force `f = -k·vt'` with `k = mu·fn/sqrt(|vt|² + v_eps²)` and
/// `vt' = (vt + h·push)/(1 + h·k·mobility)`, limited to `|f| <= mu·fn`.
#[inline(always)]
fn friction<T: Lanes>(world: &RigidWorld<T>, normal: T, vt: Vec3<T>, push: Vec3<T>, mobility: T) -> (Vec3<T>, FrictionTrace<T>) {
    let zero = c::<T>(0.0);
    let limit = normal * world.friction;
    let root = (vt.x * vt.x + vt.y * vt.y + c::<T>(FRICTION_SPEED * FRICTION_SPEED)).sqrt();
    let k = limit / root;
    let denom = c::<T>(1.0) + k * mobility * H;
    let fx = -(k * (vt.x + push.x * H)) / denom;
    let fy = -(k * (vt.y + push.y * H)) / denom;
    let f2 = fx * fx + fy * fy;
    let clamped = f2.gt(limit * limit);
    let mut trace = FrictionTrace { limit, root, k, denom, fx, fy, clamped, length: zero };
    if !T::any(clamped) {
        return (Vec3::new(fx, fy, zero), trace);
    }
    let length = f2.sqrt();
    let s = limit / length;
    trace.length = T::select(clamped, length, zero);
    (Vec3::new(T::select(clamped, fx * s, fx), T::select(clamped, fy * s, fy), zero), trace)
}

/// The intermediates of one [`friction`] call that its adjoint needs (RIGID 9).
#[derive(Debug, Clone, Copy)]
pub(crate) struct FrictionTrace<T: Lanes> {
    /// `mu·fn`.
    pub(crate) limit: T,
    /// `sqrt(|vt|² + v_eps²)`.
    pub(crate) root: T,
    /// `k = mu·fn/root`.
    pub(crate) k: T,
    /// `1 + h·k·mobility`.
    pub(crate) denom: T,
    /// The unclamped friction `-k·vt'`.
    pub(crate) fx: T,
    /// Its `y` component.
    pub(crate) fy: T,
    /// Whether the cone clamp bound.
    pub(crate) clamped: T::Mask,
    /// `|(fx, fy)|` where clamped (0 elsewhere).
    pub(crate) length: T,
}

impl<T: Lanes> FrictionTrace<T> {
    #[inline(always)]
    fn none() -> Self {
        let z = c::<T>(0.0);
        Self { limit: z, root: z, k: z, denom: z, fx: z, fy: z, clamped: never::<T>(), length: z }
    }
}

/// The intermediates of one [`cap_force`] call: the uncapped force, its length, the cap and
/// whether it bound.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CapTrace<T: Lanes> {
    /// The force before the cap.
    pub(crate) uncapped: Vec3<T>,
    /// Its length (SPEC's guarded norm).
    pub(crate) norm: T,
    /// Whether `|F| > a_max·m` (then the force is scaled to length `a_max·m`).
    pub(crate) capped: T::Mask,
}

impl<T: Lanes> PairTrace<T> {
    /// No contact.
    #[inline(always)]
    fn none() -> Self {
        let z = c::<T>(0.0);
        Self { active: never::<T>(), n: Vec3::zero(), dist: z, pen: z, vn: z, den: z, damping: z, f: z }
    }
}

impl<T: Lanes> CapTrace<T> {
    /// A cap not reached.
    #[inline(always)]
    fn none() -> Self {
        Self { uncapped: Vec3::zero(), norm: c::<T>(0.0), capped: never::<T>() }
    }
}

impl<T: Lanes> LegTrace<T> {
    /// A leg before its substep.
    #[inline(always)]
    fn none() -> Self {
        let z = c::<T>(0.0);
        Self {
            sin_psi: z,
            cos_psi: z,
            offset: Vec3::zero(),
            offset_rate: Vec3::zero(),
            arm: Vec3::zero(),
            numerator: Vec3::zero(),
            other0: Vec3::zero(),
            other: Vec3::zero(),
            mobility: z,
            push: Vec3::zero(),
            friction: FrictionTrace::none(),
            cap0: CapTrace::none(),
            actuator0: Vec3::zero(),
            lever: Vec3::zero(),
            cap1: CapTrace::none(),
        }
    }
}

impl<T: Lanes> SubstepTrace<T> {
    /// A trace before its substep (every intermediate zero, no branch taken).
    #[inline(always)]
    pub(crate) fn empty() -> Self {
        let z = c::<T>(0.0);
        Self {
            pairs: [PairTrace::none(); 10],
            legs: [LegTrace::none(); N_LEGS],
            matrix: [[z; 3]; 3],
            solved: Vec3::zero(),
            delta_omega: Vec3::zero(),
            body_force0: Vec3::zero(),
            body_friction: FrictionTrace::none(),
            exp: ExpTrace { y: z, series: never::<T>(), cos_t: z, sinc: z, p: [z; 4], n: z },
        }
    }
}

/// One sphere pair's contact in one substep (RIGID 4), for the adjoint.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PairTrace<T: Lanes> {
    /// Whether the pair exerted a force (distance above eps, penetrating, force positive).
    pub(crate) active: T::Mask,
    /// `n = d/dist`.
    pub(crate) n: Vec3<T>,
    /// `dist = |p_a - p_b|`.
    pub(crate) dist: T,
    /// `pen = r_a + r_b - dist`.
    pub(crate) pen: T,
    /// `vn = (v_a - v_b)·n`.
    pub(crate) vn: T,
    /// `pen/delta + 1`.
    pub(crate) den: T,
    /// `c = D_c·pen/den`.
    pub(crate) damping: T,
    /// `f = m_ab·(K_c·pen - c·vn)`.
    pub(crate) f: T,
}

/// One leg's intermediates in one substep (RIGID 3, 5, 6), for the adjoint.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LegTrace<T: Lanes> {
    /// `sin(psi_i)`.
    pub(crate) sin_psi: T,
    /// `cos(psi_i)`.
    pub(crate) cos_psi: T,
    /// The body-frame offset `o_i`.
    pub(crate) offset: Vec3<T>,
    /// `do_i`.
    pub(crate) offset_rate: Vec3<T>,
    /// The arm `a_i = R(q)·o_i`.
    pub(crate) arm: Vec3<T>,
    /// The PD numerator `N_i`.
    pub(crate) numerator: Vec3<T>,
    /// `G0_i`: weight, sphere contacts, ground normal.
    pub(crate) other0: Vec3<T>,
    /// `G_i = G0_i + f_i`.
    pub(crate) other: Vec3<T>,
    /// `1/(m_i·(1 + beta_i))` (where in contact).
    pub(crate) mobility: T,
    /// `(N_i + G0_i)·mobility` (where in contact).
    pub(crate) push: Vec3<T>,
    /// The leg's friction solve (where in contact).
    pub(crate) friction: FrictionTrace<T>,
    /// The first cap, of `(N_i - beta_i·G_i)/(1 + beta_i)`.
    pub(crate) cap0: CapTrace<T>,
    /// `F_i^0`, after the first cap.
    pub(crate) actuator0: Vec3<T>,
    /// `l_i = p_i - p_b`.
    pub(crate) lever: Vec3<T>,
    /// The second cap, of `F_i^0 + kappa_i·(delta_omega × a_i)`.
    pub(crate) cap1: CapTrace<T>,
}

/// The quaternion step's intermediates ([`exp_step`]), for the adjoint.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ExpTrace<T: Lanes> {
    /// `y = (|omega|·h/2)²`.
    pub(crate) y: T,
    /// Whether the Taylor series was taken (`y < EXP_SERIES_BELOW`).
    pub(crate) series: T::Mask,
    /// `cos(sqrt y)`.
    pub(crate) cos_t: T,
    /// `sin(sqrt y)/sqrt y`.
    pub(crate) sinc: T,
    /// The unnormalised product `exp(omega·h/2) ⊗ q`.
    pub(crate) p: Quat<T>,
    /// Its length.
    pub(crate) n: T,
}

/// Everything one substep computed that its hand-written adjoint needs ([`adjoint`]); the
/// forward pass fills it and drops it, the reverse pass replays each substep into one.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SubstepTrace<T: Lanes> {
    /// The ten pair contacts, in [`PAIRS`] order.
    pub(crate) pairs: [PairTrace<T>; 10],
    /// The four legs.
    pub(crate) legs: [LegTrace<T>; N_LEGS],
    /// `I_b·1 + h·D`.
    pub(crate) matrix: [[T; 3]; 3],
    /// `(I_b·1 + h·D)⁻¹·tau^0` (then `delta_omega` is this times `h`).
    pub(crate) solved: Vec3<T>,
    /// `delta_omega`.
    pub(crate) delta_omega: Vec3<T>,
    /// The body's force before its friction.
    pub(crate) body_force0: Vec3<T>,
    /// The body's friction solve (where in contact).
    pub(crate) body_friction: FrictionTrace<T>,
    /// The quaternion step.
    pub(crate) exp: ExpTrace<T>,
}

/// One substep `q_s -> q_(s+1)` of the rigid model (RIGID 3–6): every force from the start
/// state, then semi-implicit Euler and the quaternion's exponential step. Always inlined: the
/// lanes' caller is compiled with the CPU's vector instructions, and a substep compiled apart
/// from it would call each of them as a function (docs/PERFORMANCE.md, "Both models").
#[inline(always)]
pub fn substep<T: Lanes>(robot: &RigidRobot<T>, world: &RigidWorld<T>, s: usize, q: &RigidState<T>) -> (RigidState<T>, RigidRecord<T>) {
    let (next, record, _, _) = substep_traced(robot, world, s, q);
    (next, record)
}

/// [`substep`], with the intermediates its adjoint needs (the same operations: the same bits),
/// in a trace of its own.
#[inline(always)]
pub(crate) fn substep_traced<T: Lanes>(
    robot: &RigidRobot<T>,
    world: &RigidWorld<T>,
    s: usize,
    q: &RigidState<T>,
) -> (RigidState<T>, RigidRecord<T>, SubstepTrace<T>, TractionTrace<T>) {
    let (mut next, mut record, mut trace, mut traction) = (*q, RigidRecord::empty(), SubstepTrace::empty(), TractionTrace::empty());
    substep_in_place(robot, world, s, q, &mut next, &mut record, &mut trace, &mut traction);
    (next, record, trace, traction)
}

/// [`substep`], writing the new state into `next`, the record into `record` and the
/// intermediates its adjoint needs into `trace` (the traction controller's into `traction`,
/// where it drives the robot), each in place (every field of each, so buffers
/// reused from substep to substep hold this substep's alone): the rollouts' and the reverse
/// pass's form. Built apart and moved into place, the trace was copied twice a substep (about
/// 10% of the gradient's instructions, callgrind); built by value and returned, the record
/// (about 2 KB in lanes) was copied in up to three `memcpy` calls a substep (12% of the rigid
/// lanes' forward instructions). The traction controller's trace is a buffer apart from
/// `trace`: where the lanes do not inline the controller ([`Lanes::INLINE_LARGE`]) it is
/// written by a call, and a reference into `trace` held by a call lets all of `trace` escape,
/// so that a forward pass that drops it can no longer skip its stores, whatever the
/// controller (a field of `trace`, it cost 10% of `grad --json`'s instructions under the CPG).
///
/// Each branch of the model is a mask (RIGID 10): its work is done where any lane needs it
/// (with one lane: where the branch is taken) and kept by a select where the mask holds, so a
/// lane's numbers are those of the scalar engine whatever its neighbours hold.
// The state in and out, and the three buffers it writes.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn substep_in_place<T: Lanes>(
    robot: &RigidRobot<T>,
    world: &RigidWorld<T>,
    s: usize,
    q: &RigidState<T>,
    next: &mut RigidState<T>,
    record: &mut RigidRecord<T>,
    trace: &mut SubstepTrace<T>,
    traction_trace: &mut TractionTrace<T>,
) {
    debug_assert_eq!(world.kd, robot.gains.kd, "the robot's damping terms are the world's");
    let zero = c::<T>(0.0);
    let pairs = &mut trace.pairs;
    // Element by element: an array expression would be built apart and copied in.
    for p in pairs.iter_mut() {
        *p = PairTrace::none();
    }
    let RigidRecord {
        ground_normal: ground_n,
        ground_friction: ground_f,
        in_contact,
        pair_force,
        actuator,
        actuator_norm,
        leg_speed,
        torque,
    } = record;
    let g = world.gravity;
    // RIGID 4: sphere–sphere contact.
    for f in pair_force.iter_mut() {
        *f = Vec3::zero();
    }
    if world.sphere_contact {
        // One call a pair, each with its spheres known at compile time: a loop over the pairs
        // indexed the state at run time and was not unrolled (callgrind: 11 instructions a
        // pair on the differences alone).
        pair_contact::<0, T>(robot, world, q, pairs, pair_force);
        pair_contact::<1, T>(robot, world, q, pairs, pair_force);
        pair_contact::<2, T>(robot, world, q, pairs, pair_force);
        pair_contact::<3, T>(robot, world, q, pairs, pair_force);
        pair_contact::<4, T>(robot, world, q, pairs, pair_force);
        pair_contact::<5, T>(robot, world, q, pairs, pair_force);
        pair_contact::<6, T>(robot, world, q, pairs, pair_force);
        pair_contact::<7, T>(robot, world, q, pairs, pair_force);
        pair_contact::<8, T>(robot, world, q, pairs, pair_force);
        pair_contact::<9, T>(robot, world, q, pairs, pair_force);
    }
    // RIGID 5: ground normal forces (SPEC 6's law, at the lowest point of each sphere).
    for j in 0..N_SPHERES {
        let (f, touching) = ground_normal(world, robot.mass[j], robot.radius[j], q.pos[j], q.vel[j]);
        ground_n[j] = f;
        in_contact[j] = touching;
        ground_f[j] = Vec3::zero();
    }
    // RIGID 3: actuators, body-frame CPG targets.
    let omega = robot.gains.omega();
    let clock = cpg_clock(s, omega);
    let (sin_a, cos_a) = (world.sin_slope, world.cos_slope);
    let a_amp = robot.stride_amplitude;
    let mut other = [Vec3::<T>::zero(); N_LEGS];
    let mut arms = [Vec3::<T>::zero(); N_LEGS];
    let mut explicit_torque = Vec3::<T>::zero();
    let mut damping = [[zero; 3]; 3];
    let legs = &mut trace.legs;
    // The loop below writes every field of each leg's trace but those of its friction solve,
    // which it writes only where some lane touches: those are reset here (the whole trace
    // reset was a `memset` a leg, 6% of the gradient's instructions).
    for leg in legs.iter_mut() {
        (leg.mobility, leg.push, leg.friction) = (zero, Vec3::zero(), FrictionTrace::none());
    }
    // RIGID 16: the traction controller's targets, from every leg at once.
    let traction = match &robot.traction {
        Some(tr) => Some(traction::targets(robot, tr, world, s, q, traction_trace)),
        None => None,
    };
    for i in 0..N_LEGS {
        let j = 1 + i;
        let (target, target_vel, arm, sin_psi, cos_psi, offset, offset_rate);
        if let Some(t) = &traction {
            (target, target_vel, arm) = t[i];
            (sin_psi, cos_psi, offset, offset_rate) = (zero, zero, Vec3::zero(), Vec3::zero());
        } else {
            (sin_psi, cos_psi) = cpg_angle(robot.sin_phase[i], robot.cos_phase[i], clock);
            let mut o = Vec3::new(
                robot.stance_half_length * LEG_SIGN_X[i] + a_amp * sin_a * sin_psi,
                robot.stance_half_width * LEG_SIGN_Y[i],
                robot.radius[j] - c::<T>(robot.gains.h_ref) + a_amp * cos_a * cos_psi,
            );
            if let Some(gains) = world.posture {
                // RIGID 14: the levelling reflex, from the hip's rise h_i and its rate
                let (rise, rise_rate) = hip_rise(robot, i, &q.quat, q.omega);
                o.z += rise * gains.stiffness + rise_rate * gains.damping;
            }
            offset = o;
            offset_rate = Vec3::new(a_amp * (sin_a * omega) * cos_psi, zero, -(a_amp * (cos_a * omega) * sin_psi));
            arm = rotate(&q.quat, offset);
            target = q.pos[BODY] + arm;
            target_vel = q.vel[BODY] + cross(q.omega, arm) + rotate(&q.quat, offset_rate);
        }
        let numerator = (target - q.pos[j]).scale(world.kp) + (target_vel - q.vel[j]).scale(world.kd);
        let beta = robot.beta[i];
        let one_plus_beta = robot.one_plus_beta[i];
        let other0 = g * robot.mass[j] + pair_force[j] + Vec3::new(zero, zero, ground_n[j]);
        let leg = &mut legs[i];
        let touching = in_contact[j];
        if T::any(touching) {
            let mobility = robot.mobility[i];
            let push = (numerator + other0) * mobility;
            let (f, trace) = friction(world, ground_n[j], q.vel[j], push, mobility);
            ground_f[j] = f.select(touching, Vec3::zero());
            (leg.mobility, leg.push, leg.friction) = (mobility, push, trace);
        }
        other[i] = other0 + ground_f[j];
        let (f, _, cap0) = cap_force(robot, world, j, (numerator - other[i] * beta) / one_plus_beta);
        actuator[i] = f;
        leg_speed[i] = q.vel[j].norm();
        (leg.sin_psi, leg.cos_psi, leg.offset, leg.offset_rate, leg.arm) = (sin_psi, cos_psi, offset, offset_rate, arm);
        (leg.numerator, leg.other0, leg.other, leg.cap0, leg.actuator0) = (numerator, other0, other[i], cap0, f);
        arms[i] = arm;
        let lever = q.pos[j] - q.pos[BODY];
        explicit_torque += cross(lever, -actuator[i]);
        // D += kappa·((l·a)·1 - a·lᵀ): the torque's derivative in omega is -D (RIGID 6)
        leg.lever = lever;
        let la = lever.dot(arm);
        let (ar, lr) = ([arm.x, arm.y, arm.z], [lever.x, lever.y, lever.z]);
        for r in 0..3 {
            for k in 0..3 {
                let diag = if r == k { la } else { zero };
                damping[r][k] += (diag - ar[r] * lr[k]) * robot.kappa[i];
            }
        }
    }
    // RIGID 6: the actuators' damping taken at the new angular velocity, linearised:
    // delta_omega = h·(I_b·1 + h·D)^-1·torque, and each leg's damping force follows it,
    // F_i <- cap(F_i + kappa_i·(delta_omega × a_i)), so action and reaction stay equal.
    let mut m = damping;
    for r in 0..3 {
        for k in 0..3 {
            m[r][k] = m[r][k] * H;
        }
        m[r][r] += robot.inertia;
    }
    let solved = solve3(&m, explicit_torque);
    let delta_omega = solved.scale(H);
    let mut body_force = g * robot.mass[BODY] + pair_force[BODY] + Vec3::new(zero, zero, ground_n[BODY]);
    *torque = Vec3::zero();
    let mut leg_total = [Vec3::<T>::zero(); N_LEGS];
    for i in 0..N_LEGS {
        let j = 1 + i;
        let (f, norm, cap1) = cap_force(robot, world, j, actuator[i] + cross(delta_omega, arms[i]) * robot.kappa[i]);
        legs[i].cap1 = cap1;
        actuator[i] = f;
        actuator_norm[i] = norm;
        leg_total[i] = f + other[i];
        body_force -= f;
        *torque += cross(q.pos[j] - q.pos[BODY], -f);
    }
    // RIGID 5: the body's friction, at its centre (the body skids, it does not roll).
    let body_force0 = body_force;
    let body_friction = &mut trace.body_friction;
    *body_friction = FrictionTrace::none();
    let touching = in_contact[BODY];
    if T::any(touching) {
        let push = body_force * robot.inv_mass[BODY];
        let (f, trace) = friction(world, ground_n[BODY], q.vel[BODY], push, robot.inv_mass[BODY]);
        *body_friction = trace;
        ground_f[BODY] = f.select(touching, Vec3::zero());
        add_vec_where(touching, &mut body_force, f);
    }
    // RIGID 6: semi-implicit Euler, then the exponential map for the orientation.
    for i in 0..N_LEGS {
        let j = 1 + i;
        next.vel[j] = q.vel[j] + (leg_total[i] * robot.inv_mass[j]).scale(H);
        next.pos[j] = q.pos[j] + next.vel[j].scale(H);
    }
    next.vel[BODY] = q.vel[BODY] + (body_force * robot.inv_mass[BODY]).scale(H);
    next.pos[BODY] = q.pos[BODY] + next.vel[BODY].scale(H);
    next.omega = q.omega + (*torque * robot.inv_inertia).scale(H);
    let exp;
    (next.quat, exp) = exp_step_traced(&q.quat, next.omega);
    (trace.matrix, trace.solved, trace.delta_omega, trace.body_force0, trace.exp) = (m, solved, delta_omega, body_force0, exp);
}

/// RIGID 4: the contact of pair `PAIR` of [`PAIRS`], added to `pair_force` of its spheres where
/// it acts, its trace written to `pairs[PAIR]` (left as no contact where no lane touches).
#[inline(always)]
fn pair_contact<const PAIR: usize, T: Lanes>(
    robot: &RigidRobot<T>,
    world: &RigidWorld<T>,
    q: &RigidState<T>,
    pairs: &mut [PairTrace<T>; 10],
    pair_force: &mut [Vec3<T>; N_SPHERES],
) {
    let zero = c::<T>(0.0);
    let (a, b) = PAIRS[PAIR];
    let d = q.pos[a] - q.pos[b];
    let d2 = d.dot(d);
    // Coincident centres have no contact normal: no force, and no derivative (never
    // sqrt(0) or 0/0). Any other distance gives the smooth penalty below.
    let apart = T::not(d2.le(c::<T>(PAIR_DISTANCE_EPS * PAIR_DISTANCE_EPS)));
    // Where `d2 >= reach_clear` the pair is apart (`pen <= 0` below), so a batch with no lane
    // nearer skips the root: the same bits, one root fewer (most pairs, most substeps). A NaN
    // anywhere counts as near.
    let near = T::not(robot.reach_clear[PAIR].le(d2));
    if !T::any(T::and(apart, near)) {
        return;
    }
    let dist = d2.sqrt();
    let pen = robot.reach[PAIR] - dist;
    let touching = T::and(apart, T::not(pen.le(zero)));
    if !T::any(touching) {
        return;
    }
    let n = d / dist;
    let vn = (q.vel[a] - q.vel[b]).dot(n);
    let den = pen * (1.0 / PAIR_DAMPING_DEPTH) + c::<T>(1.0);
    let damping = pen * world.pair_damping / den;
    let f = robot.reduced[PAIR] * (pen * CONTACT_STIFFNESS - damping * vn);
    let active = T::and(touching, T::not(f.le(zero)));
    if !T::any(active) {
        return;
    }
    pairs[PAIR] = PairTrace { active, n, dist, pen, vn, den, damping, f };
    pair_force[a] = (pair_force[a] + n * f).select(active, pair_force[a]);
    pair_force[b] = (pair_force[b] - n * f).select(active, pair_force[b]);
}

/// The posture controller's input for leg `i` (RIGID 14): its hip's height `h_i = (R(q)·hip_i)_z`
/// above the body centre along the slope normal, and its rate `dh_i/dt = (omega × R(q)·hip_i)_z`,
/// with `hip_i = (sx_i·s_x, sy_i·s_y, 0)`.
#[inline(always)]
pub(crate) fn hip_rise<T: Lanes>(robot: &RigidRobot<T>, i: usize, quat: &Quat<T>, omega: Vec3<T>) -> (T, T) {
    let u = rotate(quat, hip(robot, i));
    (u.z, omega.x * u.y - omega.y * u.x)
}

/// Hip `i` in the body frame, `(sx_i·s_x, sy_i·s_y, 0)` (RIGID 3).
#[inline(always)]
pub(crate) fn hip<T: Lanes>(robot: &RigidRobot<T>, i: usize) -> Vec3<T> {
    Vec3::new(robot.stance_half_length * LEG_SIGN_X[i], robot.stance_half_width * LEG_SIGN_Y[i], c::<T>(0.0))
}

/// SPEC 5.3's cap on leg sphere `j`: `F <- F·(a_max·m/|F|)` when `|F| > a_max·m`; with `|F|`
/// (after the cap) and the trace of the call.
#[inline(always)]
fn cap_force<T: Lanes>(robot: &RigidRobot<T>, world: &RigidWorld<T>, j: usize, f: Vec3<T>) -> (Vec3<T>, T, CapTrace<T>) {
    let norm = f.norm();
    let cap = robot.mass[j] * world.force_cap;
    let capped = norm.gt(cap);
    let trace = CapTrace { uncapped: f, norm, capped };
    if !T::any(capped) {
        return (f, norm, trace);
    }
    ((f * (cap / norm)).select(capped, f), T::select(capped, cap, norm), trace)
}

/// `m⁻¹·b` for a 3×3 matrix `m` (rows), by cofactors (Cramer's rule).
#[inline(always)]
pub fn solve3<T: Lanes>(m: &[[T; 3]; 3], b: Vec3<T>) -> Vec3<T> {
    let c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    let c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    let c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    let det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
    let inv = c::<T>(1.0) / det;
    // adjugate (transpose of the cofactors) times b
    let c10 = m[0][2] * m[2][1] - m[0][1] * m[2][2];
    let c11 = m[0][0] * m[2][2] - m[0][2] * m[2][0];
    let c12 = m[0][1] * m[2][0] - m[0][0] * m[2][1];
    let c20 = m[0][1] * m[1][2] - m[0][2] * m[1][1];
    let c21 = m[0][2] * m[1][0] - m[0][0] * m[1][2];
    let c22 = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    Vec3::new(
        (c00 * b.x + c10 * b.y + c20 * b.z) * inv,
        (c01 * b.x + c11 * b.y + c21 * b.z) * inv,
        (c02 * b.x + c12 * b.y + c22 * b.z) * inv,
    )
}

/// `normalise(exp(omega·h/2) ⊗ q)` (RIGID 6): the rotation by the angle `|omega|·h` about
/// `omega`, applied in the world frame; `sin(|omega|h/2)/|omega|` by its series near zero, so
/// the derivative never takes `sqrt(0)`.
#[inline(always)]
pub fn exp_step<T: Lanes>(q: &Quat<T>, omega: Vec3<T>) -> Quat<T> {
    exp_step_traced(q, omega).0
}

/// [`exp_step`] with its intermediates.
#[inline(always)]
pub(crate) fn exp_step_traced<T: Lanes>(q: &Quat<T>, omega: Vec3<T>) -> (Quat<T>, ExpTrace<T>) {
    let half = 0.5 * H;
    let y = omega.dot(omega) * (half * half);
    let series = c::<T>(EXP_SERIES_BELOW).gt(y);
    let (mut cos_t, mut sinc) = (c::<T>(0.0), c::<T>(0.0));
    if T::any(series) {
        let y2 = y * y;
        let y3 = y2 * y;
        cos_t = c::<T>(1.0) - y * 0.5 + y2 * (1.0 / 24.0) - y3 * (1.0 / 720.0);
        sinc = c::<T>(1.0) - y * (1.0 / 6.0) + y2 * (1.0 / 120.0) - y3 * (1.0 / 5040.0);
    }
    if T::any(T::not(series)) {
        let t = y.sqrt();
        cos_t = T::select(series, cos_t, t.cos());
        sinc = T::select(series, sinc, t.sin() / t);
    }
    let k = sinc * half;
    let (w, x, yy, z) = (cos_t, omega.x * k, omega.y * k, omega.z * k);
    let p = [
        w * q[0] - x * q[1] - yy * q[2] - z * q[3],
        w * q[1] + x * q[0] + yy * q[3] - z * q[2],
        w * q[2] - x * q[3] + yy * q[0] + z * q[1],
        w * q[3] + x * q[2] - yy * q[1] + z * q[0],
    ];
    let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]).sqrt();
    ([p[0] / n, p[1] / n, p[2] / n, p[3] / n], ExpTrace { y, series, cos_t, sinc, p, n })
}

/// The per-substep part of the loss (RIGID 7), already divided by `S`:
/// `(-lambda_h·z_CoM' + lambda_u·((z_b' - h_ref)² + l_tilt²·(1 - R_zz')) + lambda_v·vz_b'² +
/// lambda_E·P)/S` with the world's weights (SPEC's 0.3, 0.4, 0.1, 0.005), `'` the state after
/// the substep and `P` the power of the record.
#[inline(always)]
pub fn step_loss<T: Lanes>(
    robot: &RigidRobot<T>,
    world: &RigidWorld<T>,
    record: &RigidRecord<T>,
    next: &RigidState<T>,
    substeps: usize,
) -> (T, [T; 5]) {
    let terms = step_terms(robot, record, next);
    let w = world.weights;
    let loss = (-(terms[0] * w.height) + terms[1] * w.posture + terms[2] * w.bounce + terms[3] * w.energy) * (1.0 / substeps as f64);
    (loss, terms)
}

/// `[z_CoM', e² + l_tilt²·(1 - R_zz'), vz_b'², P, 1 - R_zz']` of one substep.
#[inline(always)]
fn step_terms<T: Lanes>(robot: &RigidRobot<T>, record: &RigidRecord<T>, next: &RigidState<T>) -> [T; 5] {
    let z = next.centre_of_mass(robot).z;
    let e = next.pos[BODY].z - c::<T>(robot.gains.h_ref);
    let tilt = c::<T>(1.0) - upright(&next.quat);
    let vz = next.vel[BODY].z;
    [z, e * e + tilt * (TILT_LENGTH * TILT_LENGTH), vz * vz, record.power(), tilt]
}

/// The loss terms of a rollout (RIGID 7): SPEC's five, with `e_b2` the extended posture error,
/// plus the mean tilt `1 - R_zz` on its own.
#[derive(Debug, Clone, Copy)]
pub struct RigidTerms<T> {
    /// SPEC 8's terms (`e_b2` includes the tilt).
    pub terms: LossTerms<T>,
    /// Mean of `1 - R_zz` over `q_1..q_S` (already inside `e_b2`, times `l_tilt²`).
    pub tilt: T,
    /// The final state `q_S`.
    pub last: RigidState<T>,
}

/// What watches a rigid rollout: called after every substep with its index `s`, its start
/// state `q_s`, its record and the state `q_(s+1)` it reached. A trait rather than a closure,
/// so that the lane engine's observers inline into the code compiled for its instruction set.
pub trait RigidObserver<T: Lanes> {
    /// Take in substep `s`.
    fn observe(&mut self, s: usize, q: &RigidState<T>, record: &RigidRecord<T>, next: &RigidState<T>);
}

/// A closure as an observer ([`rollout_with`]).
struct Closure<F>(F);

impl<T: Lanes, F: FnMut(usize, &RigidState<T>, &RigidRecord<T>, &RigidState<T>)> RigidObserver<T> for Closure<F> {
    #[inline(always)]
    fn observe(&mut self, s: usize, q: &RigidState<T>, record: &RigidRecord<T>, next: &RigidState<T>) {
        (self.0)(s, q, record, next)
    }
}

/// Run the rigid forward pass from `q0` over `substeps`, telling `observer` every substep;
/// the loss terms (RIGID 7).
#[inline(always)]
pub fn rollout<T: Lanes, O: RigidObserver<T>>(
    robot: &RigidRobot<T>,
    world: &RigidWorld<T>,
    q0: RigidState<T>,
    substeps: usize,
    observer: &mut O,
) -> RigidTerms<T> {
    let zero = c::<T>(0.0);
    let mut sums = [zero; 5];
    // Two states in turn, one record and one trace, each written in place: nothing is copied
    // from substep to substep.
    let (mut first, mut second) = (q0, q0);
    let (mut q, mut next) = (&mut first, &mut second);
    let mut record = RigidRecord::empty();
    let (mut trace, mut traction_trace) = (SubstepTrace::empty(), TractionTrace::empty());
    for s in 0..substeps {
        substep_in_place(robot, world, s, q, next, &mut record, &mut trace, &mut traction_trace);
        let t = step_terms(robot, &record, next);
        for k in 0..5 {
            sums[k] += t[k];
        }
        observer.observe(s, q, &record, next);
        std::mem::swap(&mut q, &mut next);
    }
    let q = *q;
    let n = 1.0 / substeps as f64;
    RigidTerms {
        terms: LossTerms {
            d_x: q.centre_of_mass(robot).x - q0.centre_of_mass(robot).x,
            z_bar: sums[0] * n,
            e_b2: sums[1] * n,
            vz2: sums[2] * n,
            energy: sums[3] * n,
        },
        tilt: sums[4] * n,
        last: q,
    }
}

/// [`rollout`], calling `observe(s, q_s, record_s, q_(s+1))` after every substep (for tests
/// and tools).
pub fn rollout_with<T: Lanes, F>(
    robot: &RigidRobot<T>,
    world: &RigidWorld<T>,
    q0: RigidState<T>,
    substeps: usize,
    observe: F,
) -> RigidTerms<T>
where
    F: FnMut(usize, &RigidState<T>, &RigidRecord<T>, &RigidState<T>),
{
    rollout(robot, world, q0, substeps, &mut Closure(observe))
}

/// The rigid loss of a physical design over any [`Real`], from SPEC's initial state: the
/// forward-mode oracle's entry point (dual numbers over this give the gradient).
///
/// # Panics
/// If the scenario is not the rigid model's.
pub fn loss_of_theta<T: Real>(theta: &[T; N_PARAMS], scenario: &Scenario) -> T {
    assert_rigid(scenario);
    let world = RigidWorld::of(scenario);
    let robot = RigidRobot::in_world(theta, &world);
    let q0 = RigidState::initial(&robot);
    rollout_with(&robot, &world.splat(), q0, scenario.substeps(), |_, _, _, _| {}).terms.loss(&world.weights)
}

/// The rigid loss of a raw design over any `num_dual` scalar (the reparameterisation of SPEC 3
/// in the scenario's bounds in front of [`loss_of_theta`]).
///
/// # Panics
/// If the scenario is not the rigid model's.
pub fn loss_of_raw<T: Scalar>(raw: &[T; N_PARAMS], scenario: &Scenario) -> T {
    loss_of_theta(&scenario.bounds.theta_of(raw), scenario)
}

/// SPEC 10's metrics of a rigid rollout (the same definitions and accumulator as SPEC's
/// model; the contact of substep `s` is the ground contact computed from `q_s`).
struct RigidMetrics<L: Lanes>(MetricsAccumulator<L>);

impl<L: Lanes> RigidObserver<L> for RigidMetrics<L> {
    #[inline(always)]
    fn observe(&mut self, _: usize, _: &RigidState<L>, record: &RigidRecord<L>, next: &RigidState<L>) {
        let n = &record.ground_normal;
        self.0.observe(&record.in_contact, &[n[1], n[2], n[3], n[4]], &next.pos);
    }
}

/// A rigid evaluation: the [`Evaluation`] every command shows, and the mean tilt.
#[derive(Debug, Clone, Copy)]
pub struct RigidEvaluation {
    /// Loss (RIGID 7), terms, metrics and masses.
    pub evaluation: Evaluation,
    /// Mean `1 - R_zz` over the substeps.
    pub tilt: f64,
    /// The final state.
    pub last: RigidState<f64>,
}

/// Evaluate a design under the rigid model (the scalar engine): loss, terms, metrics and the
/// mean tilt, no gradient.
///
/// # Panics
/// If the scenario is not the rigid model's.
pub fn evaluate_rigid(design: &Design, scenario: &Scenario) -> RigidEvaluation {
    let out = run::<Rigid>(Engine::Scalar, &[(*design, *scenario)], Want::EVALUATION).remove(0);
    RigidEvaluation { evaluation: out.evaluation(), tilt: out.extra.tilt, last: out.extra.last }
}

/// Panics unless the scenario is the rigid model's.
fn assert_rigid(scenario: &Scenario) {
    assert_eq!(scenario.model, Model::Rigid, "the rigid simulator was given a case of the {} model", scenario.model);
}

/// What only the rigid model computes for a case, besides [`Output`]'s common fields.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RigidExtra {
    /// Mean `1 - R_zz` over the substeps.
    tilt: f64,
    /// The final state.
    last: RigidState<f64>,
}

/// What a lane batch watches in its forward pass: the metrics, the states for the reverse
/// pass and trajectory frames, each where asked for.
struct Watch<L: Lanes> {
    metrics: Option<RigidMetrics<L>>,
    states: Option<Vec<RigidState<L>>>,
    frames: Option<(usize, Vec<Vec<crate::sim::trajectory::Frame>>)>,
}

impl<L: Lanes> RigidObserver<L> for Watch<L> {
    #[inline(always)]
    fn observe(&mut self, s: usize, q: &RigidState<L>, record: &RigidRecord<L>, next: &RigidState<L>) {
        if let Some(m) = &mut self.metrics {
            m.observe(s, q, record, next);
        }
        if let Some(states) = &mut self.states {
            states.push(*next);
        }
        if let Some((stride, lanes)) = &mut self.frames {
            if s.is_multiple_of(*stride) {
                let zero = c::<L>(0.0);
                let contact: [Vec3<L>; N_SPHERES] =
                    std::array::from_fn(|j| record.ground_friction[j] + Vec3::new(zero, zero, record.ground_normal[j]));
                for (k, frames) in lanes.iter_mut().enumerate() {
                    frames.push(crate::sim::trajectory::Frame {
                        substep: s,
                        time: s as f64 * H,
                        pos: q.pos.map(|p| p.lane(k)),
                        vel: q.vel.map(|v| v.lane(k)),
                        actuator_force: record.actuator.map(|a| a.lane(k)),
                        contact_force: contact.map(|f| f.lane(k)),
                    });
                }
            }
        }
    }
}

/// The rigid model, as the lane batch its [`Simulator`](crate::sim::Simulator) runs
/// ([`Model::simulator`]; the same bits on either engine).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rigid;

/// What the lanes of one batch share: the horizon, the controller, the world (slope,
/// friction coefficient, mass budget, gains) and the bounds; gravity and force cap are per lane.
type Shared = (usize, Controller, [u64; crate::limits::WorldField::ALL.len()], [u64; 2 * crate::model::design::N_MORPHOLOGY]);

impl LaneBatch for Rigid {
    const MODEL: Model = Model::Rigid;
    type Extra = RigidExtra;
    type Shared = Shared;
    /// The key of [`Shared`] of one case.
    fn shared(case: &Case) -> Shared {
        (case.1.steps, case.1.controller, case.1.world_bits(), case.1.bounds_bits())
    }
    /// Run up to `L::WIDTH` rigid cases that share the horizon, the controller and the world in
    /// lockstep (a short chunk is padded with copies of its first case, whose outputs are
    /// dropped): each lane has its own design, gravity and force cap.
    #[inline(always)]
    fn run_chunk<L: Lanes>(chunk: &[Case], want: Want) -> Vec<Output<RigidExtra>> {
        let case = |k: usize| if k < chunk.len() { &chunk[k] } else { &chunk[0] };
        for (_, s) in chunk {
            assert_rigid(s);
        }
        Self::assert_one_batch::<L>(chunk);
        let thetas: Vec<[f64; N_PARAMS]> = (0..L::WIDTH).map(|k| case(k).0.theta(&case(k).1.bounds)).collect();
        let theta: [L; N_PARAMS] = std::array::from_fn(|j| L::from_fn(|k| thetas[k][j]));
        let worlds: Vec<RigidWorld<f64>> = (0..L::WIDTH).map(|k| RigidWorld::of(&case(k).1)).collect();
        let world = RigidWorld::<L>::gather(&worlds);
        let robot = RigidRobot::<L>::in_world(&theta, &world);
        let substeps = chunk[0].1.substeps();
        let q0 = RigidState::initial(&robot);
        // `if`s, not `Option::then` or `map`, around lane code: a closure would be compiled
        // outside this function, for the baseline CPU rather than the lanes' instruction set.
        let mut watch = Watch {
            metrics: if want.metrics { Some(RigidMetrics(MetricsAccumulator::new(&robot.radius, &q0.pos))) } else { None },
            states: if want.gradient {
                let mut states = Vec::with_capacity(substeps + 1);
                states.push(q0);
                Some(states)
            } else {
                None
            },
            frames: want.frames.map(|stride| (stride.max(1), vec![Vec::new(); L::WIDTH])),
        };
        let t = rollout(&robot, &world, q0, substeps, &mut watch);
        let mut gradients = None;
        if let Some(states) = &watch.states {
            gradients = Some(adjoint::reverse_lanes(&robot, &world, states, &thetas));
        }
        let mut frames = watch.frames.map(|f| f.1).unwrap_or_default().into_iter();
        (0..chunk.len())
            .map(|k| Output {
                terms: t.terms.lane(k),
                metrics: watch.metrics.as_ref().map(|m| m.0.finish(k)),
                gradient: gradients.as_ref().map(|g| {
                    let d = case(k).1.bounds.dtheta_du(&case(k).0.raw);
                    Gradient { raw: std::array::from_fn(|j| g[k][j] * d[j]), theta: g[k] }
                }),
                radius: robot.radius.map(|r| r.lane(k)),
                mass: robot.mass.map(|m| m.lane(k)),
                frames: frames.next().unwrap_or_default(),
                weights: case(k).1.loss_weights(),
                extra: RigidExtra { tilt: t.tilt.lane(k), last: t.last.lane(k) },
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::lane_batch;
    use crate::simd::{at_width, WithLanes, WIDTHS};

    /// Every number a run gives, as bits.
    fn bits(o: &Output<RigidExtra>) -> Vec<u64> {
        let t = &o.terms;
        let mut v = vec![t.d_x, t.z_bar, t.e_b2, t.vz2, t.energy, o.extra.tilt];
        v.extend(o.extra.last.to_array());
        v.extend(o.mass);
        if let Some(m) = &o.metrics {
            v.extend([m.body_contact_frac, m.body_pen_max, m.leg_overlap_max, m.flight_frac]);
            v.extend(m.leg_contact_frac);
            v.extend(m.leg_normal_force_mean);
        }
        if let Some(g) = &o.gradient {
            v.extend(g.raw);
            v.extend(g.theta);
        }
        for f in &o.frames {
            v.extend(f.pos.iter().chain(&f.vel).chain(&f.actuator_force).chain(&f.contact_force).flat_map(|p| [p.x, p.y, p.z]));
        }
        v.into_iter().map(f64::to_bits).collect()
    }

    /// Designs that take every branch: spread, saturated at the bounds, the smallest stride
    /// (a body nearly at rest, the quaternion step's series), big legs that touch one another
    /// and the body, a heavy body on tiny legs that falls and tumbles (the closed form), in
    /// several gravities and caps (a tight cap binds both caps and the friction clamp).
    fn cases(steps: usize) -> Vec<Case> {
        let mut raw = [[0.3, -0.8, 1.2, -1.4, 0.5, -0.2, 0.9, 0.4, 1.0, 2.0, 4.0]; 9];
        raw[1] = [25.0, -25.0, 25.0, -25.0, 25.0, -25.0, 25.0, 25.0, 0.0, 0.0, 0.0];
        raw[2][7] = -25.0;
        raw[3] = [25.0, 25.0, 25.0, 25.0, -1.0, -25.0, -25.0, 0.5, 3.1, 0.2, 5.0];
        raw[4] = [-25.0, -25.0, -25.0, -25.0, 25.0, 0.0, 0.0, 1.0, 1.5, 3.0, 4.5];
        raw[5] = [-1.5; N_PARAMS];
        raw[6] = [1.5; N_PARAMS];
        raw[7] = Design::centre().raw;
        raw[8][3] = -2.0;
        let worlds = [(9.81, 60.0), (1.62, 120.0), (3.71, 30.0), (9.81, 3.0), (1.35, 1e9), (25.0, 60.0)];
        let mut cases: Vec<Case> = raw
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let (g, cap) = worlds[k % worlds.len()];
                (Design { raw: *r }, Scenario::with_steps(g, cap, steps).with_model(Model::Rigid))
            })
            .collect();
        // The posture controller (RIGID 14) on three of them, between the others: a batch
        // is split where the controller changes.
        for k in [7, 3, 0] {
            let (d, s) = cases[k];
            cases.insert(k + 1, (d, s.with_controller(Controller::Posture)));
        }
        // The traction controller (RIGID 16) on three more, the same way.
        for k in [10, 5, 1] {
            let (d, s) = cases[k];
            cases.insert(k + 1, (d, s.with_controller(Controller::Traction)));
        }
        cases
    }

    /// The designs of [`cases`] take every branch of the model, each in some substep and not in
    /// others (so lanes of one batch disagree on it).
    #[test]
    fn the_cases_take_every_branch() {
        let mut count = [0usize; 8];
        let mut substeps = 0;
        for (d, s) in cases(90) {
            let world = RigidWorld::of(&s);
            let robot = RigidRobot::<f64>::in_world(&d.theta_spec(), &world);
            let mut q = RigidState::initial(&robot);
            for k in 0..s.substeps() {
                let (next, record, t, _) = substep_traced(&robot, &world, k, &q);
                let hits = [
                    t.pairs.iter().any(|p| p.active),
                    t.pairs[6..].iter().any(|p| p.active),
                    record.in_contact[BODY],
                    t.legs.iter().any(|l| l.friction.clamped) || t.body_friction.clamped,
                    t.legs.iter().any(|l| l.cap0.capped),
                    t.legs.iter().any(|l| l.cap1.capped),
                    t.exp.series,
                    !t.exp.series,
                ];
                for (c, h) in count.iter_mut().zip(hits) {
                    *c += h as usize;
                }
                substeps += 1;
                q = next;
            }
        }
        // leg pairs, leg-body pairs, body on the ground, friction clamp, both caps, both
        // forms of the quaternion step
        assert!(count.iter().all(|&c| c > 0 && c < substeps), "{count:?} of {substeps}");
    }

    /// Every lane width (8, 4, 2 and 1; a width the CPU lacks is emulated by the array lanes)
    /// gives the scalar engine's numbers bit for bit: loss, terms, tilt, final state, metrics,
    /// gradient and frames, in full and partial batches.
    #[test]
    fn every_lane_width_equals_the_scalar_engine() {
        for steps in [1, 90] {
            lane_batch::check::every_lane_width_equals_the_scalar_engine::<Rigid>(&cases(steps), bits);
        }
    }

    /// Physical designs no raw design reaches, in lanes beside ordinary ones: coincident legs
    /// (`s_y = 0`, no contact normal), a robot at rest (`A = 0`, the body at `q = 1`), zero
    /// and negative sizes, NaN and huge entries. Each lane's loss, states and gradient are
    /// those of the scalar engine, whatever its neighbours hold, at every width.
    #[test]
    fn odd_physical_designs_change_no_other_lane() {
        let centre = Design::centre().theta_spec();
        let mut thetas = vec![centre; 8];
        thetas[1][STANCE_HALF_WIDTH] = 0.0;
        thetas[2][STRIDE_AMPLITUDE] = 0.0;
        thetas[2][STANCE_HALF_WIDTH] = 0.0;
        thetas[3][BODY_RADIUS] = f64::NAN;
        thetas[4][LEG_RADIUS] = 1e300;
        thetas[5][STRIDE_AMPLITUDE] = -0.3;
        thetas[6][PHASE] = f64::INFINITY;
        thetas[7][..4].copy_from_slice(&[0.2; 4]);
        thetas[7][STANCE_HALF_LENGTH] = 0.16;
        // Under the CPG and under the traction controller (RIGID 16), whose solve and cone see
        // the odd lanes too.
        for traction in [None, Some(traction::TractionParams::DEFAULT)] {
            let mut world = RigidWorld::new(gravity_vector(9.81), 60.0);
            world.traction = traction;
            odd_designs_in(&thetas, world);
        }
    }

    fn odd_designs_in(thetas: &[[f64; N_PARAMS]], world: RigidWorld) {
        let substeps = 160;
        struct Run<'a>(&'a [[f64; N_PARAMS]], RigidWorld, usize);
        impl WithLanes for Run<'_> {
            type Output = Vec<(Vec<u64>, [u64; N_PARAMS])>;
            fn with_lanes<L: Lanes>(self) -> Self::Output {
                let Run(all, world, substeps) = self;
                let mut out = Vec::new();
                for chunk in all.chunks(L::WIDTH) {
                    let thetas: Vec<[f64; N_PARAMS]> = (0..L::WIDTH).map(|k| chunk[k.min(chunk.len() - 1)]).collect();
                    let theta: [L; N_PARAMS] = std::array::from_fn(|j| L::from_fn(|k| thetas[k][j]));
                    let world = world.splat::<L>();
                    let robot = RigidRobot::<L>::in_world(&theta, &world);
                    let q0 = RigidState::initial(&robot);
                    let mut states = vec![q0];
                    let t = rollout_with(&robot, &world, q0, substeps, |_, _, _, next| states.push(*next));
                    let g = adjoint::reverse_lanes(&robot, &world, &states, &thetas);
                    for k in 0..chunk.len() {
                        let mut v: Vec<u64> = states.iter().flat_map(|q| q.lane(k).to_array()).map(f64::to_bits).collect();
                        v.push(t.terms.lane(k).loss(&world.weights).to_bits());
                        out.push((v, g[k].map(f64::to_bits)));
                    }
                }
                out
            }
        }
        let scalar = Run(thetas, world, substeps).with_lanes::<f64>();
        // The ordinary lanes are finite, the odd ones are what the scalar engine makes of them.
        assert!(scalar[0].1.iter().chain(&scalar[1].1).chain(&scalar[2].1).all(|b| f64::from_bits(*b).is_finite()));
        // Bit for bit, a NaN equal to any NaN (the payload of a NaN is not part of IEEE's result).
        let same = |a: &[u64], b: &[u64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x == y || (f64::from_bits(*x).is_nan() && f64::from_bits(*y).is_nan()))
        };
        assert!(scalar[3].0.iter().any(|b| f64::from_bits(*b).is_nan()), "the NaN lane is NaN");
        for width in WIDTHS {
            let lanes = at_width(width, Run(thetas, world, substeps)).unwrap();
            for (k, (a, b)) in scalar.iter().zip(&lanes).enumerate() {
                assert!(same(&a.0, &b.0) && same(&a.1, &b.1), "width {width}: lane {k} differs from the scalar engine");
            }
        }
    }

    #[test]
    #[should_panic(expected = "the rigid simulator was given a case of the spec model")]
    fn a_spec_case_is_refused() {
        Model::Rigid.simulator().loss(Engine::Lanes, &[(Design::centre(), Scenario::with_steps(9.81, 60.0, 2))]);
    }

    /// The pairs' shortcut (`RigidRobot::reach_clear`) never skips a pair that touches: at and
    /// around the bound, for reaches over six decades, every squared distance `d2` the shortcut
    /// skips (`d2 >= reach_clear`) has `pen = R - sqrt(d2) <= 0`, and squared distances of pairs
    /// that touch lie below the bound. Counts both, so the test sees both sides.
    #[test]
    fn a_pair_the_shortcut_skips_does_not_touch() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(18);
        let (mut skipped, mut touching) = (0, 0);
        for _ in 0..200_000 {
            let mut log_uniform = || 10f64.powf(rng.random_range(-4.0..2.0));
            let radius = [log_uniform(), log_uniform()];
            let theta: [f64; N_PARAMS] = std::array::from_fn(|k| match k {
                BODY_RADIUS => radius[0],
                k if k == LEG_RADIUS => radius[1],
                _ => Design::centre().theta_spec()[k],
            });
            let robot = RigidRobot::<f64>::from_theta(&theta);
            let pair = PAIRS.iter().position(|&p| p == (0, 1)).expect("the body and the first leg");
            let reach = robot.reach[pair];
            // d2 at the bound, a few units in the last place below it, or within 3e-9 of R²
            let d2 = match rng.random_range(0..3) {
                0 => robot.reach_clear[pair],
                1 => f64::from_bits(robot.reach_clear[pair].to_bits() - rng.random_range(0..4)),
                _ => reach * reach * (1.0 + rng.random_range(-3e-9..3e-9)),
            };
            let pen = reach - d2.sqrt();
            if !robot.reach_clear[pair].le(d2) {
                touching += (pen > 0.0) as usize;
                continue;
            }
            skipped += 1;
            assert!(pen <= 0.0, "skipped a touching pair: R = {reach:e}, d2 = {d2:e}, pen = {pen:e}");
        }
        assert!(skipped > 50_000 && touching > 20_000, "both sides seen: {skipped} skipped, {touching} touching");
    }
}
