//! The posture controller's gains swept (docs/RIGID.md §14): for a design at each of the
//! study's nine gravities, how far the body tilts, whether it tips past 60°, how often it lies
//! on the ground, how often a loaded foot slips, and how far it climbs, under SPEC's open-loop
//! CPG (`cpg`) and under the posture controller with each pair of gains `(k_h, k_d)`.
//!
//! `cargo run --release --example posture_sweep -- [force_cap] [raw JSON array]`
//! (default: 60 N/kg, the centre design).

#[path = "common/footing.rs"]
mod footing;

use footing::footing;
use spheropod::model::environment::ENVIRONMENTS;
use spheropod::model::Design;
use spheropod::sim::rigid::{PostureGains, RigidWorld};
use spheropod::sim::{Model, Scenario};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cap: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(60.0);
    let design = match args.get(2) {
        Some(json) => Design::from_raw(serde_json::from_str(json).expect("a JSON array of 11 raw parameters")).unwrap(),
        None => Design::centre(),
    };
    let theta = design.theta_spec();
    let mut controllers: Vec<(String, Option<PostureGains>)> = vec![("cpg".into(), None)];
    for stiffness in [1.0, 2.0, 4.0, 8.0] {
        for damping in [0.0, 0.05, 0.2] {
            controllers.push((format!("k_h {stiffness} k_d {damping}"), Some(PostureGains { stiffness, damping })));
        }
    }
    println!(
        "force cap {cap} N/kg; per gravity: d_x m / largest tilt 1-R_zz / tipped past 60 deg at s / body on ground / loaded feet slipping"
    );
    for (name, gains) in &controllers {
        println!("{name}");
        for env in &ENVIRONMENTS {
            let scenario = Scenario::new(env.gravity, cap).with_model(Model::Rigid);
            let mut world = RigidWorld::of(&scenario);
            world.posture = *gains;
            let o = footing(&theta, &world, scenario.substeps());
            println!(
                "  {:<6} d_x {:+.3}  tilt {:.3}  tipped {:>5}  body {:>3.0}%  slip {:>3.0}%",
                env.name,
                o.d_x,
                o.tilt_max,
                o.tipped_at.map(|t| format!("{t:.2}")).unwrap_or_else(|| "no".into()),
                100.0 * o.body_on_ground,
                100.0 * o.loaded_slipping
            );
        }
    }
}
