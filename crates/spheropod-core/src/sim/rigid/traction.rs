//! The traction controller (`--controller traction`, docs/RIGID.md §16): a gait clock with a
//! duty factor, a virtual spring–damper on the body distributed over the loaded feet by a
//! regularised least-squares solve, each foot's force kept inside a friction cone with a
//! margin, realised through SPEC's PD actuators; swing feet placed with a downhill lean.
//!
//! Every step is smooth (rational sigmoids, a smooth positive part and a smooth cone limit; no
//! branch), so the controller has no mask in lanes and its hand-written adjoint
//! (`targets_adjoint`) is exact everywhere. A comment "R16.n" refers to step n of RIGID §16.2.

use super::{c, cross, rotate, RigidRobot, RigidState, RigidWorld};
use crate::math::{Lanes, Vec3};
use crate::model::constants::{BODY, H, LEG_SIGN_X, LEG_SIGN_Y, N_LEGS};

/// The body's speed gain `k_v`, 1/s (RIGID 16.1).
pub const SPEED_GAIN: f64 = 6.0;
/// The body height's stiffness `k_z`, 1/s².
pub const HEIGHT_STIFFNESS: f64 = 60.0;
/// The body height's damping `d_z`, 1/s.
pub const HEIGHT_DAMPING: f64 = 12.0;
/// The attitude's stiffness `k_R`, 1/s².
pub const ATTITUDE_STIFFNESS: f64 = 60.0;
/// The attitude's damping `d_R`, 1/s.
pub const ATTITUDE_DAMPING: f64 = 12.0;
/// The width `w_s` of the clock's stance weight (in `cos theta`).
pub const CLOCK_WIDTH: f64 = 0.15;
/// The foot height `z_c` above its touching height below which the foot counts as loaded, m.
pub const CONTACT_HEIGHT: f64 = 0.006;
/// The width `w_c` of the height's stance weight, m.
pub const CONTACT_WIDTH: f64 = 0.002;
/// The force block's regularisation `lambda_f` of the distribution (dimensionless, as the
/// stance weights).
pub const FORCE_REGULARISATION: f64 = 0.01;
/// The torque block's regularisation `lambda_tau` of the distribution, m².
pub const TORQUE_REGULARISATION: f64 = 1e-3;
/// The smoothing force `eps_N` of the estimated normal force's positive part, N.
pub const NORMAL_SMOOTHING: f64 = 1.0;

/// The controller's parameters (RIGID 16.1): the desired speed up the slope, the footholds'
/// lean downhill, the desired body height, the duty factor and the friction coefficient the
/// cone limit plans with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TractionParams {
    /// `v_des`, m/s.
    pub speed: f64,
    /// `lambda`, m.
    pub lean: f64,
    /// `h_des`, m.
    pub height: f64,
    /// `d`, the share of a cycle a foot is in stance.
    pub duty: f64,
    /// `mu_c`, the planning friction coefficient.
    pub cone: f64,
}

impl TractionParams {
    /// The parameters of RIGID 16.1.
    pub const DEFAULT: TractionParams = TractionParams { speed: 0.2, lean: 0.14, height: 0.30, duty: 0.75, cone: 0.6 };
}

/// The controller's per-robot constants in lanes (RIGID 16.1): its parameters, the clock's
/// warp `c = tan(pi·d/2)`, the legs' half phases and the virtual model's inertia `J`.
#[derive(Debug, Clone, Copy)]
pub struct TractionRobot<T> {
    /// `v_des`.
    pub speed: T,
    /// `lambda`.
    pub lean: T,
    /// `h_des`.
    pub height: T,
    /// `c = tan(pi·d/2)`.
    pub warp: T,
    /// `mu_c`.
    pub cone: T,
    /// `sin(phi_i/2)`.
    pub sin_half_phase: [T; N_LEGS],
    /// `cos(phi_i/2)`.
    pub cos_half_phase: [T; N_LEGS],
    /// `J = I_b + (s_x² + s_y²)·sum_i m_i`, kg·m².
    pub inertia: T,
}

impl<T: Lanes> TractionRobot<T> {
    /// The constants of `robot` under `params`, with the legs' phases `phase` (`phi_FL = 0`).
    pub fn new(robot: &RigidRobot<T>, params: &TractionParams, phase: &[T; N_LEGS]) -> Self {
        let half_duty = c::<T>(params.duty * (0.5 * std::f64::consts::PI));
        let legs = robot.mass[1] + robot.mass[2] + robot.mass[3] + robot.mass[4];
        let (sx, sy) = (robot.stance_half_length, robot.stance_half_width);
        Self {
            speed: c(params.speed),
            lean: c(params.lean),
            height: c(params.height),
            warp: half_duty.sin() / half_duty.cos(),
            cone: c(params.cone),
            sin_half_phase: phase.map(|p| (p * 0.5).sin()),
            cos_half_phase: phase.map(|p| (p * 0.5).cos()),
            inertia: robot.inertia + (sx * sx + sy * sy) * legs,
        }
    }
}

/// One leg's intermediates (RIGID 16.2), for the adjoint.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TractionLeg<T> {
    sh: T,
    ch: T,
    den: T,
    cos_t: T,
    sin_t: T,
    rate: T,
    x1: T,
    root1: T,
    s1: T,
    x2: T,
    root2: T,
    s2: T,
    weight: T,
    lever: Vec3<T>,
    unweighted: Vec3<T>,
    wrench: Vec3<T>,
    normal_root: T,
    normal: T,
    limit2: T,
    u2: T,
    u4: T,
    q1: T,
    q2: T,
    q3: T,
    scale: T,
    stance_target: Vec3<T>,
    offset: Vec3<T>,
    offset_rate: Vec3<T>,
    swing_arm: Vec3<T>,
    swing_target: Vec3<T>,
    swing_vel: Vec3<T>,
}

/// The controller's intermediates in one substep, for the adjoint.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TractionTrace<T> {
    legs: [TractionLeg<T>; N_LEGS],
    clock: (f64, f64),
    force: Vec3<T>,
    attitude: Vec3<T>,
    feedback: Vec3<T>,
    sum_lever: Vec3<T>,
    inv_a: T,
    schur: [[T; 3]; 3],
    rhs: Vec3<T>,
    y_tau: Vec3<T>,
    y_f: Vec3<T>,
}

impl<T: Lanes> TractionTrace<T> {
    /// A trace before its substep.
    #[inline(always)]
    pub(crate) fn empty() -> Self {
        let z = c::<T>(0.0);
        let v = Vec3::zero();
        let leg = TractionLeg {
            sh: z,
            ch: z,
            den: z,
            cos_t: z,
            sin_t: z,
            rate: z,
            x1: z,
            root1: z,
            s1: z,
            x2: z,
            root2: z,
            s2: z,
            weight: z,
            lever: v,
            unweighted: v,
            wrench: v,
            normal_root: z,
            normal: z,
            limit2: z,
            u2: z,
            u4: z,
            q1: z,
            q2: z,
            q3: z,
            scale: z,
            stance_target: v,
            offset: v,
            offset_rate: v,
            swing_arm: v,
            swing_target: v,
            swing_vel: v,
        };
        Self {
            legs: [leg; N_LEGS],
            clock: (0.0, 1.0),
            force: v,
            attitude: v,
            feedback: v,
            sum_lever: v,
            inv_a: z,
            schur: [[z; 3]; 3],
            rhs: v,
            y_tau: v,
            y_f: v,
        }
    }
}

/// Each leg's PD target, target velocity, and the arm whose `omega ×` the target velocity
/// contains (for the implicit rotational damping of RIGID 6), in the world frame.
pub(crate) type LegTargets<T> = [(Vec3<T>, Vec3<T>, Vec3<T>); N_LEGS];

/// `sig(x) = (1 + x/sqrt(1 + x²))/2` and its root `sqrt(1 + x²)`.
#[inline(always)]
fn sigmoid<T: Lanes>(x: T) -> (T, T) {
    let root = (x * x + 1.0).sqrt();
    ((x / root + 1.0) * 0.5, root)
}

/// `m⁻¹·b` for a symmetric 3×3 `m` (RIGID 6's `solve3`).
#[inline(always)]
fn solve<T: Lanes>(m: &[[T; 3]; 3], b: Vec3<T>) -> Vec3<T> {
    super::solve3(m, b)
}

/// The controller's targets in substep `s` from the state `q` (RIGID 16.2, steps 1–8), its
/// intermediates written to `trace`: inlined where the lanes need it ([`Lanes::INLINE_LARGE`]),
/// else one call.
#[inline(always)]
pub(crate) fn targets<T: Lanes>(
    robot: &RigidRobot<T>,
    tr: &TractionRobot<T>,
    world: &RigidWorld<T>,
    s: usize,
    q: &RigidState<T>,
    trace: &mut TractionTrace<T>,
) -> LegTargets<T> {
    if T::INLINE_LARGE {
        targets_inlined(robot, tr, world, s, q, trace)
    } else {
        targets_called(robot, tr, world, s, q, trace)
    }
}

/// [`targets_inlined`], called.
#[inline(never)]
fn targets_called<T: Lanes>(
    robot: &RigidRobot<T>,
    tr: &TractionRobot<T>,
    world: &RigidWorld<T>,
    s: usize,
    q: &RigidState<T>,
    trace: &mut TractionTrace<T>,
) -> LegTargets<T> {
    targets_inlined(robot, tr, world, s, q, trace)
}

/// The body of [`targets`].
#[inline(always)]
fn targets_inlined<T: Lanes>(
    robot: &RigidRobot<T>,
    tr: &TractionRobot<T>,
    world: &RigidWorld<T>,
    s: usize,
    q: &RigidState<T>,
    trace: &mut TractionTrace<T>,
) -> LegTargets<T> {
    let zero = c::<T>(0.0);
    let g = world.gravity;
    let omega = robot.gains.omega();
    // R16.1: the half clock.
    let clock = ((0.5 * omega) * (s as f64 * H)).sin_cos();
    let (sin_half, cos_half) = clock;
    trace.clock = clock;
    let warp2 = tr.warp * tr.warp;
    let (pb, vb) = (q.pos[BODY], q.vel[BODY]);
    for i in 0..N_LEGS {
        let j = 1 + i;
        let leg = &mut trace.legs[i];
        // R16.1: the warped clock theta_i, tan(theta/2) = c·tan(psi/2)
        let sh = tr.sin_half_phase[i] * cos_half + tr.cos_half_phase[i] * sin_half;
        let ch = tr.cos_half_phase[i] * cos_half - tr.sin_half_phase[i] * sin_half;
        let (sh2, ch2) = (sh * sh, ch * ch);
        let den = ch2 + warp2 * sh2;
        leg.cos_t = (ch2 - warp2 * sh2) / den;
        leg.sin_t = tr.warp * sh * ch * 2.0 / den;
        leg.rate = tr.warp * omega / den;
        (leg.sh, leg.ch, leg.den) = (sh, ch, den);
        // R16.2: the stance weight from the clock and the foot's height
        leg.x1 = -leg.cos_t * (1.0 / CLOCK_WIDTH);
        (leg.s1, leg.root1) = sigmoid(leg.x1);
        leg.x2 = (robot.radius[j] - q.pos[j].z + CONTACT_HEIGHT) * (1.0 / CONTACT_WIDTH);
        (leg.s2, leg.root2) = sigmoid(leg.x2);
        leg.weight = leg.s1 * leg.s2;
        leg.lever = q.pos[j] - pb;
    }
    // R16.3: the virtual spring–damper on the body.
    let feedback =
        Vec3::new((tr.speed - vb.x) * SPEED_GAIN, -(vb.y * SPEED_GAIN), (tr.height - pb.z) * HEIGHT_STIFFNESS - vb.z * HEIGHT_DAMPING);
    let force = (feedback - g).scale(robot.budget.total_mass);
    let attitude = Vec3::new(q.quat[1], q.quat[2], q.quat[3]) * (q.quat[0] * 2.0);
    let mut torque = (attitude.scale(ATTITUDE_STIFFNESS) + q.omega.scale(ATTITUDE_DAMPING)) * (-tr.inertia);
    for i in 0..N_LEGS {
        torque -= cross(trace.legs[i].lever, g) * robot.mass[1 + i];
    }
    // R16.4: the distribution, by the Schur complement of the 6×6 system's force block.
    let mut sum_w = c::<T>(FORCE_REGULARISATION);
    let mut sum_lever = Vec3::<T>::zero();
    let mut schur = [[zero; 3]; 3];
    for i in 0..N_LEGS {
        let leg = &trace.legs[i];
        let (w, l) = (leg.weight, leg.lever);
        sum_w += w;
        sum_lever += l * w;
        let ll = l.dot(l);
        let lr = [l.x, l.y, l.z];
        for r in 0..3 {
            for k in 0..3 {
                let diag = if r == k { ll } else { zero };
                schur[r][k] += (diag - lr[r] * lr[k]) * w;
            }
        }
    }
    let inv_a = c::<T>(1.0) / sum_w;
    let sv = [sum_lever.x, sum_lever.y, sum_lever.z];
    let ss = sum_lever.dot(sum_lever);
    for r in 0..3 {
        for k in 0..3 {
            let diag = if r == k { ss } else { zero };
            schur[r][k] += (sv[r] * sv[k] - diag) * inv_a;
        }
        schur[r][r] += c::<T>(TORQUE_REGULARISATION);
    }
    let rhs = torque - cross(sum_lever, force) * inv_a;
    let y_tau = solve(&schur, rhs);
    let y_f = (force + cross(sum_lever, y_tau)) * inv_a;
    (trace.force, trace.attitude, trace.feedback, trace.sum_lever, trace.inv_a) = (force, attitude, feedback, sum_lever, inv_a);
    (trace.schur, trace.rhs, trace.y_tau, trace.y_f) = (schur, rhs, y_tau, y_f);
    let (sin_a, cos_a) = (world.sin_slope, world.cos_slope);
    let amp = robot.stride_amplitude;
    let mut out = [(Vec3::zero(), Vec3::zero(), Vec3::zero()); N_LEGS];
    for i in 0..N_LEGS {
        let j = 1 + i;
        let leg = &mut trace.legs[i];
        // R16.4: the foot's share of the wrench
        leg.unweighted = y_f + cross(y_tau, leg.lever);
        leg.wrench = leg.unweighted * leg.weight;
        let b = leg.wrench;
        // R16.5: the friction cone with a margin, on the estimated normal force
        leg.normal_root = (b.z * b.z + NORMAL_SMOOTHING * NORMAL_SMOOTHING).sqrt();
        leg.normal = (b.z + leg.normal_root) * 0.5;
        let limit = leg.normal * tr.cone;
        leg.limit2 = limit * limit;
        leg.u2 = (b.x * b.x + b.y * b.y) / leg.limit2;
        leg.u4 = leg.u2 * leg.u2;
        leg.q1 = (leg.u4 * leg.u4 + 1.0).sqrt();
        leg.q2 = leg.q1.sqrt();
        leg.q3 = leg.q2.sqrt();
        leg.scale = c::<T>(1.0) / leg.q3;
        let foot = Vec3::new(b.x * leg.scale, b.y * leg.scale, leg.normal);
        // R16.6: the stance target realises the foot force through the PD law
        let demand = -(foot + g * robot.mass[j]);
        leg.stance_target = q.pos[j] + demand.scale(1.0 / world.kp);
        // R16.7: the swing target, in the body frame, leaning downhill
        leg.offset = Vec3::new(
            robot.stance_half_length * LEG_SIGN_X[i] - tr.lean + amp * sin_a * leg.sin_t,
            robot.stance_half_width * LEG_SIGN_Y[i],
            robot.radius[j] - tr.height + amp * cos_a * leg.cos_t,
        );
        leg.offset_rate = Vec3::new(amp * sin_a * leg.cos_t * leg.rate, zero, -(amp * cos_a * leg.sin_t * leg.rate));
        leg.swing_arm = rotate(&q.quat, leg.offset);
        leg.swing_target = pb + leg.swing_arm;
        leg.swing_vel = vb + cross(q.omega, leg.swing_arm) + rotate(&q.quat, leg.offset_rate);
        // R16.8: the blend
        let w = leg.weight;
        let target = leg.swing_target + (leg.stance_target - leg.swing_target) * w;
        let target_vel = leg.swing_vel + (q.vel[j] - leg.swing_vel) * w;
        out[i] = (target, target_vel, leg.swing_arm * (c::<T>(1.0) - w));
    }
    out
}

/// Adjoints of the controller's constants ([`TractionRobot`]) summed over a trajectory: what the
/// parameters' gradient is made of (RIGID 16.3).
#[derive(Debug, Clone, Copy)]
pub(crate) struct TractionAdjoint<T> {
    pub(crate) speed: T,
    pub(crate) lean: T,
    pub(crate) height: T,
    pub(crate) warp: T,
    pub(crate) cone: T,
    pub(crate) sin_half_phase: [T; N_LEGS],
    pub(crate) cos_half_phase: [T; N_LEGS],
    pub(crate) inertia: T,
}

impl<T: Lanes> TractionAdjoint<T> {
    /// Nothing accumulated.
    #[inline(always)]
    pub(crate) fn zero() -> Self {
        let z = c::<T>(0.0);
        Self { speed: z, lean: z, height: z, warp: z, cone: z, sin_half_phase: [z; N_LEGS], cos_half_phase: [z; N_LEGS], inertia: z }
    }
    /// Lane `k`.
    pub(crate) fn lane(&self, k: usize) -> TractionAdjoint<f64> {
        TractionAdjoint {
            speed: self.speed.lane(k),
            lean: self.lean.lane(k),
            height: self.height.lane(k),
            warp: self.warp.lane(k),
            cone: self.cone.lane(k),
            sin_half_phase: self.sin_half_phase.map(|x| x.lane(k)),
            cos_half_phase: self.cos_half_phase.map(|x| x.lane(k)),
            inertia: self.inertia.lane(k),
        }
    }
}

/// What [`targets_adjoint`] adds to: the adjoints of the state's parts and of the robot's
/// fields the controller reads.
pub(crate) struct Sinks<'a, T> {
    pub(crate) pos: &'a mut [Vec3<T>; 5],
    pub(crate) vel: &'a mut [Vec3<T>; 5],
    pub(crate) quat: &'a mut [T; 4],
    pub(crate) omega: &'a mut Vec3<T>,
    pub(crate) radius: &'a mut [T; 5],
    pub(crate) mass: &'a mut [T; 5],
    pub(crate) stance_half_length: &'a mut T,
    pub(crate) stance_half_width: &'a mut T,
    pub(crate) amplitude: &'a mut T,
    pub(crate) traction: &'a mut TractionAdjoint<T>,
}

/// The vector–Jacobian product of [`targets`] (RIGID 16.3): from the adjoints of each leg's
/// target, target velocity and damping arm to those of the state and the robot. Inlined or
/// called as [`targets`] is.
#[inline(always)]
pub(crate) fn targets_adjoint<T: Lanes>(
    robot: &RigidRobot<T>,
    tr: &TractionRobot<T>,
    world: &RigidWorld<T>,
    q: &RigidState<T>,
    trace: &TractionTrace<T>,
    bars: &LegTargets<T>,
    out: Sinks<'_, T>,
) {
    if T::INLINE_LARGE {
        targets_adjoint_inlined(robot, tr, world, q, trace, bars, out)
    } else {
        targets_adjoint_called(robot, tr, world, q, trace, bars, out)
    }
}

/// [`targets_adjoint_inlined`], called.
#[inline(never)]
fn targets_adjoint_called<T: Lanes>(
    robot: &RigidRobot<T>,
    tr: &TractionRobot<T>,
    world: &RigidWorld<T>,
    q: &RigidState<T>,
    trace: &TractionTrace<T>,
    bars: &LegTargets<T>,
    out: Sinks<'_, T>,
) {
    targets_adjoint_inlined(robot, tr, world, q, trace, bars, out)
}

/// The body of [`targets_adjoint`].
#[inline(always)]
fn targets_adjoint_inlined<T: Lanes>(
    robot: &RigidRobot<T>,
    tr: &TractionRobot<T>,
    world: &RigidWorld<T>,
    q: &RigidState<T>,
    trace: &TractionTrace<T>,
    bars: &LegTargets<T>,
    out: Sinks<'_, T>,
) {
    let zero = c::<T>(0.0);
    let one = c::<T>(1.0);
    let g = world.gravity;
    let omega = robot.gains.omega();
    let (sin_a, cos_a) = (world.sin_slope, world.cos_slope);
    let amp = robot.stride_amplitude;
    let (y_tau, inv_a) = (trace.y_tau, trace.inv_a);
    let mut weight_bar = [zero; N_LEGS];
    let mut lever_bar = [Vec3::<T>::zero(); N_LEGS];
    let mut cos_t_bar = [zero; N_LEGS];
    let mut sin_t_bar = [zero; N_LEGS];
    let mut rate_bar = [zero; N_LEGS];
    let mut y_f_bar = Vec3::<T>::zero();
    let mut y_tau_bar = Vec3::<T>::zero();
    for i in 0..N_LEGS {
        let j = 1 + i;
        let leg = &trace.legs[i];
        let (target_bar, target_vel_bar, arm_bar) = bars[i];
        let w = leg.weight;
        let omw = one - w;
        // R16.8: arm = a_sw·(1 - w), target = t_sw + (p_st - t_sw)·w, vel likewise
        let mut swing_arm_bar = arm_bar * omw;
        let mut wb = -arm_bar.dot(leg.swing_arm);
        let stance_bar = target_bar * w;
        let swing_target_bar = target_bar * omw;
        wb += target_bar.dot(leg.stance_target - leg.swing_target);
        out.vel[j] += target_vel_bar * w;
        let swing_vel_bar = target_vel_bar * omw;
        wb += target_vel_bar.dot(q.vel[j] - leg.swing_vel);
        // R16.7: t_sw = p_b + a_sw, v_sw = v_b + omega × a_sw + R(q)·do
        out.vel[BODY] += swing_vel_bar;
        *out.omega += cross(leg.swing_arm, swing_vel_bar);
        swing_arm_bar += cross(swing_vel_bar, q.omega);
        let offset_rate_bar = super::adjoint::rotate_adjoint(&q.quat, leg.offset_rate, swing_vel_bar, out.quat);
        out.pos[BODY] += swing_target_bar;
        swing_arm_bar += swing_target_bar;
        let offset_bar = super::adjoint::rotate_adjoint(&q.quat, leg.offset, swing_arm_bar, out.quat);
        *out.stance_half_length += offset_bar.x * LEG_SIGN_X[i];
        *out.stance_half_width += offset_bar.y * LEG_SIGN_Y[i];
        out.traction.lean -= offset_bar.x;
        out.radius[j] += offset_bar.z;
        out.traction.height -= offset_bar.z;
        let (st, ct, rt) = (leg.sin_t, leg.cos_t, leg.rate);
        *out.amplitude += offset_bar.x * sin_a * st + offset_bar.z * cos_a * ct + offset_rate_bar.x * sin_a * ct * rt
            - offset_rate_bar.z * cos_a * st * rt;
        sin_t_bar[i] += offset_bar.x * amp * sin_a - offset_rate_bar.z * amp * cos_a * rt;
        cos_t_bar[i] += offset_bar.z * amp * cos_a + offset_rate_bar.x * amp * sin_a * rt;
        rate_bar[i] += offset_rate_bar.x * amp * sin_a * ct - offset_rate_bar.z * amp * cos_a * st;
        // R16.6: p_st = p_j + demand/Kp, demand = -(foot + m_j·g)
        out.pos[j] += stance_bar;
        let demand_bar = stance_bar.scale(1.0 / world.kp);
        let foot_bar = -demand_bar;
        out.mass[j] -= demand_bar.dot(g);
        // R16.5: foot = (b_x·k, b_y·k, N), k = 1/q3, q3 = q2^(1/2), q2 = q1^(1/2), q1 = (u4² + 1)^(1/2)
        let b = leg.wrench;
        let scale_bar = foot_bar.x * b.x + foot_bar.y * b.y;
        let mut b_bar = Vec3::new(foot_bar.x * leg.scale, foot_bar.y * leg.scale, zero);
        let mut normal_bar = foot_bar.z;
        let q3_bar = -(scale_bar * leg.scale * leg.scale);
        let q2_bar = q3_bar * 0.5 / leg.q3;
        let q1_bar = q2_bar * 0.5 / leg.q2;
        let u8_bar = q1_bar * 0.5 / leg.q1;
        let u2_bar = u8_bar * leg.u4 * 2.0 * leg.u2 * 2.0;
        // u2 = (b_x² + b_y²)/limit², limit = N·mu_c
        b_bar.x += u2_bar * b.x * 2.0 / leg.limit2;
        b_bar.y += u2_bar * b.y * 2.0 / leg.limit2;
        let limit_bar = -(u2_bar * leg.u2 / leg.limit2) * (leg.normal * tr.cone) * 2.0;
        normal_bar += limit_bar * tr.cone;
        out.traction.cone += limit_bar * leg.normal;
        // N = (b_z + sqrt(b_z² + eps²))/2
        b_bar.z += normal_bar * 0.5 * (b.z / leg.normal_root + 1.0);
        // R16.4: b = (y_f + y_tau × l)·w
        let bw = b_bar * w;
        wb += b_bar.dot(leg.unweighted);
        y_f_bar += bw;
        y_tau_bar += cross(leg.lever, bw);
        lever_bar[i] += cross(bw, y_tau);
        weight_bar[i] = wb;
    }
    // R16.4: y_f = (F + s × y_tau)·inv_a
    let sv = trace.sum_lever;
    let yfa = y_f_bar * inv_a;
    let mut force_bar = yfa;
    let mut sum_lever_bar = cross(y_tau, yfa);
    y_tau_bar += cross(yfa, sv);
    let mut inv_a_bar = y_f_bar.dot(trace.force + cross(sv, y_tau));
    // y_tau = S⁻¹·rhs
    let s = &trace.schur;
    let transpose = std::array::from_fn(|r| std::array::from_fn(|k| s[k][r]));
    let rhs_bar = solve(&transpose, y_tau_bar);
    let (rb, yt) = ([rhs_bar.x, rhs_bar.y, rhs_bar.z], [y_tau.x, y_tau.y, y_tau.z]);
    let schur_bar: [[T; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|k| -(rb[r] * yt[k])));
    // rhs = torque - (s × F)·inv_a
    let torque_bar = rhs_bar;
    let ra = rhs_bar * (-inv_a);
    sum_lever_bar += cross(trace.force, ra);
    force_bar += cross(ra, sv);
    inv_a_bar -= rhs_bar.dot(cross(sv, trace.force));
    // S += (s·sᵀ - |s|²·1)·inv_a
    let svr = [sv.x, sv.y, sv.z];
    let ss = sv.dot(sv);
    let schur_trace = schur_bar[0][0] + schur_bar[1][1] + schur_bar[2][2];
    let mut sb = [zero; 3];
    for r in 0..3 {
        for k in 0..3 {
            let diag = if r == k { ss } else { zero };
            inv_a_bar += schur_bar[r][k] * (svr[r] * svr[k] - diag);
            sb[r] += (schur_bar[r][k] + schur_bar[k][r]) * svr[k] * inv_a;
        }
    }
    sum_lever_bar += Vec3::new(sb[0], sb[1], sb[2]) - sv * (schur_trace * inv_a * 2.0);
    // inv_a = 1/(lambda_f + sum w)
    let sum_w_bar = -(inv_a_bar * inv_a * inv_a);
    // torque = -(e_R·k_R + omega·d_R)·J - sum_i m_i·(l_i × g)
    let attitude_bar = torque_bar * (-(tr.inertia * ATTITUDE_STIFFNESS));
    *out.omega -= torque_bar * (tr.inertia * ATTITUDE_DAMPING);
    out.traction.inertia -= torque_bar.dot(trace.attitude.scale(ATTITUDE_STIFFNESS) + q.omega.scale(ATTITUDE_DAMPING));
    // e_R = (x, y, z)·2w
    let e = Vec3::new(q.quat[1], q.quat[2], q.quat[3]);
    out.quat[0] += attitude_bar.dot(e) * 2.0;
    let eb = attitude_bar * (q.quat[0] * 2.0);
    out.quat[1] += eb.x;
    out.quat[2] += eb.y;
    out.quat[3] += eb.z;
    // F = (feedback - g)·M
    let feedback_bar = force_bar.scale(robot.budget.total_mass);
    out.traction.speed += feedback_bar.x * SPEED_GAIN;
    out.vel[BODY].x -= feedback_bar.x * SPEED_GAIN;
    out.vel[BODY].y -= feedback_bar.y * SPEED_GAIN;
    out.traction.height += feedback_bar.z * HEIGHT_STIFFNESS;
    out.pos[BODY].z -= feedback_bar.z * HEIGHT_STIFFNESS;
    out.vel[BODY].z -= feedback_bar.z * HEIGHT_DAMPING;
    let (sin_half, cos_half) = trace.clock;
    let warp2 = tr.warp * tr.warp;
    for i in 0..N_LEGS {
        let j = 1 + i;
        let leg = &trace.legs[i];
        let (w, l) = (leg.weight, leg.lever);
        let mut wb = weight_bar[i] + sum_w_bar + sum_lever_bar.dot(l);
        let mut lb = lever_bar[i] + sum_lever_bar * w;
        // the gravity moment -m_i·(l_i × g)
        lb -= cross(g, torque_bar) * robot.mass[j];
        out.mass[j] -= torque_bar.dot(cross(l, g));
        // S += (|l|²·1 - l·lᵀ)·w
        let lr = [l.x, l.y, l.z];
        let mut lsym = [zero; 3];
        for r in 0..3 {
            for k in 0..3 {
                let diag = if r == k { l.dot(l) } else { zero };
                wb += schur_bar[r][k] * (diag - lr[r] * lr[k]);
                lsym[r] += (schur_bar[r][k] + schur_bar[k][r]) * lr[k];
            }
        }
        lb += l * (schur_trace * w * 2.0) - Vec3::new(lsym[0], lsym[1], lsym[2]) * w;
        // l_i = p_i - p_b
        out.pos[j] += lb;
        out.pos[BODY] -= lb;
        // R16.2: w = s1·s2, s = (1 + x/r)/2, ds/dx = 1/(2·r³)
        let x1_bar = wb * leg.s2 * 0.5 / (leg.root1 * leg.root1 * leg.root1);
        let x2_bar = wb * leg.s1 * 0.5 / (leg.root2 * leg.root2 * leg.root2);
        cos_t_bar[i] -= x1_bar * (1.0 / CLOCK_WIDTH);
        let height_bar = x2_bar * (1.0 / CONTACT_WIDTH);
        out.radius[j] += height_bar;
        out.pos[j].z -= height_bar;
        // R16.1: cos_t = (ch² - c²·sh²)/den, sin_t = 2·c·sh·ch/den, rate = c·omega/den
        let (sh, ch, den) = (leg.sh, leg.ch, leg.den);
        let (ctb, stb, rtb) = (cos_t_bar[i], sin_t_bar[i], rate_bar[i]);
        let den_bar = -((ctb * leg.cos_t + stb * leg.sin_t + rtb * leg.rate) / den);
        let ch2_bar = ctb / den + den_bar;
        let sh2_bar = (den_bar - ctb / den) * warp2;
        let warp2_bar = (den_bar - ctb / den) * (sh * sh);
        out.traction.warp += stb * sh * ch * 2.0 / den + rtb * omega / den + warp2_bar * tr.warp * 2.0;
        let sh_bar = stb * tr.warp * ch * 2.0 / den + sh2_bar * sh * 2.0;
        let ch_bar = stb * tr.warp * sh * 2.0 / den + ch2_bar * ch * 2.0;
        out.traction.sin_half_phase[i] += sh_bar * cos_half - ch_bar * sin_half;
        out.traction.cos_half_phase[i] += sh_bar * sin_half + ch_bar * cos_half;
    }
}
