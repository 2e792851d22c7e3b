//! SPEC's model (docs/MODEL.md): five point masses, PD legs under a force cap, penalty ground
//! contact, written once over the lanes ([`crate::math::Lanes`]).
//!
//! - [`robot`]: the physical robot a design describes (radii, masses, stance, gait).
//! - [`substep`]: one semi-implicit Euler substep: CPG targets, PD actuators under the force
//!   cap, ground contact (SPEC 5–7).
//! - [`mod@rollout`]: the forward pass over all substeps and the loss terms (SPEC 8).
//! - [`mod@adjoint`]: the hand-written reverse pass, giving the exact gradient `dL/du`.
//!
//! The engines are instances of that one source: [`Engine::Scalar`](crate::sim::Engine::Scalar) runs it on `f64`, one
//! design at a time; [`Engine::Lanes`](crate::sim::Engine::Lanes) on the widest SIMD lanes of the CPU (8 with AVX-512, 4
//! with AVX2, else a two-entry array), `W` designs at a time in lockstep. Each lane holds one
//! design with its own gravity and force cap; the lanes of one batch share the horizon and the
//! friction time (the batch is split where they change). The start (the robot from the
//! design: `tanh`, the mass model, `sin`/`cos` of the phases) and the end (the mass Jacobian
//! and the reparameterisation of the gradient) run per lane in `f64`. A lane's numbers equal
//! the scalar engine's bit for bit, whatever its neighbours hold.
//!
//! Only the model's [`Simulator`](crate::sim::Simulator) (reached through
//! [`Model::simulator`], built from this module's lane batch by `sim::lane_batch`) evaluates
//! cases from outside this module, and it refuses cases of another model.

pub mod adjoint;
pub mod robot;
pub mod rollout;
pub mod substep;

use crate::math::Lanes;
use crate::model::constants::{H, N_LEGS};
use crate::model::design::N_PARAMS;
use crate::sim::batch::Case;
use crate::sim::lane_batch::{LaneBatch, Output, Want};
use crate::sim::metrics::MetricsAccumulator;
use crate::sim::trajectory::Frame;
use crate::sim::Model;
use adjoint::{reverse_pass, Tape};
use robot::Robot;
use rollout::{rollout, Observer};
use substep::{State, SubstepRecord, System, World};

pub use rollout::loss_terms;

/// SPEC 10's metrics, from each substep's ground contacts.
struct SpecMetrics<L: Lanes>(MetricsAccumulator<L>);

impl<L: Lanes> Observer<L> for SpecMetrics<L> {
    #[inline(always)]
    fn observe(&mut self, _: usize, _: &State<L>, record: &SubstepRecord<L>, next: &State<L>) {
        let c = &record.contact;
        let in_contact = [c[0].active, c[1].active, c[2].active, c[3].active, c[4].active];
        let leg_normal: [L; N_LEGS] = [c[1].force.z, c[2].force.z, c[3].force.z, c[4].force.z];
        self.0.observe(&in_contact, &leg_normal, &next.pos);
    }
}

/// Trajectory frames of every lane: the start state of every `stride`-th substep and its forces.
struct Frames {
    stride: usize,
    lanes: Vec<Vec<Frame>>,
}

impl<L: Lanes> Observer<L> for Frames {
    #[inline(always)]
    fn observe(&mut self, s: usize, q: &State<L>, record: &SubstepRecord<L>, _: &State<L>) {
        if !s.is_multiple_of(self.stride) {
            return;
        }
        for (k, frames) in self.lanes.iter_mut().enumerate() {
            frames.push(Frame {
                substep: s,
                time: s as f64 * H,
                pos: q.pos.map(|p| p.lane(k)),
                vel: q.vel.map(|v| v.lane(k)),
                actuator_force: record.actuator.map(|a| a.force.lane(k)),
                contact_force: record.contact.map(|c| c.force.lane(k)),
            });
        }
    }
}

/// SPEC's model, as the lane batch its [`Simulator`](crate::sim::Simulator) runs
/// ([`Model::simulator`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Spec;

/// What the lanes of one batch share: the horizon, the friction time, the world (slope,
/// friction coefficient, mass budget, gains) and the bounds; gravity and force cap are per lane.
type Shared = (usize, u64, [u64; crate::limits::WorldField::ALL.len()], [u64; 2 * crate::model::design::N_MORPHOLOGY]);

impl LaneBatch for Spec {
    const MODEL: Model = Model::Spec;
    type Extra = ();
    type Shared = Shared;
    /// The key of [`Shared`] of one case.
    fn shared(case: &Case) -> Shared {
        (case.1.steps, case.1.friction_time.to_bits(), case.1.world_bits(), case.1.bounds_bits())
    }
    /// Run up to `L::WIDTH` cases that share the horizon and the friction time in lockstep (a
    /// short chunk is padded with copies of its first case, whose outputs are dropped).
    #[inline(always)]
    fn run_chunk<L: Lanes>(chunk: &[Case], want: Want) -> Vec<Output<()>> {
        let case = |k: usize| if k < chunk.len() { &chunk[k] } else { &chunk[0] };
        for (_, s) in chunk {
            assert_eq!(s.model, Model::Spec, "SPEC's simulator was given a case of the {} model", s.model);
            assert!(s.controller.is_cpg(), "SPEC's simulator was given a case of the {} controller", s.controller);
        }
        Self::assert_one_batch::<L>(chunk);
        let robots: Vec<Robot<f64>> = (0..L::WIDTH)
            .map(|k| Robot::from_raw_with(&case(k).0.raw, &case(k).1.bounds, &case(k).1.budget(), &case(k).1.gains()))
            .collect();
        let worlds: Vec<World<f64>> = (0..L::WIDTH).map(|k| World::of(&case(k).1)).collect();
        let sys = System::new(Robot::<L>::gather(&robots), World::<L>::gather(&worlds));
        let robot = &sys.robot;
        let substeps = chunk[0].1.substeps();

        let metrics = want.metrics.then(|| SpecMetrics(MetricsAccumulator::new(&robot.radius, &State::initial(robot).pos)));
        // A `match`, not `Option::map`: a closure would be compiled outside this function, for
        // the baseline CPU rather than the lanes' instruction set.
        let tape = match want.gradient {
            true => Some(Tape::new(robot, substeps)),
            false => None,
        };
        let frames = want.frames.map(|stride| Frames { stride: stride.max(1), lanes: vec![Vec::new(); L::WIDTH] });
        let mut observer = (metrics, (tape, frames));
        let terms = rollout(&sys, substeps, &mut observer);
        let (metrics, (tape, frames)) = observer;
        let chain: Vec<[f64; N_PARAMS]> = (0..L::WIDTH).map(|k| case(k).1.bounds.dtheta_du(&case(k).0.raw)).collect();
        let gradients = match tape {
            Some(t) => {
                let gradients = reverse_pass(&robots, &sys, &t, &chain);
                t.give_back();
                Some(gradients)
            }
            None => None,
        };
        let mut frames = frames.map(|f| f.lanes).unwrap_or_default().into_iter();
        (0..chunk.len())
            .map(|k| Output {
                terms: terms.lane(k),
                metrics: metrics.as_ref().map(|m| m.0.finish(k)),
                gradient: gradients.as_ref().map(|g| g[k]),
                radius: robots[k].radius,
                mass: robots[k].mass,
                frames: frames.next().unwrap_or_default(),
                weights: case(k).1.loss_weights(),
                extra: (),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Design;
    use crate::sim::batch::Engine;
    use crate::sim::lane_batch;
    use crate::sim::Scenario;
    use crate::simd::{divider_count, F64s};

    /// Every number a run gives, as bits (every NaN as one: its payload is not specified).
    fn bits(o: &Output<()>) -> Vec<u64> {
        let t = &o.terms;
        let mut v = vec![t.d_x, t.z_bar, t.e_b2, t.vz2, t.energy];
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
        v.into_iter().map(|x| if x.is_nan() { f64::NAN.to_bits() } else { x.to_bits() }).collect()
    }

    /// Designs and scenarios that reach every branch: the spread of the benchmarks, saturated
    /// bounds, in-phase legs, a NaN design, a huge cap, tiny and large gravities.
    fn cases(steps: usize) -> Vec<Case> {
        let mut designs = Design::spread(9);
        designs.push(Design { raw: [25.0; N_PARAMS] });
        designs.push(Design { raw: [-25.0; N_PARAMS] });
        designs.push(Design { raw: [0.0; N_PARAMS] });
        let mut nan = Design::centre();
        nan.raw[3] = f64::NAN;
        designs.push(nan);
        let scenarios = [(9.81, 60.0), (1.62, 30.0), (1e-3, 120.0), (40.0, 1e6), (3.71, 1.0)];
        designs.iter().enumerate().map(|(k, d)| (*d, Scenario::with_steps(scenarios[k % 5].0, scenarios[k % 5].1, steps))).collect()
    }

    /// Every lane width the code has (8, 4, 2 and 1: the CPU's registers where it has them,
    /// arrays where not) gives the scalar engine's bits, for every output, on partial batches.
    #[test]
    fn every_lane_width_equals_the_scalar_engine() {
        for steps in [1, 37] {
            lane_batch::check::every_lane_width_equals_the_scalar_engine::<Spec>(&cases(steps), bits);
        }
    }

    /// The divider's work per substep of a batch of 8 lanes and of 4: vector divisions and
    /// square roots, counted on the array lanes (the same lane code as `vdivpd`/`vsqrtpd` on
    /// AVX-512 and AVX2), for the benchmarks' batch ([`Design::spread`]).
    /// docs/PERFORMANCE.md ("What bounds it") quotes these counts:
    /// `cargo test --release -p spheropod-core --lib divider_work -- --nocapture`.
    #[test]
    fn divider_work_per_substep() {
        fn count<L: Lanes>(g: f64, cap: f64) -> [f64; 4] {
            let cases: Vec<Case> = Design::spread(L::WIDTH).into_iter().map(|d| (d, Scenario::new(g, cap))).collect();
            let substeps = cases[0].1.substeps() as f64;
            let per_substep = |want| {
                divider_count::take();
                Spec::run_chunk::<L>(&cases, want);
                let (div, sqrt) = divider_count::take();
                (div as f64 / substeps, sqrt as f64 / substeps)
            };
            let (fd, fs) = per_substep(Want::LOSS);
            let (gd, gs) = per_substep(Want::GRADIENT);
            [fd, fs, gd, gs]
        }
        for (g, cap) in [(9.81, 60.0), (1.62, 30.0), (1.35, 120.0), (3.71, 60.0)] {
            for (width, [fd, fs, gd, gs]) in [(8, count::<F64s<8>>(g, cap)), (4, count::<F64s<4>>(g, cap))] {
                println!("{width} lanes, g = {g}, cap = {cap}: forward {fd:.2} div + {fs:.2} sqrt; loss + gradient {gd:.2} div + {gs:.2} sqrt a substep");
                // One root per leg for its power, and a root and a division per leg at the
                // cap and per sphere at the Coulomb limit, where some lane is there; the
                // reverse pass replays them and adds one division per leg (and, once per
                // design, a few at its ends: 0.01 a substep is 80 of them).
                assert!((4.0..=13.0).contains(&fs) && fd <= fs - 4.0 + 0.01, "forward {fd} div, {fs} sqrt");
                assert!(gs <= 2.0 * fs + 0.01 && gd <= 2.0 * fd + 4.01, "loss + gradient {gd} div, {gs} sqrt");
            }
        }
    }

    #[test]
    #[should_panic(expected = "SPEC's simulator was given a case of the rigid model")]
    fn a_rigid_case_is_refused() {
        let case = (Design::centre(), Scenario::with_steps(9.81, 60.0, 3).with_model(Model::Rigid));
        Model::Spec.simulator().evaluate(Engine::Scalar, &[case]);
    }
}
