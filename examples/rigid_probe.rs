//! Measure the rigid model beside SPEC's on the centre design: loss terms, metrics, and the
//! time of one forward pass and one gradient (docs/RIGID.md §11).
//!
//! `cargo run --release --example rigid_probe [gravity] [force_cap] [steps]`

use spheropod::model::Design;
use spheropod::sim::{Model, Scenario};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let g: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(9.81);
    let cap: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(60.0);
    let steps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(2000);
    let scenario = Scenario::with_steps(g, cap, steps);
    let design = Design::centre();
    let t = Instant::now();
    let spec = scenario.evaluate(&design);
    let spec_time = t.elapsed();
    let t = Instant::now();
    let r = spheropod::sim::rigid::evaluate_rigid(&design, &scenario.with_model(Model::Rigid));
    let rigid_time = t.elapsed();
    println!("g = {g}, a_max = {cap}, T = {steps}");
    println!("spec : loss {:.6} terms {:?}\n       metrics {:?}\n       forward {:?}", spec.loss, spec.terms, spec.metrics, spec_time);
    println!(
        "rigid: loss {:.6} terms {:?}\n       tilt {:.3e}\n       metrics {:?}\n       forward {:?}",
        r.evaluation.loss, r.evaluation.terms, r.tilt, r.evaluation.metrics, rigid_time
    );
    println!("rigid last state {:?}", r.last);
    let t = Instant::now();
    let (_, gs) = scenario.evaluate_with_gradient(&design);
    let spec_grad_time = t.elapsed();
    let t = Instant::now();
    let (_, gr) = scenario.with_model(Model::Rigid).evaluate_with_gradient(&design);
    let rigid_grad_time = t.elapsed();
    println!("spec  dL/dtheta {:?} ({spec_grad_time:?})", gs.theta);
    println!("rigid dL/dtheta {:?} ({rigid_grad_time:?})", gr.theta);
}
