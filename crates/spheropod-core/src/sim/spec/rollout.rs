//! The forward pass: all `S = 4·T` substeps from the initial state and the loss terms of
//! SPEC 8, over the lanes, feeding each substep to [`Observer`]s (the metrics, the reverse
//! pass's tape, trajectory frames).
//!
//! See docs/MODEL.md §7, §8 and §10.2.

use crate::math::{Lanes, Scalar};
use crate::model::constants::BODY;
use crate::model::design::N_PARAMS;
use crate::sim::loss::LossTerms;
use crate::sim::spec::robot::Robot;
use crate::sim::spec::substep::{forces, integrate_into, State, SubstepRecord, System, World};
use crate::sim::{Model, Scenario};

/// What watches a rollout: called after every substep with its index `s`, its start state
/// `q_s`, its record and the state `q_(s+1)` it reached. A trait rather than a closure so
/// that the lane engine's observers inline into the code compiled for its instruction set.
pub trait Observer<L: Lanes> {
    /// Take in substep `s`.
    fn observe(&mut self, s: usize, q: &State<L>, record: &SubstepRecord<L>, next: &State<L>);
}

/// Nothing watches.
impl<L: Lanes> Observer<L> for () {
    #[inline(always)]
    fn observe(&mut self, _: usize, _: &State<L>, _: &SubstepRecord<L>, _: &State<L>) {}
}

/// An observer that may be absent.
impl<L: Lanes, O: Observer<L>> Observer<L> for Option<O> {
    #[inline(always)]
    fn observe(&mut self, s: usize, q: &State<L>, record: &SubstepRecord<L>, next: &State<L>) {
        if let Some(o) = self {
            o.observe(s, q, record, next);
        }
    }
}

/// Two observers, in order.
impl<L: Lanes, A: Observer<L>, B: Observer<L>> Observer<L> for (A, B) {
    #[inline(always)]
    fn observe(&mut self, s: usize, q: &State<L>, record: &SubstepRecord<L>, next: &State<L>) {
        self.0.observe(s, q, record, next);
        self.1.observe(s, q, record, next);
    }
}

/// A closure as an observer (for tests and tools; the engines use their own observers).
pub struct Each<F>(pub F);

impl<L: Lanes, F: FnMut(usize, &State<L>, &SubstepRecord<L>, &State<L>)> Observer<L> for Each<F> {
    #[inline(always)]
    fn observe(&mut self, s: usize, q: &State<L>, record: &SubstepRecord<L>, next: &State<L>) {
        (self.0)(s, q, record, next)
    }
}

/// Run the forward pass of `substeps` substeps and return the loss terms:
///
/// ```text
/// d_x  = x_CoM(q_S) - x_CoM(q_0)
/// z_bar = mean z_CoM(q_s+1),  e_b2 = mean (z_b(q_s+1) - h_ref)²,  vz2 = mean vz_b(q_s+1)²
/// E    = mean sum_i |F_i|·|v_i|   (the substeps' start states)
/// ```
#[inline(always)]
pub fn rollout<L: Lanes, O: Observer<L>>(sys: &System<L>, substeps: usize, observer: &mut O) -> LossTerms<L> {
    let robot = &sys.robot;
    let q0 = State::initial(robot);
    let zero = L::splat(0.0);
    let (mut z_sum, mut e_sum, mut vz_sum, mut power_sum) = (zero, zero, zero, zero);
    // Two buffers, `q_s` and `q_(s+1)`, trading places by reference after each substep (a
    // state does not fit in the registers, and a copy of it would be half a substep's loads).
    let mut buffers = [q0, q0];
    let (first, second) = buffers.split_at_mut(1);
    let (mut q, mut next) = (&mut first[0], &mut second[0]);
    for s in 0..substeps {
        let record = forces(sys, s, q);
        integrate_into(sys, q, &record, next);
        power_sum += record.power();
        z_sum += next.centre_of_mass_height(robot);
        let e = next.pos[BODY].z - robot.gains.h_ref;
        e_sum += e * e;
        vz_sum += next.vel[BODY].z * next.vel[BODY].z;
        observer.observe(s, q, &record, next);
        std::mem::swap(&mut q, &mut next);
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

/// The loss terms of a raw design vector in a scenario of SPEC's model, over any scalar: the
/// dual-number oracle's entry point (with `f64`, the scalar engine's forward pass).
///
/// # Panics
/// If the scenario is not SPEC's model.
pub fn loss_terms<T: Scalar>(raw: &[T; N_PARAMS], scenario: &Scenario) -> LossTerms<T> {
    assert_eq!(scenario.model, Model::Spec, "spec::loss_terms simulates SPEC's model only");
    let world = World::<T>::gather(&[World::of(scenario)]);
    rollout(
        &System::new(Robot::from_raw_with(raw, &scenario.bounds, &scenario.budget(), &scenario.gains()), world),
        scenario.substeps(),
        &mut (),
    )
}
