//! The rigid model (docs/RIGID.md): its physics (RIGID 12) and its gradient (RIGID 9).
//!
//! Every physics test is built so that it fails when the part of the model it tests is
//! removed (the contact test runs once without the sphere contact and checks that the legs
//! then do pass through each other).

use num_dual::Dual64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spheropod::math::{Vec3, Vec3f};
use spheropod::model::constants::*;
use spheropod::model::design::N_PARAMS;
use spheropod::model::{Design, ENVIRONMENTS};
use spheropod::sim::rigid::{self, cross, rollout_with, upright, RigidRobot, RigidState, RigidWorld};
use spheropod::sim::Scenario;

mod world_support;

/// The centre design's physical values, with the stride amplitude `A` replaced.
fn centre_theta(amplitude: f64) -> [f64; N_PARAMS] {
    let mut t = Design::centre().theta_spec();
    t[7] = amplitude;
    t
}

fn no_gravity() -> Vec3f {
    Vec3f::new(0.0, 0.0, 0.0)
}

fn flat(g: f64) -> Vec3f {
    Vec3f::new(0.0, 0.0, -g)
}

fn run(robot: &RigidRobot<f64>, world: &RigidWorld, q0: RigidState<f64>, substeps: usize) -> Vec<RigidState<f64>> {
    let mut states = vec![q0];
    rollout_with(robot, world, q0, substeps, |_, _, _, next| states.push(*next));
    states
}

fn angular_momentum(robot: &RigidRobot<f64>, q: &RigidState<f64>) -> Vec3f {
    let mut l = q.omega.scale(robot.inertia);
    for j in 0..N_SPHERES {
        l += cross(q.pos[j], q.vel[j]).scale(robot.mass[j]);
    }
    l
}

fn momentum(robot: &RigidRobot<f64>, q: &RigidState<f64>) -> Vec3f {
    let mut p = Vec3::zero();
    for j in 0..N_SPHERES {
        p += q.vel[j].scale(robot.mass[j]);
    }
    p
}

/// A free-flying robot with its legs moving and its body spinning.
fn tumbling_start(robot: &RigidRobot<f64>) -> RigidState<f64> {
    let mut q = RigidState::initial(robot);
    for p in q.pos.iter_mut() {
        p.z += 2.0;
    }
    q.vel[1] = Vec3::new(0.4, -0.3, 0.2);
    q.vel[3] = Vec3::new(-0.2, 0.5, -0.1);
    q.pos[2].x += 0.05;
    q.omega = Vec3::new(0.7, -1.1, 2.3);
    q
}

#[test]
fn angular_and_linear_momentum_are_conserved_in_free_flight() {
    let robot = RigidRobot::from_theta(&centre_theta(0.135));
    let mut world = RigidWorld::new(no_gravity(), 60.0);
    world.ground = false;
    let states = run(&robot, &world, tumbling_start(&robot), 4000);
    let (l0, p0) = (angular_momentum(&robot, &states[0]), momentum(&robot, &states[0]));
    let mut turned = 0.0f64;
    for q in &states {
        let l = angular_momentum(&robot, q);
        let p = momentum(&robot, q);
        assert!((l - l0).norm() < 1e-11 * (1.0 + l0.norm()), "angular momentum {l0:?} -> {l:?}");
        assert!((p - p0).norm() < 1e-11 * (1.0 + p0.norm()), "momentum {p0:?} -> {p:?}");
        turned = turned.max(1.0 - q.quat[0].abs());
    }
    assert!(turned > 0.1, "the body did turn ({turned})");
    // The actuators do turn the body: its spin is not constant.
    let w_end = states.last().unwrap().omega;
    assert!((w_end - states[0].omega).norm() > 0.1, "{w_end:?}");
}

#[test]
fn energy_is_conserved_without_damping() {
    // No damping anywhere, no ground, no gravity, no stride: the springs of the actuators
    // (targets fixed in the body frame) are the only forces, and they are conservative.
    let robot = RigidRobot::from_theta(&centre_theta(0.0)).without_damping();
    let mut world = RigidWorld::new(no_gravity(), 1e9);
    world.ground = false;
    world.kd = 0.0;
    (world.ground_damping, world.pair_damping) = (0.0, 0.0);
    let q0 = tumbling_start(&robot);
    let states = run(&robot, &world, q0, 8000);
    let energy = |q: &RigidState<f64>| {
        let mut e = 0.5 * robot.inertia * q.omega.dot(q.omega);
        for j in 0..N_SPHERES {
            e += 0.5 * robot.mass[j] * q.vel[j].dot(q.vel[j]);
        }
        for i in 0..N_LEGS {
            let offset =
                Vec3::new(robot.stance_half_length * LEG_SIGN_X[i], robot.stance_half_width * LEG_SIGN_Y[i], robot.radius[1 + i] - H_REF);
            let e_i = q.pos[BODY] + rigid::rotate(&q.quat, offset) - q.pos[1 + i];
            e += 0.5 * KP * e_i.dot(e_i);
        }
        e
    };
    let es: Vec<f64> = states.iter().map(energy).collect();
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let (first, last) = (mean(&es[..1280]), mean(&es[es.len() - 1280..]));
    let (lo, hi) = es.iter().fold((f64::MAX, f64::MIN), |(a, b), &e| (a.min(e), b.max(e)));
    println!("energy {first} -> {last}, range {lo}..{hi}");
    // Semi-implicit Euler keeps a nearby energy exactly: the energy oscillates by O(h) and does
    // not drift.
    assert!((last - first).abs() < 1e-3 * first, "drift {first} -> {last}");
    assert!(hi - lo < 0.05 * first, "oscillation {lo}..{hi}");
}

#[test]
fn a_dropped_robot_comes_to_rest_upright_on_flat_ground() {
    let robot = RigidRobot::from_theta(&centre_theta(0.0));
    let world = RigidWorld::new(flat(9.81), 60.0);
    let mut q0 = RigidState::initial(&robot);
    for p in q0.pos.iter_mut() {
        p.z += 0.15;
    }
    // tilted by 0.2 rad about x and spinning a little
    q0.quat = [(0.1f64).cos(), (0.1f64).sin(), 0.0, 0.0];
    q0.omega = Vec3::new(0.3, -0.5, 0.2);
    let states = run(&robot, &world, q0, 4 * 480 * 4);
    let q = states.last().unwrap();
    for j in 0..N_SPHERES {
        assert!(q.vel[j].norm() < 1e-3, "sphere {j} still moves: {:?}", q.vel[j]);
    }
    assert!(q.omega.norm() < 1e-3, "still turning: {:?}", q.omega);
    assert!(upright(&q.quat) > 0.999, "not upright: {:?}", q.quat);
    assert!(q.pos[BODY].z > robot.radius[BODY], "the body stands on its legs: {}", q.pos[BODY].z);
    for i in 0..N_LEGS {
        assert!(q.pos[1 + i].z < robot.radius[1 + i], "leg {i} is on the ground");
    }
}

#[test]
fn legs_pressed_together_stop_at_contact() {
    // The targets of the left and right legs are 4 cm apart (s_y = 0.02) but the legs are
    // 25 cm wide: the actuators press them together; the contact must keep them apart.
    let mut theta = centre_theta(0.0);
    theta[6] = 0.02;
    let robot = RigidRobot::from_theta(&theta);
    let wide = RigidRobot::from_theta(&centre_theta(0.0));
    let q0 = RigidState::initial(&wide);
    let gap = |states: &[RigidState<f64>]| states[960..].iter().map(|q| (q.pos[1] - q.pos[2]).norm()).fold(f64::MAX, f64::min);
    let mut world = RigidWorld::new(no_gravity(), 60.0);
    world.ground = false;
    let touching = robot.radius[1] + robot.radius[2];
    let with = gap(&run(&robot, &world, q0, 3840));
    assert!(with > touching - 0.01, "legs overlap by {} m", touching - with);
    let mut ghost = world;
    ghost.sphere_contact = false;
    let without = gap(&run(&robot, &ghost, q0, 3840));
    assert!(without < touching - 0.1, "without contact the legs pass through each other ({without})");
}

/// Feet held still (A = 0) on the 25° slope at gravity `g`: once settled (from 1 s on; a
/// design whose legs start inside its body is first pushed apart), the largest tangential
/// slide of a foot, the centre of mass's and the body centre's tangential displacement
/// once settled (from 1 s on), and the final tilt `1 - R_zz`.
fn creep(radii: &[f64; 5], g: f64, force_cap: f64, settle: usize) -> (f64, f64, f64, f64) {
    let mut theta = centre_theta(0.0);
    theta[..5].copy_from_slice(radii);
    let robot = RigidRobot::from_theta(&theta);
    let world = RigidWorld::new(gravity_vector(g), force_cap);
    let states = run(&robot, &world, RigidState::initial(&robot), 4 * STEPS);
    let (first, settled, last) = (&states[0], &states[settle], states.last().unwrap());
    let along = |d: Vec3f| (d.x * d.x + d.y * d.y).sqrt();
    let (mut feet, mut from_start) = (0.0f64, 0.0f64);
    for j in 1..N_SPHERES {
        feet = feet.max(along(last.pos[j] - settled.pos[j]));
        from_start = from_start.max(along(last.pos[j] - first.pos[j]));
    }
    let com = along(last.centre_of_mass(&robot) - settled.centre_of_mass(&robot));
    let body = along(last.pos[BODY] - settled.pos[BODY]);
    println!("  foot slide from t = 0: {from_start:.2e} m");
    (feet, com, body, 1.0 - upright(&last.quat))
}

#[test]
fn the_creep_bound_holds_at_every_gravity_and_leg_mass() {
    // Robots that stand on their legs (the force cap of SPEC's own creep test, 120 N/kg),
    // from 2.7 kg legs to 0.39 kg legs (lighter legs cannot carry the robot at every gravity: it falls over, which is not a matter of friction): once settled (after 1 s), no foot slides 1 mm and the
    // centre of mass moves less than 1 mm over the rest of the horizon.
    let standing = [
        [0.22, 0.22, 0.22, 0.22, 0.10], // 2.7 kg legs
        [0.125, 0.125, 0.125, 0.125, 0.20],
        [0.08, 0.15, 0.12, 0.17, 0.20], // unequal legs, none touching the body
        [0.11, 0.11, 0.11, 0.11, 0.20], // 0.39 kg legs
    ];
    let mut worst = [0.0f64; 3];
    for env in &ENVIRONMENTS {
        for radii in &standing {
            let (feet, com, body, tilt) = creep(radii, env.gravity, 120.0, 1920);
            println!("{} {radii:?}: foot slide {feet:.2e} m, CoM {com:.2e} m, body {body:.2e} m, tilt {tilt:.1e}", env.name);
            worst = [worst[0].max(feet), worst[1].max(com), worst[2].max(body)];
            assert!(feet < 1e-3, "{} {radii:?}: a foot slid {feet} m", env.name);
            assert!(com < 1e-3, "{} {radii:?}: the robot crept {com} m", env.name);
            assert!(tilt < 1e-2, "{} {radii:?}: it stands upright ({tilt})", env.name);
        }
    }
    // The lightest legs (2.7 g, the smallest radius) cannot carry the body at any cap of the
    // study: the body comes down onto the slope (at Titan's gravity it lands after about 1 s
    // and is settled by 2 s) and its own friction must hold it there. Its orientation is not
    // held: it skids without rolling resistance and its weak legs turn it.
    for env in &ENVIRONMENTS {
        for cap in [30.0, 120.0] {
            let (feet, com, body, tilt) = creep(&[0.03, 0.03, 0.03, 0.03, 0.3], env.gravity, cap, 3840);
            println!("{} lightest legs, cap {cap}: foot slide {feet:.2e} m, CoM {com:.2e} m, body {body:.2e} m, tilt {tilt:.1e}", env.name);
            worst[2] = worst[2].max(body);
            assert!(body < 1e-3, "{}: the resting body crept {body} m", env.name);
        }
    }
    println!("worst: foot slide {} m, CoM {} m, body {} m", worst[0], worst[1], worst[2]);
}

#[test]
fn trot_pace_and_bound_differ_on_a_design_with_equal_legs() {
    let scenario = Scenario::with_steps(3.71, 60.0, 500);
    let pi = std::f64::consts::PI;
    let loss = |phases: [f64; 3]| {
        let mut raw = Design::centre().raw;
        raw[8..].copy_from_slice(&phases);
        scenario.with_model(Model::Rigid).evaluate(&Design::from_raw(raw).unwrap()).loss
    };
    let (trot, pace, bound) = (loss([pi, pi, 0.0]), loss([pi, 0.0, pi]), loss([0.0, pi, pi]));
    println!("rigid: trot {trot}, pace {pace}, bound {bound}");
    let differ = |a: f64, b: f64| (a - b).abs() > 1e-3 * (a.abs() + b.abs());
    assert!(differ(trot, pace) && differ(trot, bound) && differ(pace, bound));
}

#[test]
fn stance_has_a_non_zero_gradient() {
    let scenario = Scenario::with_steps(3.71, 60.0, 250);
    let (_, g) = scenario.with_model(Model::Rigid).loss_and_gradient(&Design::centre());
    println!("dL/ds_x = {}, dL/ds_y = {}", g.theta[5], g.theta[6]);
    assert!(g.theta[5].abs() > 1e-3 && g.theta[6].abs() > 1e-3, "{:?}", g.theta);
    // SPEC's point-mass model, for contrast: the stance does not enter its loss.
    let (_, spec) = scenario.with_model(Model::Spec).loss_and_gradient(&Design::centre());
    assert!(spec.theta[5].abs() < 1e-10 && spec.theta[6].abs() < 1e-10, "{:?}", spec.theta);
}

fn random_design(rng: &mut ChaCha8Rng) -> Design {
    let mut raw = [0.0; N_PARAMS];
    for u in raw.iter_mut().take(8) {
        *u = rng.random_range(-1.5..1.5);
    }
    for u in raw.iter_mut().skip(8) {
        *u = rng.random_range(0.0..std::f64::consts::TAU);
    }
    Design::from_raw(raw).unwrap()
}

/// dL/du by dual numbers over the same generic forward code.
fn dual_gradient(design: &Design, scenario: &Scenario) -> [f64; N_PARAMS] {
    std::array::from_fn(|k| {
        let raw: [Dual64; N_PARAMS] = std::array::from_fn(|j| Dual64::new(design.raw[j], if j == k { 1.0 } else { 0.0 }));
        rigid::loss_of_raw(&raw, &scenario.with_model(Model::Rigid)).eps
    })
}

#[test]
fn the_reverse_pass_equals_dual_numbers_over_the_same_forward_code() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut cases = vec![(Design::centre(), Scenario::with_steps(9.81, 60.0, 300))];
    for k in 0..5 {
        let g = [1.35, 3.71, 9.81, 6.5, 1.62][k];
        let cap = [30.0, 60.0, 120.0, 30.0, 120.0][k];
        cases.push((random_design(&mut rng), Scenario::with_steps(g, cap, 200 + 50 * k)));
    }
    for (design, scenario) in &cases {
        let (terms, g) = scenario.with_model(Model::Rigid).loss_and_gradient(design);
        let loss = rigid::loss_of_raw(&design.raw, &scenario.with_model(Model::Rigid));
        assert_eq!(loss.to_bits(), terms.loss(&scenario.loss_weights()).to_bits(), "same loss");
        let dual = dual_gradient(design, scenario);
        let scale = dual.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for j in 0..N_PARAMS {
            assert!(g.raw[j].is_finite());
            let err = (g.raw[j] - dual[j]).abs();
            assert!(err <= 1e-9 * scale.max(1.0), "param {j}: reverse {} vs dual {} (scale {scale})", g.raw[j], dual[j]);
        }
    }
}

#[test]
fn the_hand_written_adjoint_equals_the_tape_and_dual_numbers_at_600_steps() {
    // The gradient every command uses (the hand-written adjoint) against dual numbers, and the
    // hand-written reverse pass against the taped one on the same states, over 2400 substeps:
    // random designs, saturated bounds, in-phase legs, tight caps (both bind) and a huge one.
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let mut cases = vec![
        (Design::centre(), Scenario::with_steps(3.71, 60.0, 600)),
        (Design::centre(), Scenario::with_steps(9.81, 3.0, 600)),
        (Design::centre(), Scenario::with_steps(1.62, 1e9, 600)),
        (
            Design::from_raw([25.0, -25.0, 25.0, -25.0, 25.0, -25.0, 25.0, 25.0, 0.0, 0.0, 0.0]).unwrap(),
            Scenario::with_steps(1.35, 30.0, 600),
        ),
    ];
    for k in 0..3 {
        cases.push((random_design(&mut rng), Scenario::with_steps([1.62, 6.5, 9.81][k], [120.0, 30.0, 60.0][k], 600)));
    }
    for (design, scenario) in &cases {
        let scenario = scenario.with_model(Model::Rigid);
        let (terms, g) = scenario.loss_and_gradient(design);
        assert_eq!(rigid::loss_of_raw(&design.raw, &scenario).to_bits(), terms.loss(&scenario.loss_weights()).to_bits(), "same loss");
        let dual = dual_gradient(design, &scenario);
        let scale = dual.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let theta = design.theta_spec();
        let world = RigidWorld::of(&scenario);
        let robot = RigidRobot::from_theta(&theta);
        let states = run(&robot, &world, RigidState::initial(&robot), scenario.substeps());
        let hand = rigid::adjoint::reverse(&theta, &world, &states);
        let taped = rigid::gradient::reverse(&theta, &world, &states);
        let theta_scale = taped.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for j in 0..N_PARAMS {
            assert!((g.raw[j] - dual[j]).abs() <= 1e-9 * scale, "param {j}: hand-written {} vs dual {} (scale {scale})", g.raw[j], dual[j]);
            assert_eq!(g.theta[j].to_bits(), hand[j].to_bits(), "the library's gradient is the hand-written one");
            assert!((hand[j] - taped[j]).abs() <= 1e-9 * theta_scale, "theta {j}: hand-written {} vs taped {}", hand[j], taped[j]);
        }
    }
}

#[test]
fn the_gradient_matches_central_differences_on_a_smooth_case() {
    // Short horizon from SPEC's initial state: the contacts are smooth (continuous forces), no
    // cap binds; the gradient must match central differences of the loss.
    // Under each controller (RIGID 14, 16): the traction controller's clock, stance weights,
    // solve and cone are smooth, so its gradient is held to the same tolerance.
    use spheropod::sim::Controller;
    let design = Design::from_raw([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.3, 0.4, 2.0, 3.5, 0.7]).unwrap();
    for controller in [Controller::Cpg, Controller::Posture, Controller::Traction] {
        let scenario = Scenario::with_steps(3.71, 120.0, 60).with_model(Model::Rigid).with_controller(controller);
        world_support::central_differences(&scenario, &design);
    }
}

#[test]
fn the_gradient_is_never_nan_at_rest_at_identity_and_with_zero_length_normals() {
    // s_y = 0: the left and right legs start at the same point (a zero-length contact normal);
    // the body starts at rest with q = (1, 0, 0, 0) (the quaternion step's series branch).
    let mut theta = Design::centre().theta_spec();
    theta[7] = 0.0;
    theta[6] = 0.0;
    let robot = RigidRobot::from_theta(&theta);
    let world = RigidWorld::new(gravity_vector(9.81), 60.0);
    let q0 = RigidState::initial(&robot);
    assert_eq!((q0.pos[1] - q0.pos[2]).norm(), 0.0);
    let states = run(&robot, &world, q0, 400);
    let g = rigid::gradient::reverse(&theta, &world, &states);
    assert!(g.iter().all(|x| x.is_finite()), "{g:?}");
    let hand = rigid::adjoint::reverse(&theta, &world, &states);
    let scale = g.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for j in 0..N_PARAMS {
        assert!(hand[j].is_finite() && (hand[j] - g[j]).abs() <= 1e-9 * scale, "param {j}: hand {} taped {}", hand[j], g[j]);
    }
    // the same with dual numbers
    for k in 0..N_PARAMS {
        let th: [Dual64; N_PARAMS] = std::array::from_fn(|j| Dual64::new(theta[j], if j == k { 1.0 } else { 0.0 }));
        let l = rigid::loss_of_theta(&th, &Scenario::with_steps(9.81, 60.0, 100).with_model(Model::Rigid));
        assert!(l.re.is_finite() && l.eps.is_finite(), "{k}: {l:?}");
    }
    // and a body exactly at rest at identity through the quaternion step alone
    let q = rigid::exp_step(
        &[Dual64::new(1.0, 0.0), Dual64::new(0.0, 1.0), Dual64::new(0.0, 0.0), Dual64::new(0.0, 0.0)],
        Vec3::new(Dual64::new(0.0, 1.0), Dual64::new(0.0, 1.0), Dual64::new(0.0, 0.0)),
    );
    assert!(q.iter().all(|x| x.re.is_finite() && x.eps.is_finite()), "{q:?}");
}

#[test]
fn the_quaternion_stays_unit_and_the_series_matches_the_closed_form() {
    let w = Vec3f::new(3.0, -2.0, 1.0);
    let q0 = [1.0f64, 0.0, 0.0, 0.0];
    let q = rigid::exp_step(&q0, w);
    let angle = w.norm() * H;
    assert!((q[0] - (angle / 2.0).cos()).abs() < 1e-15);
    assert!((q.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-15);
    // on both sides of the switch to the series
    let y_switch = rigid::EXP_SERIES_BELOW;
    let speed = y_switch.sqrt() / (0.5 * H);
    let a = rigid::exp_step(&q0, Vec3f::new(speed * (1.0 - 1e-9), 0.0, 0.0));
    let b = rigid::exp_step(&q0, Vec3f::new(speed * (1.0 + 1e-9), 0.0, 0.0));
    assert!((a[1] - b[1]).abs() < 1e-11 && (a[0] - b[0]).abs() < 1e-11, "{a:?} {b:?}");
}

#[test]
fn solve3_inverts_a_matrix() {
    let m = [[2.0, 0.3, -0.1], [0.2, 1.5, 0.4], [-0.3, 0.1, 3.0]];
    let x = Vec3f::new(0.7, -1.2, 0.4);
    let b = Vec3f::new(
        m[0][0] * x.x + m[0][1] * x.y + m[0][2] * x.z,
        m[1][0] * x.x + m[1][1] * x.y + m[1][2] * x.z,
        m[2][0] * x.x + m[2][1] * x.y + m[2][2] * x.z,
    );
    let y = rigid::solve3(&m, b);
    assert!((y - x).norm() < 1e-14, "{y:?}");
}

// --- Plumbing: the model choice in scenarios, batches, the study configuration, the CLI ---

use spheropod::sim::batch::{evaluate_batch, evaluate_with_gradient_batch, loss_and_gradient_batch};
use spheropod::sim::{Engine, Model};

#[test]
fn spec_is_the_default_model_and_stays_out_of_the_json() {
    let spec = Scenario::with_steps(9.81, 60.0, 100);
    assert_eq!(spec.model, Model::Spec);
    let text = serde_json::to_string(&spec).unwrap();
    assert!(!text.contains("model"), "{text}");
    let old: Scenario = serde_json::from_str(r#"{"gravity":9.81,"force_cap":60.0,"steps":100,"friction_time":0.002}"#).unwrap();
    assert_eq!(old, spec);
    let rigid = spec.with_model(Model::Rigid);
    let text = serde_json::to_string(&rigid).unwrap();
    assert!(text.contains(r#""model":"rigid""#), "{text}");
    assert_eq!(serde_json::from_str::<Scenario>(&text).unwrap(), rigid);
    assert_eq!("rigid".parse::<Model>().unwrap(), Model::Rigid);
    assert!("Rigid".parse::<Model>().is_err());
}

#[test]
fn every_engine_runs_rigid_cases_through_the_rigid_model() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let cases: Vec<_> = (0..3)
        .map(|k| {
            let s = Scenario::with_steps(3.71, 60.0, 80);
            (random_design(&mut rng), if k == 1 { s } else { s.with_model(Model::Rigid) })
        })
        .collect();
    for engine in [Engine::Scalar, Engine::Lanes] {
        let e = evaluate_batch(engine, &cases);
        let g = evaluate_with_gradient_batch(engine, &cases);
        let lg = loss_and_gradient_batch(engine, &cases);
        for (k, (d, s)) in cases.iter().enumerate() {
            // Each case alone, through its own model's simulator.
            let (want, want_g) = s.model.simulator().evaluate_with_gradient(Engine::Scalar, &[(*d, *s)]).remove(0);
            assert_eq!(e[k].loss.to_bits(), want.loss.to_bits(), "{engine} case {k}");
            assert_eq!(g[k].0.loss.to_bits(), want.loss.to_bits());
            assert_eq!(g[k].1.raw, want_g.raw);
            assert_eq!(lg[k].1.raw, want_g.raw);
        }
    }
    // the rigid and SPEC losses of one design differ
    let (d, s) = cases[0];
    assert_ne!(s.with_model(Model::Rigid).evaluate(&d).loss, s.with_model(Model::Spec).evaluate(&d).loss);
}

#[test]
fn a_study_configuration_records_the_model_and_old_ones_read_as_spec() {
    use spheropod::optimize::trial::TrialSpec;
    use spheropod::study::{Overrides, StudyConfig};
    let spec = StudyConfig::resolve(None, &Overrides::default()).unwrap();
    assert_eq!(spec.trial.model, Model::Spec);
    assert!(!spec.to_toml().contains("model"), "SPEC's model stays out of the text");
    let c = StudyConfig::resolve(Some("model = \"rigid\""), &Overrides::default()).unwrap();
    assert_eq!(c.trial.model, Model::Rigid);
    assert!(c.to_toml().contains("model = \"rigid\""));
    assert_eq!(StudyConfig::resolve(Some(&c.to_toml()), &Overrides::default()).unwrap(), c);
    assert_eq!(spec.first_difference(&c).unwrap().0, "model");
    let o = Overrides::default().with("model", Model::Rigid);
    assert_eq!(StudyConfig::resolve(None, &o).unwrap().trial.model, Model::Rigid);
    assert!(StudyConfig::resolve(Some("model = \"point\""), &Overrides::default()).is_err());
    let trial = TrialSpec { environment: "Mars".into(), gravity: 3.71, force_cap: 60.0, seed: 0 };
    assert_eq!(trial.scenario(&c.trial_settings()).model, Model::Rigid);
    assert_eq!(trial.scenario(&spec.trial_settings()).model, Model::Spec);
}

#[test]
fn simulate_and_grad_take_model_rigid() {
    use std::process::Command;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("d.json");
    std::fs::write(&file, r#"{"raw": [0,0,0,0,0,0,0,0,3.141592653589793,3.141592653589793,0]}"#).unwrap();
    let run = |extra: &[&str]| {
        let mut args =
            vec!["grad", "--design", file.to_str().unwrap(), "--gravity", "mars", "--force-cap", "60", "--steps", "60", "--json"];
        args.extend_from_slice(extra);
        let out = Command::new(env!("CARGO_BIN_EXE_spheropod")).args(&args).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let scenario = Scenario::with_steps(3.71, 60.0, 60);
    let (want, grad) = scenario.with_model(Model::Rigid).evaluate_with_gradient(&Design::centre());
    for extra in [&["--model", "rigid"][..], &["--model", "rigid", "--engine", "scalar"][..]] {
        let v = run(extra);
        assert_eq!(v["model"], "rigid");
        assert_eq!(v["loss"].as_f64().unwrap().to_bits(), want.loss.to_bits());
        assert_eq!(v["grad_raw"][5].as_f64().unwrap().to_bits(), grad.raw[5].to_bits());
    }
    let spec = run(&[]);
    assert!(spec.get("model").is_none(), "SPEC's output has no model key");
    assert_eq!(spec["loss"].as_f64().unwrap().to_bits(), scenario.with_model(Model::Spec).evaluate(&Design::centre()).loss.to_bits());
}

#[test]
fn a_rigid_trial_judges_its_final_design_by_the_rigid_model() {
    // The regression: the trial's final evaluation (loss, terms, metrics, survivor verdict)
    // once ran SPEC's model whatever the scenario's model, so a rigid study stored SPEC's
    // verdict on rigid-optimised designs.
    use spheropod::optimize::trial::{run_trial, TrialSettings, TrialSpec, Unobserved};
    use spheropod::optimize::OptimizerKind;
    use spheropod::sim::Model;
    let settings = TrialSettings { iters: 4, steps: 60, model: Model::Rigid, ..TrialSettings::spec(OptimizerKind::Adam) };
    let trial = TrialSpec { environment: "Mars".into(), gravity: 3.71, force_cap: 60.0, seed: 1 };
    let record = run_trial(&trial, &settings, &mut Unobserved).unwrap();
    let design = Design::from_raw(record.design_raw).unwrap();
    let scenario = Scenario::with_steps(3.71, 60.0, 60);
    let want = scenario.with_model(Model::Rigid).evaluate(&design);
    assert_eq!(record.final_loss.to_bits(), want.loss.to_bits());
    assert_eq!(record.terms.d_x.to_bits(), want.terms.d_x.to_bits());
    let spec = scenario.with_model(Model::Spec).evaluate(&design);
    assert_ne!(record.final_loss.to_bits(), spec.loss.to_bits(), "SPEC's model gives another loss here");
    assert_eq!(
        scenario.with_model(Model::Rigid).evaluate(&design).loss.to_bits(),
        want.loss.to_bits(),
        "Scenario::evaluate follows the model"
    );
}

/// The posture controller (docs/RIGID.md §14) moves only the actuators' targets, so the
/// actuators stay an internal action–reaction pair: a tumbling robot in free flight keeps its
/// momenta under it too, while the reflex changes how the body turns.
#[test]
fn the_posture_controller_conserves_momentum_in_free_flight_and_changes_the_motion() {
    let robot = RigidRobot::from_theta(&centre_theta(0.135));
    let mut world = RigidWorld::new(no_gravity(), 60.0);
    world.ground = false;
    let open_loop = run(&robot, &world, tumbling_start(&robot), 4000);
    world.posture = Some(rigid::PostureGains { stiffness: 8.0, damping: 0.2 });
    let states = run(&robot, &world, tumbling_start(&robot), 4000);
    let (l0, p0) = (angular_momentum(&robot, &states[0]), momentum(&robot, &states[0]));
    for q in &states {
        let (l, p) = (angular_momentum(&robot, q), momentum(&robot, q));
        assert!((l - l0).norm() < 1e-11 * (1.0 + l0.norm()), "angular momentum {l0:?} -> {l:?}");
        assert!((p - p0).norm() < 1e-11 * (1.0 + p0.norm()), "momentum {p0:?} -> {p:?}");
    }
    let (a, b) = (open_loop.last().unwrap().omega, states.last().unwrap().omega);
    assert!((a - b).norm() > 1e-3, "the reflex changes the motion: {a:?} and {b:?}");
}

/// The rule of docs/RIGID.md §14: with the default gains the centre design at 60 N/kg tips past
/// 60° at none of the nine gravities; under SPEC's open-loop CPG it tips at eight.
#[test]
fn the_posture_controller_keeps_the_centre_design_upright_at_every_gravity() {
    use spheropod::sim::{Controller, Model};
    let design = Design::centre();
    let robot = RigidRobot::<f64>::from_theta(&design.theta_spec());
    let mut tipped = [0usize; 2];
    for env in ENVIRONMENTS.iter() {
        for (k, controller) in [Controller::Cpg, Controller::Posture].into_iter().enumerate() {
            let scenario = Scenario::new(env.gravity, 60.0).with_model(Model::Rigid).with_controller(controller);
            let world = RigidWorld::of(&scenario);
            let mut largest: f64 = 0.0;
            rollout_with(&robot, &world, RigidState::initial(&robot), scenario.substeps(), |_, _, _, next| {
                largest = largest.max(1.0 - upright(&next.quat));
            });
            tipped[k] += (largest > 0.5) as usize;
        }
    }
    assert_eq!(tipped, [8, 0], "gravities where the centre design tips, under cpg and posture");
}

/// `--controller posture` on the command line: `grad --json` gives the library's numbers and
/// says `"controller": "posture"`; under SPEC's model it is refused with one line; a study
/// configuration records it, reads back, and names it as the difference from `cpg`.
#[test]
fn the_posture_controller_is_reachable_and_recorded() {
    use spheropod::sim::{Controller, Model};
    use spheropod::study::config::{Overrides, StudyConfig};
    use std::process::Command;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("d.json");
    std::fs::write(&file, r#"{"raw": [0,0,0,0,0,0,0,0,3.141592653589793,3.141592653589793,0]}"#).unwrap();
    let grad = |extra: &[&str]| {
        let mut args =
            vec!["grad", "--design", file.to_str().unwrap(), "--gravity", "earth", "--force-cap", "60", "--steps", "120", "--json"];
        args.extend_from_slice(extra);
        Command::new(env!("CARGO_BIN_EXE_spheropod")).args(&args).output().unwrap()
    };
    let scenario = Scenario::with_steps(9.81, 60.0, 120).with_model(Model::Rigid);
    let (want, g) = scenario.with_controller(Controller::Posture).evaluate_with_gradient(&Design::centre());
    let cpg = scenario.evaluate(&Design::centre());
    assert_ne!(want.loss.to_bits(), cpg.loss.to_bits(), "the controller changes the loss");
    for engine in ["lanes", "scalar"] {
        let out = grad(&["--model", "rigid", "--controller", "posture", "--engine", engine]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["controller"], "posture");
        assert_eq!(v["loss"].as_f64().unwrap().to_bits(), want.loss.to_bits());
        assert_eq!(v["grad_raw"][6].as_f64().unwrap().to_bits(), g.raw[6].to_bits());
    }
    let out = grad(&["--model", "rigid"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v.get("controller").is_none(), "cpg is the default and stays out of the JSON");
    let refused = grad(&["--controller", "posture"]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("posture controller needs the rigid model"), "{err}");
    // The study configuration.
    let toml = "model = \"rigid\"\ncontroller = \"posture\"\n";
    let posture = StudyConfig::resolve(Some(toml), &Overrides::default()).unwrap();
    assert_eq!(posture.trial.controller, Controller::Posture);
    assert_eq!(StudyConfig::resolve(Some(&posture.to_toml()), &Overrides::default()).unwrap(), posture);
    let cpg = StudyConfig::resolve(None, &Overrides::default().with("model", "rigid")).unwrap();
    assert_eq!(cpg.trial.controller, Controller::Cpg);
    assert!(!cpg.to_toml().contains("controller"), "{}", cpg.to_toml());
    let (field, ..) = posture.first_difference(&cpg).unwrap();
    assert_eq!(field, "controller");
    let e = StudyConfig::resolve(Some("controller = \"posture\"\n"), &Overrides::default()).unwrap_err().to_string();
    assert!(e.contains("controller posture needs model = \"rigid\""), "{e}");
}

/// `--controller traction` (RIGID 16) on the command line and in a study configuration, as
/// `posture` is: `grad --json` gives the library's numbers on both engines and says
/// `"controller": "traction"`; SPEC's model refuses it with one line; a configuration records
/// it and reads it back.
#[test]
fn the_traction_controller_is_reachable_and_recorded() {
    use spheropod::sim::{Controller, Model};
    use spheropod::study::config::{Overrides, StudyConfig};
    use std::process::Command;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("d.json");
    std::fs::write(&file, r#"{"raw": [0,0,0,0,0,0,0,0,3.141592653589793,3.141592653589793,0]}"#).unwrap();
    let grad = |extra: &[&str]| {
        let mut args =
            vec!["grad", "--design", file.to_str().unwrap(), "--gravity", "earth", "--force-cap", "120", "--steps", "120", "--json"];
        args.extend_from_slice(extra);
        Command::new(env!("CARGO_BIN_EXE_spheropod")).args(&args).output().unwrap()
    };
    let scenario = Scenario::with_steps(9.81, 120.0, 120).with_model(Model::Rigid);
    let (want, g) = scenario.with_controller(Controller::Traction).evaluate_with_gradient(&Design::centre());
    for other in [Controller::Cpg, Controller::Posture] {
        let theirs = scenario.with_controller(other).evaluate(&Design::centre());
        assert_ne!(want.loss.to_bits(), theirs.loss.to_bits(), "the controller changes the loss");
    }
    for engine in ["lanes", "scalar"] {
        let out = grad(&["--model", "rigid", "--controller", "traction", "--engine", engine]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["controller"], "traction");
        assert_eq!(v["loss"].as_f64().unwrap().to_bits(), want.loss.to_bits());
        for j in 0..N_PARAMS {
            assert_eq!(v["grad_raw"][j].as_f64().unwrap().to_bits(), g.raw[j].to_bits(), "{engine}: dL/du[{j}]");
        }
    }
    let refused = grad(&["--controller", "traction"]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("traction controller needs the rigid model"), "{err}");
    let toml = "model = \"rigid\"\ncontroller = \"traction\"\n";
    let traction = StudyConfig::resolve(Some(toml), &Overrides::default()).unwrap();
    assert_eq!(traction.trial.controller, Controller::Traction);
    assert_eq!(StudyConfig::resolve(Some(&traction.to_toml()), &Overrides::default()).unwrap(), traction);
    let posture = StudyConfig::resolve(Some("model = \"rigid\"\ncontroller = \"posture\"\n"), &Overrides::default()).unwrap();
    assert_eq!(traction.first_difference(&posture).unwrap().0, "controller");
    let e = StudyConfig::resolve(Some("controller = \"traction\"\n"), &Overrides::default()).unwrap_err().to_string();
    assert!(e.contains("controller traction needs model = \"rigid\""), "{e}");
}

/// The rule of docs/RIGID.md §16.4: the optimised design of trial (g6.5, 120 N/kg, seed 3)
/// climbs more than 0.5 m under the traction controller and survives, where the same body
/// under `cpg` and `posture` does not climb 0.5 m. (A trial's number, rerun as the docs ask.)
#[test]
fn an_optimised_traction_design_climbs_at_g65_where_the_same_body_under_cpg_and_posture_does_not() {
    use spheropod::sim::{Controller, Model};
    use std::process::Command;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("trial.json");
    let run = Command::new(env!("CARGO_BIN_EXE_spheropod"))
        .args(["optimize", "--gravity", "g6.5", "--force-cap", "120", "--seed", "3", "--model", "rigid", "--controller", "traction"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(v["survivor"], true, "{}", v["survivor_reasons"]);
    let raw: Vec<f64> = v["final"]["raw"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let design = Design::from_raw(raw.try_into().unwrap()).unwrap();
    let scenario = Scenario::new(6.5, 120.0).with_model(Model::Rigid);
    let climbed = |c| scenario.with_controller(c).evaluate(&design).terms.d_x;
    assert!(climbed(Controller::Traction) > 0.5);
    for other in [Controller::Cpg, Controller::Posture] {
        assert!(climbed(other) < 0.5, "{other:?}: {}", climbed(other));
    }
}
