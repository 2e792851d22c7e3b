//! The rigid model's hand-written reverse pass (docs/RIGID.md §9): the exact gradient
//! `dL/dtheta` through all `S` substeps, without a tape.
//!
//! Like the forward pass, it is written once over [`Lanes`]: with `f64` it is the scalar
//! engine's reverse pass, with SIMD lanes that of `W` designs in lockstep, each branch a mask
//! (a sum the scalar code makes inside a branch is kept by a select where the mask holds), so
//! every lane's gradient equals the scalar engine's bit for bit.
//!
//! The forward pass keeps only the states `q_0..q_S`. Walking back from `q_S`, each substep
//! `s` is replayed from `q_s` by the forward pass's own code
//! (`substep_in_place` in the parent module: the same operations, so the same bits and the same branches),
//! which writes the intermediates below into a trace; then its vector–Jacobian product is applied by
//! hand. `x̄` is `dL/dx`; `a × b` is the cross product, whose adjoint is
//! `ā += b × c̄`, `b̄ += c̄ × a` for `c = a × b`. The adjoint of the state `q_(s+1)` enters,
//! that of `q_s` leaves; the robot's parameters (radii, masses, `1/m_j`, `I_b`, `1/I_b`,
//! `beta_i`, stance, amplitude, `sin phi_i`, `cos phi_i`) accumulate their adjoints over the
//! whole trajectory and are pushed through the robot's construction at the end.
//!
//! In reverse order of the forward substep (RIGID 6):
//!
//! ```text
//! loss at q_(s+1), w = 1/S:  z̄_j += -0.3·w·m_j/M,  m̄_j += -0.3·w·z_j/M,  z̄_b += 0.8·w·(z_b - h_ref),
//!                            q̄_x += 1.6·w·l_tilt²·q_x,  q̄_y += 1.6·w·l_tilt²·q_y,  v̄z_b += 0.2·w·vz_b,
//!                            |F_i|‾ = 0.005·w·|v_i|,  v̄_i += 0.005·w·|F_i|·v_i/|v_i| (0 at v_i = 0)
//! q' = p/|p|:                p̄ = (q̄' - q'·(q'·q̄'))/|p|
//! p = e ⊗ q:                 ē, q̄ by the product's bilinearity (e = (cos_t, omega'·k), k = sinc·h/2)
//! cos_t, sinc of y:          ȳ = c̄os·dcos/dy + s̄inc·dsinc/dy, series: (-1/2 + y/12 - y²/240, -1/6 + y/60 - y²/1680),
//!                            closed form (t = sqrt y): (-sinc/2, (cos_t - sinc)/(2y));  ω̄' += 2·ȳ·(h/2)²·omega'
//! omega' = omega + h·tau/I_b: ω̄ += ω̄',  τ̄ = h·ω̄'/I_b,  (1/I_b)‾ += h·ω̄'·tau
//! v' = v + h·F/m, p' = p + h·v':  v̄'' = v̄' + h·p̄',  p̄ += p̄',  v̄ += v̄'',  F̄ = h·v̄''/m,  (1/m)‾ += h·v̄''·F
//! F_b += f_b (friction):     see friction below, push = F_b^0/m_b, mobility = 1/m_b
//! F_b^0 = m_b·g + P_b + N_b·z - sum F_i:  m̄_b += F̄_b^0·g,  P̄_b += F̄_b^0,  N̄_b += F̄_b^0_z,  F̄_i -= F̄_b^0
//! tau = sum l_i × (-F_i):    l̄_i += (-F_i) × τ̄,  F̄_i += l_i × τ̄
//! F_i = cap(U_i):            capped (|U| > a_max·m): Ū = F̄·c/|U| - U·(c·(F̄·U)/|U|³) ... see cap below
//! U_i = F_i^0 + kappa_i·(dω × a_i):  F̄_i^0 += Ū,  κ̄_i += Ū·(dω × a_i),  d̄ω += a_i × (κ_i·Ū),  ā_i += (κ_i·Ū) × dω
//! dω = h·x, M·x = tau^0:     b̄ = M⁻ᵀ·(h·d̄ω) (solve3 with the transpose),  τ̄^0 = b̄,  M̄ = -b̄·xᵀ
//! M = I_b·1 + h·D:           Ī_b += trace M̄,  D̄ = h·M̄
//! D = sum kappa_i·((l·a)·1 - a·lᵀ):  κ̄ += D̄:((l·a)·1 - a·lᵀ),  (l·a)‾ = κ·trace D̄,
//!                            ā -= κ·D̄·l,  l̄ -= κ·D̄ᵀ·a,  then l̄ += (l·a)‾·a,  ā += (l·a)‾·l
//! tau^0 = sum l_i × (-F_i^0): as tau;  kappa = Kd/(1 + beta): (1+β)‾ -= κ̄·κ/(1 + β)
//! l_i = p_i - p_b:           p̄_i += l̄_i,  p̄_b -= l̄_i
//! F_i^0 = cap((N_i - beta·G_i)/(1 + beta)): X̄ = F̄^0u/(1+β), N̄ += X̄, Ḡ -= β·X̄, β̄ -= X̄·G, (1+β)‾ -= F̄^0u·F^0u/(1+β)
//! G_i = G0_i + f_i;  f_i = friction(N_j, v_i, push = (N_i + G0_i)·mob, mob = (1/m_i)/(1 + beta))
//! G0_i = m_i·g + P_i + N_j·z:  m̄ += Ḡ0·g,  P̄_i += Ḡ0,  N̄_j += Ḡ0_z
//! N_i = Kp·(p_b + a_i - p_i) + Kd·(v_b + omega × a_i + R(q)·do_i - v_i)
//! R(q)·u = u + w·t + e × t, t = 2·e × u:  ū += ō + 2·(t̄ × e),  w̄ += t·ō,  ē += t × ō + 2·(u × t̄),  t̄ = w·ō + ō × e
//! o_i, do_i of s_x, s_y, r_i, A, sin psi, cos psi;  (sin psi, cos psi) = CPG angle of (sin phi, cos phi)
//! ground normal N = m·pen·(K_c - D_c·vz), pen = r - z (where in contact)
//! pair contact f = m_ab·(K_c·pen - c·vn) along n (where it acted)
//! ```
//!
//! The friction's adjoint (RIGID 5): `f = -k·vt'`, `vt' = (vt + h·push)/(1 + h·k·mob)`,
//! `k = mu·N/sqrt(|vt|² + v_eps²)`; where the cone clamp bound, `f = f_u·mu·N/|f_u|` and
//! `f̄_u = (mu·N/|f_u|)·(f̄ - u·(u·f̄))`, `(mu·N)‾ += u·f̄` with `u = f_u/|f_u|`. The cap's:
//! where it bound, `F = U·c/|U|` (`c = a_max·m`) and `Ū = (c/|U|)·(F̄ - û·(û·F̄))`,
//! `c̄ = û·F̄ + |F|‾`; elsewhere `Ū = F̄ + |F|‾·U/|U|` (0 at `U = 0`).
//!
//! Every branch (contact or not, each pair's, the friction clamp, both caps, the quaternion
//! step's series or closed form) is the one the replay took, which is the one the forward
//! pass took: the gradient is that of the branch the trajectory is on, as with the taped
//! oracle ([`super::gradient::reverse`]) and forward-mode dual numbers over the same code.
//! Never NaN: every division is by a length that the branch guarantees positive (a pair
//! acts only beyond `eps`, a cap binds only above `a_max·m > 0`, the friction root contains
//! `v_eps²`, the closed form of the quaternion step needs `y >= 1e-6`), and the length of a
//! zero vector (`|v_i|`, `|U|`) has gradient zero.
//!
//! At the end: `d_x` enters at both ends (`-x_CoM(q_S)` first, `+x_CoM(q_0)` last), the
//! initial state `q_0(theta)` passes its adjoint to the stance and the leg radii, and the
//! robot's construction is reversed: `1/I_b`, `I_b = 0.4·m_b·r_b²`, `beta_i = h·Kd/m_i`,
//! `1/m_j`, the mass model (`model::mass::mass_jacobian`) and `sin`, `cos` of the
//! phases.

use super::traction::{self, Sinks, TractionAdjoint, TractionTrace};
use super::{
    add_vec_where, add_where, cross, hip, rotate, solve3, substep_in_place, CapTrace, ExpTrace, FrictionTrace, Quat, RigidRecord,
    RigidRobot, RigidState, RigidWorld, SubstepTrace, PAIRS, PAIR_DAMPING_DEPTH, TILT_LENGTH,
};
use crate::math::{Lanes, Vec3};
use crate::model::constants::*;
use crate::model::design::{BODY_RADIUS, LEG_RADIUS, N_PARAMS, PHASE, STANCE_HALF_LENGTH, STANCE_HALF_WIDTH, STRIDE_AMPLITUDE};
use crate::model::mass::mass_jacobian;
use crate::sim::loss::LossWeights;
use crate::sim::spec::substep::cpg_clock;

/// `x - v` where `m` holds, `x` elsewhere.
#[inline(always)]
fn sub_where<L: Lanes>(m: L::Mask, x: &mut L, v: L) {
    *x = L::select(m, *x - v, *x);
}

/// [`sub_where`] for a vector.
#[inline(always)]
fn sub_vec_where<L: Lanes>(m: L::Mask, x: &mut Vec3<L>, v: Vec3<L>) {
    *x = (*x - v).select(m, *x);
}

/// Adjoints of the robot's parameters ([`RigidRobot`]'s fields), summed over the trajectory.
#[derive(Debug, Clone, Copy)]
struct RobotAdjoint<L> {
    radius: [L; N_SPHERES],
    mass: [L; N_SPHERES],
    inv_mass: [L; N_SPHERES],
    inertia: L,
    inv_inertia: L,
    beta: [L; N_LEGS],
    stance_half_length: L,
    stance_half_width: L,
    amplitude: L,
    sin_phase: [L; N_LEGS],
    cos_phase: [L; N_LEGS],
    /// The traction controller's constants (RIGID 16).
    traction: TractionAdjoint<L>,
}

impl<L: Lanes> RobotAdjoint<L> {
    #[inline(always)]
    fn zero() -> Self {
        let z = L::splat(0.0);
        Self {
            radius: [z; N_SPHERES],
            mass: [z; N_SPHERES],
            inv_mass: [z; N_SPHERES],
            inertia: z,
            inv_inertia: z,
            beta: [z; N_LEGS],
            stance_half_length: z,
            stance_half_width: z,
            amplitude: z,
            sin_phase: [z; N_LEGS],
            cos_phase: [z; N_LEGS],
            traction: TractionAdjoint::zero(),
        }
    }
    /// Lane `k`.
    fn lane(&self, k: usize) -> RobotAdjoint<f64> {
        RobotAdjoint {
            radius: self.radius.map(|x| x.lane(k)),
            mass: self.mass.map(|x| x.lane(k)),
            inv_mass: self.inv_mass.map(|x| x.lane(k)),
            inertia: self.inertia.lane(k),
            inv_inertia: self.inv_inertia.lane(k),
            beta: self.beta.map(|x| x.lane(k)),
            stance_half_length: self.stance_half_length.lane(k),
            stance_half_width: self.stance_half_width.lane(k),
            amplitude: self.amplitude.lane(k),
            sin_phase: self.sin_phase.map(|x| x.lane(k)),
            cos_phase: self.cos_phase.map(|x| x.lane(k)),
            traction: self.traction.lane(k),
        }
    }
}

/// Adjoint of a [`RigidState`].
#[derive(Debug, Clone, Copy)]
struct StateAdjoint<L> {
    pos: [Vec3<L>; N_SPHERES],
    vel: [Vec3<L>; N_SPHERES],
    quat: Quat<L>,
    omega: Vec3<L>,
}

impl<L: Lanes> StateAdjoint<L> {
    #[inline(always)]
    fn zero() -> Self {
        Self { pos: [Vec3::zero(); N_SPHERES], vel: [Vec3::zero(); N_SPHERES], quat: [L::splat(0.0); 4], omega: Vec3::zero() }
    }
}

/// `dL/dtheta` from the stored states `q_0..q_S` of a forward pass of the physical design
/// `theta` in `world` (the same meaning as the taped [`super::gradient::reverse`], which is
/// this function's test oracle), by the hand-written adjoint of every substep: the scalar
/// engine's reverse pass.
pub fn reverse(theta: &[f64; N_PARAMS], world: &RigidWorld, states: &[RigidState<f64>]) -> [f64; N_PARAMS] {
    let robot = RigidRobot::<f64>::in_world(theta, world);
    reverse_lanes(&robot, world, states, &[*theta]).remove(0)
}

/// `dL/dtheta` of every lane: `robot` is [`RigidRobot::from_theta_with`] of the lanes' designs
/// `thetas`, and `states` the lanes' states `q_0..q_S` of its forward pass in `world`.
#[inline(always)]
pub(crate) fn reverse_lanes<L: Lanes>(
    robot: &RigidRobot<L>,
    world: &RigidWorld<L>,
    states: &[RigidState<L>],
    thetas: &[[f64; N_PARAMS]],
) -> Vec<[f64; N_PARAMS]> {
    assert_eq!(thetas.len(), L::WIDTH, "one design per lane");
    let substeps = states.len() - 1;
    let w = 1.0 / substeps as f64;
    let mut bar = RobotAdjoint::zero();
    let mut next_bar = StateAdjoint::zero();
    // L contains -d_x = -x_CoM(q_S) + x_CoM(q_0).
    centre_of_mass_x_adjoint(robot, &states[substeps], -1.0, &mut next_bar, &mut bar);
    let (mut trace, mut traction_trace) = (SubstepTrace::empty(), TractionTrace::empty());
    let (mut next, mut record) = (states[substeps], RigidRecord::empty());
    // The adjoints of q_(s+1) and of q_s, in turn: written in place, never copied.
    let mut q_bar_buffer = StateAdjoint::zero();
    let (mut next_bar, mut q_bar) = (&mut next_bar, &mut q_bar_buffer);
    for s in (0..substeps).rev() {
        if s > 0 {
            crate::sim::prefetch(&states[s - 1]);
        }
        let q = &states[s];
        substep_in_place(robot, world, s, q, &mut next, &mut record, &mut trace, &mut traction_trace);
        debug_assert!(
            (0..L::WIDTH).all(|k| next.lane(k).to_array().map(f64::to_bits) == states[s + 1].lane(k).to_array().map(f64::to_bits))
        );
        // The terms of this substep's loss at q_(s+1).
        step_loss_adjoint(robot, &world.weights, &next, w, next_bar, &mut bar);
        let traces = (&trace, &traction_trace);
        substep_adjoint(robot, world, s, q, &next, &record, traces, next_bar, w * world.weights.energy, &mut bar, q_bar);
        std::mem::swap(&mut next_bar, &mut q_bar);
    }
    let q0 = &states[0];
    centre_of_mass_x_adjoint(robot, q0, 1.0, next_bar, &mut bar);
    // q_0(theta): the legs start at (sx_i·s_x, sy_i·s_y, r_i); everything else is constant.
    for i in 0..N_LEGS {
        let p = next_bar.pos[1 + i];
        bar.stance_half_length += p.x * LEG_SIGN_X[i];
        bar.stance_half_width += p.y * LEG_SIGN_Y[i];
        bar.radius[1 + i] += p.z;
    }
    // The robot's construction, per lane in f64.
    thetas.iter().enumerate().map(|(k, theta)| theta_adjoint(&RigidRobot::<f64>::in_world(theta, world), &mut bar.lane(k))).collect()
}

/// `weight · x_CoM(q)`, `x_CoM = sum_j m_j·x_j / M`.
#[inline(always)]
fn centre_of_mass_x_adjoint<L: Lanes>(
    robot: &RigidRobot<L>,
    q: &RigidState<L>,
    weight: f64,
    q_bar: &mut StateAdjoint<L>,
    bar: &mut RobotAdjoint<L>,
) {
    let k = weight / robot.budget.total_mass;
    for j in 0..N_SPHERES {
        q_bar.pos[j].x += robot.mass[j] * k;
        bar.mass[j] += q.pos[j].x * k;
    }
}

/// The terms of [`super::step_loss`] that depend on the new state `q' = next` (the power's
/// part is in [`substep_adjoint`]), `w = 1/S`.
#[inline(always)]
fn step_loss_adjoint<L: Lanes>(
    robot: &RigidRobot<L>,
    weights: &LossWeights,
    next: &RigidState<L>,
    w: f64,
    q_bar: &mut StateAdjoint<L>,
    bar: &mut RobotAdjoint<L>,
) {
    let height = -weights.height * w / robot.budget.total_mass;
    for j in 0..N_SPHERES {
        q_bar.pos[j].z += robot.mass[j] * height;
        bar.mass[j] += next.pos[j].z * height;
    }
    let posture = weights.posture * w;
    q_bar.pos[BODY].z += (next.pos[BODY].z - robot.gains.h_ref) * (posture * 2.0);
    // tilt = 1 - R_zz = 2·(x² + y²)
    let tilt = posture * TILT_LENGTH * TILT_LENGTH * 4.0;
    q_bar.quat[1] += next.quat[1] * tilt;
    q_bar.quat[2] += next.quat[2] * tilt;
    q_bar.vel[BODY].z += next.vel[BODY].z * (weights.bounce * w * 2.0);
}

/// The vector–Jacobian product of substep `s` from `q` (its replay gave `next`, `record` and
/// the two traces, the traction controller's apart): from the adjoint of `q_(s+1)` (`next_bar`) to that of `q_s` (returned), with the
/// parameters' adjoints accumulated into `bar`. `energy_weight = 0.005/S` is the weight of the
/// substep's power `sum_i |F_i|·|v_i|`.
// The arguments are the replay's outputs and the adjoints, as in the equations.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn substep_adjoint<L: Lanes>(
    robot: &RigidRobot<L>,
    world: &RigidWorld<L>,
    s: usize,
    q: &RigidState<L>,
    next: &RigidState<L>,
    record: &RigidRecord<L>,
    (trace, traction_trace): (&SubstepTrace<L>, &TractionTrace<L>),
    next_bar: &StateAdjoint<L>,
    energy_weight: f64,
    bar: &mut RobotAdjoint<L>,
    qb: &mut StateAdjoint<L>,
) {
    let zero = L::splat(0.0);
    *qb = StateAdjoint::zero();
    let g = world.gravity;

    // The power sum_i |F_i|·|v_i|: |F_i| after the second cap, |v_i| at the start.
    let mut norm_bar = [zero; N_LEGS];
    for i in 0..N_LEGS {
        let j = 1 + i;
        norm_bar[i] = record.leg_speed[i] * energy_weight;
        let speed = record.leg_speed[i];
        let moving = speed.gt(zero);
        if L::any(moving) {
            add_vec_where(moving, &mut qb.vel[j], q.vel[j] * (record.actuator_norm[i] * energy_weight / speed));
        }
    }

    // q' = normalise(exp(omega'·h/2) ⊗ q).
    let (quat_bar, omega_exp_bar) = exp_step_adjoint(&q.quat, next.omega, &trace.exp, &next_bar.quat);
    qb.quat = quat_bar;
    // omega' = omega + (tau·(1/I_b))·h.
    let omega_next_bar = next_bar.omega + omega_exp_bar;
    qb.omega += omega_next_bar;
    bar.inv_inertia += omega_next_bar.dot(record.torque) * H;
    let torque_bar = omega_next_bar * (robot.inv_inertia * H);

    // Semi-implicit Euler: v' = v + (F·(1/m))·h, p' = p + v'·h.
    let mut force_bar = [Vec3::<L>::zero(); N_SPHERES];
    for j in 0..N_SPHERES {
        let vb = next_bar.vel[j] + next_bar.pos[j].scale(H);
        qb.pos[j] += next_bar.pos[j];
        qb.vel[j] += vb;
        let force =
            if j == BODY { trace.body_force0 + record.ground_friction[BODY] } else { record.actuator[j - 1] + trace.legs[j - 1].other };
        bar.inv_mass[j] += vb.dot(force) * H;
        force_bar[j] = vb * (robot.inv_mass[j] * H);
    }

    let mut normal_bar = [zero; N_SPHERES];
    let mut pair_bar = [Vec3::<L>::zero(); N_SPHERES];

    // The body's friction: F_b = F_b^0 + f_b, push = F_b^0·(1/m_b), mobility 1/m_b.
    let mut body_force0_bar = force_bar[BODY];
    let touching = record.in_contact[BODY];
    if L::any(touching) {
        let inv_m = robot.inv_mass[BODY];
        let push = trace.body_force0 * inv_m;
        let fa = friction_adjoint(world, &trace.body_friction, q.vel[BODY], push, inv_m, force_bar[BODY]);
        add_where(touching, &mut normal_bar[BODY], fa.normal);
        add_where(touching, &mut qb.vel[BODY].x, fa.vt.0);
        add_where(touching, &mut qb.vel[BODY].y, fa.vt.1);
        add_where(touching, &mut body_force0_bar.x, fa.push.0 * inv_m);
        add_where(touching, &mut body_force0_bar.y, fa.push.1 * inv_m);
        add_where(touching, &mut bar.inv_mass[BODY], fa.push.0 * trace.body_force0.x + fa.push.1 * trace.body_force0.y + fa.mobility);
    }
    // F_b^0 = m_b·g + P_b + N_b·z - sum_i F_i.
    bar.mass[BODY] += body_force0_bar.dot(g);
    pair_bar[BODY] += body_force0_bar;
    normal_bar[BODY] += body_force0_bar.z;

    // Per leg: F_i into Euler, the body's force and the torque; then the second cap.
    let mut delta_omega_bar = Vec3::<L>::zero();
    let mut actuator0_bar = [Vec3::<L>::zero(); N_LEGS];
    let mut arm_bar = [Vec3::<L>::zero(); N_LEGS];
    let mut lever_bar = [Vec3::<L>::zero(); N_LEGS];
    let mut kappa_bar = [zero; N_LEGS];
    for i in 0..N_LEGS {
        let j = 1 + i;
        let leg = &trace.legs[i];
        let f = record.actuator[i];
        // tau = sum l_i × (-F_i)
        let f_bar = force_bar[j] - body_force0_bar + cross(leg.lever, torque_bar);
        lever_bar[i] += cross(-f, torque_bar);
        // U_i = F_i^0 + (dω × a_i)·kappa_i, F_i = cap(U_i)
        let u_bar = cap_adjoint(robot, world, j, &leg.cap1, f_bar, norm_bar[i], bar);
        actuator0_bar[i] += u_bar;
        let turn = cross(trace.delta_omega, leg.arm);
        kappa_bar[i] += u_bar.dot(turn);
        let turn_bar = u_bar * robot.kappa[i];
        delta_omega_bar += cross(leg.arm, turn_bar);
        arm_bar[i] += cross(turn_bar, trace.delta_omega);
    }

    // dω = x·h, M·x = tau^0: b̄ = M⁻ᵀ·x̄, M̄ = -b̄·xᵀ.
    let solved_bar = delta_omega_bar.scale(H);
    let m = &trace.matrix;
    let transpose = std::array::from_fn(|r| std::array::from_fn(|k| m[k][r]));
    let b_bar = solve3(&transpose, solved_bar);
    let (bb, xs) = ([b_bar.x, b_bar.y, b_bar.z], [trace.solved.x, trace.solved.y, trace.solved.z]);
    // M = D·h + I_b·1
    let mut damping_bar = [[zero; 3]; 3];
    for r in 0..3 {
        for k in 0..3 {
            let m_bar = -bb[r] * xs[k];
            damping_bar[r][k] = m_bar * H;
            if r == k {
                bar.inertia += m_bar;
            }
        }
    }
    let torque0_bar = b_bar;
    let damping_trace = damping_bar[0][0] + damping_bar[1][1] + damping_bar[2][2];

    let omega = robot.gains.omega();
    let clock = cpg_clock(s, omega);
    let (sin_a, cos_a) = (world.sin_slope, world.cos_slope);
    let amp = robot.stride_amplitude;
    let mut traction_bars = [(Vec3::<L>::zero(), Vec3::<L>::zero(), Vec3::<L>::zero()); N_LEGS];
    for i in 0..N_LEGS {
        let j = 1 + i;
        let leg = &trace.legs[i];
        let (l, a, kappa) = (leg.lever, leg.arm, robot.kappa[i]);
        // tau^0 = sum l_i × (-F_i^0)
        lever_bar[i] += cross(-leg.actuator0, torque0_bar);
        actuator0_bar[i] += cross(l, torque0_bar);
        // D += ((l·a)·1 - a·lᵀ)·kappa
        let la = l.dot(a);
        let (ar, lr) = ([a.x, a.y, a.z], [l.x, l.y, l.z]);
        let mut a_bar = [zero; 3];
        let mut l_bar = [zero; 3];
        for r in 0..3 {
            for k in 0..3 {
                let db = damping_bar[r][k];
                let diag = if r == k { la } else { zero };
                kappa_bar[i] += db * (diag - ar[r] * lr[k]);
                a_bar[r] -= kappa * db * lr[k];
                l_bar[k] -= kappa * db * ar[r];
            }
        }
        let la_bar = kappa * damping_trace;
        arm_bar[i] += Vec3::new(a_bar[0], a_bar[1], a_bar[2]) + l * la_bar;
        lever_bar[i] += Vec3::new(l_bar[0], l_bar[1], l_bar[2]) + a * la_bar;
        // kappa = Kd/(1 + beta)
        let beta = robot.beta[i];
        let one_plus_beta = robot.one_plus_beta[i];
        let mut opb_bar = -kappa_bar[i] * kappa / one_plus_beta;
        // l_i = p_i - p_b
        qb.pos[j] += lever_bar[i];
        qb.pos[BODY] -= lever_bar[i];
        // F_i^0 = cap(X/(1 + beta)), X = N_i - G_i·beta
        let fu_bar = cap_adjoint(robot, world, j, &leg.cap0, actuator0_bar[i], zero, bar);
        let x_bar = fu_bar / one_plus_beta;
        opb_bar -= fu_bar.dot(leg.cap0.uncapped) / one_plus_beta;
        let mut numerator_bar = x_bar;
        let other_bar = force_bar[j] - x_bar * beta;
        let mut beta_bar = -x_bar.dot(leg.other);
        // G_i = G0_i + f_i
        let mut other0_bar = other_bar;
        let touching = record.in_contact[j];
        if L::any(touching) {
            let fa = friction_adjoint(world, &leg.friction, q.vel[j], leg.push, leg.mobility, other_bar);
            add_where(touching, &mut normal_bar[j], fa.normal);
            add_where(touching, &mut qb.vel[j].x, fa.vt.0);
            add_where(touching, &mut qb.vel[j].y, fa.vt.1);
            // push = (N_i + G0_i)·mobility, mobility = (1/m_i)/(1 + beta)
            let push_bar = Vec3::new(fa.push.0, fa.push.1, zero);
            add_vec_where(touching, &mut numerator_bar, push_bar * leg.mobility);
            add_vec_where(touching, &mut other0_bar, push_bar * leg.mobility);
            let mobility_bar = push_bar.dot(leg.numerator + leg.other0) + fa.mobility;
            add_where(touching, &mut bar.inv_mass[j], mobility_bar / one_plus_beta);
            sub_where(touching, &mut opb_bar, mobility_bar * leg.mobility / one_plus_beta);
        }
        // G0_i = m_i·g + P_i + N_i·z
        bar.mass[j] += other0_bar.dot(g);
        pair_bar[j] += other0_bar;
        normal_bar[j] += other0_bar.z;
        beta_bar += opb_bar;
        bar.beta[i] += beta_bar;
        // N_i = (target - p_i)·Kp + (target_vel - v_i)·Kd
        let target_bar = numerator_bar.scale(world.kp);
        let target_vel_bar = numerator_bar.scale(world.kd);
        qb.pos[j] -= target_bar;
        qb.vel[j] -= target_vel_bar;
        if robot.traction.is_some() {
            // RIGID 16: the targets are the traction controller's, taken back below
            traction_bars[i] = (target_bar, target_vel_bar, arm_bar[i]);
            continue;
        }
        // target = p_b + a_i;  target_vel = v_b + omega × a_i + R(q)·do_i
        qb.pos[BODY] += target_bar;
        arm_bar[i] += target_bar;
        qb.vel[BODY] += target_vel_bar;
        qb.omega += cross(a, target_vel_bar);
        arm_bar[i] += cross(target_vel_bar, q.omega);
        let rate_bar = rotate_adjoint(&q.quat, leg.offset_rate, target_vel_bar, &mut qb.quat);
        // a_i = R(q)·o_i
        let offset_bar = rotate_adjoint(&q.quat, leg.offset, arm_bar[i], &mut qb.quat);
        if let Some(gains) = world.posture {
            // RIGID 14: o_i.z += k_h·h_i + k_d·dh_i/dt, with u = R(q)·hip_i, h_i = u_z and
            // dh_i/dt = omega_x·u_y - omega_y·u_x
            let hip_i = hip(robot, i);
            let u = rotate(&q.quat, hip_i);
            let rise_bar = offset_bar.z * gains.stiffness;
            let rate_bar = offset_bar.z * gains.damping;
            qb.omega.x += rate_bar * u.y;
            qb.omega.y -= rate_bar * u.x;
            let u_bar = Vec3::new(-(rate_bar * q.omega.y), rate_bar * q.omega.x, rise_bar);
            let hip_bar = rotate_adjoint(&q.quat, hip_i, u_bar, &mut qb.quat);
            bar.stance_half_length += hip_bar.x * LEG_SIGN_X[i];
            bar.stance_half_width += hip_bar.y * LEG_SIGN_Y[i];
        }
        // o_i = (s_x·sx_i + A·sin(alpha)·sin psi, s_y·sy_i, r_i - h_ref + A·cos(alpha)·cos psi)
        // do_i = (A·(omega·sin(alpha))·cos psi, 0, -A·(omega·cos(alpha))·sin psi)
        let (sin_psi, cos_psi) = (leg.sin_psi, leg.cos_psi);
        bar.stance_half_length += offset_bar.x * LEG_SIGN_X[i];
        bar.stance_half_width += offset_bar.y * LEG_SIGN_Y[i];
        bar.radius[j] += offset_bar.z;
        bar.amplitude += offset_bar.x * sin_a * sin_psi + offset_bar.z * cos_a * cos_psi + rate_bar.x * (sin_a * omega) * cos_psi
            - rate_bar.z * (cos_a * omega) * sin_psi;
        let sin_psi_bar = offset_bar.x * amp * sin_a - rate_bar.z * amp * (cos_a * omega);
        let cos_psi_bar = offset_bar.z * amp * cos_a + rate_bar.x * amp * (sin_a * omega);
        // (sin psi, cos psi) = (sp·cos wt + cp·sin wt, cp·cos wt - sp·sin wt)
        let (sin_wt, cos_wt) = clock;
        bar.sin_phase[i] += sin_psi_bar * cos_wt - cos_psi_bar * sin_wt;
        bar.cos_phase[i] += sin_psi_bar * sin_wt + cos_psi_bar * cos_wt;
    }
    if let Some(tr) = &robot.traction {
        let sinks = Sinks {
            pos: &mut qb.pos,
            vel: &mut qb.vel,
            quat: &mut qb.quat,
            omega: &mut qb.omega,
            radius: &mut bar.radius,
            mass: &mut bar.mass,
            stance_half_length: &mut bar.stance_half_length,
            stance_half_width: &mut bar.stance_half_width,
            amplitude: &mut bar.amplitude,
            traction: &mut bar.traction,
        };
        traction::targets_adjoint(robot, tr, world, q, traction_trace, &traction_bars, sinks);
    }

    // Ground normals: N_j = m_j·pen·(K_c - vz·D_c), pen = r_j - z_j, where in contact (the
    // ground's K_c and D_c).
    for j in 0..N_SPHERES {
        let touching = record.in_contact[j];
        if !L::any(touching) {
            continue;
        }
        let nb = normal_bar[j];
        let pen = robot.radius[j] - q.pos[j].z;
        let stiffness = L::splat(world.ground_stiffness) - q.vel[j].z * world.ground_damping;
        add_where(touching, &mut bar.mass[j], nb * pen * stiffness);
        let pen_bar = nb * robot.mass[j] * stiffness;
        sub_where(touching, &mut qb.vel[j].z, nb * robot.mass[j] * pen * world.ground_damping);
        add_where(touching, &mut bar.radius[j], pen_bar);
        sub_where(touching, &mut qb.pos[j].z, pen_bar);
    }

    // Sphere pairs: +f·n on a, -f·n on b, where the pair acted; one call a pair with its
    // spheres known at compile time, as in the forward pass (`super::pair_contact`).
    pair_adjoint::<0, L>(robot, world, q, trace, &pair_bar, qb, bar);
    pair_adjoint::<1, L>(robot, world, q, trace, &pair_bar, qb, bar);
    pair_adjoint::<2, L>(robot, world, q, trace, &pair_bar, qb, bar);
    pair_adjoint::<3, L>(robot, world, q, trace, &pair_bar, qb, bar);
    pair_adjoint::<4, L>(robot, world, q, trace, &pair_bar, qb, bar);
    pair_adjoint::<5, L>(robot, world, q, trace, &pair_bar, qb, bar);
    pair_adjoint::<6, L>(robot, world, q, trace, &pair_bar, qb, bar);
    pair_adjoint::<7, L>(robot, world, q, trace, &pair_bar, qb, bar);
    pair_adjoint::<8, L>(robot, world, q, trace, &pair_bar, qb, bar);
    pair_adjoint::<9, L>(robot, world, q, trace, &pair_bar, qb, bar);
}

/// The adjoint of pair `PAIR`'s contact ([`super::pair_contact`]), from the adjoint
/// `pair_bar` of the pair forces' sums, where the pair acted.
#[inline(always)]
fn pair_adjoint<const PAIR: usize, L: Lanes>(
    robot: &RigidRobot<L>,
    world: &RigidWorld<L>,
    q: &RigidState<L>,
    trace: &SubstepTrace<L>,
    pair_bar: &[Vec3<L>; N_SPHERES],
    qb: &mut StateAdjoint<L>,
    bar: &mut RobotAdjoint<L>,
) {
    let (a, b) = PAIRS[PAIR];
    let t = &trace.pairs[PAIR];
    let acted = t.active;
    if !L::any(acted) {
        return;
    }
    let gap_bar = pair_bar[a] - pair_bar[b];
    let mut n_bar = gap_bar * t.f;
    let f_bar = gap_bar.dot(t.n);
    // f = m_ab·(pen·K_c - c·vn)
    let inner = t.pen * CONTACT_STIFFNESS - t.damping * t.vn;
    let reduced_bar = f_bar * inner;
    let reduced = robot.reduced[PAIR];
    let inner_bar = f_bar * reduced;
    let mut pen_bar = inner_bar * CONTACT_STIFFNESS;
    let damping_bar = -inner_bar * t.vn;
    let vn_bar = -inner_bar * t.damping;
    // c = pen·D_c/(pen/delta + 1)
    pen_bar += damping_bar * (L::splat(world.pair_damping) - t.damping / PAIR_DAMPING_DEPTH) / t.den;
    // m_ab = m_a·m_b/(m_a + m_b)
    let sum = robot.mass[a] + robot.mass[b];
    add_where(acted, &mut bar.mass[a], reduced_bar * (robot.mass[b] - reduced) / sum);
    add_where(acted, &mut bar.mass[b], reduced_bar * (robot.mass[a] - reduced) / sum);
    // vn = (v_a - v_b)·n
    let dv = q.vel[a] - q.vel[b];
    add_vec_where(acted, &mut qb.vel[a], t.n * vn_bar);
    sub_vec_where(acted, &mut qb.vel[b], t.n * vn_bar);
    n_bar += dv * vn_bar;
    // n = d/dist, pen = r_a + r_b - dist, dist = |d|
    let mut d_bar = n_bar / t.dist;
    let dist_bar = -(n_bar.dot(t.n)) / t.dist - pen_bar;
    add_where(acted, &mut bar.radius[a], pen_bar);
    add_where(acted, &mut bar.radius[b], pen_bar);
    d_bar += t.n * dist_bar;
    add_vec_where(acted, &mut qb.pos[a], d_bar);
    sub_vec_where(acted, &mut qb.pos[b], d_bar);
}

/// The adjoint of a [`super::cap_force`] call on sphere `j`, from the adjoints of the capped
/// force and of its length: the adjoint of the uncapped force (the cap's `a_max·m_j` passes its
/// adjoint to `m_j` in `bar`).
#[inline(always)]
fn cap_adjoint<L: Lanes>(
    robot: &RigidRobot<L>,
    world: &RigidWorld<L>,
    j: usize,
    t: &CapTrace<L>,
    f_bar: Vec3<L>,
    norm_bar: L,
    bar: &mut RobotAdjoint<L>,
) -> Vec3<L> {
    let u = t.uncapped;
    let mut out = f_bar;
    // Below the cap: F = U, |F| = |U| (whose gradient at U = 0 is zero).
    let free = L::and(L::not(t.capped), t.norm.gt(L::splat(0.0)));
    if L::any(free) {
        out = (f_bar + u * (norm_bar / t.norm)).select(free, out);
    }
    if L::any(t.capped) {
        // F = U·(c/|U|), |F| = c, c = m_j·a_max
        let cap = robot.mass[j] * world.force_cap;
        let ratio = cap / t.norm;
        let ratio_bar = f_bar.dot(u);
        let cap_bar = norm_bar + ratio_bar / t.norm;
        add_where(t.capped, &mut bar.mass[j], cap_bar * world.force_cap);
        let n_bar = -ratio_bar * ratio / t.norm;
        out = (f_bar * ratio + u * (n_bar / t.norm)).select(t.capped, out);
    }
    out
}

/// The adjoints of a [`super::friction`] call's inputs.
struct FrictionAdjoint<L> {
    normal: L,
    vt: (L, L),
    push: (L, L),
    mobility: L,
}

/// The adjoint of a [`super::friction`] call (inputs `vt`, `push`, `mobility` and the trace
/// of its normal force), from the adjoint `f_bar` of the friction force (its `x`, `y`).
#[inline(always)]
fn friction_adjoint<L: Lanes>(
    world: &RigidWorld<L>,
    t: &FrictionTrace<L>,
    vt: Vec3<L>,
    push: Vec3<L>,
    mobility: L,
    f_bar: Vec3<L>,
) -> FrictionAdjoint<L> {
    let (mut fx_bar, mut fy_bar) = (f_bar.x, f_bar.y);
    let mut limit_bar = L::splat(0.0);
    if L::any(t.clamped) {
        // f = f_u·(limit/|f_u|)
        let s = t.limit / t.length;
        let (ux, uy) = (t.fx / t.length, t.fy / t.length);
        let along = ux * f_bar.x + uy * f_bar.y;
        fx_bar = L::select(t.clamped, s * (f_bar.x - ux * along), fx_bar);
        fy_bar = L::select(t.clamped, s * (f_bar.y - uy * along), fy_bar);
        add_where(t.clamped, &mut limit_bar, along);
    }
    // f_u = -(k·(vt + push·h))/denom
    let (ax, ay) = (vt.x + push.x * H, vt.y + push.y * H);
    let mut k_bar = -(fx_bar * ax + fy_bar * ay) / t.denom;
    let (ax_bar, ay_bar) = (-fx_bar * t.k / t.denom, -fy_bar * t.k / t.denom);
    let denom_bar = -(fx_bar * t.fx + fy_bar * t.fy) / t.denom;
    // denom = 1 + k·mobility·h
    k_bar += denom_bar * mobility * H;
    let mobility_bar = denom_bar * t.k * H;
    // k = limit/root, root = sqrt(|vt|² + v_eps²), limit = mu·N
    limit_bar += k_bar / t.root;
    let root_bar = -k_bar * t.k / t.root;
    FrictionAdjoint {
        normal: limit_bar * world.friction,
        vt: (ax_bar + root_bar * vt.x / t.root, ay_bar + root_bar * vt.y / t.root),
        push: (ax_bar * H, ay_bar * H),
        mobility: mobility_bar,
    }
}

/// The adjoint of `R(q)·v` ([`super::rotate`]): adds the quaternion's to `quat_bar`, returns
/// `v`'s.
#[inline(always)]
pub(crate) fn rotate_adjoint<L: Lanes>(q: &Quat<L>, v: Vec3<L>, out_bar: Vec3<L>, quat_bar: &mut Quat<L>) -> Vec3<L> {
    // out = v + t·w + e × t, t = (e × v)·2
    let e = Vec3::new(q[1], q[2], q[3]);
    let t = cross(e, v).scale(2.0);
    quat_bar[0] += t.dot(out_bar);
    let t_bar = out_bar * q[0] + cross(out_bar, e);
    let mut e_bar = cross(t, out_bar);
    let c_bar = t_bar.scale(2.0);
    e_bar += cross(v, c_bar);
    quat_bar[1] += e_bar.x;
    quat_bar[2] += e_bar.y;
    quat_bar[3] += e_bar.z;
    out_bar + cross(c_bar, e)
}

/// The adjoint of [`super::exp_step`] (`q' = normalise(exp(omega·h/2) ⊗ q)`): the adjoints of
/// `q` and `omega` from that of `q'`.
#[inline(always)]
fn exp_step_adjoint<L: Lanes>(q: &Quat<L>, omega: Vec3<L>, t: &ExpTrace<L>, out_bar: &Quat<L>) -> (Quat<L>, Vec3<L>) {
    let half = 0.5 * H;
    // q' = p/|p|
    let out: Quat<L> = std::array::from_fn(|k| t.p[k] / t.n);
    let along = out[0] * out_bar[0] + out[1] * out_bar[1] + out[2] * out_bar[2] + out[3] * out_bar[3];
    let pb: Quat<L> = std::array::from_fn(|k| (out_bar[k] - out[k] * along) / t.n);
    // p = (w, x, y, z) ⊗ q
    let k = t.sinc * half;
    let (w, x, y, z) = (t.cos_t, omega.x * k, omega.y * k, omega.z * k);
    let w_bar = pb[0] * q[0] + pb[1] * q[1] + pb[2] * q[2] + pb[3] * q[3];
    let x_bar = -pb[0] * q[1] + pb[1] * q[0] - pb[2] * q[3] + pb[3] * q[2];
    let y_bar = -pb[0] * q[2] + pb[1] * q[3] + pb[2] * q[0] - pb[3] * q[1];
    let z_bar = -pb[0] * q[3] - pb[1] * q[2] + pb[2] * q[1] + pb[3] * q[0];
    let q_bar = [
        pb[0] * w + pb[1] * x + pb[2] * y + pb[3] * z,
        -pb[0] * x + pb[1] * w + pb[2] * z - pb[3] * y,
        -pb[0] * y - pb[1] * z + pb[2] * w + pb[3] * x,
        -pb[0] * z + pb[1] * y - pb[2] * x + pb[3] * w,
    ];
    // (x, y, z) = omega·k, k = sinc·h/2
    let mut omega_bar = Vec3::new(x_bar, y_bar, z_bar) * k;
    let sinc_bar = (x_bar * omega.x + y_bar * omega.y + z_bar * omega.z) * half;
    // cos_t and sinc of y = |omega|²·(h/2)²
    let yv = t.y;
    let (mut dcos, mut dsinc) = (L::splat(0.0), L::splat(0.0));
    if L::any(t.series) {
        dcos = L::splat(-0.5) + yv * (1.0 / 12.0) - yv * yv * (1.0 / 240.0);
        dsinc = L::splat(-1.0 / 6.0) + yv * (1.0 / 60.0) - yv * yv * (1.0 / 1680.0);
    }
    if L::any(L::not(t.series)) {
        dcos = L::select(t.series, dcos, t.sinc * -0.5);
        dsinc = L::select(t.series, dsinc, (t.cos_t - t.sinc) / (yv * 2.0));
    }
    let y_bar = w_bar * dcos + sinc_bar * dsinc;
    omega_bar += omega * (y_bar * 2.0 * half * half);
    (q_bar, omega_bar)
}

/// From the adjoints of the robot's fields to `dL/dtheta`: reverse [`RigidRobot::from_theta`].
fn theta_adjoint(robot: &RigidRobot<f64>, bar: &mut RobotAdjoint<f64>) -> [f64; N_PARAMS] {
    // RIGID 16.1: the traction controller's J = I_b + (s_x² + s_y²)·sum_i m_i
    if robot.traction.is_some() {
        let j_bar = bar.traction.inertia;
        let (sx, sy) = (robot.stance_half_length, robot.stance_half_width);
        let legs = robot.mass[1] + robot.mass[2] + robot.mass[3] + robot.mass[4];
        bar.inertia += j_bar;
        bar.stance_half_length += j_bar * sx * 2.0 * legs;
        bar.stance_half_width += j_bar * sy * 2.0 * legs;
        for i in 0..N_LEGS {
            bar.mass[1 + i] += j_bar * (sx * sx + sy * sy);
        }
    }
    // 1/I_b, I_b = m_b·r_b·r_b·0.4
    bar.inertia -= bar.inv_inertia * robot.inv_inertia * robot.inv_inertia;
    let r_b = robot.radius[BODY];
    bar.mass[BODY] += bar.inertia * r_b * r_b * 0.4;
    bar.radius[BODY] += bar.inertia * robot.mass[BODY] * r_b * 0.8;
    // beta_i = (1/m_i)·h·Kd
    for i in 0..N_LEGS {
        bar.inv_mass[1 + i] += bar.beta[i] * (H * robot.gains.kd);
    }
    // 1/m_j
    for j in 0..N_SPHERES {
        bar.mass[j] -= bar.inv_mass[j] * robot.inv_mass[j] * robot.inv_mass[j];
    }
    // the mass model m(r)
    let jac = mass_jacobian(&robot.radius, &robot.budget);
    let mut radius_bar = bar.radius;
    for (k, r) in radius_bar.iter_mut().enumerate() {
        for j in 0..N_SPHERES {
            *r += jac[j][k] * bar.mass[j];
        }
    }
    let mut theta = [0.0; N_PARAMS];
    theta[LEG_RADIUS..LEG_RADIUS + N_LEGS].copy_from_slice(&radius_bar[1..]);
    theta[BODY_RADIUS] = radius_bar[BODY];
    theta[STANCE_HALF_LENGTH] = bar.stance_half_length;
    theta[STANCE_HALF_WIDTH] = bar.stance_half_width;
    theta[STRIDE_AMPLITUDE] = bar.amplitude;
    // sin phi_i, cos phi_i (phi_FL = 0 is not a parameter)
    for i in 1..N_LEGS {
        theta[PHASE + i - 1] = bar.sin_phase[i] * robot.cos_phase[i] - bar.cos_phase[i] * robot.sin_phase[i];
        // RIGID 16.1: sin(phi_i/2), cos(phi_i/2)
        if let Some(tr) = &robot.traction {
            let t = &bar.traction;
            theta[PHASE + i - 1] += (t.sin_half_phase[i] * tr.cos_half_phase[i] - t.cos_half_phase[i] * tr.sin_half_phase[i]) * 0.5;
        }
    }
    theta
}

#[cfg(test)]
mod tests {
    use super::super::traction::TractionParams;
    use super::super::{gradient, loss_of_theta, rollout_with, substep_traced, RigidState, RigidWorld};
    use super::*;
    use crate::model::constants::gravity_vector;
    use crate::model::Design;
    use crate::sim::{Controller, Model, Scenario};
    use num_dual::Dual64;

    /// Which branches a trajectory took, summed over its substeps.
    #[derive(Debug, Default)]
    struct Branches {
        pairs: usize,
        body_ground: usize,
        legs_ground: usize,
        clamped: usize,
        cap0: usize,
        cap1: usize,
        series: usize,
        closed: usize,
    }

    fn states_of(theta: &[f64; N_PARAMS], world: &RigidWorld, substeps: usize) -> (Vec<RigidState<f64>>, Branches) {
        let robot = RigidRobot::<f64>::in_world(theta, world);
        let q0 = RigidState::initial(&robot);
        let mut states = vec![q0];
        rollout_with(&robot, world, q0, substeps, |_, _, _, next| states.push(*next));
        let mut b = Branches::default();
        for s in 0..substeps {
            let (next, rec, t, _) = substep_traced(&robot, world, s, &states[s]);
            assert_eq!(next.to_array().map(f64::to_bits), states[s + 1].to_array().map(f64::to_bits), "the replay is the forward pass");
            b.pairs += t.pairs.iter().filter(|p| p.active).count();
            b.body_ground += rec.in_contact[BODY] as usize;
            b.legs_ground += rec.in_contact[1..].iter().filter(|&&c| c).count();
            b.clamped += t.legs.iter().filter(|l| l.friction.clamped).count() + t.body_friction.clamped as usize;
            b.cap0 += t.legs.iter().filter(|l| l.cap0.capped).count();
            b.cap1 += t.legs.iter().filter(|l| l.cap1.capped).count();
            b.series += t.exp.series as usize;
            b.closed += !t.exp.series as usize;
        }
        (states, b)
    }

    fn dual(theta: &[f64; N_PARAMS], scenario: &Scenario) -> [f64; N_PARAMS] {
        std::array::from_fn(|k| {
            let th: [Dual64; N_PARAMS] = std::array::from_fn(|j| Dual64::new(theta[j], if j == k { 1.0 } else { 0.0 }));
            loss_of_theta(&th, scenario).eps
        })
    }

    /// The hand-written gradient against the taped one and dual numbers, to 1e-9 of the
    /// largest entry; returns the branches taken.
    fn check(theta: &[f64; N_PARAMS], gravity: f64, cap: f64, steps: usize) -> Branches {
        check_under(theta, gravity, cap, steps, Controller::Cpg)
    }

    /// [`check`] under a controller.
    fn check_under(theta: &[f64; N_PARAMS], gravity: f64, cap: f64, steps: usize, controller: Controller) -> Branches {
        let scenario = Scenario::with_steps(gravity, cap, steps).with_model(Model::Rigid).with_controller(controller);
        let world = RigidWorld::of(&scenario);
        let (states, branches) = states_of(theta, &world, scenario.substeps());
        let hand = reverse(theta, &world, &states);
        let taped = gradient::reverse(theta, &world, &states);
        let dual = dual(theta, &scenario);
        let scale = dual.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(scale > 0.0);
        for j in 0..N_PARAMS {
            assert!(hand[j].is_finite(), "{hand:?}");
            let (e_tape, e_dual) = ((hand[j] - taped[j]).abs(), (hand[j] - dual[j]).abs());
            assert!(
                e_tape <= 1e-9 * scale && e_dual <= 1e-9 * scale,
                "theta {j}: hand {} taped {} dual {} (scale {scale}, {theta:?}, g {gravity}, cap {cap}, {steps} steps)",
                hand[j],
                taped[j],
                dual[j]
            );
        }
        branches
    }

    fn theta(raw: [f64; N_PARAMS]) -> [f64; N_PARAMS] {
        Design::from_raw(raw).unwrap().theta_spec()
    }

    /// A small deterministic generator (no dev-dependency): raw designs in [-1.5, 1.5] and
    /// phases in [0, 2 pi).
    fn random_raw(seed: &mut u64) -> [f64; N_PARAMS] {
        let mut next = || {
            *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (*seed >> 11) as f64 / (1u64 << 53) as f64
        };
        std::array::from_fn(|j| if j < 8 { 3.0 * next() - 1.5 } else { std::f64::consts::TAU * next() })
    }

    #[test]
    fn the_hand_written_adjoint_equals_the_tape_and_dual_numbers_on_the_centre_design() {
        let b = check(&Design::centre().theta_spec(), 3.71, 60.0, 60);
        assert!(b.legs_ground > 0 && b.clamped > 0 && b.cap0 > 0 && b.cap1 > 0 && b.series > 0, "{b:?}");
    }

    #[test]
    fn the_hand_written_adjoint_equals_the_tape_on_random_designs() {
        let mut seed = 7;
        let mut closed = 0;
        for k in 0..6 {
            let g = [1.35, 3.71, 9.81, 6.5, 1.62, 8.87][k];
            let cap = [30.0, 60.0, 120.0, 30.0, 120.0, 60.0][k];
            let b = check(&theta(random_raw(&mut seed)), g, cap, 60 + 20 * k);
            println!("{b:?}");
            closed += b.closed;
        }
        // the quaternion step's closed form (a body turning faster than 3.8 rad/s)
        assert!(closed > 0);
    }

    /// The posture controller's reflex (RIGID 14) has its own adjoint terms: in the body's
    /// orientation, its angular velocity and the hip's position. Checked where the body tilts
    /// and turns fast (random designs at Earth), at rest and on saturated bounds.
    #[test]
    fn the_posture_controllers_adjoint_equals_the_tape_and_dual_numbers() {
        let b = check_under(&Design::centre().theta_spec(), 9.81, 60.0, 80, Controller::Posture);
        assert!(b.legs_ground > 0 && b.clamped > 0, "{b:?}");
        let mut seed = 11;
        for k in 0..4 {
            let g = [9.81, 1.62, 3.71, 6.5][k];
            let cap = [120.0, 30.0, 60.0, 120.0][k];
            check_under(&theta(random_raw(&mut seed)), g, cap, 70 + 10 * k, Controller::Posture);
        }
        check_under(&theta([25.0, -25.0, 25.0, -25.0, 25.0, -25.0, 25.0, 25.0, 0.0, 0.0, 0.0]), 9.81, 30.0, 60, Controller::Posture);
        let mut t = Design::centre().theta_spec();
        t[STRIDE_AMPLITUDE] = 0.0;
        check_under(&t, 9.81, 60.0, 60, Controller::Posture);
        // The reflex's damping (0 in the default gains): against the tape, with other gains.
        for (k, gains) in [(2.0, 0.2), (8.0, 0.05), (0.0, 1.0)].into_iter().enumerate() {
            let mut world = RigidWorld::of(&Scenario::with_steps([9.81, 6.5, 1.62][k], 60.0, 80).with_model(Model::Rigid));
            world.posture = Some(super::super::PostureGains { stiffness: gains.0, damping: gains.1 });
            let theta = theta(random_raw(&mut seed));
            let (states, _) = states_of(&theta, &world, 320);
            let hand = reverse(&theta, &world, &states);
            let taped = gradient::reverse(&theta, &world, &states);
            let scale = taped.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for j in 0..N_PARAMS {
                assert!((hand[j] - taped[j]).abs() <= 1e-9 * scale, "gains {gains:?}, theta {j}: hand {} taped {}", hand[j], taped[j]);
            }
        }
    }

    /// The traction controller (RIGID 16) has its own adjoint: the clock's warp, the stance
    /// weights, the virtual model, the Schur-complement solve and the friction cone. Checked on
    /// the centre design and random ones across gravities and caps, and, against the tape, with
    /// other parameters (a narrow cone that binds, a wide one, short and long duty factors).
    #[test]
    fn the_traction_controllers_adjoint_equals_the_tape_and_dual_numbers() {
        let b = check_under(&Design::centre().theta_spec(), 9.81, 120.0, 120, Controller::Traction);
        assert!(b.legs_ground > 0, "{b:?}");
        let mut seed = 23;
        for k in 0..4 {
            let g = [6.5, 1.62, 3.71, 9.81][k];
            let cap = [120.0, 30.0, 60.0, 60.0][k];
            check_under(&theta(random_raw(&mut seed)), g, cap, 80 + 10 * k, Controller::Traction);
        }
        check_under(&theta([25.0, -25.0, 25.0, -25.0, 25.0, -25.0, 25.0, 25.0, 0.0, 0.0, 0.0]), 9.81, 30.0, 60, Controller::Traction);
        let params = [
            TractionParams { speed: 0.05, lean: 0.0, height: 0.2, duty: 0.55, cone: 0.2 },
            TractionParams { speed: 0.5, lean: 0.25, height: 0.4, duty: 0.9, cone: 1.2 },
            TractionParams { speed: 0.3, lean: -0.1, height: 0.3, duty: 0.65, cone: 0.05 },
        ];
        for (k, p) in params.into_iter().enumerate() {
            let scenario =
                Scenario::with_steps([9.81, 6.5, 3.71][k], 120.0, 80).with_model(Model::Rigid).with_controller(Controller::Traction);
            let mut world = RigidWorld::of(&scenario);
            world.traction = Some(p);
            let theta = theta(random_raw(&mut seed));
            let (states, _) = states_of(&theta, &world, 320);
            let hand = reverse(&theta, &world, &states);
            let taped = gradient::reverse(&theta, &world, &states);
            let scale = taped.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            assert!(scale > 0.0);
            for j in 0..N_PARAMS {
                assert!((hand[j] - taped[j]).abs() <= 1e-9 * scale, "{p:?}, theta {j}: hand {} taped {}", hand[j], taped[j]);
            }
        }
    }

    #[test]
    fn both_caps_and_the_friction_clamp_bind_under_a_tight_cap_and_none_under_a_huge_one() {
        let t = Design::centre().theta_spec();
        let tight = check(&t, 9.81, 3.0, 80);
        assert!(tight.cap0 > 0 && tight.cap1 > 0 && tight.clamped > 0, "{tight:?}");
        let huge = check(&t, 9.81, 1e9, 80);
        assert!(huge.cap0 == 0 && huge.cap1 == 0, "{huge:?}");
    }

    #[test]
    fn saturated_bounds_in_phase_legs_and_zero_amplitude() {
        check(&theta([25.0, -25.0, 25.0, -25.0, 25.0, -25.0, 25.0, 25.0, 0.0, 0.0, 0.0]), 3.71, 60.0, 60);
        check(&theta([-25.0, 25.0, -25.0, 25.0, -25.0, 25.0, -25.0, -25.0, 1.0, 2.0, 3.0]), 9.81, 30.0, 60);
        check(&theta([-25.0; N_PARAMS]), 1.62, 120.0, 60);
        check(&theta([25.0; N_PARAMS]), 1.62, 120.0, 60);
        let mut t = Design::centre().theta_spec();
        t[STRIDE_AMPLITUDE] = 0.0;
        check(&t, 9.81, 60.0, 60);
    }

    #[test]
    fn legs_touching_each_other_and_the_body_on_the_ground() {
        // Big legs close together: the leg pairs and leg–body pairs touch.
        let mut t = Design::centre().theta_spec();
        t[..4].copy_from_slice(&[0.2; 4]);
        t[STANCE_HALF_LENGTH] = 0.16;
        t[STANCE_HALF_WIDTH] = 0.12;
        let b = check(&t, 3.71, 60.0, 60);
        assert!(b.pairs > 0, "{b:?}");
        // Tiny legs that cannot carry the body: it drops onto the slope and rests there.
        let mut t = Design::centre().theta_spec();
        t[..4].copy_from_slice(&[0.03; 4]);
        t[BODY_RADIUS] = 0.3;
        let b = check(&t, 9.81, 30.0, 150);
        assert!(b.body_ground > 0, "{b:?}");
    }

    #[test]
    fn a_resting_body_at_identity_and_coincident_legs_give_no_nan() {
        // s_y = 0: left and right legs start at the same point (no contact normal); A = 0:
        // the body starts at rest at q = 1 (the quaternion step's series).
        let mut t = Design::centre().theta_spec();
        t[STRIDE_AMPLITUDE] = 0.0;
        t[STANCE_HALF_WIDTH] = 0.0;
        let b = check(&t, 9.81, 60.0, 40);
        assert!(b.series > 0, "{b:?}");
        // No gravity, no ground: nothing moves, every derivative is finite (the taped pass too).
        let mut world = RigidWorld::new(gravity_vector(0.0), 60.0);
        world.ground = false;
        let (states, b) = states_of(&t, &world, 100);
        assert!(b.closed == 0, "{b:?}");
        let g = reverse(&t, &world, &states);
        let taped = gradient::reverse(&t, &world, &states);
        for j in 0..N_PARAMS {
            assert!(g[j].is_finite() && (g[j] - taped[j]).abs() <= 1e-9 * (1e-12 + taped[j].abs()), "{g:?} {taped:?}");
        }
    }

    /// One substep's vector–Jacobian product against the tape's, for a random adjoint of
    /// `q_(s+1)`, state by state (what a failing comparison of whole gradients points into).
    #[test]
    fn one_substep_equals_the_tape() {
        use super::super::tape::{self, Var};
        use super::super::STATE_LEN;
        let mut seed = 3;
        let (cpg, posture, traction) = (Controller::Cpg, Controller::Posture, Controller::Traction);
        for (theta, g, cap, steps, controller) in [
            (Design::centre().theta_spec(), 0.0, 1e9, 60, cpg),
            (Design::centre().theta_spec(), 3.71, 60.0, 60, cpg),
            (theta(random_raw(&mut seed)), 1.35, 30.0, 60, cpg),
            (Design::centre().theta_spec(), 9.81, 3.0, 80, cpg),
            (Design::centre().theta_spec(), 9.81, 60.0, 80, posture),
            (theta(random_raw(&mut seed)), 6.5, 120.0, 80, posture),
            (Design::centre().theta_spec(), 9.81, 120.0, 80, traction),
            (theta(random_raw(&mut seed)), 3.71, 60.0, 80, traction),
            (theta(random_raw(&mut seed)), 1.35, 30.0, 60, traction),
        ] {
            let scenario = Scenario::with_steps(g, cap, steps).with_model(Model::Rigid).with_controller(controller);
            let mut world = RigidWorld::of(&scenario);
            if let Some(gains) = &mut world.posture {
                gains.damping = 0.1; // the default's is 0: the damping's terms too
            }
            let (states, _) = states_of(&theta, &world, scenario.substeps());
            let robot = RigidRobot::<f64>::in_world(&theta, &world);
            for s in (0..scenario.substeps()).step_by(7) {
                let r = random_raw(&mut seed);
                let nb_arr: [f64; STATE_LEN] = std::array::from_fn(|k| r[k % N_PARAMS] + 0.01 * k as f64);
                let nbs = RigidState::<f64>::from_array(&nb_arr);
                let next_bar = StateAdjoint { pos: nbs.pos, vel: nbs.vel, quat: nbs.quat, omega: nbs.omega };
                let mut bar = RobotAdjoint::<f64>::zero();
                let q = &states[s];
                let (next, record, trace, traced) = substep_traced(&robot, &world, s, q);
                let mut qb = StateAdjoint::zero();
                substep_adjoint(&robot, &world, s, q, &next, &record, (&trace, &traced), &next_bar, 0.01, &mut bar, &mut qb);
                let mine = RigidState { pos: qb.pos, vel: qb.vel, quat: qb.quat, omega: qb.omega }.to_array();
                tape::reset();
                let th: [Var; N_PARAMS] = std::array::from_fn(|k| Var::constant(theta[k]));
                let qv: [Var; STATE_LEN] = q.to_array().map(Var::leaf);
                let rv = RigidRobot::in_world(&th, &world);
                let (nv, rec) = super::super::substep(&rv, &world.splat(), s, &RigidState::from_array(&qv));
                let mut seeds: Vec<(Var, f64)> = nv.to_array().iter().zip(nb_arr.iter()).map(|(v, a)| (*v, *a)).collect();
                seeds.push((rec.power(), 0.01));
                let mut adj = [0.0; STATE_LEN];
                tape::backward(&seeds, &qv, &mut adj);
                tape::reset();
                let bad: Vec<_> = (0..STATE_LEN)
                    .filter(|&k| (mine[k] - adj[k]).abs() > 1e-9 * (1.0 + adj[k].abs()))
                    .map(|k| (k, mine[k], adj[k]))
                    .collect();
                if !bad.is_empty() {
                    println!("substep {s} ({g}, {cap}): {bad:?}");
                }
                for k in 0..STATE_LEN {
                    assert!(
                        (mine[k] - adj[k]).abs() <= 1e-9 * (1.0 + adj[k].abs()),
                        "substep {s}, state {k}: hand {} taped {} ({g}, {cap})",
                        mine[k],
                        adj[k]
                    );
                }
            }
        }
    }

    #[test]
    fn the_quaternion_step_adjoint_matches_dual_numbers_in_both_branches() {
        let q = [0.9f64, 0.1, -0.3, 0.2];
        let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        let q = q.map(|x| x / n);
        let ob = [0.3, -1.1, 0.7, 0.4];
        for omega in [Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.5, -0.2, 0.1), Vec3::new(3.0, 1.0, -2.0), Vec3::new(300.0, -100.0, 50.0)] {
            let (_, t) = super::super::exp_step_traced(&q, omega);
            let (qb, wb) = exp_step_adjoint(&q, omega, &t, &ob);
            let wb = [wb.x, wb.y, wb.z];
            for k in 0..7 {
                let d = |j: usize| Dual64::new(0.0, if j == k { 1.0 } else { 0.0 });
                let qd: Quat<Dual64> = std::array::from_fn(|j| d(j) + q[j]);
                let wd = Vec3::new(d(4) + omega.x, d(5) + omega.y, d(6) + omega.z);
                let out = super::super::exp_step(&qd, wd);
                let dir: f64 = (0..4).map(|j| out[j].eps * ob[j]).sum();
                let mine = if k < 4 { qb[k] } else { wb[k - 4] };
                assert!((dir - mine).abs() <= 1e-13 * (1.0 + dir.abs()), "omega {omega:?}, input {k}: {mine} vs {dir}");
            }
        }
    }
}
