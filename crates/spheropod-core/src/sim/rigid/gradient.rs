//! The taped reverse pass of the rigid model (docs/RIGID.md §9): the test oracle of the
//! hand-written one ([`super::adjoint`]), which the engines run.
//!
//! [`reverse`] is the gradient `dL/dtheta` by reverse-mode AD of the same forward code: it
//! walks back from `q_S`; for each substep it re-runs the *generic forward code*
//! ([`super::substep`], [`super::step_loss`]) over the taped scalar [`Var`], with the design
//! `theta` and the start state `q_s` as the tape's leaves, seeds the outputs with the adjoint of
//! `q_(s+1)` and with 1 for the substep's share of the loss, and sweeps the tape once
//! backwards. That gives the adjoint of `q_s` (carried to the previous substep) and this
//! substep's contribution to `dL/dtheta` (summed). The `d_x` term is taped at both ends:
//! `-x_CoM(q_S)` first, and `x_CoM(q_0)` with `q_0 = initial(theta)` last. It costs about
//! 25–30 forward passes (the hand-written adjoint a few).
//!
//! Branches (contact or not, friction at the cone or not, cap bound or not, the quaternion
//! step's series or closed form) are those the forward pass took, as with forward-mode dual
//! numbers over the same code; tests check all three agree to 1e-9.

use super::tape::{self, Var};
use super::{step_loss, substep, RigidRobot, RigidState, RigidWorld, STATE_LEN};
use crate::model::design::N_PARAMS;

fn leaves<const N: usize>(values: &[f64; N]) -> [Var; N] {
    std::array::from_fn(|k| Var::leaf(values[k]))
}

/// `dL/dtheta` from the stored states `q_0..q_S`, by the tape: the test oracle of the
/// hand-written [`super::adjoint::reverse`] (same arguments, same meaning).
pub fn reverse(theta: &[f64; N_PARAMS], world: &RigidWorld, states: &[RigidState<f64>]) -> [f64; N_PARAMS] {
    let world = &world.splat::<Var>();
    let substeps = states.len() - 1;
    let mut theta_adj = [0.0; N_PARAMS];
    let mut add = |adj: &[f64]| {
        for j in 0..N_PARAMS {
            theta_adj[j] += adj[j];
        }
    };
    // L contains -d_x = -x_CoM(q_S) + x_CoM(q_0).
    tape::reset();
    let th = leaves(theta);
    let qs = leaves(&states[substeps].to_array());
    let robot = RigidRobot::in_world(&th, world);
    let x = RigidState::from_array(&qs).centre_of_mass(&robot).x;
    let mut all = [Var::constant(0.0); N_PARAMS + STATE_LEN];
    let mut adj = [0.0; N_PARAMS + STATE_LEN];
    let gather = |all: &mut [Var; N_PARAMS + STATE_LEN], th: &[Var; N_PARAMS], q: &[Var; STATE_LEN]| {
        all[..N_PARAMS].copy_from_slice(th);
        all[N_PARAMS..].copy_from_slice(q);
    };
    gather(&mut all, &th, &qs);
    tape::backward(&[(x, -1.0)], &all, &mut adj);
    add(&adj[..N_PARAMS]);
    let mut state_adj: [f64; STATE_LEN] = std::array::from_fn(|k| adj[N_PARAMS + k]);
    let mut seeds = Vec::with_capacity(STATE_LEN + 1);
    for s in (0..substeps).rev() {
        tape::reset();
        let th = leaves(theta);
        let qv = leaves(&states[s].to_array());
        let robot = RigidRobot::in_world(&th, world);
        let (next, record) = substep(&robot, world, s, &RigidState::from_array(&qv));
        let (loss, _) = step_loss(&robot, world, &record, &next, substeps);
        let out = next.to_array();
        seeds.clear();
        seeds.push((loss, 1.0));
        seeds.extend(out.iter().zip(state_adj.iter()).map(|(v, a)| (*v, *a)));
        gather(&mut all, &th, &qv);
        tape::backward(&seeds, &all, &mut adj);
        add(&adj[..N_PARAMS]);
        state_adj = std::array::from_fn(|k| adj[N_PARAMS + k]);
    }
    tape::reset();
    let th = leaves(theta);
    let robot = RigidRobot::in_world(&th, world);
    let q0 = RigidState::initial(&robot);
    let x0 = q0.centre_of_mass(&robot).x;
    seeds.clear();
    seeds.push((x0, 1.0));
    seeds.extend(q0.to_array().iter().zip(state_adj.iter()).map(|(v, a)| (*v, *a)));
    let mut adj = [0.0; N_PARAMS];
    tape::backward(&seeds, &th, &mut adj);
    add(&adj);
    tape::reset();
    theta_adj
}
