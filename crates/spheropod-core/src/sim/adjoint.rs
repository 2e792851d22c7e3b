//! The reverse pass: the exact gradient `dL/du` of the loss through all `S` substeps.
//!
//! The forward pass stores the states `q_0..q_S` and each substep's PD forces (3.2 MB at the
//! full horizon). The reverse pass walks back from `q_S`, recomputes each substep's other
//! intermediates from its start state with the same [`forces`] code the forward pass ran, and applies the
//! vector–Jacobian product of that substep by hand. The adjoint of the state,
//! `(p̄_j, v̄_j) = (dL/dp_j, dL/dv_j)`, flows backwards; the adjoints of the robot's
//! parameters (radii, masses, stance, amplitude, phases) accumulate along the way, and at the
//! end go through the mass model and the reparameterisation to `dL/dtheta` and `dL/du`.
//!
//! Semi-implicit Euler `v' = v + h·a`, `p' = p + h·v'` reverses as
//!
//! ```text
//! v̄' = v̄'_direct + h·p̄'        p̄ = p̄'        v̄ = v̄'        ā = h·v̄'
//! ```
//!
//! and every force's adjoint follows from `a_j = (F_actuator_j + F_contact_j)/m_j + g_vec`.
//! Branches (contact, friction regime, force cap) are those the forward pass took: the
//! gradient is that of the branch the trajectory is on, as forward-mode dual numbers over the
//! same code give it (tests check both agree to rounding).

use crate::math::Vec3f;
use crate::model::constants::*;
use crate::model::design::{dtheta_du, BODY_RADIUS, LEG_RADIUS, N_PARAMS, PHASE, STANCE_HALF_LENGTH, STANCE_HALF_WIDTH, STRIDE_AMPLITUDE};
use crate::model::mass::mass_jacobian;
use crate::model::Design;
use crate::sim::loss::LossTerms;
use crate::sim::robot::Robot;
use crate::sim::rollout::{rollout, rollout_with_metrics, Evaluation};
use crate::sim::substep::{forces, Contact, ContactBranch, PdForce, State, SubstepRecord, World};
use crate::sim::Scenario;
use serde::{Deserialize, Serialize};

/// The gradient of the loss.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gradient {
    /// `dL/du`, over the raw vector the optimiser moves.
    pub raw: [f64; N_PARAMS],
    /// `dL/dtheta`, over the physical design (`raw_j = theta_j · dtheta_j/du_j`).
    pub theta: [f64; N_PARAMS],
}

/// Adjoints of the robot's parameters, accumulated over the trajectory.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct RobotAdjoint {
    pub(crate) radius: [f64; N_SPHERES],
    pub(crate) mass: [f64; N_SPHERES],
    pub(crate) stance_half_length: f64,
    pub(crate) stance_half_width: f64,
    pub(crate) stride_amplitude: f64,
    /// `dL/dphi_i / A`, scaled by the amplitude at the end.
    pub(crate) phase_over_amplitude: [f64; N_LEGS],
    /// Per leg, the sum over substeps of the adjoint of the PD numerator `N_i`, through which
    /// the stance `s_x, s_y` and the radius `r_i` enter (`Kp·(sx·s_x, sy·s_y, r_i)`).
    pub(crate) numerator_sum: [Vec3f; N_LEGS],
}

/// Adjoint of the state: `dL/dp_j`, `dL/dv_j`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StateAdjoint {
    pub(crate) pos: [Vec3f; N_SPHERES],
    pub(crate) vel: [Vec3f; N_SPHERES],
}

/// What the forward pass keeps for the reverse pass: every state `q_0..q_S` and, per
/// substep, the legs' PD forces before the cap with their lengths and the legs' speeds
/// (400 bytes a substep: 3.2 MB at the full horizon). The reverse pass recomputes the rest of
/// each substep (contacts, cap, accelerations) from these, with the same [`forces`] code the
/// forward pass ran.
struct Tape {
    states: Vec<State<f64>>,
    uncapped: Vec<[PdForce<f64>; N_LEGS]>,
}

impl Tape {
    fn new(robot: &Robot<f64>, substeps: usize) -> Self {
        let mut states = Vec::with_capacity(substeps + 1);
        states.push(State::initial(robot));
        Self { states, uncapped: Vec::with_capacity(substeps) }
    }
    #[inline(always)]
    fn record(&mut self, record: &SubstepRecord<f64>, next: &State<f64>) {
        self.states.push(*next);
        let a = &record.actuator;
        let pd = |i: usize| PdForce { force: a[i].uncapped, norm: a[i].uncapped_norm, leg_speed: a[i].speed };
        self.uncapped.push([pd(0), pd(1), pd(2), pd(3)]);
    }
}

/// Evaluate a design (loss, terms, metrics) and the exact gradient of its loss.
pub fn evaluate_with_gradient(design: &Design, scenario: &Scenario) -> (Evaluation, Gradient) {
    let robot = Robot::<f64>::from_raw(&design.raw);
    let mut tape = Tape::new(&robot, scenario.substeps());
    let (terms, metrics) = rollout_with_metrics(&robot, scenario, |_, _, record, next| tape.record(record, next));
    let evaluation = Evaluation::of(&robot, terms, metrics);
    let gradient = reverse_pass(design, scenario, &robot, &tape);
    (evaluation, gradient)
}

/// The loss terms and the exact gradient, without the trajectory metrics: what one
/// optimiser iteration needs, and the fastest way to get it.
pub fn loss_and_gradient(design: &Design, scenario: &Scenario) -> (LossTerms<f64>, Gradient) {
    let robot = Robot::<f64>::from_raw(&design.raw);
    let mut tape = Tape::new(&robot, scenario.substeps());
    let terms = rollout(&robot, scenario, |_, _, record, next| tape.record(record, next));
    let gradient = reverse_pass(design, scenario, &robot, &tape);
    (terms, gradient)
}

/// The reverse pass over the tape of a forward pass.
fn reverse_pass(design: &Design, scenario: &Scenario, robot: &Robot<f64>, tape: &Tape) -> Gradient {
    let robot = *robot;
    let states = &tape.states;
    let world = World::of(scenario);
    let substeps = scenario.substeps();
    debug_assert_eq!(states.len(), substeps + 1);

    let n = substeps as f64;
    let mut bar = RobotAdjoint::default();
    let zero = Vec3f::new(0.0, 0.0, 0.0);
    let mut q_bar = StateAdjoint { pos: [zero; N_SPHERES], vel: [zero; N_SPHERES] };

    // d_x = x_CoM(q_S) - x_CoM(q_0), entering L with weight -1.
    centre_of_mass_x_adjoint(&robot, &states[substeps], -1.0, &mut q_bar, &mut bar);
    for s in (0..substeps).rev() {
        let next = &states[s + 1];
        // Terms at q_(s+1): -0.3·z_CoM, 0.4·(z_b - h_ref)², 0.1·vz_b², each a mean over S.
        let w_height = -WEIGHT_HEIGHT / n / TOTAL_MASS;
        for j in 0..N_SPHERES {
            q_bar.pos[j].z += w_height * robot.mass[j];
            bar.mass[j] += w_height * next.pos[j].z;
        }
        q_bar.pos[BODY].z += WEIGHT_POSTURE / n * 2.0 * (next.pos[BODY].z - H_REF);
        q_bar.vel[BODY].z += WEIGHT_BOUNCE / n * 2.0 * next.vel[BODY].z;

        let q = &states[s];
        let stored = &tape.uncapped[s];
        let record = forces(&robot, &world, s, q, |leg, _, _| stored[leg]);
        substep_adjoint(&robot, &world, q, &record, WEIGHT_ENERGY / n, &mut q_bar, &mut bar);
    }
    finish_reverse_pass(&design.raw, &robot, &states[0], &mut q_bar, &mut bar)
}

/// The end of the reverse pass, once the adjoint has reached `q_0`: the `-x_CoM(q_0)` half
/// of `d_x`, the initial state's and the summed PD numerators' dependence on the design, then
/// [`gradient_of`]. The lane engine ends each lane here too.
pub(crate) fn finish_reverse_pass(
    raw: &[f64; N_PARAMS],
    robot: &Robot<f64>,
    q0: &State<f64>,
    q_bar: &mut StateAdjoint,
    bar: &mut RobotAdjoint,
) -> Gradient {
    centre_of_mass_x_adjoint(robot, q0, 1.0, q_bar, bar);
    for i in 0..N_LEGS {
        let n = bar.numerator_sum[i];
        bar.stance_half_length += KP * LEG_SIGN_X[i] * n.x;
        bar.stance_half_width += KP * LEG_SIGN_Y[i] * n.y;
        bar.radius[1 + i] += KP * n.z;
        bar.stance_half_length += LEG_SIGN_X[i] * q_bar.pos[1 + i].x;
        bar.stance_half_width += LEG_SIGN_Y[i] * q_bar.pos[1 + i].y;
        bar.radius[1 + i] += q_bar.pos[1 + i].z;
    }
    gradient_of(raw, robot, bar)
}

/// Accumulate the adjoint of `weight · x_CoM(q)` with `x_CoM = sum_j m_j·x_j / M`.
fn centre_of_mass_x_adjoint(robot: &Robot<f64>, q: &State<f64>, weight: f64, q_bar: &mut StateAdjoint, bar: &mut RobotAdjoint) {
    for j in 0..N_SPHERES {
        q_bar.pos[j].x += weight * robot.mass[j] / TOTAL_MASS;
        bar.mass[j] += weight * q.pos[j].x / TOTAL_MASS;
    }
}

/// From the parameter adjoints to `dL/dtheta` (through the mass model) and `dL/du`.
fn gradient_of(raw: &[f64; N_PARAMS], robot: &Robot<f64>, bar: &RobotAdjoint) -> Gradient {
    let jac = mass_jacobian(&robot.radius);
    let mut radius_bar = bar.radius;
    for (k, r) in radius_bar.iter_mut().enumerate() {
        for j in 0..N_SPHERES {
            *r += jac[j][k] * bar.mass[j];
        }
    }
    let mut theta = [0.0; N_PARAMS];
    theta[LEG_RADIUS..LEG_RADIUS + N_LEGS].copy_from_slice(&radius_bar[1..1 + N_LEGS]);
    theta[BODY_RADIUS] = radius_bar[BODY];
    theta[STANCE_HALF_LENGTH] = bar.stance_half_length;
    theta[STANCE_HALF_WIDTH] = bar.stance_half_width;
    theta[STRIDE_AMPLITUDE] = bar.stride_amplitude;
    for i in 1..N_LEGS {
        theta[PHASE + i - 1] = bar.phase_over_amplitude[i] * robot.stride_amplitude;
    }
    let scale = dtheta_du(raw);
    Gradient { raw: std::array::from_fn(|j| theta[j] * scale[j]), theta }
}

/// The vector–Jacobian product of one substep: on entry `q_bar` is the adjoint of `q_(s+1)`,
/// on exit that of `q_s`; parameter adjoints accumulate into `bar`. `energy_weight` is
/// `0.005/S`, the weight of this substep's power `sum_i |F_i|·|v_i|` in the loss.
#[inline(always)]
fn substep_adjoint(
    robot: &Robot<f64>,
    world: &World,
    q: &State<f64>,
    record: &SubstepRecord<f64>,
    energy_weight: f64,
    q_bar: &mut StateAdjoint,
    bar: &mut RobotAdjoint,
) {
    let zero = Vec3f::new(0.0, 0.0, 0.0);
    // p' = p + h·v',  v' = v + h·a
    let mut accel_bar = [zero; N_SPHERES];
    for j in 0..N_SPHERES {
        q_bar.vel[j] += q_bar.pos[j].scale(H);
        accel_bar[j] = q_bar.vel[j].scale(H);
    }
    let g = world.gravity;
    let mut contact_bar = [zero; N_SPHERES];
    let mut force_bar = [zero; N_LEGS];

    // Body: a_b = (-sum_i F_i + F_contact_b)/m_b + g_vec
    let per_mass = accel_bar[BODY].scale(robot.inv_mass[BODY]);
    contact_bar[BODY] += per_mass;
    for f in force_bar.iter_mut() {
        *f -= per_mass;
    }
    bar.mass[BODY] -= per_mass.dot(record.accel[BODY] - g);

    let (sin_a, cos_a) = (world.sin_slope, world.cos_slope);
    let omega_kd = OMEGA * KD;
    let mut amplitude_bar = 0.0;
    for i in 0..N_LEGS {
        let j = 1 + i;
        let m = robot.mass[j];
        let act = &record.actuator[i];
        // a_i = (F_i + F_contact_i)/m_i + g_vec
        let per_mass = accel_bar[j].scale(robot.inv_mass[j]);
        force_bar[i] += per_mass;
        contact_bar[j] += per_mass;
        let mut mass_bar = -per_mass.dot(record.accel[j] - g);

        // Power |F_i|·|v_i| (|F_i| = a_max·m_i when capped).
        if act.capped {
            mass_bar += energy_weight * act.speed * world.force_cap;
        } else if act.force_norm > 0.0 {
            force_bar[i] += act.force.scale(energy_weight * act.speed / act.force_norm);
        }
        if act.speed > 0.0 {
            q_bar.vel[j] += q.vel[j].scale(energy_weight * act.force_norm / act.speed);
        }

        // Cap: F = Fu·(a_max·m/|Fu|).
        let uncapped_bar = if act.capped {
            let n = act.uncapped_norm;
            let unit = act.uncapped.scale(1.0 / n);
            let along = force_bar[i].dot(unit);
            mass_bar += world.force_cap * along;
            (force_bar[i] - unit.scale(along)).scale(world.force_cap * m / n)
        } else {
            force_bar[i]
        };

        // Fu = N/(1 + beta),  N = Kp·(p_b + o - p_i) + Kd·(v_b + do - v_i) - beta·G
        let beta = act.beta;
        let inv_d = robot.inv_one_plus_beta[i];
        let numerator_bar = uncapped_bar.scale(inv_d);
        let beta_bar = -(uncapped_bar.dot(act.uncapped) * inv_d) - numerator_bar.dot(act.other_forces);
        let offset_bar = numerator_bar.scale(KP);
        let rate_bar = numerator_bar.scale(KD);
        q_bar.pos[BODY] += offset_bar;
        q_bar.pos[j] -= offset_bar;
        q_bar.vel[BODY] += rate_bar;
        q_bar.vel[j] -= rate_bar;
        // G = F_contact + m·g_vec;  beta = h·Kd/m
        let other_bar = numerator_bar.scale(-beta);
        contact_bar[j] += other_bar;
        mass_bar += other_bar.dot(g) - beta_bar * beta * robot.inv_mass[j];
        bar.mass[j] += mass_bar;

        // o_i and do_i/dt. The stance and radius terms are linear in the numerator's adjoint,
        // so its sum over the substeps is kept and scaled at the end; with
        // P = Kp·sin(psi) + omega·Kd·cos(psi) and Q = Kp·cos(psi) - omega·Kd·sin(psi),
        // dN/dA = (sin(alpha)·P, 0, cos(alpha)·Q) and dN/dphi = A·(sin(alpha)·Q, 0, -cos(alpha)·P).
        bar.numerator_sum[i] += numerator_bar;
        let (sp, cp) = (act.sin_psi, act.cos_psi);
        let p = KP * sp + omega_kd * cp;
        let q_ = KP * cp - omega_kd * sp;
        let (x_bar, z_bar) = (sin_a * numerator_bar.x, cos_a * numerator_bar.z);
        amplitude_bar += x_bar * p + z_bar * q_;
        bar.phase_over_amplitude[i] += x_bar * q_ - z_bar * p;
    }
    bar.stride_amplitude += amplitude_bar;

    for j in 0..N_SPHERES {
        contact_adjoint(robot, world, j, q, &record.contact[j], contact_bar[j], q_bar, bar);
    }
}

/// The vector–Jacobian product of [`crate::sim::substep::ground_contact`] for sphere `j`.
// The arguments are the forward pass's inputs and the adjoints of its outputs, as in the
// equations; a struct of them would exist for this one call.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn contact_adjoint(
    robot: &Robot<f64>,
    world: &World,
    j: usize,
    q: &State<f64>,
    contact: &Contact<f64>,
    force_bar: Vec3f,
    q_bar: &mut StateAdjoint,
    bar: &mut RobotAdjoint,
) {
    let (m, p, v) = (robot.mass[j], q.pos[j], q.vel[j]);
    let normal = contact.force.z;
    let mut normal_bar = force_bar.z;
    match contact.branch {
        ContactBranch::Free | ContactBranch::Unloaded => return,
        ContactBranch::Viscous => {
            // ft = -vt·m/tau_f
            q_bar.vel[j].x -= force_bar.x * m / world.friction_time;
            q_bar.vel[j].y -= force_bar.y * m / world.friction_time;
            bar.mass[j] -= (force_bar.x * v.x + force_bar.y * v.y) / world.friction_time;
        }
        ContactBranch::Sliding => {
            // ft = -mu·fn·vt/|vt|
            let speed = (v.x * v.x + v.y * v.y).sqrt();
            let (tx, ty) = (v.x / speed, v.y / speed);
            let along = force_bar.x * tx + force_bar.y * ty;
            normal_bar -= FRICTION_COEFFICIENT * along;
            let k = FRICTION_COEFFICIENT * normal / speed;
            q_bar.vel[j].x -= k * (force_bar.x - tx * along);
            q_bar.vel[j].y -= k * (force_bar.y - ty * along);
        }
    }
    // fn = m·pen·(K_c - D_c·vz),  pen = r - z
    let penetration = robot.radius[j] - p.z;
    let stiffness = CONTACT_STIFFNESS - CONTACT_DAMPING * v.z;
    bar.mass[j] += normal_bar * penetration * stiffness;
    let penetration_bar = normal_bar * m * stiffness;
    q_bar.vel[j].z -= normal_bar * m * penetration * CONTACT_DAMPING;
    bar.radius[j] += penetration_bar;
    q_bar.pos[j].z -= penetration_bar;
}
