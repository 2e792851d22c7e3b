//! The gradient of the loss with respect to the world (issue 20 point 6): `dL/dg`,
//! `dL/d(slope in degrees)` and `dL/dmu` of one design in its scenario, under either model.
//!
//! Forward-mode dual numbers with three directions over the models' own forward code (the
//! code every engine runs, generic over its scalar): gravity enters through `g_vec`, the
//! slope through `g_vec` and the foot paths' `sin(alpha)`, `cos(alpha)` (with
//! `alpha = slope_deg·(pi/180)`), `mu` through the ground friction. The derivatives are exact
//! to rounding, as the dual numbers differentiate every operation of the forward pass; the
//! tests check them against central differences of the loss (tests/world.rs).

use crate::model::design::N_PARAMS;
use crate::model::Design;
use crate::sim::rigid::{rollout_with, RigidRobot, RigidState, RigidWorld};
use crate::sim::spec::robot::Robot;
use crate::sim::spec::rollout::rollout;
use crate::sim::spec::substep::{System, World};
use crate::sim::{Model, Scenario};
use num_dual::{DualNum, DualSVec64};
use serde::Serialize;

/// Three directions: gravity, slope (degrees), friction coefficient.
type D3 = DualSVec64<3>;

/// `dL/dg`, `dL/d(slope_deg)` and `dL/dmu` of a design in its scenario (`grad --json`'s
/// `grad_world`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WorldGradient {
    /// `dL/dg`, per m/s².
    pub gravity: f64,
    /// `dL/d(slope_deg)`, per degree.
    pub slope_deg: f64,
    /// `dL/dmu`.
    pub mu: f64,
}

impl WorldGradient {
    /// Its three entries, each with its name (`dL/dg`, `dL/dslope`, `dL/dmu`).
    pub fn numbers(&self) -> impl Iterator<Item = (String, f64)> {
        [("dL/dg", self.gravity), ("dL/dslope", self.slope_deg), ("dL/dmu", self.mu)].into_iter().map(|(n, v)| (n.to_string(), v))
    }
}

/// The world's three quantities as dual numbers, each its own direction, and what follows from
/// them: `g_vec`, `sin(alpha)`, `cos(alpha)` (the operations of `World::of` and
/// `RigidWorld::of`, so the real parts are theirs).
struct DualWorld {
    gravity: crate::math::Vec3<D3>,
    sin_slope: D3,
    cos_slope: D3,
    mu: D3,
}

impl DualWorld {
    fn of(scenario: &Scenario) -> Self {
        let g = D3::from_re(scenario.gravity).derivative(0);
        let slope_deg = D3::from_re(scenario.slope_deg).derivative(1);
        let mu = D3::from_re(scenario.mu).derivative(2);
        let alpha = slope_deg * (std::f64::consts::PI / 180.0);
        let (sin_slope, cos_slope) = (alpha.sin(), alpha.cos());
        let gravity = crate::math::Vec3::new(-g * sin_slope, D3::from_re(0.0), -g * cos_slope);
        Self { gravity, sin_slope, cos_slope, mu }
    }
}

/// The loss of `design` in `scenario` and its gradient with respect to the world, under the
/// scenario's model (the loss is that of the dual-number pass: the engines' to rounding).
///
/// # Panics
/// If the scenario does not validate.
pub fn world_gradient(design: &Design, scenario: &Scenario) -> (f64, WorldGradient) {
    scenario.validate().expect("a valid scenario");
    let w = DualWorld::of(scenario);
    // The design is a constant here: its physical values are the engines' (`Design::theta`
    // in the scenario's bounds, in `f64`; num-dual's `tanh` of a huge raw entry is NaN where
    // `f64`'s is 1).
    let theta: [D3; N_PARAMS] = design.theta(&scenario.bounds).map(D3::from_re);
    let loss = match scenario.model {
        Model::Spec => {
            let world = World::<D3> {
                gravity: w.gravity,
                force_cap: D3::from_re(scenario.force_cap),
                sin_slope: w.sin_slope,
                cos_slope: w.cos_slope,
                friction: w.mu,
                inv_friction_time: 1.0 / scenario.friction_time,
                contact_stiffness: scenario.contact_stiffness,
                contact_damping: scenario.contact_damping,
                weights: scenario.loss_weights(),
            };
            let robot = Robot::<D3>::from_theta_with(&theta, &scenario.budget(), &scenario.gains());
            rollout(&System::new(robot, world), scenario.substeps(), &mut ()).loss(&scenario.loss_weights())
        }
        Model::Rigid => {
            let mut world = RigidWorld::of(scenario).splat::<D3>();
            (world.gravity, world.sin_slope, world.cos_slope, world.friction) = (w.gravity, w.sin_slope, w.cos_slope, w.mu);
            let robot = RigidRobot::in_world(&theta, &world);
            let q0 = RigidState::initial(&robot);
            rollout_with(&robot, &world, q0, scenario.substeps(), |_, _, _, _| {}).terms.loss(&scenario.loss_weights())
        }
    };
    // No derivative at all (`None`) is a zero one.
    let eps = loss.eps.0.map_or([0.0; 3], |d| [d[0], d[1], d[2]]);
    (loss.re, WorldGradient { gravity: eps[0], slope_deg: eps[1], mu: eps[2] })
}
