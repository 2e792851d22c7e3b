//! One substep of SPEC's simulation (SPEC 5–7), written once over the lanes.
//!
//! Every force is computed from the state `q_s` at the start of the substep, then every sphere
//! takes a semi-implicit Euler step:
//!
//! ```text
//! a_j = (F_actuator_j + F_contact_j)/m_j + g_vec
//! v_j <- v_j + h·a_j
//! p_j <- p_j + h·v_j            (the new velocity)
//! ```
//!
//! [`forces`] returns a [`SubstepRecord`] of the net forces and of every intermediate the
//! loss, the metrics and the reverse pass (`spec::adjoint`) need. Each branch of SPEC 5–6 is a
//! [`Lanes::Mask`] and a select (with one lane, `f64`, a plain `if`):
//!
//! | branch (SPEC) | mask |
//! |---|---|
//! | `pen > 0` (6: touching) and `fn > 0` (6: loaded) | [`Contact::active`], SPEC 10's "in contact" |
//! | `m/tau_f > mu·fn/|vt|` (6: friction at the Coulomb limit), as `(m/tau_f)²·|vt|² > (mu·fn)²` | [`Contact::sliding`] |
//! | `|F_i| > a_max·m_i` (5: the cap binds), as `|F_i|² > (a_max·m_i)²` | [`Actuator::capped`] |
//! | `|F_i|·|v_i| > 0` (8: length of a zero vector) | inside [`Lanes::sqrt_or_zero`] |
//!
//! Work every lane would discard is skipped where no lane needs it (`if L::any(mask)`), which
//! changes no bit.
//!
//! Divisions and square roots share one slow unit of the CPU, the divider, which bounds the
//! lanes (docs/PERFORMANCE.md), so a substep takes few of them: branches are decided on
//! squared lengths, constants are multiplied by their reciprocals (`1/m_j`, `1/(1 + beta_i)`,
//! `1/tau_f`), each leg's power `|F_i|·|v_i|` is one root of `|F_i|²·|v_i|²`, and the roots
//! and reciprocals a contact or an actuator takes (`1/|vt|` where sliding, `1/|F_i|` where
//! capped) stay in its record for the reverse pass. A substep takes one root per leg, and one
//! root and one division per leg at the cap and per sphere at the Coulomb limit.
//!
//! See docs/MODEL.md §5 (controller), §6 (contact) and §7 (integration, initial state).

use crate::math::{Lanes, Real, Vec3, Vec3f};
use crate::model::constants::*;
use crate::sim::loss::LossWeights;
use crate::sim::spec::robot::Robot;
use std::sync::LazyLock;

/// The state of the five spheres: positions and velocities, in sphere order (body, FL, FR, BL, BR).
#[derive(Debug, Clone, Copy)]
pub struct State<L> {
    /// Positions `p_j`, m.
    pub pos: [Vec3<L>; N_SPHERES],
    /// Velocities `v_j`, m/s.
    pub vel: [Vec3<L>; N_SPHERES],
}

/// SPEC 7's initial positions, shared by both models: body at `(0, 0, h_ref)`, leg `i` at
/// `(sx_i·s_x, sy_i·s_y, r_i)` resting on the ground.
#[inline(always)]
pub fn initial_positions<L: Lanes>(
    stance_half_length: L,
    stance_half_width: L,
    radius: &[L; N_SPHERES],
    h_ref: f64,
) -> [Vec3<L>; N_SPHERES] {
    let zero = L::splat(0.0);
    let mut pos = [Vec3::zero(); N_SPHERES];
    pos[BODY] = Vec3::new(zero, zero, L::splat(h_ref));
    for i in 0..N_LEGS {
        pos[1 + i] = Vec3::new(stance_half_length * LEG_SIGN_X[i], stance_half_width * LEG_SIGN_Y[i], radius[1 + i]);
    }
    pos
}

impl<L: Lanes> State<L> {
    /// The initial state of SPEC 7: [`initial_positions`], every velocity zero.
    #[inline(always)]
    pub fn initial(robot: &Robot<L>) -> Self {
        Self {
            pos: initial_positions(robot.stance_half_length, robot.stance_half_width, &robot.radius, robot.gains.h_ref),
            vel: [Vec3::zero(); N_SPHERES],
        }
    }

    /// The height of the centre of mass, `sum_j m_j·z_j / M`.
    #[inline(always)]
    pub fn centre_of_mass_height(&self, robot: &Robot<L>) -> L {
        let mut z = L::splat(0.0);
        for j in 0..N_SPHERES {
            z += self.pos[j].z * robot.mass[j];
        }
        z * (1.0 / robot.budget.total_mass)
    }

    /// The centre of mass, `sum_j m_j·p_j / M`.
    #[inline(always)]
    pub fn centre_of_mass(&self, robot: &Robot<L>) -> Vec3<L> {
        let mut c = Vec3::zero();
        for j in 0..N_SPHERES {
            c += self.pos[j] * robot.mass[j];
        }
        c.scale(1.0 / robot.budget.total_mass)
    }

    /// Lane `k` as a scalar state.
    pub fn lane(&self, k: usize) -> State<f64> {
        State { pos: self.pos.map(|p| p.lane(k)), vel: self.vel.map(|v| v.lane(k)) }
    }
}

impl<T: Real> State<T> {
    /// The real parts.
    pub fn value(&self) -> State<f64> {
        State { pos: self.pos.map(|p| p.value()), vel: self.vel.map(|v| v.value()) }
    }
}

/// The world a substep runs in: the gravity vector and the force cap per lane; the slope, the
/// friction coefficient, the friction time, the ground's contact stiffness and damping and the
/// loss's weights are shared by the lanes of a batch.
#[derive(Debug, Clone, Copy)]
pub struct World<L = f64> {
    /// `g_vec` in the slope frame.
    pub gravity: Vec3<L>,
    /// Force cap `a_max`, N/kg.
    pub force_cap: L,
    /// `sin(alpha)` (in lanes, the same in every lane; a type of its own so that dual numbers
    /// differentiate it: [`crate::sim::world_gradient`]).
    pub sin_slope: L,
    /// `cos(alpha)`.
    pub cos_slope: L,
    /// Friction coefficient `mu` (the same in every lane).
    pub friction: L,
    /// `1/tau_f`, 1/s, of the friction regularisation time `tau_f`: sphere `j`'s viscous
    /// friction coefficient is `m_j·(1/tau_f)` (SPEC 6's `m/tau_f`, by a multiplication).
    pub inv_friction_time: f64,
    /// The ground's contact stiffness per unit mass `K_c`, 1/s² (SPEC's [`CONTACT_STIFFNESS`]).
    pub contact_stiffness: f64,
    /// The ground's contact damping per unit mass and depth `D_c`, 1/(s·m) (SPEC's
    /// [`CONTACT_DAMPING`]).
    pub contact_damping: f64,
    /// The loss's weights, which the reverse pass reads (SPEC's [`LossWeights::SPEC`]).
    pub weights: LossWeights,
}

impl World<f64> {
    /// The world of a gravity magnitude and force cap, with SPEC's slope and friction.
    pub fn new(gravity: f64, force_cap: f64) -> Self {
        Self::with_gravity_vector(gravity_vector(gravity), force_cap)
    }
    /// The world of a scenario: its gravity on its slope, its force cap, its friction
    /// coefficient and friction time, its ground's stiffness and damping and its loss's weights.
    pub fn of(scenario: &crate::sim::Scenario) -> Self {
        let alpha = scenario.slope_angle();
        Self {
            gravity: gravity_on_slope(scenario.gravity, alpha),
            force_cap: scenario.force_cap,
            sin_slope: alpha.sin(),
            cos_slope: alpha.cos(),
            friction: scenario.mu,
            inv_friction_time: 1.0 / scenario.friction_time,
            contact_stiffness: scenario.contact_stiffness,
            contact_damping: scenario.contact_damping,
            weights: scenario.loss_weights(),
        }
    }
    /// A world with any gravity vector (tests use zero gravity), with SPEC's slope (for the
    /// foot paths), friction, ground and weights.
    pub fn with_gravity_vector(gravity: Vec3f, force_cap: f64) -> Self {
        Self {
            gravity,
            force_cap,
            sin_slope: SLOPE_ANGLE.sin(),
            cos_slope: SLOPE_ANGLE.cos(),
            friction: FRICTION_COEFFICIENT,
            inv_friction_time: 1.0 / FRICTION_TIME,
            contact_stiffness: CONTACT_STIFFNESS,
            contact_damping: CONTACT_DAMPING,
            weights: LossWeights::SPEC,
        }
    }
}

impl<L: Lanes> World<L> {
    /// One world per lane (`worlds.len() == L::WIDTH`); they must share the slope, the friction
    /// coefficient, the friction time, the ground and the weights.
    ///
    /// # Panics
    /// If they do not.
    pub fn gather(worlds: &[World<f64>]) -> Self {
        debug_assert_eq!(worlds.len(), L::WIDTH);
        let shared = |w: &World<f64>| {
            let x = w.weights;
            [w.sin_slope, w.cos_slope, w.friction, w.inv_friction_time, w.contact_stiffness, w.contact_damping]
                .into_iter()
                .chain([x.height, x.posture, x.bounce, x.energy])
                .map(f64::to_bits)
                .collect::<Vec<u64>>()
        };
        assert!(
            worlds.iter().all(|w| shared(w) == shared(&worlds[0])),
            "the lanes of one batch share the slope, the friction, the ground and the loss's weights"
        );
        Self {
            gravity: Vec3::from_fn(|k| worlds[k].gravity),
            force_cap: L::from_fn(|k| worlds[k].force_cap),
            sin_slope: L::splat(worlds[0].sin_slope),
            cos_slope: L::splat(worlds[0].cos_slope),
            friction: L::splat(worlds[0].friction),
            inv_friction_time: worlds[0].inv_friction_time,
            contact_stiffness: worlds[0].contact_stiffness,
            contact_damping: worlds[0].contact_damping,
            weights: worlds[0].weights,
        }
    }
}

/// The ground contact of one sphere in one substep.
#[derive(Debug, Clone, Copy)]
pub struct Contact<L: Lanes> {
    /// The contact force `F_contact_j`, N.
    pub force: Vec3<L>,
    /// Touching and loaded (`pen > 0`, `fn > 0`): the force is not zero, SPEC 10's "in
    /// contact".
    pub active: L::Mask,
    /// Active, with friction at the Coulomb limit, `ft = -mu·fn·vt/|vt|`. Elsewhere in
    /// contact friction is viscous, `ft = -vt·m/tau_f` (also at `|vt| = 0`, where the force is
    /// zero and its derivative is the viscous one, the limit of both sides).
    pub sliding: L::Mask,
    /// The friction coefficient `k` of `ft = -vt·k` where active: `mu·fn/|vt|` where
    /// sliding, `m/tau_f` elsewhere.
    pub friction: L,
    /// `1/|vt|` where sliding (elsewhere unspecified), for the reverse pass.
    pub inv_slip_speed: L,
}

/// Ground contact of one sphere (SPEC 6): a per-unit-mass Hunt–Crossley penalty with
/// regularised Coulomb friction, of the ground's stiffness `K_c` and damping `D_c` (SPEC's
/// [`CONTACT_STIFFNESS`] and [`CONTACT_DAMPING`] unless a scenario changes them).
///
/// ```text
/// pen = r - z
/// if pen > 0:
///     fn = m·pen·(K_c - D_c·vz)
///     if fn > 0:
///         ft = -vt · min(m/tau_f, mu·fn/|vt|)     vt = (vx, vy, 0),  ft = 0 when |vt| = 0
///         F  = ft + (0, 0, fn)
/// otherwise F = 0
/// ```
///
/// computed with one division and one square root, and only where some lane slides:
///
/// ```text
/// m/tau_f = m·(1/tau_f)                              (1/tau_f: World::inv_friction_time)
/// sliding ⇔ (m/tau_f)²·|vt|² > (mu·fn)²               (m/tau_f > mu·fn/|vt|, both sides ≥ 0)
/// mu·fn/|vt| = mu·fn · (1/sqrt(|vt|²))
/// ```
#[inline(always)]
pub fn ground_contact<L: Lanes>(
    mass: L,
    radius: L,
    (mu, inv_friction_time, stiffness, damping): (L, f64, f64, f64),
    pos: Vec3<L>,
    vel: Vec3<L>,
) -> Contact<L> {
    let zero = L::splat(0.0);
    let penetration = radius - pos.z;
    let touching = L::not(penetration.le(zero));
    if !L::any(touching) {
        // Every lane is free of the ground (the common case in flight).
        return Contact { force: Vec3::zero(), active: touching, sliding: touching, friction: zero, inv_slip_speed: zero };
    }
    let normal = mass * penetration * (-vel.z * damping + stiffness);
    let active = L::and(touching, L::not(normal.le(zero)));
    let viscous = mass * inv_friction_time;
    let slip_sq = vel.x * vel.x + vel.y * vel.y;
    let limit = normal * mu;
    // Never at |vt| = 0, where the left side is 0.
    let sliding = L::and(active, L::not((viscous * viscous * slip_sq).le(limit * limit)));
    let (friction, inv_slip_speed) = if L::any(sliding) {
        // Unselected lanes may divide by a zero root; one lane never does (it slides).
        let inv_slip_speed = L::splat(1.0) / slip_sq.sqrt();
        (L::select(sliding, limit * inv_slip_speed, viscous), inv_slip_speed)
    } else {
        (viscous, zero)
    };
    let force = Vec3::new(-vel.x * friction, -vel.y * friction, normal).select(active, Vec3::zero());
    Contact { force, active, sliding, friction, inv_slip_speed }
}

/// The ground contact of sphere `j` of a system in state `q` ([`ground_contact`]).
#[inline(always)]
pub fn sphere_contact<L: Lanes>(sys: &System<L>, q: &State<L>, j: usize) -> Contact<L> {
    let w = &sys.world;
    ground_contact(
        sys.robot.mass[j],
        sys.robot.radius[j],
        (w.friction, w.inv_friction_time, w.contact_stiffness, w.contact_damping),
        q.pos[j],
        q.vel[j],
    )
}

/// `(sin, cos)` of the CPG clock `omega·t_s` at SPEC's `omega` for one period of substeps
/// (`t_s = s·h`).
static CPG_CLOCK: LazyLock<Vec<(f64, f64)>> =
    LazyLock::new(|| (0..CPG_PERIOD_SUBSTEPS).map(|s| (OMEGA * (s as f64 * H)).sin_cos()).collect());

/// `(sin(omega·t_s), cos(omega·t_s))` at substep `s` for the angular frequency `omega`: at
/// SPEC's [`OMEGA`] from the table of one period (`s mod 1280`), at any other
/// `(omega·(s·h)).sin_cos()`, directly (no period of a whole number of substeps to tabulate).
#[inline]
pub fn cpg_clock(s: usize, omega: f64) -> (f64, f64) {
    if omega.to_bits() == OMEGA.to_bits() {
        CPG_CLOCK[s % CPG_PERIOD_SUBSTEPS]
    } else {
        (omega * (s as f64 * H)).sin_cos()
    }
}

/// The actuator of one leg in one substep (SPEC 5).
#[derive(Debug, Clone, Copy)]
pub struct Actuator<L: Lanes> {
    /// The PD force before the cap.
    pub uncapped: Vec3<L>,
    /// Whether the cap `a_max·m_i` bound the force.
    pub capped: L::Mask,
    /// `1/|uncapped|` where capped (elsewhere unspecified).
    pub inv_uncapped_norm: L,
    /// The force `F_i` on the leg (`-F_i` acts on the body), N.
    pub force: Vec3<L>,
    /// `|F_i|²`: `(a_max·m_i)²` where capped.
    pub force_sq: L,
    /// `|v_i|²` at the start of the substep.
    pub speed_sq: L,
    /// The power proxy `|F_i|·|v_i| = sqrt(|F_i|²·|v_i|²)` (one root for both lengths).
    pub power: L,
}

/// A leg's phase gains `(P_i, Q_i) = (Kp·sin(phi_i) + omega·Kd·cos(phi_i),
/// Kp·cos(phi_i) - omega·Kd·sin(phi_i))`, through which its amplitude and phase enter the PD
/// law ([`LegDrive`]; the reverse pass's `ClockSums`).
#[inline(always)]
pub fn phase_gains<L: Lanes>(sin_phase: L, cos_phase: L, gains: &Gains) -> (L, L) {
    let omega_kd = gains.omega() * gains.kd;
    (sin_phase * gains.kp + cos_phase * omega_kd, cos_phase * gains.kp - sin_phase * omega_kd)
}

/// Everything one substep computed besides the new state.
#[derive(Debug, Clone, Copy)]
pub struct SubstepRecord<L: Lanes> {
    /// Ground contact of each sphere (body, FL, FR, BL, BR).
    pub contact: [Contact<L>; N_SPHERES],
    /// Actuator of each leg (FL, FR, BL, BR).
    pub actuator: [Actuator<L>; N_LEGS],
    /// The net force `F_actuator_j + F_contact_j` on each sphere (`a_j = F/m_j + g_vec`).
    pub net_force: [Vec3<L>; N_SPHERES],
}

impl<L: Lanes> SubstepRecord<L> {
    /// `sum_i |F_i|·|v_i|`, the actuator power proxy of this substep (SPEC 8's `E` integrand).
    #[inline(always)]
    pub fn power(&self) -> L {
        let mut p = L::splat(0.0);
        for a in &self.actuator {
            p += a.power;
        }
        p
    }
}

/// `(sin(psi_i), cos(psi_i))` of a leg's CPG angle `psi_i = omega·t_s + phi_i`, by the
/// angle-addition formulas from `(sin(phi_i), cos(phi_i))` and the clock
/// `(sin(omega·t_s), cos(omega·t_s))` (the rigid model's targets; SPEC's model folds the
/// angle into [`LegDrive`]).
#[inline(always)]
pub fn cpg_angle<L: Lanes>(sin_phase: L, cos_phase: L, clock: (f64, f64)) -> (L, L) {
    let (sin_wt, cos_wt) = clock;
    let (sp, cp) = (sin_phase, cos_phase);
    (sp * cos_wt + cp * sin_wt, cp * cos_wt - sp * sin_wt)
}

/// The PD force of leg `i` before the cap (SPEC 5), its damping linearly implicit in the
/// leg's new velocity, with `G_i = F_contact_i + m_i·g_vec` the leg's other forces:
///
/// ```text
/// o_i   = ( sx_i·s_x + A·sin(alpha)·sin(psi_i),  sy_i·s_y,  r_i - h_ref + A·cos(alpha)·cos(psi_i) )
/// do_i  = ( A·omega·sin(alpha)·cos(psi_i),       0,         -A·omega·cos(alpha)·sin(psi_i) )
/// F_i   = ( Kp·(p_b + o_i - p_i) + Kd·(v_b + do_i - v_i) - beta_i·G_i ) / (1 + beta_i)
/// ```
///
/// evaluated with the constants of the robot in its world folded in ([`LegDrive`]):
///
/// ```text
/// F_i = kp_i·(p_b - p_i) + kd_i·(v_b - v_i) - b_i·F_contact_i + c_i + cos(omega·t_s)·u_i + sin(omega·t_s)·w_i
/// ```
#[inline(always)]
pub fn pd_force<L: Lanes>(
    drive: &LegDrive<L>,
    (sin_wt, cos_wt): (f64, f64),
    body: (Vec3<L>, Vec3<L>),
    leg: (Vec3<L>, Vec3<L>),
    contact_force: Vec3<L>,
) -> Vec3<L> {
    let d = drive;
    let (pos_gap, vel_gap) = (body.0 - leg.0, body.1 - leg.1);
    let gaps = pos_gap * d.position_gain + vel_gap * d.velocity_gain - contact_force * d.contact_gain;
    Vec3::new(
        gaps.x + (d.target.x + d.target_cos.x * cos_wt + d.target_sin.x * sin_wt),
        gaps.y + d.target.y,
        gaps.z + (d.target.z + d.target_cos.z * cos_wt + d.target_sin.z * sin_wt),
    )
}

/// The PD law of one leg with the constants of the robot in its world folded in, per lane
/// (SPEC 5; [`pd_force`]). With `D_i = 1 + beta_i`, `P_i = Kp·sin(phi_i) + omega·Kd·cos(phi_i)`
/// and `Q_i = Kp·cos(phi_i) - omega·Kd·sin(phi_i)`, the angle-addition formulas for
/// `psi_i = omega·t_s + phi_i` give
///
/// ```text
/// kp_i = Kp/D_i      kd_i = Kd/D_i      b_i = beta_i/D_i
/// c_i  = ( Kp·(sx_i·s_x, sy_i·s_y, r_i - h_ref) - beta_i·m_i·g_vec ) / D_i
/// u_i  = A/D_i·( sin(alpha)·P_i, 0,  cos(alpha)·Q_i )
/// w_i  = A/D_i·( sin(alpha)·Q_i, 0, -cos(alpha)·P_i )
/// ```
#[derive(Debug, Clone, Copy)]
pub struct LegDrive<L> {
    /// `kp_i`, 1/s² (per unit of the leg's force: N/m).
    pub position_gain: L,
    /// `kd_i`, N·s/m.
    pub velocity_gain: L,
    /// `b_i`, dimensionless.
    pub contact_gain: L,
    /// `c_i`, N.
    pub target: Vec3<L>,
    /// `u_i`, N (`y` is zero).
    pub target_cos: Vec3<L>,
    /// `w_i`, N (`y` is zero).
    pub target_sin: Vec3<L>,
}

/// A robot in its world: what a substep reads, with each leg's PD law precomputed.
#[derive(Debug, Clone, Copy)]
pub struct System<L: Lanes> {
    /// The robot.
    pub robot: Robot<L>,
    /// Its world.
    pub world: World<L>,
    /// Each leg's PD law (FL, FR, BL, BR).
    pub drive: [LegDrive<L>; N_LEGS],
    /// `h/m_j`, the velocity change per unit force over a substep.
    pub velocity_step: [L; N_SPHERES],
    /// `h·g_vec`, the velocity change of gravity over a substep.
    pub gravity_step: Vec3<L>,
}

impl<L: Lanes> System<L> {
    /// The robot in the world, its legs' [`LegDrive`]s computed.
    #[inline(always)]
    pub fn new(robot: Robot<L>, world: World<L>) -> Self {
        let (sin_a, cos_a) = (world.sin_slope, world.cos_slope);
        let drive = std::array::from_fn(|i| {
            let j = 1 + i;
            let inv_d = robot.inv_one_plus_beta[i];
            let (p, q) = phase_gains(robot.sin_phase[i], robot.cos_phase[i], &robot.gains);
            let (kp, kd, h_ref) = (robot.gains.kp, robot.gains.kd, robot.gains.h_ref);
            let a = robot.stride_amplitude * inv_d;
            let stance =
                Vec3::new(robot.stance_half_length * LEG_SIGN_X[i], robot.stance_half_width * LEG_SIGN_Y[i], robot.radius[j] - h_ref);
            let zero = L::splat(0.0);
            LegDrive {
                position_gain: inv_d * kp,
                velocity_gain: inv_d * kd,
                contact_gain: robot.beta[i] * inv_d,
                target: (stance.scale(kp) - world.gravity * (robot.beta[i] * robot.mass[j])) * inv_d,
                target_cos: Vec3::new(a * p * sin_a, zero, a * q * cos_a),
                target_sin: Vec3::new(a * q * sin_a, zero, -(a * p * cos_a)),
            }
        });
        Self { robot, world, drive, velocity_step: robot.inv_mass.map(|k| k * H), gravity_step: world.gravity.scale(H) }
    }
}

/// The actuator of leg `leg`: its PD force, then the force cap, decided on squared lengths,
/// and the power proxy:
///
/// ```text
/// if |F_i|² > (a_max·m_i)²:  F_i <- F_i·(a_max·m_i · 1/sqrt(|F_i|²))
/// |F_i|·|v_i| = sqrt(|F_i|²·|v_i|²)          (|F_i|² = (a_max·m_i)² when capped)
/// ```
#[inline(always)]
pub fn leg_actuator<L: Lanes>(sys: &System<L>, clock: (f64, f64), q: &State<L>, contact: &Contact<L>, leg: usize) -> Actuator<L> {
    let j = 1 + leg;
    let m = sys.robot.mass[j];
    let uncapped = pd_force(&sys.drive[leg], clock, (q.pos[BODY], q.vel[BODY]), (q.pos[j], q.vel[j]), contact.force);
    let uncapped_sq = uncapped.dot(uncapped);
    let speed_sq = q.vel[j].dot(q.vel[j]);
    let cap = m * sys.world.force_cap;
    let cap_sq = cap * cap;
    let capped = uncapped_sq.gt(cap_sq);
    let (force, force_sq, inv_uncapped_norm) = if L::any(capped) {
        // A capped lane's |F_i|² exceeds a positive cap²: its root is never of zero.
        let inv = L::splat(1.0) / uncapped_sq.sqrt();
        ((uncapped * (cap * inv)).select(capped, uncapped), L::select(capped, cap_sq, uncapped_sq), inv)
    } else {
        (uncapped, uncapped_sq, L::splat(0.0))
    };
    let power = L::sqrt_or_zero(force_sq * speed_sq);
    Actuator { uncapped, capped, inv_uncapped_norm, force, force_sq, speed_sq, power }
}

/// All forces of one substep, from the state `q_s` at substep index `s`: ground contact of
/// every sphere, then each leg's actuator under the cap, and each sphere's net force
/// `F_actuator_j + F_contact_j` (`-F_i` on the body). The forward pass runs it; the reverse
/// pass replays its parts, [`sphere_contact`] and [`leg_actuator`], from the stored state.
#[inline(always)]
pub fn forces<L: Lanes>(sys: &System<L>, s: usize, q: &State<L>) -> SubstepRecord<L> {
    let clock = cpg_clock(s, sys.robot.gains.omega());
    // Spelled out rather than `array::from_fn`, which does not inline here.
    let c = |j: usize| sphere_contact(sys, q, j);
    let contact = [c(0), c(1), c(2), c(3), c(4)];
    let a = |leg: usize| leg_actuator(sys, clock, q, &contact[1 + leg], leg);
    let actuator = [a(0), a(1), a(2), a(3)];
    let mut body_actuation = Vec3::zero();
    for a in &actuator {
        body_actuation -= a.force;
    }
    let mut net_force = [Vec3::zero(); N_SPHERES];
    net_force[BODY] = body_actuation + contact[BODY].force;
    for i in 0..N_LEGS {
        net_force[1 + i] = actuator[i].force + contact[1 + i].force;
    }
    SubstepRecord { contact, actuator, net_force }
}

/// Semi-implicit Euler: `v_j <- v_j + h·a_j`, then `p_j <- p_j + h·v_j` with the new velocity,
/// as `v_j + F_j·(h/m_j) + h·g_vec` ([`System::velocity_step`], [`System::gravity_step`]).
#[inline(always)]
pub fn integrate<L: Lanes>(sys: &System<L>, q: &State<L>, record: &SubstepRecord<L>) -> State<L> {
    let mut next = *q;
    integrate_into(sys, q, record, &mut next);
    next
}

/// [`integrate`] into the state `next`.
#[inline(always)]
pub fn integrate_into<L: Lanes>(sys: &System<L>, q: &State<L>, record: &SubstepRecord<L>, next: &mut State<L>) {
    for j in 0..N_SPHERES {
        next.vel[j] = q.vel[j] + record.net_force[j] * sys.velocity_step[j] + sys.gravity_step;
        next.pos[j] = q.pos[j] + next.vel[j].scale(H);
    }
}

/// One substep `q_s -> q_(s+1)` at substep index `s`: [`forces`], then [`integrate`].
#[inline(always)]
pub fn substep<L: Lanes>(sys: &System<L>, s: usize, q: &State<L>) -> (State<L>, SubstepRecord<L>) {
    let record = forces(sys, s, q);
    (integrate(sys, q, &record), record)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Design;

    fn centre_robot() -> Robot<f64> {
        Robot::from_raw(&Design::centre().raw)
    }

    #[test]
    fn the_clock_is_specs_table_at_specs_frequency_and_the_formula_elsewhere() {
        for s in [0, 1, 639, 1280, 1281, 7999] {
            let t = s as f64 * H;
            let (a, b) = cpg_clock(s, OMEGA);
            assert!((a - (OMEGA * t).sin()).abs() < 1e-9 && (b - (OMEGA * t).cos()).abs() < 1e-9, "{s}");
            let omega = cpg_omega(2.5);
            assert_eq!(cpg_clock(s, omega), (omega * t).sin_cos(), "{s}");
        }
        assert_eq!(cpg_clock(1280 + 17, OMEGA), cpg_clock(17, OMEGA));
        assert_ne!(cpg_clock(1280 + 17, cpg_omega(2.5)), cpg_clock(17, cpg_omega(2.5)));
    }

    #[test]
    fn contact_is_continuous_at_touch_down() {
        let c = ground_contact(
            1.0,
            0.1,
            (FRICTION_COEFFICIENT, 1.0 / FRICTION_TIME, CONTACT_STIFFNESS, CONTACT_DAMPING),
            Vec3::new(0.0, 0.0, 0.1 - 1e-12),
            Vec3::new(0.0, 0.0, -0.5),
        );
        assert!(c.force.z > 0.0 && c.force.z < 1e-6);
        let c = ground_contact(
            1.0,
            0.1,
            (FRICTION_COEFFICIENT, 1.0 / FRICTION_TIME, CONTACT_STIFFNESS, CONTACT_DAMPING),
            Vec3::new(0.0, 0.0, 0.1),
            Vec3::new(0.0, 0.0, -0.5),
        );
        assert!(!c.active && c.force.z == 0.0);
    }

    #[test]
    fn friction_never_exceeds_the_coulomb_cone() {
        for vx in [1e-6, 1e-3, 0.01, 0.1, 1.0, 10.0] {
            let c = ground_contact(
                2.0f64,
                0.1,
                (FRICTION_COEFFICIENT, 1.0 / FRICTION_TIME, CONTACT_STIFFNESS, CONTACT_DAMPING),
                Vec3::new(0.0, 0.0, 0.09),
                Vec3::new(vx, -0.3 * vx, 0.0),
            );
            let ft = (c.force.x * c.force.x + c.force.y * c.force.y).sqrt();
            assert!(ft <= FRICTION_COEFFICIENT * c.force.z * (1.0 + 1e-14), "{vx}: {ft}");
            assert!(c.force.x < 0.0 && c.force.y > 0.0, "friction opposes sliding");
        }
    }

    #[test]
    fn the_force_cap_is_never_exceeded() {
        let robot = centre_robot();
        for cap in [30.0, 60.0, 120.0] {
            let world = World::new(9.81, cap);
            let mut q = State::initial(&robot);
            q.pos[BODY].z += 0.3; // far from the targets: the PD force saturates
            for s in 0..400 {
                let (next, rec) = substep(&System::new(robot, world), s, &q);
                for (i, a) in rec.actuator.iter().enumerate() {
                    let limit = cap * robot.mass[1 + i];
                    assert!(a.force.norm() <= limit * (1.0 + 1e-12));
                }
                q = next;
            }
        }
    }

    #[test]
    fn actuators_conserve_momentum() {
        // With no gravity and no ground contact, the total momentum never changes.
        let robot = centre_robot();
        let world = World::with_gravity_vector(Vec3::new(0.0, 0.0, 0.0), 60.0);
        let mut q = State::initial(&robot);
        for p in q.pos.iter_mut() {
            p.z += 1.0;
        }
        q.vel[2] = Vec3::new(0.3, -0.2, 0.1);
        let momentum = |q: &State<f64>| {
            let mut m = Vec3::new(0.0, 0.0, 0.0);
            for j in 0..N_SPHERES {
                m += q.vel[j].scale(robot.mass[j]);
            }
            m
        };
        let start = momentum(&q);
        for s in 0..2000 {
            q = substep(&System::new(robot, world), s, &q).0;
        }
        let end = momentum(&q);
        assert!((end - start).norm() < 1e-12, "{start:?} -> {end:?}");
    }
}
