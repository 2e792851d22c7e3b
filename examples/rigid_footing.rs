//! Why walking robots lose their footing under the rigid model (docs/RIGID.md §13): for a
//! design and a scenario, how the centre of mass moves while the feet stand, slide or fly,
//! how often a loaded foot is at the friction cone, and how far the body tilts.
//!
//! `cargo run --release --example rigid_footing -- [gravity] [force_cap] [raw JSON array]`
//! (default: the centre design, Mars, 60 N/kg). Amplitude 0 (`A = 0`) is run beside it.

use spheropod::model::Design;
use spheropod::sim::rigid::{rollout_with, upright, RigidRobot, RigidState, RigidWorld, FRICTION_SPEED};
use spheropod::sim::Scenario;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let g: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3.71);
    let cap: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(60.0);
    let design = match args.get(3) {
        Some(json) => Design::from_raw(serde_json::from_str(json).expect("a JSON array of 11 raw parameters")).unwrap(),
        None => Design::centre(),
    };
    let scenario = Scenario::new(g, cap);
    let theta = design.theta_spec();
    let reference = spheropod::sim::rigid::evaluate_rigid(&design, &scenario);
    println!("g = {g}, cap = {cap}, theta = {theta:?}, evaluate_rigid d_x = {:+.3} m", reference.evaluation.terms.d_x);
    for amplitude in [theta[7], 0.0] {
        let mut th = theta;
        th[7] = amplitude;
        probe(&th, &scenario);
    }
}

fn probe(theta: &[f64; 11], scenario: &Scenario) {
    let world = RigidWorld::of(scenario);
    let robot = RigidRobot::<f64>::in_world(theta, &world);
    let q0 = RigidState::initial(&robot);
    let mu = world.friction;
    let n = scenario.substeps();
    // Per leg: substeps loaded, of which at the cone, and of which slipping (> 10 v_eps).
    let (mut loaded, mut at_cone, mut slipping) = ([0usize; 4], [0usize; 4], [0usize; 4]);
    // CoM downhill motion split by how many feet are loaded and whether any loaded foot slips.
    let mut dx_by_feet = [0.0f64; 5];
    let (mut dx_slip, mut dx_grip) = (0.0, 0.0);
    let mut body_contact = 0usize;
    let mut tilt_max: f64 = 0.0;
    let mut tilt_sum = 0.0;
    let mut fallen_at = None;
    let t = rollout_with(&robot, &world, q0, n, |s, q, rec, next| {
        let dx = next.centre_of_mass(&robot).x - q.centre_of_mass(&robot).x;
        let mut feet = 0;
        let mut any_slip = false;
        for i in 0..4 {
            let j = 1 + i;
            if rec.in_contact[j] {
                feet += 1;
                loaded[i] += 1;
                let f = rec.ground_friction[j];
                if (f.x * f.x + f.y * f.y).sqrt() >= 0.999 * mu * rec.ground_normal[j] {
                    at_cone[i] += 1;
                }
                let v = q.vel[j];
                if (v.x * v.x + v.y * v.y).sqrt() > 10.0 * FRICTION_SPEED {
                    slipping[i] += 1;
                    any_slip = true;
                }
            }
        }
        dx_by_feet[feet] += dx;
        if any_slip {
            dx_slip += dx;
        } else if feet > 0 {
            dx_grip += dx;
        }
        if rec.in_contact[0] {
            body_contact += 1;
        }
        let tilt = 1.0 - upright(&next.quat);
        tilt_sum += tilt;
        tilt_max = tilt_max.max(tilt);
        if fallen_at.is_none() && tilt > 0.5 {
            fallen_at = Some(s);
        }
    });
    let pct = |k: usize, of: usize| if of == 0 { 0.0 } else { 100.0 * k as f64 / of as f64 };
    println!(
        "A = {:.3}: d_x = {:+.3} m, mean tilt {:.3}, max tilt {:.3}, body on the ground {:.0}% of substeps{}",
        theta[7],
        t.terms.d_x,
        tilt_sum / n as f64,
        tilt_max,
        pct(body_contact, n),
        fallen_at.map(|s| format!(", past 60 degrees at t = {:.2} s", s as f64 * spheropod::model::constants::H)).unwrap_or_default()
    );
    for i in 0..4 {
        println!(
            "  leg {i}: loaded {:.0}% of substeps; of those at the friction cone {:.0}%, slipping {:.0}%",
            pct(loaded[i], n),
            pct(at_cone[i], loaded[i]),
            pct(slipping[i], loaded[i])
        );
    }
    println!("  CoM d_x while 0..4 feet are loaded: {:?}", dx_by_feet.map(|x| (x * 1000.0).round() / 1000.0));
    println!(
        "  CoM d_x airborne (no foot loaded): {:+.3} m; while a loaded foot slips: {dx_slip:+.3} m; while every loaded foot grips: {dx_grip:+.3} m",
        dx_by_feet[0]
    );
}
