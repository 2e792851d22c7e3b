//! The lane engine: the forward pass, the loss, the SPEC 10 metrics and the reverse pass of
//! `W` designs at once, in SIMD lockstep, bit-identical to the scalar engine.
//!
//! Each lane holds one design with its own gravity and force cap; the lanes of one batch share
//! the horizon `T` and the friction time. Every operation below is the scalar engine's
//! (`substep.rs`, `rollout.rs`, `metrics.rs`, `adjoint.rs`) in the same order, on
//! `L: `[`Lanes`] instead of `f64`, and every branch of SPEC 6–8 is a
//! [`Lanes::Mask`] and a select:
//!
//! | scalar branch (SPEC) | lane mask |
//! |---|---|
//! | `pen > 0` (6: in contact) | `touching` |
//! | `fn > 0` (6: loaded) | `loaded` (`active = touching & loaded`) |
//! | `m/tau_f <= mu·fn/|vt|` (6: viscous or Coulomb friction) | `sliding` |
//! | `|F_i| > a_max·m_i` (5: cap bound) | `capped` |
//! | `|x| > 0` (8: length of a zero vector) | inside [`Arith::sqrt_or_zero`] |
//!
//! Where a scalar branch updates an accumulator, the lane computes the update everywhere and
//! keeps it only where its mask holds (`select(mask, x + dx, x)`, never `x + select(mask, dx,
//! 0)`, which would turn a `-0.0` into `+0.0`), so each lane's numbers equal the scalar
//! engine's bit for bit and a NaN in one lane never reaches another. The start (the robot
//! from the design: `tanh`, the mass model, `sin`/`cos` of the phases) and the end (the mass
//! Jacobian and the reparameterisation of the gradient) run per lane through the scalar code
//! itself.
//!
//! The width is chosen at run time ([`lane_width`]): 8 lanes where the CPU has AVX-512, 4 with
//! AVX2, 2 otherwise, by the `multiversion` crate, so a plain `cargo install` runs the widest
//! lanes the machine has.

use crate::math::Vec3;
use crate::model::constants::*;
use crate::model::Design;
use crate::sim::adjoint::{finish_reverse_pass, Gradient, RobotAdjoint, StateAdjoint};
use crate::sim::loss::LossTerms;
use crate::sim::metrics::Metrics;
use crate::sim::robot::Robot;
use crate::sim::rollout::Evaluation;
use crate::sim::substep::{cpg_clock, State, World};
use crate::sim::trajectory::Frame;
use crate::sim::Scenario;
use crate::simd::{F64s, Lanes, Wide};
use pulp::{Arch, Simd, WithSimd};
use std::any::Any;
use std::cell::RefCell;

type V<L> = Vec3<L>;

/// The widest lane count any CPU gets.
pub const MAX_LANES: usize = 8;

/// What a lane batch computes besides the loss terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Want {
    /// The SPEC 10 metrics (a forward pass's bookkeeping).
    pub metrics: bool,
    /// The exact gradient (a tape and the reverse pass).
    pub gradient: bool,
    /// Record every `n`-th substep as a trajectory frame.
    pub frames: Option<usize>,
}

/// One lane's results.
#[derive(Debug, Clone)]
pub(crate) struct LaneOutput {
    pub terms: LossTerms<f64>,
    pub metrics: Option<Metrics>,
    pub gradient: Option<Gradient>,
    pub robot: Robot<f64>,
    pub frames: Vec<Frame>,
}

impl LaneOutput {
    /// The evaluation (needs the metrics).
    pub fn evaluation(&self) -> Evaluation {
        Evaluation::of(&self.robot, self.terms, self.metrics.expect("metrics were computed"))
    }
}

/// The lane count this CPU runs: 8 with AVX-512, 4 with AVX2, 2 otherwise.
pub fn lane_width() -> usize {
    struct Width;
    impl WithSimd for Width {
        type Output = usize;
        #[inline(always)]
        fn with_simd<S: Simd>(self, _: S) -> usize {
            if S::F64_LANES >= 4 {
                S::F64_LANES
            } else {
                FALLBACK_LANES
            }
        }
    }
    Arch::new().dispatch(Width)
}

/// Lanes on CPUs without AVX2: a two-entry array.
const FALLBACK_LANES: usize = 2;

/// Run `cases` (all with the same `steps` and friction time) through the widest lanes of this
/// CPU, in chunks of its width. Returns one output per case.
pub(crate) fn run_cases(cases: &[(Design, Scenario)], want: Want) -> Vec<LaneOutput> {
    struct Run<'a> {
        cases: &'a [(Design, Scenario)],
        want: Want,
    }
    impl WithSimd for Run<'_> {
        type Output = Vec<LaneOutput>;
        // Inlined into pulp's dispatch, which compiles it for the instruction set `S`.
        #[inline(always)]
        fn with_simd<S: Simd>(self, _: S) -> Vec<LaneOutput> {
            if S::F64_LANES >= 4 {
                run_all::<Wide<S>>(self.cases, self.want)
            } else {
                run_all::<F64s<FALLBACK_LANES>>(self.cases, self.want)
            }
        }
    }
    Arch::new().dispatch(Run { cases, want })
}

#[inline(always)]
fn run_all<L: Lanes>(cases: &[(Design, Scenario)], want: Want) -> Vec<LaneOutput> {
    let mut out = Vec::with_capacity(cases.len());
    for chunk in cases.chunks(L::WIDTH) {
        let lanes = run_chunk::<L>(chunk, want);
        out.extend(lanes.into_iter().take(chunk.len()));
    }
    out
}

/// Run up to `L::WIDTH` cases in lockstep (a short chunk is padded with copies of its first
/// case, whose outputs are dropped by the caller).
#[inline(always)]
fn run_chunk<L: Lanes>(chunk: &[(Design, Scenario)], want: Want) -> Vec<LaneOutput> {
    assert!(!chunk.is_empty() && chunk.len() <= L::WIDTH);
    let case = |k: usize| if k < chunk.len() { &chunk[k] } else { &chunk[0] };
    let (steps, friction_time) = (chunk[0].1.steps, chunk[0].1.friction_time);
    for (_, s) in chunk {
        assert!(
            s.steps == steps && s.friction_time.to_bits() == friction_time.to_bits(),
            "the lanes of one batch share the horizon and the friction time"
        );
    }
    let robots: Vec<Robot<f64>> = (0..L::WIDTH).map(|k| Robot::from_raw(&case(k).0.raw)).collect();
    let worlds: Vec<World> = (0..L::WIDTH).map(|k| World::of(&case(k).1)).collect();
    let robot = RobotLanes::<L>::new(&robots, friction_time);
    let world = WorldLanes::<L>::new(&worlds);
    let substeps = steps * SUBSTEPS_PER_STEP;

    let mut metrics = if want.metrics { Some(MetricsLanes::new(&robot, &StateLanes::initial(&robot))) } else { None };
    let mut tape = if want.gradient { Some(Tape::new(&robot, substeps)) } else { None };
    let mut frames = want.frames.map(|stride| Frames { stride: stride.max(1), lanes: vec![Vec::new(); L::WIDTH] });
    let terms = rollout(&robot, &world, substeps, &mut metrics, &mut tape, &mut frames);
    let metrics = metrics.map(|m| m.finish());
    let raw: Vec<_> = (0..L::WIDTH).map(|k| case(k).0.raw).collect();
    // A `match`, not `Option::map`: a closure would be compiled outside this function, for
    // the baseline CPU rather than the lanes' instruction set.
    let gradients = match tape {
        Some(t) => {
            let gradients = reverse_pass(&robots, &robot, &world, &t, &raw);
            t.give_back();
            Some(gradients)
        }
        None => None,
    };
    let mut frames = frames.map(|f| f.lanes).unwrap_or_default().into_iter();
    (0..L::WIDTH)
        .map(|k| LaneOutput {
            terms: LossTerms {
                d_x: terms.d_x.lane(k),
                z_bar: terms.z_bar.lane(k),
                e_b2: terms.e_b2.lane(k),
                vz2: terms.vz2.lane(k),
                energy: terms.energy.lane(k),
            },
            metrics: metrics.as_ref().map(|m| m[k]),
            gradient: gradients.as_ref().map(|g| g[k]),
            robot: robots[k],
            frames: frames.next().unwrap_or_default(),
        })
        .collect()
}

/// Lane `k` of a vector of lanes.
#[inline(always)]
fn lane<L: Lanes>(v: V<L>, k: usize) -> Vec3<f64> {
    Vec3::new(v.x.lane(k), v.y.lane(k), v.z.lane(k))
}

/// Lanes from one vector per lane.
#[inline(always)]
fn lanes_of<L: Lanes>(f: impl Fn(usize) -> Vec3<f64>) -> V<L> {
    Vec3::new(L::from_fn(|k| f(k).x), L::from_fn(|k| f(k).y), L::from_fn(|k| f(k).z))
}

#[inline(always)]
fn select3<L: Lanes>(m: L::Mask, a: V<L>, b: V<L>) -> V<L> {
    Vec3::new(L::select(m, a.x, b.x), L::select(m, a.y, b.y), L::select(m, a.z, b.z))
}

/// The robots of the lanes ([`Robot`], field by field).
#[derive(Clone, Copy)]
struct RobotLanes<L: Lanes> {
    radius: [L; N_SPHERES],
    mass: [L; N_SPHERES],
    inv_mass: [L; N_SPHERES],
    beta: [L; N_LEGS],
    inv_one_plus_beta: [L; N_LEGS],
    stance_half_length: L,
    stance_half_width: L,
    stride_amplitude: L,
    sin_phase: [L; N_LEGS],
    cos_phase: [L; N_LEGS],
    /// `m_j/tau_f`, the viscous friction coefficient of SPEC 6 (the scalar code divides in
    /// every substep; the quotient is the same).
    viscous: [L; N_SPHERES],
}

impl<L: Lanes> RobotLanes<L> {
    fn new(r: &[Robot<f64>], friction_time: f64) -> Self {
        let per_sphere = |f: &dyn Fn(&Robot<f64>) -> [f64; N_SPHERES]| std::array::from_fn(|j| L::from_fn(|k| f(&r[k])[j]));
        let per_leg = |f: &dyn Fn(&Robot<f64>) -> [f64; N_LEGS]| std::array::from_fn(|i| L::from_fn(|k| f(&r[k])[i]));
        Self {
            radius: per_sphere(&|r| r.radius),
            mass: per_sphere(&|r| r.mass),
            inv_mass: per_sphere(&|r| r.inv_mass),
            beta: per_leg(&|r| r.beta),
            inv_one_plus_beta: per_leg(&|r| r.inv_one_plus_beta),
            stance_half_length: L::from_fn(|k| r[k].stance_half_length),
            stance_half_width: L::from_fn(|k| r[k].stance_half_width),
            stride_amplitude: L::from_fn(|k| r[k].stride_amplitude),
            sin_phase: per_leg(&|r| r.sin_phase),
            cos_phase: per_leg(&|r| r.cos_phase),
            viscous: per_sphere(&|r| r.mass.map(|m| m / friction_time)),
        }
    }
}

/// The worlds of the lanes: per-lane gravity and force cap; the slope and the friction time
/// are shared.
#[derive(Clone, Copy)]
struct WorldLanes<L: Lanes> {
    gravity: V<L>,
    force_cap: L,
    sin_slope: f64,
    cos_slope: f64,
    friction_time: f64,
}

impl<L: Lanes> WorldLanes<L> {
    fn new(w: &[World]) -> Self {
        Self {
            gravity: lanes_of(|k| w[k].gravity),
            force_cap: L::from_fn(|k| w[k].force_cap),
            sin_slope: w[0].sin_slope,
            cos_slope: w[0].cos_slope,
            friction_time: w[0].friction_time,
        }
    }
}

/// [`State`] of the lanes.
#[derive(Clone, Copy)]
struct StateLanes<L: Lanes> {
    pos: [V<L>; N_SPHERES],
    vel: [V<L>; N_SPHERES],
}

impl<L: Lanes> StateLanes<L> {
    /// [`State::initial`].
    #[inline(always)]
    fn initial(robot: &RobotLanes<L>) -> Self {
        let zero = L::splat(0.0);
        let mut pos = [Vec3::zero(); N_SPHERES];
        pos[BODY] = Vec3::new(zero, zero, L::splat(H_REF));
        for i in 0..N_LEGS {
            pos[1 + i] = Vec3::new(robot.stance_half_length * LEG_SIGN_X[i], robot.stance_half_width * LEG_SIGN_Y[i], robot.radius[1 + i]);
        }
        Self { pos, vel: [Vec3::zero(); N_SPHERES] }
    }
    /// [`State::centre_of_mass_height`].
    #[inline(always)]
    fn centre_of_mass_height(&self, robot: &RobotLanes<L>) -> L {
        let mut z = L::splat(0.0);
        for j in 0..N_SPHERES {
            z += self.pos[j].z * robot.mass[j];
        }
        z * (1.0 / TOTAL_MASS)
    }
    /// [`State::centre_of_mass`].
    #[inline(always)]
    fn centre_of_mass(&self, robot: &RobotLanes<L>) -> V<L> {
        let mut c = Vec3::zero();
        for j in 0..N_SPHERES {
            c += self.pos[j] * robot.mass[j];
        }
        c.scale(1.0 / TOTAL_MASS)
    }
    /// Lane `k` as a scalar state.
    fn lane(&self, k: usize) -> State<f64> {
        State { pos: self.pos.map(|p| lane(p, k)), vel: self.vel.map(|v| lane(v, k)) }
    }
}

/// [`crate::sim::substep::Contact`] of the lanes: the force and the branch as masks.
#[derive(Clone, Copy)]
struct ContactLanes<L: Lanes> {
    force: V<L>,
    /// Touching and loaded: SPEC 10's "in contact" (branches `Viscous` and `Sliding`).
    active: L::Mask,
    /// Friction at the Coulomb limit (branch `Sliding` where `active`).
    sliding: L::Mask,
}

/// [`crate::sim::substep::ground_contact`], every branch a mask.
#[inline(always)]
fn ground_contact<L: Lanes>(mass: L, radius: L, viscous: L, pos: V<L>, vel: V<L>) -> ContactLanes<L> {
    let zero = L::splat(0.0);
    let penetration = radius - pos.z;
    let touching = L::not(penetration.le(zero));
    if !L::any(touching) {
        // Every lane is on the scalar code's `Free` branch (the common case in flight).
        return ContactLanes { force: Vec3::zero(), active: touching, sliding: touching };
    }
    let normal = mass * penetration * (-vel.z * CONTACT_DAMPING + CONTACT_STIFFNESS);
    let loaded = L::not(normal.le(zero));
    let active = L::and(touching, loaded);
    let speed_sq = vel.x * vel.x + vel.y * vel.y;
    let coulomb = normal * FRICTION_COEFFICIENT / speed_sq.sqrt();
    let sliding = L::and(L::not(speed_sq.eq_lanes(zero)), L::not(viscous.le(coulomb)));
    let k = L::select(sliding, coulomb, viscous);
    let force = select3(active, Vec3::new(-vel.x * k, -vel.y * k, normal), Vec3::zero());
    ContactLanes { force, active, sliding }
}

/// [`crate::sim::substep::PdForce`] of the lanes.
#[derive(Clone, Copy)]
struct PdLanes<L: Lanes> {
    force: V<L>,
    norm: L,
    leg_speed: L,
}

/// [`crate::sim::substep::Actuator`] of the lanes.
#[derive(Clone, Copy)]
struct ActuatorLanes<L: Lanes> {
    sin_psi: L,
    cos_psi: L,
    other_forces: V<L>,
    uncapped: V<L>,
    uncapped_norm: L,
    capped: L::Mask,
    force: V<L>,
    force_norm: L,
    speed: L,
}

/// [`crate::sim::substep::SubstepRecord`] of the lanes.
#[derive(Clone, Copy)]
struct RecordLanes<L: Lanes> {
    contact: [ContactLanes<L>; N_SPHERES],
    actuator: [ActuatorLanes<L>; N_LEGS],
    accel: [V<L>; N_SPHERES],
}

/// [`crate::sim::substep::pd_force`].
#[inline(always)]
fn pd_force<L: Lanes>(
    robot: &RobotLanes<L>,
    world: &WorldLanes<L>,
    leg: usize,
    (sin_psi, cos_psi): (L, L),
    q: &StateLanes<L>,
    other_forces: V<L>,
) -> V<L> {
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

/// The scalar `leg_actuator` (`sim::substep`): the PD force, then the cap.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn leg_actuator<L: Lanes>(
    robot: &RobotLanes<L>,
    world: &WorldLanes<L>,
    clock: (f64, f64),
    q: &StateLanes<L>,
    contact: &ContactLanes<L>,
    leg: usize,
) -> ActuatorLanes<L> {
    let j = 1 + leg;
    let (sin_wt, cos_wt) = clock;
    let (sp, cp) = (robot.sin_phase[leg], robot.cos_phase[leg]);
    let (sin_psi, cos_psi) = (sp * cos_wt + cp * sin_wt, cp * cos_wt - sp * sin_wt);
    let m = robot.mass[j];
    let other_forces = contact.force + world.gravity * m;
    let force = pd_force(robot, world, leg, (sin_psi, cos_psi), q, other_forces);
    let pd = PdLanes { force, norm: force.norm(), leg_speed: q.vel[j].norm() };
    let cap = m * world.force_cap;
    let capped = pd.norm.gt(cap);
    let (force, force_norm) = if L::any(capped) {
        (select3(capped, pd.force * (cap / pd.norm), pd.force), L::select(capped, cap, pd.norm))
    } else {
        (pd.force, pd.norm)
    };
    ActuatorLanes {
        sin_psi,
        cos_psi,
        other_forces,
        uncapped: pd.force,
        uncapped_norm: pd.norm,
        capped,
        force,
        force_norm,
        speed: pd.leg_speed,
    }
}

/// [`crate::sim::substep::forces`]: contacts, actuators under the cap, accelerations, all from
/// the state `q` (the forward pass, and the reverse pass replaying it).
#[inline(always)]
fn forces<L: Lanes>(robot: &RobotLanes<L>, world: &WorldLanes<L>, s: usize, q: &StateLanes<L>) -> RecordLanes<L> {
    let clock = cpg_clock(s);
    let contact = [
        ground_contact(robot.mass[0], robot.radius[0], robot.viscous[0], q.pos[0], q.vel[0]),
        ground_contact(robot.mass[1], robot.radius[1], robot.viscous[1], q.pos[1], q.vel[1]),
        ground_contact(robot.mass[2], robot.radius[2], robot.viscous[2], q.pos[2], q.vel[2]),
        ground_contact(robot.mass[3], robot.radius[3], robot.viscous[3], q.pos[3], q.vel[3]),
        ground_contact(robot.mass[4], robot.radius[4], robot.viscous[4], q.pos[4], q.vel[4]),
    ];
    let actuator = [
        leg_actuator(robot, world, clock, q, &contact[1], 0),
        leg_actuator(robot, world, clock, q, &contact[2], 1),
        leg_actuator(robot, world, clock, q, &contact[3], 2),
        leg_actuator(robot, world, clock, q, &contact[4], 3),
    ];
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
    RecordLanes { contact, actuator, accel }
}

/// [`crate::sim::substep::integrate`].
#[inline(always)]
fn integrate<L: Lanes>(q: &StateLanes<L>, record: &RecordLanes<L>) -> StateLanes<L> {
    let mut next = *q;
    for j in 0..N_SPHERES {
        next.vel[j] = q.vel[j] + record.accel[j].scale(H);
        next.pos[j] = q.pos[j] + next.vel[j].scale(H);
    }
    next
}

/// [`crate::sim::rollout::rollout`]: the forward pass, feeding each substep to the metrics
/// and the tape where asked for.
#[inline(always)]
fn rollout<L: Lanes>(
    robot: &RobotLanes<L>,
    world: &WorldLanes<L>,
    substeps: usize,
    metrics: &mut Option<MetricsLanes<L>>,
    tape: &mut Option<Tape<L>>,
    frames: &mut Option<Frames>,
) -> LossTerms<L> {
    let q0 = StateLanes::initial(robot);
    let zero = L::splat(0.0);
    let (mut z_sum, mut e_sum, mut vz_sum, mut power_sum) = (zero, zero, zero, zero);
    let mut q = q0;
    for s in 0..substeps {
        let record = forces(robot, world, s, &q);
        if let Some(f) = frames.as_mut() {
            f.record(s, &q, &record);
        }
        let next = integrate(&q, &record);
        let mut p = zero;
        for a in &record.actuator {
            p += a.force_norm * a.speed;
        }
        power_sum += p;
        z_sum += next.centre_of_mass_height(robot);
        let e = next.pos[BODY].z - H_REF;
        e_sum += e * e;
        vz_sum += next.vel[BODY].z * next.vel[BODY].z;
        if let Some(m) = metrics.as_mut() {
            m.observe(robot, &record, &next);
        }
        if let Some(t) = tape.as_mut() {
            t.record(&next);
        }
        q = next;
    }
    let n = substeps as f64;
    LossTerms {
        d_x: q.centre_of_mass(robot).x - q0.centre_of_mass(robot).x,
        z_bar: z_sum / n,
        e_b2: e_sum / n,
        vz2: vz_sum / n,
        energy: power_sum / n,
    }
}

/// [`crate::sim::metrics::MetricsAccumulator`] of the lanes.
struct MetricsLanes<L: Lanes> {
    substeps: usize,
    body_contacts: L,
    body_pen_max: L,
    leg_overlap_max: L,
    flights: L,
    leg_contacts: [L; N_LEGS],
    leg_normal_sum: [L; N_LEGS],
}

impl<L: Lanes> MetricsLanes<L> {
    fn new(robot: &RobotLanes<L>, q0: &StateLanes<L>) -> Self {
        let mut acc = Self {
            substeps: 0,
            body_contacts: L::splat(0.0),
            body_pen_max: L::splat(0.0),
            leg_overlap_max: L::splat(f64::NEG_INFINITY),
            flights: L::splat(0.0),
            leg_contacts: [L::splat(0.0); N_LEGS],
            leg_normal_sum: [L::splat(0.0); N_LEGS],
        };
        acc.observe_state(robot, q0);
        acc
    }

    #[inline(always)]
    fn observe(&mut self, robot: &RobotLanes<L>, record: &RecordLanes<L>, next: &StateLanes<L>) {
        self.substeps += 1;
        // Counts as exact small integers in f64 lanes.
        self.body_contacts += L::indicator(record.contact[BODY].active);
        let mut any_foot = record.contact[1].active;
        for i in 0..N_LEGS {
            let c = &record.contact[1 + i];
            any_foot = L::or(any_foot, c.active);
            self.leg_contacts[i] += L::indicator(c.active);
            self.leg_normal_sum[i] = L::select(c.active, self.leg_normal_sum[i] + c.force.z, self.leg_normal_sum[i]);
        }
        self.flights += L::indicator(L::not(any_foot));
        self.observe_state(robot, next);
    }

    #[inline(always)]
    fn observe_state(&mut self, robot: &RobotLanes<L>, q: &StateLanes<L>) {
        let pen = robot.radius[BODY] - q.pos[BODY].z;
        self.body_pen_max = self.body_pen_max.max(pen);
        let zero = L::splat(0.0);
        for a in 1..=N_LEGS {
            for b in a + 1..=N_LEGS {
                // As the scalar accumulator: the overlap counts only where it can beat the
                // running maximum (there the scalar code takes the square root).
                let reach = robot.radius[a] + robot.radius[b] - self.leg_overlap_max;
                let delta = q.pos[a] - q.pos[b];
                let d2 = delta.dot(delta);
                let beats = L::and(reach.gt(zero), d2.le(reach * reach));
                let overlap = robot.radius[a] + robot.radius[b] - d2.sqrt();
                self.leg_overlap_max = L::select(beats, self.leg_overlap_max.max(overlap), self.leg_overlap_max);
            }
        }
    }

    /// [`crate::sim::metrics::MetricsAccumulator::finish`], per lane.
    fn finish(&self) -> Vec<Metrics> {
        let n = self.substeps.max(1) as f64;
        (0..L::WIDTH)
            .map(|k| Metrics {
                body_contact_frac: self.body_contacts.lane(k) / n,
                body_pen_max: self.body_pen_max.lane(k),
                leg_overlap_max: self.leg_overlap_max.lane(k),
                flight_frac: self.flights.lane(k) / n,
                leg_contact_frac: std::array::from_fn(|i| self.leg_contacts[i].lane(k) / n),
                leg_normal_force_mean: std::array::from_fn(|i| self.leg_normal_sum[i].lane(k) / n),
            })
            .collect()
    }
}

/// Trajectory frames of every lane ([`crate::sim::trajectory::record`]).
struct Frames {
    stride: usize,
    lanes: Vec<Vec<Frame>>,
}

impl Frames {
    /// Frame the start state of substep `s` and its forces, every `stride` substeps.
    #[inline(always)]
    fn record<L: Lanes>(&mut self, s: usize, q: &StateLanes<L>, record: &RecordLanes<L>) {
        if !s.is_multiple_of(self.stride) {
            return;
        }
        for (k, frames) in self.lanes.iter_mut().enumerate() {
            frames.push(Frame {
                substep: s,
                time: s as f64 * H,
                pos: q.pos.map(|p| lane(p, k)),
                vel: q.vel.map(|v| lane(v, k)),
                actuator_force: record.actuator.map(|a| lane(a.force, k)),
                contact_force: record.contact.map(|c| lane(c.force, k)),
            });
        }
    }
}

/// The adjoint's tape of the lanes: the states `q_0..q_S` only, 240 bytes a substep and lane
/// (1.9 MB a design at the full horizon). Unlike the scalar tape it keeps no PD forces: the
/// reverse pass recomputes them from each state with the forward pass's own code, the same
/// bits, which costs less than moving them through memory eight lanes wide.
struct Tape<L: Lanes> {
    states: Vec<StateLanes<L>>,
}

thread_local! {
    /// The last tape this thread used, kept for its next gradient: a fresh 15 MB allocation per
    /// call would cost page faults, and freed tapes left in the allocator's per-thread arenas
    /// would double the study's memory.
    static SPARE_TAPE: RefCell<Option<Box<dyn Any>>> = const { RefCell::new(None) };
}

impl<L: Lanes> Tape<L> {
    fn new(robot: &RobotLanes<L>, substeps: usize) -> Self {
        let spare = SPARE_TAPE.with(|s| s.borrow_mut().take());
        let mut states = match spare.and_then(|b| b.downcast::<Vec<StateLanes<L>>>().ok()) {
            Some(v) => {
                let mut v = *v;
                v.clear();
                v
            }
            None => Vec::new(),
        };
        states.reserve_exact(substeps + 1);
        states.push(StateLanes::initial(robot));
        Self { states }
    }
    /// Keep this tape's memory for the thread's next gradient.
    fn give_back(self) {
        SPARE_TAPE.with(|s| *s.borrow_mut() = Some(Box::new(self.states)));
    }
    #[inline(always)]
    fn record(&mut self, next: &StateLanes<L>) {
        self.states.push(*next);
    }
}

/// [`RobotAdjoint`] of the lanes.
#[derive(Clone, Copy)]
struct RobotAdjointLanes<L: Lanes> {
    radius: [L; N_SPHERES],
    mass: [L; N_SPHERES],
    stride_amplitude: L,
    phase_over_amplitude: [L; N_LEGS],
    numerator_sum: [V<L>; N_LEGS],
}

/// [`StateAdjoint`] of the lanes.
#[derive(Clone, Copy)]
struct StateAdjointLanes<L: Lanes> {
    pos: [V<L>; N_SPHERES],
    vel: [V<L>; N_SPHERES],
}

/// The reverse pass of the lanes (the scalar `reverse_pass`), ending per lane in the scalar
/// code's own [`finish_reverse_pass`].
#[inline(always)]
fn reverse_pass<L: Lanes>(
    robots: &[Robot<f64>],
    robot: &RobotLanes<L>,
    world: &WorldLanes<L>,
    tape: &Tape<L>,
    raw: &[[f64; crate::model::design::N_PARAMS]],
) -> Vec<Gradient> {
    let states = &tape.states;
    let substeps = tape.states.len() - 1;
    let n = substeps as f64;
    let zero = L::splat(0.0);
    let mut bar = RobotAdjointLanes {
        radius: [zero; N_SPHERES],
        mass: [zero; N_SPHERES],
        stride_amplitude: zero,
        phase_over_amplitude: [zero; N_LEGS],
        numerator_sum: [Vec3::zero(); N_LEGS],
    };
    let mut q_bar = StateAdjointLanes { pos: [Vec3::zero(); N_SPHERES], vel: [Vec3::zero(); N_SPHERES] };
    // d_x's x_CoM(q_S), with weight -1 (the scalar `centre_of_mass_x_adjoint`).
    for j in 0..N_SPHERES {
        q_bar.pos[j].x += robot.mass[j] * -1.0 / TOTAL_MASS;
        bar.mass[j] += states[substeps].pos[j].x * -1.0 / TOTAL_MASS;
    }
    for s in (0..substeps).rev() {
        let next = &states[s + 1];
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
            let mut scalar_bar = RobotAdjoint {
                radius: bar.radius.map(|x| x.lane(k)),
                mass: bar.mass.map(|x| x.lane(k)),
                stride_amplitude: bar.stride_amplitude.lane(k),
                phase_over_amplitude: bar.phase_over_amplitude.map(|x| x.lane(k)),
                numerator_sum: bar.numerator_sum.map(|v| lane(v, k)),
                ..RobotAdjoint::default()
            };
            let mut scalar_q_bar = StateAdjoint { pos: q_bar.pos.map(|v| lane(v, k)), vel: q_bar.vel.map(|v| lane(v, k)) };
            finish_reverse_pass(&raw[k], &robots[k], &states[0].lane(k), &mut scalar_q_bar, &mut scalar_bar)
        })
        .collect()
}

/// The scalar `substep_adjoint`, every branch a mask.
#[inline(always)]
fn substep_adjoint<L: Lanes>(
    robot: &RobotLanes<L>,
    world: &WorldLanes<L>,
    q: &StateLanes<L>,
    record: &RecordLanes<L>,
    energy_weight: f64,
    q_bar: &mut StateAdjointLanes<L>,
    bar: &mut RobotAdjointLanes<L>,
) {
    let zero = L::splat(0.0);
    let mut accel_bar = [Vec3::zero(); N_SPHERES];
    for j in 0..N_SPHERES {
        q_bar.vel[j] += q_bar.pos[j].scale(H);
        accel_bar[j] = q_bar.vel[j].scale(H);
    }
    let g = world.gravity;
    let mut contact_bar = [Vec3::zero(); N_SPHERES];
    let mut force_bar = [Vec3::zero(); N_LEGS];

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
        let per_mass = accel_bar[j] * robot.inv_mass[j];
        force_bar[i] += per_mass;
        contact_bar[j] += per_mass;
        let mut mass_bar = -per_mass.dot(record.accel[j] - g);

        // Power |F_i|·|v_i|.
        let spends = L::and(L::not(act.capped), act.force_norm.gt(zero));
        mass_bar = L::select(act.capped, mass_bar + act.speed * energy_weight * cap, mass_bar);
        force_bar[i] = select3(spends, force_bar[i] + act.force * (act.speed * energy_weight / act.force_norm), force_bar[i]);
        let moving = act.speed.gt(zero);
        q_bar.vel[j] = select3(moving, q_bar.vel[j] + q.vel[j] * (act.force_norm * energy_weight / act.speed), q_bar.vel[j]);

        // Cap.
        let mut uncapped_bar = force_bar[i];
        if L::any(act.capped) {
            let n = act.uncapped_norm;
            let unit = act.uncapped * (L::splat(1.0) / n);
            let along = force_bar[i].dot(unit);
            mass_bar = L::select(act.capped, mass_bar + cap * along, mass_bar);
            uncapped_bar = select3(act.capped, (force_bar[i] - unit * along) * (cap * m / n), force_bar[i]);
        }

        // PD numerator.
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
        let other_bar = numerator_bar * -beta;
        contact_bar[j] += other_bar;
        mass_bar += other_bar.dot(g) - beta_bar * beta * robot.inv_mass[j];
        bar.mass[j] += mass_bar;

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

/// The scalar `contact_adjoint`, every branch a mask.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn contact_adjoint<L: Lanes>(
    robot: &RobotLanes<L>,
    world: &WorldLanes<L>,
    j: usize,
    q: &StateLanes<L>,
    contact: &ContactLanes<L>,
    force_bar: V<L>,
    q_bar: &mut StateAdjointLanes<L>,
    bar: &mut RobotAdjointLanes<L>,
) {
    let (m, p, v) = (robot.mass[j], q.pos[j], q.vel[j]);
    let active = contact.active;
    if !L::any(active) {
        // Every lane is on a branch with no contact force (`Free` or `Unloaded`).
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::divider_count;

    /// The divider's work per substep of a batch of 8 lanes: vector divisions and square roots,
    /// counted on the array lanes (the same lane code as `vdivpd`/`vsqrtpd` on AVX-512), for
    /// the benchmarks' batch ([`Design::spread`]).
    /// docs/PERFORMANCE.md ("What bounds it") quotes these counts:
    /// `cargo test --release -p spheropod-core --lib divider_work -- --nocapture`.
    #[test]
    fn divider_work_per_substep() {
        let forward = Want { metrics: false, gradient: false, frames: None };
        let gradient = Want { metrics: false, gradient: true, frames: None };
        for (g, cap) in [(9.81, 60.0), (1.62, 30.0), (1.35, 120.0), (3.71, 60.0)] {
            let cases: Vec<(Design, Scenario)> = Design::spread(8).into_iter().map(|d| (d, Scenario::new(g, cap))).collect();
            let substeps = (cases[0].1.steps * SUBSTEPS_PER_STEP) as f64;
            let per_substep = |want| {
                divider_count::take();
                run_chunk::<F64s<8>>(&cases, want);
                let (div, sqrt) = divider_count::take();
                (div as f64 / substeps, sqrt as f64 / substeps)
            };
            let (fd, fs) = per_substep(forward);
            let (gd, gs) = per_substep(gradient);
            println!("g = {g}, cap = {cap}: forward {fd:.2} div + {fs:.2} sqrt; loss + gradient {gd:.2} div + {gs:.2} sqrt a substep");
            // The loss terms' divisions alone are one per rollout; a substep's contacts and
            // actuators need square roots in every lane batch where any lane touches or moves.
            assert!((8.0..=20.0).contains(&fs) && fd <= 20.0, "forward {fd} div, {fs} sqrt");
            assert!(gd >= fd && gs >= fs, "the gradient replays the forward pass");
        }
    }
}
