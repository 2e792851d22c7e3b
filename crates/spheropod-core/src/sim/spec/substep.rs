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
//! [`forces`] returns, beside the accelerations, a [`SubstepRecord`] of every intermediate the
//! loss, the metrics and the reverse pass (`spec::adjoint`) need. Each branch of SPEC 5–6 is a
//! [`Lanes::Mask`] and a select (with one lane, `f64`, a plain `if`):
//!
//! | branch (SPEC) | mask |
//! |---|---|
//! | `pen > 0` (6: touching) and `fn > 0` (6: loaded) | [`Contact::active`], SPEC 10's "in contact" |
//! | `m/tau_f > mu·fn/|vt|` (6: friction at the Coulomb limit) | [`Contact::sliding`] |
//! | `|F_i| > a_max·m_i` (5: the cap binds) | [`Actuator::capped`] |
//! | `|x| > 0` (8: length of a zero vector) | inside [`Lanes::sqrt_or_zero`] |
//!
//! Work every lane would discard is skipped where no lane needs it (`if L::any(mask)`), which
//! changes no bit.
//!
//! See docs/MODEL.md §5 (controller), §6 (contact) and §7 (integration, initial state).

use crate::math::{Lanes, Real, Vec3, Vec3f};
use crate::model::constants::*;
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
pub fn initial_positions<L: Lanes>(stance_half_length: L, stance_half_width: L, radius: &[L; N_SPHERES]) -> [Vec3<L>; N_SPHERES] {
    let zero = L::splat(0.0);
    let mut pos = [Vec3::zero(); N_SPHERES];
    pos[BODY] = Vec3::new(zero, zero, L::splat(H_REF));
    for i in 0..N_LEGS {
        pos[1 + i] = Vec3::new(stance_half_length * LEG_SIGN_X[i], stance_half_width * LEG_SIGN_Y[i], radius[1 + i]);
    }
    pos
}

impl<L: Lanes> State<L> {
    /// The initial state of SPEC 7: [`initial_positions`], every velocity zero.
    #[inline(always)]
    pub fn initial(robot: &Robot<L>) -> Self {
        Self { pos: initial_positions(robot.stance_half_length, robot.stance_half_width, &robot.radius), vel: [Vec3::zero(); N_SPHERES] }
    }

    /// The height of the centre of mass, `sum_j m_j·z_j / M`.
    #[inline(always)]
    pub fn centre_of_mass_height(&self, robot: &Robot<L>) -> L {
        let mut z = L::splat(0.0);
        for j in 0..N_SPHERES {
            z += self.pos[j].z * robot.mass[j];
        }
        z * (1.0 / TOTAL_MASS)
    }

    /// The centre of mass, `sum_j m_j·p_j / M`.
    #[inline(always)]
    pub fn centre_of_mass(&self, robot: &Robot<L>) -> Vec3<L> {
        let mut c = Vec3::zero();
        for j in 0..N_SPHERES {
            c += self.pos[j] * robot.mass[j];
        }
        c.scale(1.0 / TOTAL_MASS)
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

/// The world a substep runs in: the gravity vector and the force cap per lane; the slope and
/// the friction time are shared by the lanes of a batch.
#[derive(Debug, Clone, Copy)]
pub struct World<L = f64> {
    /// `g_vec` in the slope frame.
    pub gravity: Vec3<L>,
    /// Force cap `a_max`, N/kg.
    pub force_cap: L,
    /// `sin(alpha)`.
    pub sin_slope: f64,
    /// `cos(alpha)`.
    pub cos_slope: f64,
    /// Friction regularisation time `tau_f`, s (the robot's [`Robot::viscous`] must be for
    /// the same: [`Robot::with_friction_time`]).
    pub friction_time: f64,
}

impl World<f64> {
    /// The world of a gravity magnitude and force cap, with SPEC's friction.
    pub fn new(gravity: f64, force_cap: f64) -> Self {
        Self::with_gravity_vector(gravity_vector(gravity), force_cap)
    }
    /// The world of a scenario.
    pub fn of(scenario: &crate::sim::Scenario) -> Self {
        Self { friction_time: scenario.friction_time, ..Self::new(scenario.gravity, scenario.force_cap) }
    }
    /// A world with any gravity vector (tests use zero gravity), with SPEC's friction.
    pub fn with_gravity_vector(gravity: Vec3f, force_cap: f64) -> Self {
        Self { gravity, force_cap, sin_slope: SLOPE_ANGLE.sin(), cos_slope: SLOPE_ANGLE.cos(), friction_time: FRICTION_TIME }
    }
}

impl<L: Lanes> World<L> {
    /// One world per lane (`worlds.len() == L::WIDTH`); they must share the slope and the
    /// friction time (the first lane's are taken).
    pub fn gather(worlds: &[World<f64>]) -> Self {
        debug_assert_eq!(worlds.len(), L::WIDTH);
        Self {
            gravity: Vec3::from_fn(|k| worlds[k].gravity),
            force_cap: L::from_fn(|k| worlds[k].force_cap),
            sin_slope: worlds[0].sin_slope,
            cos_slope: worlds[0].cos_slope,
            friction_time: worlds[0].friction_time,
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
    /// Friction at the Coulomb limit `ft = -mu·fn·vt/|vt|` (where `active`); elsewhere viscous,
    /// `ft = -vt·m/tau_f` (also at `|vt| = 0`, where the force is zero and its derivative is
    /// the viscous one, the limit of both sides).
    pub sliding: L::Mask,
}

/// Ground contact of one sphere (SPEC 6): a per-unit-mass Hunt–Crossley penalty with
/// regularised Coulomb friction.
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
/// with `viscous = m/tau_f` precomputed ([`Robot::viscous`]).
#[inline(always)]
pub fn ground_contact<L: Lanes>(mass: L, radius: L, viscous: L, pos: Vec3<L>, vel: Vec3<L>) -> Contact<L> {
    let zero = L::splat(0.0);
    let penetration = radius - pos.z;
    let touching = L::not(penetration.le(zero));
    if !L::any(touching) {
        // Every lane is free of the ground (the common case in flight).
        return Contact { force: Vec3::zero(), active: touching, sliding: touching };
    }
    let normal = mass * penetration * (-vel.z * CONTACT_DAMPING + CONTACT_STIFFNESS);
    let loaded = L::not(normal.le(zero));
    let active = L::and(touching, loaded);
    let speed_sq = vel.x * vel.x + vel.y * vel.y;
    let coulomb = normal * FRICTION_COEFFICIENT / speed_sq.sqrt();
    let sliding = L::and(L::not(speed_sq.eq_lanes(zero)), L::not(viscous.le(coulomb)));
    let k = L::select(sliding, coulomb, viscous);
    let force = Vec3::new(-vel.x * k, -vel.y * k, normal).select(active, Vec3::zero());
    Contact { force, active, sliding }
}

/// `(sin, cos)` of the CPG clock `omega·t_s` for one period of substeps (`t_s = s·h`).
static CPG_CLOCK: LazyLock<Vec<(f64, f64)>> =
    LazyLock::new(|| (0..CPG_PERIOD_SUBSTEPS).map(|s| (OMEGA * (s as f64 * H)).sin_cos()).collect());

/// `(sin(omega·t_s), cos(omega·t_s))` at substep `s`.
#[inline]
pub fn cpg_clock(s: usize) -> (f64, f64) {
    CPG_CLOCK[s % CPG_PERIOD_SUBSTEPS]
}

/// The actuator of one leg in one substep (SPEC 5).
#[derive(Debug, Clone, Copy)]
pub struct Actuator<L: Lanes> {
    /// `sin(psi_i)`, `psi_i = omega·t_s + phi_i`.
    pub sin_psi: L,
    /// `cos(psi_i)`.
    pub cos_psi: L,
    /// The leg's other forces `G_i = F_contact_i + m_i·g_vec`.
    pub other_forces: Vec3<L>,
    /// The PD force before the cap.
    pub uncapped: Vec3<L>,
    /// `|uncapped|`.
    pub uncapped_norm: L,
    /// Whether the cap `a_max·m_i` bound the force.
    pub capped: L::Mask,
    /// The force `F_i` on the leg (`-F_i` acts on the body), N.
    pub force: Vec3<L>,
    /// `|F_i|`.
    pub force_norm: L,
    /// `|v_i|` at the start of the substep.
    pub speed: L,
}

/// Everything one substep computed besides the new state.
#[derive(Debug, Clone, Copy)]
pub struct SubstepRecord<L: Lanes> {
    /// Ground contact of each sphere (body, FL, FR, BL, BR).
    pub contact: [Contact<L>; N_SPHERES],
    /// Actuator of each leg (FL, FR, BL, BR).
    pub actuator: [Actuator<L>; N_LEGS],
    /// Accelerations `a_j`.
    pub accel: [Vec3<L>; N_SPHERES],
}

impl<L: Lanes> SubstepRecord<L> {
    /// `sum_i |F_i|·|v_i|`, the actuator power proxy of this substep (SPEC 8's `E` integrand).
    #[inline(always)]
    pub fn power(&self) -> L {
        let mut p = L::splat(0.0);
        for a in &self.actuator {
            p += a.force_norm * a.speed;
        }
        p
    }
}

/// `(sin(psi_i), cos(psi_i))` of a leg's CPG angle `psi_i = omega·t_s + phi_i`, by the
/// angle-addition formulas from `(sin(phi_i), cos(phi_i))` and the clock
/// `(sin(omega·t_s), cos(omega·t_s))` (both models).
#[inline(always)]
pub fn cpg_angle<L: Lanes>(sin_phase: L, cos_phase: L, clock: (f64, f64)) -> (L, L) {
    let (sin_wt, cos_wt) = clock;
    let (sp, cp) = (sin_phase, cos_phase);
    (sp * cos_wt + cp * sin_wt, cp * cos_wt - sp * sin_wt)
}

/// The PD force of leg `i` before the cap (SPEC 5), its damping linearly implicit in the
/// leg's new velocity, with `G_i` the leg's other forces:
///
/// ```text
/// o_i   = ( sx_i·s_x + A·sin(alpha)·sin(psi_i),  sy_i·s_y,  r_i - h_ref + A·cos(alpha)·cos(psi_i) )
/// do_i  = ( A·omega·sin(alpha)·cos(psi_i),       0,         -A·omega·cos(alpha)·sin(psi_i) )
/// F_i   = ( Kp·(p_b + o_i - p_i) + Kd·(v_b + do_i - v_i) - beta_i·G_i ) / (1 + beta_i)
/// ```
#[inline(always)]
pub fn pd_force<L: Lanes>(
    robot: &Robot<L>,
    world: &World<L>,
    leg: usize,
    (sin_psi, cos_psi): (L, L),
    q: &State<L>,
    other_forces: Vec3<L>,
) -> Vec3<L> {
    let j = 1 + leg;
    let a = robot.stride_amplitude;
    let (sin_a, cos_a) = (world.sin_slope, world.cos_slope);
    let offset = Vec3::new(
        robot.stance_half_length * LEG_SIGN_X[leg] + a * sin_a * sin_psi,
        robot.stance_half_width * LEG_SIGN_Y[leg],
        robot.radius[j] - H_REF + a * cos_a * cos_psi,
    );
    let offset_rate = Vec3::new(a * (OMEGA * sin_a) * cos_psi, L::splat(0.0), -(a * (OMEGA * cos_a) * sin_psi));
    let pd = (q.pos[BODY] + offset - q.pos[j]).scale(KP) + (q.vel[BODY] + offset_rate - q.vel[j]).scale(KD);
    (pd - other_forces * robot.beta[leg]) * robot.inv_one_plus_beta[leg]
}

/// The actuator of leg `leg`: its PD force, then the force cap
///
/// ```text
/// if |F_i| > a_max·m_i:  F_i <- F_i·(a_max·m_i/|F_i|)
/// ```
#[inline(always)]
fn leg_actuator<L: Lanes>(
    robot: &Robot<L>,
    world: &World<L>,
    clock: (f64, f64),
    q: &State<L>,
    contact: &Contact<L>,
    leg: usize,
) -> Actuator<L> {
    let j = 1 + leg;
    let (sin_psi, cos_psi) = cpg_angle(robot.sin_phase[leg], robot.cos_phase[leg], clock);
    let m = robot.mass[j];
    let other_forces = contact.force + world.gravity * m;
    let uncapped = pd_force(robot, world, leg, (sin_psi, cos_psi), q, other_forces);
    let uncapped_norm = uncapped.norm();
    let speed = q.vel[j].norm();
    let cap = m * world.force_cap;
    let capped = uncapped_norm.gt(cap);
    let (force, force_norm) = if L::any(capped) {
        ((uncapped * (cap / uncapped_norm)).select(capped, uncapped), L::select(capped, cap, uncapped_norm))
    } else {
        (uncapped, uncapped_norm)
    };
    Actuator { sin_psi, cos_psi, other_forces, uncapped, uncapped_norm, capped, force, force_norm, speed }
}

/// All forces of one substep, from the state `q_s` at substep index `s`: ground contact of
/// every sphere, then each leg's actuator under the cap, and the accelerations
/// `a_j = (F_actuator_j + F_contact_j)/m_j + g_vec` (`-F_i` on the body). The forward pass
/// runs it, and the reverse pass replays it from the stored state.
#[inline(always)]
pub fn forces<L: Lanes>(robot: &Robot<L>, world: &World<L>, s: usize, q: &State<L>) -> SubstepRecord<L> {
    let clock = cpg_clock(s);
    // Spelled out rather than `array::from_fn`, which does not inline here.
    let c = |j: usize| ground_contact(robot.mass[j], robot.radius[j], robot.viscous[j], q.pos[j], q.vel[j]);
    let contact = [c(0), c(1), c(2), c(3), c(4)];
    let a = |leg: usize| leg_actuator(robot, world, clock, q, &contact[1 + leg], leg);
    let actuator = [a(0), a(1), a(2), a(3)];
    let g = world.gravity;
    let mut body_actuation = Vec3::zero();
    for a in &actuator {
        body_actuation -= a.force;
    }
    let mut accel = [Vec3::zero(); N_SPHERES];
    accel[BODY] = (body_actuation + contact[BODY].force) * robot.inv_mass[BODY] + g;
    for i in 0..N_LEGS {
        accel[1 + i] = (actuator[i].force + contact[1 + i].force) * robot.inv_mass[1 + i] + g;
    }
    SubstepRecord { contact, actuator, accel }
}

/// Semi-implicit Euler: `v_j <- v_j + h·a_j`, then `p_j <- p_j + h·v_j` with the new velocity.
#[inline(always)]
pub fn integrate<L: Lanes>(q: &State<L>, record: &SubstepRecord<L>) -> State<L> {
    let mut next = *q;
    for j in 0..N_SPHERES {
        next.vel[j] = q.vel[j] + record.accel[j].scale(H);
        next.pos[j] = q.pos[j] + next.vel[j].scale(H);
    }
    next
}

/// One substep `q_s -> q_(s+1)` at substep index `s`: [`forces`], then [`integrate`].
#[inline(always)]
pub fn substep<L: Lanes>(robot: &Robot<L>, world: &World<L>, s: usize, q: &State<L>) -> (State<L>, SubstepRecord<L>) {
    let record = forces(robot, world, s, q);
    (integrate(q, &record), record)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Design;

    fn centre_robot() -> Robot<f64> {
        Robot::from_raw(&Design::centre().raw)
    }

    #[test]
    fn contact_is_continuous_at_touch_down() {
        let c = ground_contact(1.0, 0.1, 1.0 / FRICTION_TIME, Vec3::new(0.0, 0.0, 0.1 - 1e-12), Vec3::new(0.0, 0.0, -0.5));
        assert!(c.force.z > 0.0 && c.force.z < 1e-6);
        let c = ground_contact(1.0, 0.1, 1.0 / FRICTION_TIME, Vec3::new(0.0, 0.0, 0.1), Vec3::new(0.0, 0.0, -0.5));
        assert!(!c.active && c.force.z == 0.0);
    }

    #[test]
    fn friction_never_exceeds_the_coulomb_cone() {
        for vx in [1e-6, 1e-3, 0.01, 0.1, 1.0, 10.0] {
            let c = ground_contact(2.0f64, 0.1, 2.0 / FRICTION_TIME, Vec3::new(0.0, 0.0, 0.09), Vec3::new(vx, -0.3 * vx, 0.0));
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
                let (next, rec) = substep(&robot, &world, s, &q);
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
            q = substep(&robot, &world, s, &q).0;
        }
        let end = momentum(&q);
        assert!((end - start).norm() < 1e-12, "{start:?} -> {end:?}");
    }
}
