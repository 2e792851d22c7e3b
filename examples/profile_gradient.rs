//! Run a fixed number of full-horizon evaluations, for profilers that count instructions
//! (`valgrind --tool=callgrind`) rather than time: repeatable whatever else the machine runs.
//!
//! `cargo run --release --example profile_gradient -- [grad|forward] [N] [scalar|lanes] [spec|rigid]`
//!
//! Each of the `N` rounds evaluates one lane batch ([`Design::spread`] of the CPU's lane
//! width, Earth, 60 N/kg) through the engine and model asked for; divide the count by
//! `N × width` for one design.

use spheropod::model::Design;
use spheropod::sim::batch::{loss_and_gradient_batch, loss_batch, Case, Engine};
use spheropod::sim::{lane_width, Model, Scenario};

fn main() {
    let mut args = std::env::args().skip(1);
    let what = args.next().unwrap_or_else(|| "grad".into());
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(10);
    let engine: Engine = args.next().map_or(Engine::Scalar, |s| s.parse().expect("scalar or lanes"));
    let model: Model = args.next().map_or(Model::Spec, |s| s.parse().expect("spec or rigid"));
    let cases: Vec<Case> = Design::spread(lane_width()).into_iter().map(|d| (d, Scenario::new(9.81, 60.0).with_model(model))).collect();
    let mut sink = 0.0;
    for _ in 0..n {
        sink += match what.as_str() {
            "forward" => loss_batch(engine, &cases)[0].d_x,
            _ => loss_and_gradient_batch(engine, &cases)[0].1.raw[0],
        };
    }
    println!("{} designs of width {}: {sink}", n * cases.len(), lane_width());
}
