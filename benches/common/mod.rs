//! What the benchmarks share: their batch of designs, their scenario, and the rigid model's
//! taped loss and gradient (the baseline of issue 18's targets).

use spheropod::model::Design;
use spheropod::sim::batch::Case;
use spheropod::sim::{lane_width, Controller, Model, Scenario};

/// The benchmarks' batch: [`Design::spread`] (no RNG dependency in the benchmark).
pub fn designs(n: usize) -> Vec<Design> {
    Design::spread(n)
}

/// Earth, 60 N/kg, SPEC's horizon.
pub fn scenario() -> Scenario {
    Scenario::new(9.81, 60.0)
}

/// One lane batch of [`designs`] in [`scenario`] under `model`.
pub fn cases(model: Model) -> Vec<Case> {
    cases_under(model, Controller::Cpg)
}

/// One lane batch of [`designs`] in [`scenario`] under `model` and `controller`.
#[allow(dead_code)] // the paired benchmark's
pub fn cases_under(model: Model, controller: Controller) -> Vec<Case> {
    designs(lane_width()).into_iter().map(|d| (d, scenario().with_model(model).with_controller(controller))).collect()
}

/// The rigid model's loss and gradient by its taped reverse pass, one design at a time (the
/// forward pass keeps the states, the tape replays each substep): the rigid engine before the
/// hand-written adjoint, now the tests' oracle. Returns a sum of the results, to be kept.
pub fn rigid_taped_loss_and_gradient(cases: &[Case]) -> f64 {
    use spheropod::sim::rigid::{gradient, rollout_with, RigidRobot, RigidState, RigidWorld};
    let mut sink = 0.0;
    for (d, s) in cases {
        let theta = d.theta_spec();
        let world = RigidWorld::of(s);
        let robot = RigidRobot::<f64>::in_world(&theta, &world);
        let q0 = RigidState::initial(&robot);
        let mut states = vec![q0];
        let t = rollout_with(&robot, &world, q0, s.substeps(), |_, _, _, next| states.push(*next));
        sink += t.terms.loss(&world.weights) + gradient::reverse(&theta, &world, &states)[0];
    }
    sink
}

/// The CPU's name (Linux's `/proc/cpuinfo`) and the lanes the engine runs, for the record a
/// timing needs: a speed is a ratio measured in one run on one named CPU.
#[allow(dead_code)] // the paired benchmark's; divan names no CPU
pub fn cpu_name() -> String {
    let name = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| t.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split(':').nth(1)).map(|s| s.trim().to_owned()))
        .unwrap_or_else(|| "an unnamed CPU".to_owned());
    format!("{name}, {} lanes", lane_width())
}
