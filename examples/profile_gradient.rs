//! Run a fixed number of full-horizon evaluations, for profilers that count instructions
//! (`valgrind --tool=callgrind`) rather than time: repeatable whatever else the machine runs.
//!
//! `cargo run --release --example profile_gradient -- [grad|forward] [N]`

use spheropod::model::Design;
use spheropod::sim::{spec::loss_terms, Scenario};

fn main() {
    let mut args = std::env::args().skip(1);
    let what = args.next().unwrap_or_else(|| "grad".into());
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(10);
    let design = Design::from_raw([0.3, -0.7, 1.1, 0.2, -0.4, 0.8, -1.2, 0.5, 1.0, 2.5, 4.0]).unwrap();
    let scenario = Scenario::new(9.81, 60.0);
    let mut sink = 0.0;
    for _ in 0..n {
        sink += match what.as_str() {
            "forward" => loss_terms(&design.raw, &scenario).loss(),
            _ => scenario.loss_and_gradient(&design).1.raw[0],
        };
    }
    println!("{sink}");
}
