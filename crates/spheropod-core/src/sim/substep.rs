//! One substep of the simulation (SPEC 5–7), generic over the scalar.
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
//! The function returns, beside the new state, a [`SubstepRecord`] of every intermediate the
//! loss, the metrics and the reverse pass (`sim::adjoint`) need.
//!
//! See docs/MODEL.md §5 (controller), §6 (contact) and §7 (integration, initial state).

use crate::math::{Scalar, Vec3, Vec3f};
use crate::model::constants::*;
use crate::sim::robot::Robot;
use std::sync::LazyLock;

/// The state of the five spheres: positions and velocities, in sphere order (body, FL, FR, BL, BR).
#[derive(Debug, Clone, Copy)]
pub struct State<T> {
    /// Positions `p_j`, m.
    pub pos: [Vec3<T>; N_SPHERES],
    /// Velocities `v_j`, m/s.
    pub vel: [Vec3<T>; N_SPHERES],
}

impl<T: Scalar> State<T> {
    /// The initial state of SPEC 7: body at `(0, 0, h_ref)`, leg `i` at `(sx_i·s_x, sy_i·s_y, r_i)`
    /// resting on the ground, every velocity zero.
    pub fn initial(robot: &Robot<T>) -> Self {
        let zero = T::constant(0.0);
        let mut pos = [Vec3::zero(); N_SPHERES];
        pos[BODY] = Vec3::new(zero, zero, T::constant(H_REF));
        for i in 0..N_LEGS {
            pos[1 + i] = Vec3::new(robot.stance_half_length * LEG_SIGN_X[i], robot.stance_half_width * LEG_SIGN_Y[i], robot.radius[1 + i]);
        }
        Self { pos, vel: [Vec3::zero(); N_SPHERES] }
    }

    /// The height of the centre of mass, `sum_j m_j·z_j / M`.
    #[inline]
    pub(crate) fn centre_of_mass_height(&self, robot: &Robot<T>) -> T {
        let mut z = T::constant(0.0);
        for j in 0..N_SPHERES {
            z += self.pos[j].z * robot.mass[j];
        }
        z * (1.0 / TOTAL_MASS)
    }

    /// The centre of mass, `sum_j m_j·p_j / M`.
    pub fn centre_of_mass(&self, robot: &Robot<T>) -> Vec3<T> {
        let mut c = Vec3::zero();
        for j in 0..N_SPHERES {
            c += self.pos[j] * robot.mass[j];
        }
        c.scale(1.0 / TOTAL_MASS)
    }

    /// The real parts.
    pub fn value(&self) -> State<f64> {
        State { pos: self.pos.map(|p| p.value()), vel: self.vel.map(|v| v.value()) }
    }
}

/// Which branch of the contact law of SPEC 6 a sphere is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ContactBranch {
    /// `pen <= 0`: not touching the ground.
    #[default]
    Free,
    /// `pen > 0` but the Hunt–Crossley normal force is not positive (separating fast).
    Unloaded,
    /// Touching, friction in its viscous regime `ft = -vt·m/tau_f` (also at `|vt| = 0`, where
    /// the force is zero and its derivative is the viscous one, the limit of both sides).
    Viscous,
    /// Touching, friction at the Coulomb limit `ft = -mu·fn·vt/|vt|`.
    Sliding,
}

/// The ground contact of one sphere in one substep.
#[derive(Debug, Clone, Copy, Default)]
pub struct Contact<T> {
    /// The contact force `F_contact_j`, N.
    pub force: Vec3<T>,
    /// The branch of the contact law.
    pub branch: ContactBranch,
}

impl<T> Contact<T> {
    /// Whether the contact force is non-zero (SPEC 10's "in contact").
    pub fn in_contact(&self) -> bool {
        !matches!(self.branch, ContactBranch::Free | ContactBranch::Unloaded)
    }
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
#[inline(always)]
pub(crate) fn ground_contact<T: Scalar>(mass: T, radius: T, pos: Vec3<T>, vel: Vec3<T>, friction_time: f64) -> Contact<T> {
    let penetration = radius - pos.z;
    if penetration.value() <= 0.0 {
        return Contact { force: Vec3::zero(), branch: ContactBranch::Free };
    }
    let normal = mass * penetration * (-vel.z * CONTACT_DAMPING + CONTACT_STIFFNESS);
    if normal.value() <= 0.0 {
        return Contact { force: Vec3::zero(), branch: ContactBranch::Unloaded };
    }
    let viscous = mass / friction_time;
    let speed_sq = vel.x * vel.x + vel.y * vel.y;
    let (k, branch) = if speed_sq.value() == 0.0 {
        (viscous, ContactBranch::Viscous)
    } else {
        let coulomb = normal * FRICTION_COEFFICIENT / speed_sq.sqrt();
        if viscous.value() <= coulomb.value() {
            (viscous, ContactBranch::Viscous)
        } else {
            (coulomb, ContactBranch::Sliding)
        }
    };
    Contact { force: Vec3::new(-vel.x * k, -vel.y * k, normal), branch }
}

/// `(sin, cos)` of the CPG clock `omega·t_s` for one period of substeps (`t_s = s·h`).
static CPG_CLOCK: LazyLock<Vec<(f64, f64)>> =
    LazyLock::new(|| (0..CPG_PERIOD_SUBSTEPS).map(|s| (OMEGA * (s as f64 * H)).sin_cos()).collect());

/// `(sin(omega·t_s), cos(omega·t_s))` at substep `s`.
#[inline]
pub(crate) fn cpg_clock(s: usize) -> (f64, f64) {
    CPG_CLOCK[s % CPG_PERIOD_SUBSTEPS]
}

/// The actuator of one leg in one substep (SPEC 5).
#[derive(Debug, Clone, Copy, Default)]
pub struct Actuator<T> {
    /// `sin(psi_i)`, `psi_i = omega·t_s + phi_i`.
    pub sin_psi: T,
    /// `cos(psi_i)`.
    pub cos_psi: T,
    /// The leg's other forces `G_i = F_contact_i + m_i·g_vec`.
    pub other_forces: Vec3<T>,
    /// `beta_i = h·Kd/m_i`.
    pub beta: T,
    /// The PD force before the cap.
    pub uncapped: Vec3<T>,
    /// `|uncapped|`.
    pub uncapped_norm: T,
    /// Whether the cap `a_max·m_i` bound the force.
    pub capped: bool,
    /// The force `F_i` on the leg (`-F_i` acts on the body), N.
    pub force: Vec3<T>,
    /// `|F_i|`.
    pub force_norm: T,
    /// `|v_i|` at the start of the substep.
    pub speed: T,
}

/// Everything one substep computed besides the new state.
#[derive(Debug, Clone, Copy)]
pub struct SubstepRecord<T> {
    /// Ground contact of each sphere (body, FL, FR, BL, BR).
    pub contact: [Contact<T>; N_SPHERES],
    /// Actuator of each leg (FL, FR, BL, BR).
    pub actuator: [Actuator<T>; N_LEGS],
    /// Accelerations `a_j`.
    pub accel: [Vec3<T>; N_SPHERES],
}

impl<T: Scalar> SubstepRecord<T> {
    /// `sum_i |F_i|·|v_i|`, the actuator power proxy of this substep (SPEC 8's `E` integrand).
    pub fn power(&self) -> T {
        let mut p = T::constant(0.0);
        for a in &self.actuator {
            p += a.force_norm * a.speed;
        }
        p
    }
}

/// The world a substep runs in: the gravity vector and the force cap.
#[derive(Debug, Clone, Copy)]
pub struct World {
    /// `g_vec` in the slope frame.
    pub gravity: Vec3f,
    /// Force cap `a_max`, N/kg.
    pub force_cap: f64,
    /// `sin(alpha)`.
    pub sin_slope: f64,
    /// `cos(alpha)`.
    pub cos_slope: f64,
    /// Friction regularisation time `tau_f`, s.
    pub friction_time: f64,
}

impl World {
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

/// `(sin(psi_i), cos(psi_i))` of leg `i`'s CPG angle `psi_i = omega·t_s + phi_i`, by the
/// angle-addition formulas from the clock `(sin(omega·t_s), cos(omega·t_s))`.
#[inline(always)]
pub(crate) fn cpg_angle<T: Scalar>(robot: &Robot<T>, clock: (f64, f64), leg: usize) -> (T, T) {
    let (sin_wt, cos_wt) = clock;
    let (sp, cp) = (robot.sin_phase[leg], robot.cos_phase[leg]);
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
pub(crate) fn pd_force<T: Scalar>(
    robot: &Robot<T>,
    world: &World,
    leg: usize,
    (sin_psi, cos_psi): (T, T),
    q: &State<T>,
    other_forces: Vec3<T>,
) -> Vec3<T> {
    let j = 1 + leg;
    let a = robot.stride_amplitude;
    let (sin_a, cos_a) = (world.sin_slope, world.cos_slope);
    let offset = Vec3::new(
        robot.stance_half_length * LEG_SIGN_X[leg] + a * sin_a * sin_psi,
        robot.stance_half_width * LEG_SIGN_Y[leg],
        robot.radius[j] - H_REF + a * cos_a * cos_psi,
    );
    let offset_rate = Vec3::new(a * (OMEGA * sin_a) * cos_psi, T::constant(0.0), -(a * (OMEGA * cos_a) * sin_psi));
    let pd = (q.pos[BODY] + offset - q.pos[j]).scale(KP) + (q.vel[BODY] + offset_rate - q.vel[j]).scale(KD);
    (pd - other_forces * robot.beta[leg]) * robot.inv_one_plus_beta[leg]
}

/// The PD force of a leg before the cap, with the two lengths the rest of the substep needs.
#[derive(Debug, Clone, Copy)]
pub struct PdForce<T> {
    /// The force before the cap.
    pub force: Vec3<T>,
    /// Its length.
    pub norm: T,
    /// The leg's speed `|v_i|` at the start of the substep.
    pub leg_speed: T,
}

impl<T: Scalar> PdForce<T> {
    /// A PD force, measuring both lengths.
    #[inline(always)]
    pub fn new(force: Vec3<T>, leg_velocity: Vec3<T>) -> Self {
        Self { force, norm: force.norm(), leg_speed: leg_velocity.norm() }
    }
}

/// The actuator of leg `leg`: its PD force from `uncapped`, then the force cap.
#[inline(always)]
fn leg_actuator<T: Scalar, U>(
    robot: &Robot<T>,
    world: &World,
    clock: (f64, f64),
    contact: &Contact<T>,
    leg: usize,
    uncapped: &U,
) -> Actuator<T>
where
    U: Fn(usize, (T, T), Vec3<T>) -> PdForce<T>,
{
    let j = 1 + leg;
    let (sin_psi, cos_psi) = cpg_angle(robot, clock, leg);
    let m = robot.mass[j];
    let other_forces = contact.force + Vec3::constant(world.gravity) * m;
    let pd = uncapped(leg, (sin_psi, cos_psi), other_forces);
    let (uncapped, uncapped_norm) = (pd.force, pd.norm);
    let cap = m * world.force_cap;
    let capped = uncapped_norm.value() > cap.value();
    let (force, force_norm) = if capped { (uncapped * (cap / uncapped_norm), cap) } else { (uncapped, uncapped_norm) };
    Actuator {
        sin_psi,
        cos_psi,
        other_forces,
        beta: robot.beta[leg],
        uncapped,
        uncapped_norm,
        capped,
        force,
        force_norm,
        speed: pd.leg_speed,
    }
}

/// All forces of one substep, from the state `q_s`: ground contact of every sphere, then each
/// leg's actuator, with its PD force from `uncapped(leg, (sin psi, cos psi), G_i)` (the
/// forward pass passes `pd_force`; the reverse pass the [`PdForce`]s it stored), under the cap
///
/// ```text
/// if |F_i| > a_max·m_i:  F_i <- F_i·(a_max·m_i/|F_i|)
/// ```
///
/// and the accelerations `a_j = (F_actuator_j + F_contact_j)/m_j + g_vec` (`-F_i` on the body).
#[inline(always)]
pub fn forces<T: Scalar, U>(robot: &Robot<T>, world: &World, s: usize, q: &State<T>, uncapped: U) -> SubstepRecord<T>
where
    U: Fn(usize, (T, T), Vec3<T>) -> PdForce<T>,
{
    let clock = cpg_clock(s);
    // Spelled out rather than `array::from_fn`, which does not inline here.
    let c = |j: usize| ground_contact(robot.mass[j], robot.radius[j], q.pos[j], q.vel[j], world.friction_time);
    let contact = [c(0), c(1), c(2), c(3), c(4)];
    let g = Vec3::constant(world.gravity);
    let a = |leg: usize| leg_actuator(robot, world, clock, &contact[1 + leg], leg, &uncapped);
    let actuator = [a(0), a(1), a(2), a(3)];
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

/// One substep `q_s -> q_(s+1)` at substep index `s`: [`forces`], then semi-implicit Euler.
#[inline(always)]
pub fn substep<T: Scalar>(robot: &Robot<T>, world: &World, s: usize, q: &State<T>) -> (State<T>, SubstepRecord<T>) {
    let record = forces(robot, world, s, q, |leg, angle, other| PdForce::new(pd_force(robot, world, leg, angle, q, other), q.vel[1 + leg]));
    (integrate(q, &record), record)
}

/// Semi-implicit Euler: `v_j <- v_j + h·a_j`, then `p_j <- p_j + h·v_j` with the new velocity.
#[inline(always)]
pub(crate) fn integrate<T: Scalar>(q: &State<T>, record: &SubstepRecord<T>) -> State<T> {
    let accel = &record.accel;
    let mut next = *q;
    for j in 0..N_SPHERES {
        next.vel[j] = q.vel[j] + accel[j].scale(H);
        next.pos[j] = q.pos[j] + next.vel[j].scale(H);
    }
    next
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
        let c = ground_contact(1.0, 0.1, Vec3::new(0.0, 0.0, 0.1 - 1e-12), Vec3::new(0.0, 0.0, -0.5), FRICTION_TIME);
        assert!(c.force.z > 0.0 && c.force.z < 1e-6);
        let c = ground_contact(1.0, 0.1, Vec3::new(0.0, 0.0, 0.1), Vec3::new(0.0, 0.0, -0.5), FRICTION_TIME);
        assert_eq!(c.branch, ContactBranch::Free);
    }

    #[test]
    fn friction_never_exceeds_the_coulomb_cone() {
        for vx in [1e-6, 1e-3, 0.01, 0.1, 1.0, 10.0] {
            let c = ground_contact(2.0f64, 0.1, Vec3::new(0.0, 0.0, 0.09), Vec3::new(vx, -0.3 * vx, 0.0), FRICTION_TIME);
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
                    assert!(a.force.value().norm() <= limit * (1.0 + 1e-12));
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
