//! The reverse pass: the exact gradient `dL/du` of SPEC's loss through all `S` substeps, over
//! the lanes.
//!
//! The forward pass stores the states `q_0..q_S` (240 bytes a substep and lane: 1.9 MB a
//! design at the full horizon). The reverse pass walks back from `q_S`, replays each substep's
//! intermediates from its start state with the same [`forces`] code the forward pass ran (the
//! same bits; cheaper than moving them through memory), and applies the vector–Jacobian
//! product of that substep by hand. The adjoint of the state, `(p̄_j, v̄_j) = (dL/dp_j,
//! dL/dv_j)`, flows backwards; the adjoints of the robot's parameters (radii, masses, stance,
//! amplitude, phases) accumulate along the way, and at the end go, lane by lane, through the
//! mass model and the reparameterisation to `dL/dtheta` and `dL/du`.
//!
//! Semi-implicit Euler `v' = v + h·a`, `p' = p + h·v'` reverses as
//!
//! ```text
//! v̄' = v̄'_direct + h·p̄'        p̄ = p̄'        v̄ = v̄'        ā = h·v̄'
//! ```
//!
//! and every force's adjoint follows from `a_j = (F_actuator_j + F_contact_j)/m_j + g_vec`.
//! Branches (contact, friction regime, force cap) are those the forward pass took, as masks:
//! the gradient is that of the branch the trajectory is on, as forward-mode dual numbers over
//! the same code give it (tests check both agree to rounding). Where a branch updates an
//! accumulator, the update is computed everywhere and kept where its mask holds
//! (`select(mask, x + dx, x)`, never `x + select(mask, dx, 0)`, which would turn a `-0.0`
//! into `+0.0`).

use crate::math::{Lanes, Vec3};
use crate::model::constants::*;
use crate::model::design::{dtheta_du, BODY_RADIUS, LEG_RADIUS, N_PARAMS, PHASE, STANCE_HALF_LENGTH, STANCE_HALF_WIDTH, STRIDE_AMPLITUDE};
use crate::model::mass::mass_jacobian;
use crate::sim::output::Gradient;
use crate::sim::spec::robot::Robot;
use crate::sim::spec::rollout::Observer;
use crate::sim::spec::substep::{forces, Contact, State, SubstepRecord, World};
use std::any::Any;
use std::cell::RefCell;

/// Adjoints of the robot's parameters, accumulated over the trajectory.
#[derive(Debug, Clone, Copy)]
struct RobotAdjoint<L> {
    radius: [L; N_SPHERES],
    mass: [L; N_SPHERES],
    stance_half_length: L,
    stance_half_width: L,
    stride_amplitude: L,
    /// `dL/dphi_i / A`, scaled by the amplitude at the end.
    phase_over_amplitude: [L; N_LEGS],
    /// Per leg, the sum over substeps of the adjoint of the PD numerator `N_i`, through which
    /// the stance `s_x, s_y` and the radius `r_i` enter (`Kp·(sx·s_x, sy·s_y, r_i)`).
    numerator_sum: [Vec3<L>; N_LEGS],
}

impl<L: Lanes> RobotAdjoint<L> {
    fn zero() -> Self {
        let zero = L::splat(0.0);
        Self {
            radius: [zero; N_SPHERES],
            mass: [zero; N_SPHERES],
            stance_half_length: zero,
            stance_half_width: zero,
            stride_amplitude: zero,
            phase_over_amplitude: [zero; N_LEGS],
            numerator_sum: [Vec3::zero(); N_LEGS],
        }
    }
    fn lane(&self, k: usize) -> RobotAdjoint<f64> {
        RobotAdjoint {
            radius: self.radius.map(|x| x.lane(k)),
            mass: self.mass.map(|x| x.lane(k)),
            stance_half_length: self.stance_half_length.lane(k),
            stance_half_width: self.stance_half_width.lane(k),
            stride_amplitude: self.stride_amplitude.lane(k),
            phase_over_amplitude: self.phase_over_amplitude.map(|x| x.lane(k)),
            numerator_sum: self.numerator_sum.map(|v| v.lane(k)),
        }
    }
}

/// Adjoint of the state: `dL/dp_j`, `dL/dv_j`.
#[derive(Debug, Clone, Copy)]
struct StateAdjoint<L> {
    pos: [Vec3<L>; N_SPHERES],
    vel: [Vec3<L>; N_SPHERES],
}

/// What the forward pass keeps for the reverse pass: every state `q_0..q_S`.
pub(crate) struct Tape<L: Lanes> {
    states: Vec<State<L>>,
}

thread_local! {
    /// The last tape this thread used, kept for its next gradient: a fresh 15 MB allocation per
    /// call would cost page faults, and freed tapes left in the allocator's per-thread arenas
    /// would double the study's memory.
    static SPARE_TAPE: RefCell<Option<Box<dyn Any>>> = const { RefCell::new(None) };
}

impl<L: Lanes> Tape<L> {
    /// A tape for `substeps` substeps, holding `q_0`.
    pub(crate) fn new(robot: &Robot<L>, substeps: usize) -> Self {
        let spare = SPARE_TAPE.with(|s| s.borrow_mut().take());
        let mut states = match spare.and_then(|b| b.downcast::<Vec<State<L>>>().ok()) {
            Some(v) => {
                let mut v = *v;
                v.clear();
                v
            }
            None => Vec::new(),
        };
        states.reserve_exact(substeps + 1);
        states.push(State::initial(robot));
        Self { states }
    }
    /// Keep this tape's memory for the thread's next gradient.
    pub(crate) fn give_back(self) {
        SPARE_TAPE.with(|s| *s.borrow_mut() = Some(Box::new(self.states)));
    }
}

impl<L: Lanes> Observer<L> for Tape<L> {
    #[inline(always)]
    fn observe(&mut self, _: usize, _: &State<L>, _: &SubstepRecord<L>, next: &State<L>) {
        self.states.push(*next);
    }
}

/// The reverse pass over the tape of a forward pass of the lanes' robots (`robots`, one per
/// lane, and their lanes `robot`), ending per lane in [`finish_reverse_pass`]: one gradient
/// per lane.
#[inline(always)]
pub(crate) fn reverse_pass<L: Lanes>(
    robots: &[Robot<f64>],
    robot: &Robot<L>,
    world: &World<L>,
    tape: &Tape<L>,
    raw: &[[f64; N_PARAMS]],
) -> Vec<Gradient> {
    let states = &tape.states;
    let substeps = states.len() - 1;
    let n = substeps as f64;
    let mut bar = RobotAdjoint::<L>::zero();
    let mut q_bar = StateAdjoint { pos: [Vec3::zero(); N_SPHERES], vel: [Vec3::zero(); N_SPHERES] };

    // d_x = x_CoM(q_S) - x_CoM(q_0), entering L with weight -1.
    centre_of_mass_x_adjoint(robot, &states[substeps], -1.0, &mut q_bar, &mut bar);
    for s in (0..substeps).rev() {
        let next = &states[s + 1];
        // Terms at q_(s+1): -0.3·z_CoM, 0.4·(z_b - h_ref)², 0.1·vz_b², each a mean over S.
        let w_height = -WEIGHT_HEIGHT / n / TOTAL_MASS;
        for j in 0..N_SPHERES {
            q_bar.pos[j].z += robot.mass[j] * w_height;
            bar.mass[j] += next.pos[j].z * w_height;
        }
        q_bar.pos[BODY].z += (next.pos[BODY].z - H_REF) * (WEIGHT_POSTURE / n * 2.0);
        q_bar.vel[BODY].z += next.vel[BODY].z * (WEIGHT_BOUNCE / n * 2.0);

        let q = &states[s];
        let record = forces(robot, world, s, q);
        substep_adjoint(robot, world, q, &record, WEIGHT_ENERGY / n, &mut q_bar, &mut bar);
    }
    (0..L::WIDTH)
        .map(|k| {
            let mut lane_q_bar = StateAdjoint { pos: q_bar.pos.map(|v| v.lane(k)), vel: q_bar.vel.map(|v| v.lane(k)) };
            finish_reverse_pass(&raw[k], &robots[k], &states[0].lane(k), &mut lane_q_bar, &mut bar.lane(k))
        })
        .collect()
}

/// The end of the reverse pass of one lane, once the adjoint has reached `q_0`: the
/// `-x_CoM(q_0)` half of `d_x`, the initial state's and the summed PD numerators' dependence
/// on the design, then [`gradient_of`].
fn finish_reverse_pass(
    raw: &[f64; N_PARAMS],
    robot: &Robot<f64>,
    q0: &State<f64>,
    q_bar: &mut StateAdjoint<f64>,
    bar: &mut RobotAdjoint<f64>,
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
#[inline(always)]
fn centre_of_mass_x_adjoint<L: Lanes>(robot: &Robot<L>, q: &State<L>, weight: f64, q_bar: &mut StateAdjoint<L>, bar: &mut RobotAdjoint<L>) {
    for j in 0..N_SPHERES {
        q_bar.pos[j].x += robot.mass[j] * weight / TOTAL_MASS;
        bar.mass[j] += q.pos[j].x * weight / TOTAL_MASS;
    }
}

/// From the parameter adjoints to `dL/dtheta` (through the mass model) and `dL/du`.
fn gradient_of(raw: &[f64; N_PARAMS], robot: &Robot<f64>, bar: &RobotAdjoint<f64>) -> Gradient {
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
fn substep_adjoint<L: Lanes>(
    robot: &Robot<L>,
    world: &World<L>,
    q: &State<L>,
    record: &SubstepRecord<L>,
    energy_weight: f64,
    q_bar: &mut StateAdjoint<L>,
    bar: &mut RobotAdjoint<L>,
) {
    let zero = L::splat(0.0);
    // p' = p + h·v',  v' = v + h·a
    let mut accel_bar = [Vec3::zero(); N_SPHERES];
    for j in 0..N_SPHERES {
        q_bar.vel[j] += q_bar.pos[j].scale(H);
        accel_bar[j] = q_bar.vel[j].scale(H);
    }
    let g = world.gravity;
    let mut contact_bar = [Vec3::zero(); N_SPHERES];
    let mut force_bar = [Vec3::zero(); N_LEGS];

    // Body: a_b = (-sum_i F_i + F_contact_b)/m_b + g_vec
    let per_mass = accel_bar[BODY] * robot.inv_mass[BODY];
    contact_bar[BODY] += per_mass;
    for f in force_bar.iter_mut() {
        *f -= per_mass;
    }
    bar.mass[BODY] -= per_mass.dot(record.accel[BODY] - g);

    let (sin_a, cos_a) = (world.sin_slope, world.cos_slope);
    let omega_kd = OMEGA * KD;
    let mut amplitude_bar = zero;
    for i in 0..N_LEGS {
        let j = 1 + i;
        let m = robot.mass[j];
        let act = &record.actuator[i];
        let cap = world.force_cap;
        // a_i = (F_i + F_contact_i)/m_i + g_vec
        let per_mass = accel_bar[j] * robot.inv_mass[j];
        force_bar[i] += per_mass;
        contact_bar[j] += per_mass;
        let mut mass_bar = -per_mass.dot(record.accel[j] - g);

        // Power |F_i|·|v_i| (|F_i| = a_max·m_i when capped).
        let spends = L::and(L::not(act.capped), act.force_norm.gt(zero));
        mass_bar = L::select(act.capped, mass_bar + act.speed * energy_weight * cap, mass_bar);
        force_bar[i] = (force_bar[i] + act.force * (act.speed * energy_weight / act.force_norm)).select(spends, force_bar[i]);
        let moving = act.speed.gt(zero);
        q_bar.vel[j] = (q_bar.vel[j] + q.vel[j] * (act.force_norm * energy_weight / act.speed)).select(moving, q_bar.vel[j]);

        // Cap: F = Fu·(a_max·m/|Fu|).
        let mut uncapped_bar = force_bar[i];
        if L::any(act.capped) {
            let n = act.uncapped_norm;
            let unit = act.uncapped * (L::splat(1.0) / n);
            let along = force_bar[i].dot(unit);
            mass_bar = L::select(act.capped, mass_bar + cap * along, mass_bar);
            uncapped_bar = ((force_bar[i] - unit * along) * (cap * m / n)).select(act.capped, force_bar[i]);
        }

        // Fu = N/(1 + beta),  N = Kp·(p_b + o - p_i) + Kd·(v_b + do - v_i) - beta·G
        let beta = robot.beta[i];
        let inv_d = robot.inv_one_plus_beta[i];
        let numerator_bar = uncapped_bar * inv_d;
        let beta_bar = -(uncapped_bar.dot(act.uncapped) * inv_d) - numerator_bar.dot(act.other_forces);
        let offset_bar = numerator_bar.scale(KP);
        let rate_bar = numerator_bar.scale(KD);
        q_bar.pos[BODY] += offset_bar;
        q_bar.pos[j] -= offset_bar;
        q_bar.vel[BODY] += rate_bar;
        q_bar.vel[j] -= rate_bar;
        // G = F_contact + m·g_vec;  beta = h·Kd/m
        let other_bar = numerator_bar * -beta;
        contact_bar[j] += other_bar;
        mass_bar += other_bar.dot(g) - beta_bar * beta * robot.inv_mass[j];
        bar.mass[j] += mass_bar;

        // o_i and do_i/dt. The stance and radius terms are linear in the numerator's adjoint,
        // so its sum over the substeps is kept and scaled at the end; with
        // P = Kp·sin(psi) + omega·Kd·cos(psi) and Q = Kp·cos(psi) - omega·Kd·sin(psi),
        // dN/dA = (sin(alpha)·P, 0, cos(alpha)·Q) and dN/dphi = A·(sin(alpha)·Q, 0, -cos(alpha)·P).
        bar.numerator_sum[i] += numerator_bar;
        let (sp, cp) = (act.sin_psi, act.cos_psi);
        let p = sp * KP + cp * omega_kd;
        let q_ = cp * KP - sp * omega_kd;
        let (x_bar, z_bar) = (numerator_bar.x * sin_a, numerator_bar.z * cos_a);
        amplitude_bar += x_bar * p + z_bar * q_;
        bar.phase_over_amplitude[i] += x_bar * q_ - z_bar * p;
    }
    bar.stride_amplitude += amplitude_bar;

    for j in 0..N_SPHERES {
        contact_adjoint(robot, world, j, q, &record.contact[j], contact_bar[j], q_bar, bar);
    }
}

/// The vector–Jacobian product of [`crate::sim::spec::substep::ground_contact`] for sphere `j`.
// The arguments are the forward pass's inputs and the adjoints of its outputs, as in the
// equations; a struct of them would exist for this one call.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn contact_adjoint<L: Lanes>(
    robot: &Robot<L>,
    world: &World<L>,
    j: usize,
    q: &State<L>,
    contact: &Contact<L>,
    force_bar: Vec3<L>,
    q_bar: &mut StateAdjoint<L>,
    bar: &mut RobotAdjoint<L>,
) {
    let (m, p, v) = (robot.mass[j], q.pos[j], q.vel[j]);
    let active = contact.active;
    if !L::any(active) {
        // Every lane is on a branch with no contact force (free, or touching but unloaded).
        return;
    }
    let viscous = L::and(active, L::not(contact.sliding));
    let sliding = L::and(active, contact.sliding);
    let normal = contact.force.z;
    let tau = world.friction_time;
    let mut vel_bar = q_bar.vel[j];

    // Viscous: ft = -vt·m/tau_f.
    if L::any(viscous) {
        let vx = vel_bar.x - force_bar.x * m / tau;
        let vy = vel_bar.y - force_bar.y * m / tau;
        bar.mass[j] = L::select(viscous, bar.mass[j] - (force_bar.x * v.x + force_bar.y * v.y) / tau, bar.mass[j]);
        vel_bar.x = L::select(viscous, vx, vel_bar.x);
        vel_bar.y = L::select(viscous, vy, vel_bar.y);
    }

    // Sliding: ft = -mu·fn·vt/|vt|.
    let mut normal_bar = force_bar.z;
    if L::any(sliding) {
        let speed = (v.x * v.x + v.y * v.y).sqrt();
        let (tx, ty) = (v.x / speed, v.y / speed);
        let along = force_bar.x * tx + force_bar.y * ty;
        normal_bar = L::select(sliding, force_bar.z - along * FRICTION_COEFFICIENT, force_bar.z);
        let k = normal * FRICTION_COEFFICIENT / speed;
        vel_bar.x = L::select(sliding, vel_bar.x - k * (force_bar.x - tx * along), vel_bar.x);
        vel_bar.y = L::select(sliding, vel_bar.y - k * (force_bar.y - ty * along), vel_bar.y);
    }

    // fn = m·pen·(K_c - D_c·vz),  pen = r - z.
    let penetration = robot.radius[j] - p.z;
    let stiffness = L::splat(CONTACT_STIFFNESS) - v.z * CONTACT_DAMPING;
    bar.mass[j] = L::select(active, bar.mass[j] + normal_bar * penetration * stiffness, bar.mass[j]);
    let penetration_bar = normal_bar * m * stiffness;
    vel_bar.z = L::select(active, vel_bar.z - normal_bar * m * penetration * CONTACT_DAMPING, vel_bar.z);
    bar.radius[j] = L::select(active, bar.radius[j] + penetration_bar, bar.radius[j]);
    q_bar.pos[j].z = L::select(active, q_bar.pos[j].z - penetration_bar, q_bar.pos[j].z);
    q_bar.vel[j] = vel_bar;
}
