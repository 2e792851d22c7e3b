//! The reverse pass: the exact gradient `dL/du` of SPEC's loss through all `S` substeps, over
//! the lanes.
//!
//! The forward pass stores the states `q_0..q_S` (240 bytes a substep and lane: 1.9 MB a
//! design at the full horizon). The reverse pass walks back from `q_S`, replays each substep's
//! contacts and actuators from its start state with the same code the forward pass ran
//! ([`sphere_contact`], [`leg_actuator`]: the same bits; cheaper than moving them through
//! memory), leg by leg, and applies the vector–Jacobian product of each by hand, reusing the
//! replay's square roots and reciprocals (`1/|vt|`, `1/|F_i|`). The adjoint of the state,
//! `(p̄_j, v̄_j) = (dL/dp_j, dL/dv_j)`, flows backwards; the adjoints of the robot's parameters
//! (radii, masses, stance, amplitude, phases) accumulate along the way, and at the end go,
//! lane by lane, through the mass model and the reparameterisation to `dL/dtheta` and `dL/du`.
//!
//! Semi-implicit Euler `v' = v + F·(h/m) + h·g_vec`, `p' = p + h·v'` reverses as
//!
//! ```text
//! v̄' = v̄'_direct + h·p̄'        p̄ = p̄'        v̄ = v̄'        F̄ = v̄'·(h/m)
//! ```
//!
//! and every force's adjoint follows from the net force `F_j = F_actuator_j + F_contact_j`.
//! Branches (contact, friction regime, force cap) are those the forward pass took, as masks:
//! the gradient is that of the branch the trajectory is on, as forward-mode dual numbers over
//! the same code give it (tests check both agree to rounding). Where a branch updates an
//! accumulator, the update is computed everywhere and kept where its mask holds
//! (`select(mask, x + dx, x)`, never `x + select(mask, dx, 0)`, which would turn a `-0.0`
//! into `+0.0`).

use crate::math::{Lanes, Vec3};
use crate::model::constants::*;
use crate::model::design::{BODY_RADIUS, LEG_RADIUS, N_PARAMS, PHASE, STANCE_HALF_LENGTH, STANCE_HALF_WIDTH, STRIDE_AMPLITUDE};
use crate::model::mass::mass_jacobian;
use crate::sim::output::Gradient;
use crate::sim::spec::robot::Robot;
use crate::sim::spec::rollout::Observer;
use crate::sim::spec::substep::{cpg_clock, leg_actuator, phase_gains, sphere_contact, Contact, State, SubstepRecord, System, World};
use std::any::Any;
use std::cell::RefCell;

/// Adjoints of the robot's parameters, accumulated over the trajectory.
#[derive(Debug, Clone, Copy)]
struct RobotAdjoint<L> {
    radius: [L; N_SPHERES],
    mass: [L; N_SPHERES],
    stance_half_length: L,
    stance_half_width: L,
    /// Per leg, the sum over substeps of the adjoint `N̄_i` of the PD numerator `N_i`, through
    /// which the stance `s_x, s_y` and the radius `r_i` enter (`Kp·(sx·s_x, sy·s_y, r_i)`).
    numerator_sum: [Vec3<L>; N_LEGS],
    /// Per leg, the sums over substeps of `N̄_i` times the CPG clock, through which the
    /// amplitude and the phase enter (see [`ClockSums`]).
    numerator_clock: [ClockSums<L>; N_LEGS],
}

/// `sum_s N̄_x·cos(omega·t_s)`, `sum_s N̄_x·sin(omega·t_s)`, `sum_s N̄_z·cos(omega·t_s)` and
/// `sum_s N̄_z·sin(omega·t_s)` of one leg. The numerator depends on the amplitude `A` and the
/// phase `phi` through `A·sin(alpha)·P(psi)` in `x` and `A·cos(alpha)·Q(psi)` in `z`, with
/// `P(psi) = Kp·sin(psi) + omega·Kd·cos(psi) = P_0·cos(omega·t) + Q_0·sin(omega·t)` and
/// `Q(psi) = Kp·cos(psi) - omega·Kd·sin(psi) = Q_0·cos(omega·t) - P_0·sin(omega·t)`
/// (`P_0`, `Q_0` at `psi = phi`), so with
///
/// ```text
/// U = sin(alpha)·sum N̄_x·cos - cos(alpha)·sum N̄_z·sin,   V = sin(alpha)·sum N̄_x·sin + cos(alpha)·sum N̄_z·cos
/// dL/dA = P_0·U + Q_0·V,   dL/dphi = A·(Q_0·U - P_0·V)
/// ```
///
/// which need four products a substep in place of the leg's CPG angle.
#[derive(Debug, Clone, Copy)]
struct ClockSums<L> {
    x_cos: L,
    x_sin: L,
    z_cos: L,
    z_sin: L,
}

impl<L: Lanes> ClockSums<L> {
    fn lane(&self, k: usize) -> ClockSums<f64> {
        ClockSums { x_cos: self.x_cos.lane(k), x_sin: self.x_sin.lane(k), z_cos: self.z_cos.lane(k), z_sin: self.z_sin.lane(k) }
    }
}

impl<L: Lanes> RobotAdjoint<L> {
    fn zero() -> Self {
        let zero = L::splat(0.0);
        Self {
            radius: [zero; N_SPHERES],
            mass: [zero; N_SPHERES],
            stance_half_length: zero,
            stance_half_width: zero,
            numerator_sum: [Vec3::zero(); N_LEGS],
            numerator_clock: [ClockSums { x_cos: zero, x_sin: zero, z_cos: zero, z_sin: zero }; N_LEGS],
        }
    }
    fn lane(&self, k: usize) -> RobotAdjoint<f64> {
        RobotAdjoint {
            radius: self.radius.map(|x| x.lane(k)),
            mass: self.mass.map(|x| x.lane(k)),
            stance_half_length: self.stance_half_length.lane(k),
            stance_half_width: self.stance_half_width.lane(k),
            numerator_sum: self.numerator_sum.map(|v| v.lane(k)),
            numerator_clock: self.numerator_clock.map(|c| c.lane(k)),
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
/// per lane. `chain` is each lane's `dtheta/du` in its scenario's bounds
/// ([`crate::model::Bounds::dtheta_du`]).
#[inline(always)]
pub(crate) fn reverse_pass<L: Lanes>(robots: &[Robot<f64>], sys: &System<L>, tape: &Tape<L>, chain: &[[f64; N_PARAMS]]) -> Vec<Gradient> {
    let (robot, world) = (&sys.robot, &sys.world);
    let states = &tape.states;
    let substeps = states.len() - 1;
    let inv_substeps = 1.0 / substeps as f64;
    // The weights of the terms at q_(s+1), each a mean over S.
    let weights = world.weights;
    let w_height = -weights.height * inv_substeps / robot.budget.total_mass;
    let w_posture = weights.posture * inv_substeps * 2.0;
    let w_bounce = weights.bounce * inv_substeps * 2.0;
    let w_energy = weights.energy * inv_substeps;
    let mut bar = RobotAdjoint::<L>::zero();
    let mut q_bar = StateAdjoint { pos: [Vec3::zero(); N_SPHERES], vel: [Vec3::zero(); N_SPHERES] };

    // d_x = x_CoM(q_S) - x_CoM(q_0), entering L with weight -1.
    centre_of_mass_x_adjoint(robot, &states[substeps], -1.0, &mut q_bar, &mut bar);
    for s in (0..substeps).rev() {
        let next = &states[s + 1];
        // Terms at q_(s+1): -lambda_h·z_CoM, lambda_u·(z_b - h_ref)², lambda_v·vz_b².
        for j in 0..N_SPHERES {
            q_bar.pos[j].z += robot.mass[j] * w_height;
            bar.mass[j] += next.pos[j].z * w_height;
        }
        q_bar.pos[BODY].z += (next.pos[BODY].z - robot.gains.h_ref) * w_posture;
        q_bar.vel[BODY].z += next.vel[BODY].z * w_bounce;

        substep_adjoint(sys, s, &states[s], w_energy, &mut q_bar, &mut bar);
    }
    (0..L::WIDTH)
        .map(|k| {
            let mut lane_q_bar = StateAdjoint { pos: q_bar.pos.map(|v| v.lane(k)), vel: q_bar.vel.map(|v| v.lane(k)) };
            finish_reverse_pass(
                &chain[k],
                &robots[k],
                (world.sin_slope.lane(k), world.cos_slope.lane(k)),
                &states[0].lane(k),
                &mut lane_q_bar,
                &mut bar.lane(k),
            )
        })
        .collect()
}

/// The end of the reverse pass of one lane, once the adjoint has reached `q_0`: the
/// `-x_CoM(q_0)` half of `d_x`, the initial state's and the summed PD numerators' dependence
/// on the design, then [`gradient_of`].
fn finish_reverse_pass(
    chain: &[f64; N_PARAMS],
    robot: &Robot<f64>,
    (sin_slope, cos_slope): (f64, f64),
    q0: &State<f64>,
    q_bar: &mut StateAdjoint<f64>,
    bar: &mut RobotAdjoint<f64>,
) -> Gradient {
    centre_of_mass_x_adjoint(robot, q0, 1.0, q_bar, bar);
    let mut amplitude = 0.0;
    let mut phase = [0.0; N_LEGS];
    for i in 0..N_LEGS {
        let c = &bar.numerator_clock[i];
        let (p0, q0) = phase_gains(robot.sin_phase[i], robot.cos_phase[i], &robot.gains);
        let u = c.x_cos * sin_slope - c.z_sin * cos_slope;
        let v = c.x_sin * sin_slope + c.z_cos * cos_slope;
        amplitude += p0 * u + q0 * v;
        phase[i] = robot.stride_amplitude * (q0 * u - p0 * v);
    }
    for i in 0..N_LEGS {
        let n = bar.numerator_sum[i];
        let kp = robot.gains.kp;
        bar.stance_half_length += kp * LEG_SIGN_X[i] * n.x;
        bar.stance_half_width += kp * LEG_SIGN_Y[i] * n.y;
        bar.radius[1 + i] += kp * n.z;
        bar.stance_half_length += LEG_SIGN_X[i] * q_bar.pos[1 + i].x;
        bar.stance_half_width += LEG_SIGN_Y[i] * q_bar.pos[1 + i].y;
        bar.radius[1 + i] += q_bar.pos[1 + i].z;
    }
    gradient_of(chain, robot, bar, amplitude, &phase)
}

/// Accumulate the adjoint of `weight · x_CoM(q)` with `x_CoM = sum_j m_j·x_j / M`.
#[inline(always)]
fn centre_of_mass_x_adjoint<L: Lanes>(robot: &Robot<L>, q: &State<L>, weight: f64, q_bar: &mut StateAdjoint<L>, bar: &mut RobotAdjoint<L>) {
    let w = weight / robot.budget.total_mass;
    for j in 0..N_SPHERES {
        q_bar.pos[j].x += robot.mass[j] * w;
        bar.mass[j] += q.pos[j].x * w;
    }
}

/// From the parameter adjoints to `dL/dtheta` (through the mass model) and `dL/du`
/// (`dL/du_j = dL/dtheta_j · chain_j`, `chain = dtheta/du`).
fn gradient_of(chain: &[f64; N_PARAMS], robot: &Robot<f64>, bar: &RobotAdjoint<f64>, amplitude: f64, phase: &[f64; N_LEGS]) -> Gradient {
    let jac = mass_jacobian(&robot.radius, &robot.budget);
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
    theta[STRIDE_AMPLITUDE] = amplitude;
    theta[PHASE..PHASE + N_LEGS - 1].copy_from_slice(&phase[1..]);
    Gradient { raw: std::array::from_fn(|j| theta[j] * chain[j]), theta }
}

/// The vector–Jacobian product of substep `s` from state `q`: on entry `q_bar` is the
/// adjoint of `q_(s+1)`, on exit that of `q_s`; parameter adjoints accumulate into `bar`.
/// `energy_weight` is `0.005/S`, the weight of this substep's power `sum_i |F_i|·|v_i|` in the
/// loss. Each sphere's contact and each leg's actuator are replayed with the forward pass's
/// code ([`sphere_contact`], [`leg_actuator`]: the same bits) just before their adjoints, leg
/// by leg, so that their intermediates stay in registers rather than in a record.
#[inline(always)]
fn substep_adjoint<L: Lanes>(
    sys: &System<L>,
    s: usize,
    q: &State<L>,
    energy_weight: f64,
    q_bar: &mut StateAdjoint<L>,
    bar: &mut RobotAdjoint<L>,
) {
    let (robot, world) = (&sys.robot, &sys.world);
    let clock = cpg_clock(s, robot.gains.omega());
    let zero = L::splat(0.0);
    // p' = p + h·v',  v' = v + F·(h/m) + h·g_vec: the adjoint of the net force F is
    // v̄'·(h/m), and d(F·(h/m))/dm = -(F/m)·(h/m).
    let mut per_mass = [Vec3::zero(); N_SPHERES];
    for j in 0..N_SPHERES {
        q_bar.vel[j] += q_bar.pos[j].scale(H);
        per_mass[j] = q_bar.vel[j] * sys.velocity_step[j];
    }
    let g = world.gravity;
    let cap = world.force_cap;
    let (sin_wt, cos_wt) = clock;
    // The body's net force F_b = -sum_i F_i + F_contact_b.
    let mut body_actuation = Vec3::zero();
    for i in 0..N_LEGS {
        let j = 1 + i;
        let m = robot.mass[j];
        let contact = sphere_contact(sys, q, j);
        let act = leg_actuator(sys, clock, q, &contact, i);
        body_actuation -= act.force;
        // F_j = F_i + F_contact_i, and -F_i acts on the body.
        let mut force_bar = per_mass[j] - per_mass[BODY];
        let mut contact_bar = per_mass[j];
        let mut mass_bar = -per_mass[j].dot((act.force + contact.force) * robot.inv_mass[j]);

        // Power P = sqrt(|F_i|²·|v_i|²), one division for both lengths' derivatives:
        // dP = (|v_i|²·F_i·dF_i + |F_i|²·v_i·dv_i)/P, and where capped (|F_i| = a_max·m_i)
        // dP/dm_i = |v_i|²·a_max·(a_max·m_i)/P in place of the term in F_i.
        let spends = act.power.gt(zero);
        let per_power = L::splat(energy_weight) / act.power;
        let force_weight = per_power * act.speed_sq;
        mass_bar = L::select(L::and(act.capped, spends), mass_bar + force_weight * (cap * (m * cap)), mass_bar);
        force_bar = (force_bar + act.force * force_weight).select(L::and(L::not(act.capped), spends), force_bar);
        q_bar.vel[j] = (q_bar.vel[j] + q.vel[j] * (per_power * act.force_sq)).select(spends, q_bar.vel[j]);

        // Cap: F = Fu·(a_max·m/|Fu|), with 1/|Fu| from the forward pass.
        let mut uncapped_bar = force_bar;
        if L::any(act.capped) {
            let inv_n = act.inv_uncapped_norm;
            let unit = act.uncapped * inv_n;
            let along = force_bar.dot(unit);
            mass_bar = L::select(act.capped, mass_bar + cap * along, mass_bar);
            uncapped_bar = ((force_bar - unit * along) * (m * cap * inv_n)).select(act.capped, force_bar);
        }

        // Fu = N/(1 + beta),  N = Kp·(p_b + o - p_i) + Kd·(v_b + do - v_i) - beta·G
        let beta = robot.beta[i];
        let inv_d = robot.inv_one_plus_beta[i];
        let numerator_bar = uncapped_bar * inv_d;
        let other_forces = contact.force + g * m;
        let beta_bar = -(uncapped_bar.dot(act.uncapped) * inv_d) - numerator_bar.dot(other_forces);
        let offset_bar = numerator_bar.scale(robot.gains.kp);
        let rate_bar = numerator_bar.scale(robot.gains.kd);
        q_bar.pos[BODY] += offset_bar;
        q_bar.pos[j] -= offset_bar;
        q_bar.vel[BODY] += rate_bar;
        q_bar.vel[j] -= rate_bar;
        // G = F_contact + m·g_vec;  beta = h·Kd/m
        let other_bar = numerator_bar * -beta;
        contact_bar += other_bar;
        mass_bar += other_bar.dot(g) - beta_bar * beta * robot.inv_mass[j];
        bar.mass[j] += mass_bar;

        // o_i and do_i/dt: the stance and radius terms are linear in the numerator's adjoint,
        // and the amplitude and phase terms linear in it times the clock, so sums over the
        // substeps are kept and the design's factors applied at the end (ClockSums).
        bar.numerator_sum[i] += numerator_bar;
        let c = &mut bar.numerator_clock[i];
        c.x_cos += numerator_bar.x * cos_wt;
        c.x_sin += numerator_bar.x * sin_wt;
        c.z_cos += numerator_bar.z * cos_wt;
        c.z_sin += numerator_bar.z * sin_wt;

        contact_adjoint(robot, world, j, q, &contact, contact_bar, q_bar, bar);
    }
    let body_contact = sphere_contact(sys, q, BODY);
    bar.mass[BODY] -= per_mass[BODY].dot((body_actuation + body_contact.force) * robot.inv_mass[BODY]);
    contact_adjoint(robot, world, BODY, q, &body_contact, per_mass[BODY], q_bar, bar);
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
    let sliding = contact.sliding;
    // ft = -vt·k, with k = m/tau_f where viscous and mu·fn/|vt| where sliding.
    let k = contact.friction;
    let mut vel_bar = q_bar.vel[j];

    // Viscous: ft = -vt·m·(1/tau_f).
    if L::any(viscous) {
        let vx = vel_bar.x - force_bar.x * k;
        let vy = vel_bar.y - force_bar.y * k;
        let mass_bar = bar.mass[j] - (force_bar.x * v.x + force_bar.y * v.y) * world.inv_friction_time;
        bar.mass[j] = L::select(viscous, mass_bar, bar.mass[j]);
        vel_bar.x = L::select(viscous, vx, vel_bar.x);
        vel_bar.y = L::select(viscous, vy, vel_bar.y);
    }

    // Sliding: ft = -mu·fn·t, t = vt/|vt|, with 1/|vt| from the forward pass.
    let mut normal_bar = force_bar.z;
    if L::any(sliding) {
        let inv_speed = contact.inv_slip_speed;
        let (tx, ty) = (v.x * inv_speed, v.y * inv_speed);
        let along = force_bar.x * tx + force_bar.y * ty;
        normal_bar = L::select(sliding, force_bar.z - along * world.friction, force_bar.z);
        vel_bar.x = L::select(sliding, vel_bar.x - k * (force_bar.x - tx * along), vel_bar.x);
        vel_bar.y = L::select(sliding, vel_bar.y - k * (force_bar.y - ty * along), vel_bar.y);
    }

    // fn = m·pen·(K_c - D_c·vz),  pen = r - z.
    let penetration = robot.radius[j] - p.z;
    let stiffness = L::splat(world.contact_stiffness) - v.z * world.contact_damping;
    bar.mass[j] = L::select(active, bar.mass[j] + normal_bar * penetration * stiffness, bar.mass[j]);
    let penetration_bar = normal_bar * m * stiffness;
    vel_bar.z = L::select(active, vel_bar.z - normal_bar * m * penetration * world.contact_damping, vel_bar.z);
    bar.radius[j] = L::select(active, bar.radius[j] + penetration_bar, bar.radius[j]);
    q_bar.pos[j].z = L::select(active, q_bar.pos[j].z - penetration_bar, q_bar.pos[j].z);
    q_bar.vel[j] = vel_bar;
}
