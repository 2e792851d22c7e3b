//! Worlds and robots as data (issue 20): the slope, the ground's friction coefficient, the
//! mass budget and the density ratio of a scenario. Their physics (flat ground, the rigid
//! model's friction cone, SPEC's creep, the mass budget), the exact gradient in worlds other
//! than SPEC's, the lanes against the scalar engine, and the bounds, the command line, the
//! study configuration and the store.

mod world_support;
use world_support::*;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spheropod::limits::WorldField;
use spheropod::math::Vec3f;
use spheropod::model::constants::*;
use spheropod::model::mass::MassBudget;
use spheropod::model::Design;
use spheropod::sim::batch::record_batch;
use spheropod::sim::rigid::{self, rollout_with, RigidRobot, RigidState, RigidWorld};
use spheropod::sim::spec::robot::Robot;
use spheropod::sim::spec::substep::{substep, State, System, World};
use spheropod::sim::{Controller, Engine, LossWeights, Model, Scenario};

/// A scenario in a world: slope (degrees), mu, total mass, density ratio.
fn in_world(s: Scenario, (slope, mu, total_mass, density_ratio): (f64, f64, f64, f64)) -> Scenario {
    s.with_world(WorldField::Slope, slope)
        .with_world(WorldField::Mu, mu)
        .with_world(WorldField::TotalMass, total_mass)
        .with_world(WorldField::DensityRatio, density_ratio)
}

/// Worlds other than SPEC's, each field changed in one of them at least; the last is SPEC's.
const WORLDS: [(f64, f64, f64, f64); 6] = [
    (12.0, 0.6, 20.0, 4.5),
    (0.0, 0.9, 12.0, 4.5),
    (-10.0, 1.5, 5.0, 2.0),
    (35.0, 0.0, 12.0, 9.0),
    (25.0, 0.9, 800.0, 0.5),
    (25.0, 0.9, 12.0, 4.5),
];

/// A batch mixing worlds, gravities, caps, models and controllers: the lanes give the scalar
/// engine's bits for every output and every case (the batch splits where the world changes),
/// each case equal to itself alone; and every world changes the numbers.
#[test]
fn the_lanes_equal_the_scalar_engine_in_every_world() {
    let cases = mixed_cases(20, WORLDS.len(), 5, |k, _, s| in_world(s, WORLDS[k]));
    assert_lanes_equal_scalar(&cases);
    // Trajectories too.
    let (a, b) = (record_batch(Engine::Scalar, &cases[..9], 5), record_batch(Engine::Lanes, &cases[..9], 5));
    for ((_, ta), (_, tb)) in a.iter().zip(&b) {
        for (fa, fb) in ta.frames.iter().zip(&tb.frames) {
            let flat = |f: &spheropod::sim::trajectory::Frame| -> Vec<u64> {
                f.pos.iter().chain(&f.vel).chain(&f.contact_force).flat_map(|p| [p.x, p.y, p.z]).map(f64::to_bits).collect()
            };
            assert_eq!(flat(fa), flat(fb));
        }
    }
    // Each field matters: one design in SPEC's world and in each world that changes one field.
    let d = Design::centre();
    for model in [Model::Spec, Model::Rigid] {
        let spec = Scenario::with_steps(3.71, 60.0, 60).with_model(model);
        let loss = spec.evaluate(&d).loss;
        for (field, value) in
            [(WorldField::Slope, 10.0), (WorldField::Mu, 0.3), (WorldField::TotalMass, 15.0), (WorldField::DensityRatio, 3.0)]
        {
            assert_ne!(spec.with_world(field, value).evaluate(&d).loss, loss, "{model}: {field} changes nothing");
        }
    }
}

/// The JSON of a scenario in SPEC's world has none of the world's keys, and an old one reads
/// as SPEC's world; another world is written and read back.
#[test]
fn specs_world_is_the_default_and_stays_out_of_the_json() {
    let spec = Scenario::with_steps(9.81, 60.0, 100);
    assert!(spec.has_spec_world());
    assert_eq!(
        (spec.slope_deg, spec.mu, spec.total_mass, spec.density_ratio),
        (SLOPE_ANGLE_DEG, FRICTION_COEFFICIENT, TOTAL_MASS, DENSITY_RATIO)
    );
    assert_eq!(spec.slope_angle().to_bits(), SLOPE_ANGLE.to_bits());
    let text = serde_json::to_string(&spec).unwrap();
    for field in WorldField::ALL {
        assert!(!text.contains(field.key()), "{text}");
    }
    let old: Scenario = serde_json::from_str(r#"{"gravity":9.81,"force_cap":60.0,"steps":100,"friction_time":0.002}"#).unwrap();
    assert_eq!(old, spec);
    let other = in_world(spec, WORLDS[2]);
    let text = serde_json::to_string(&other).unwrap();
    assert!(text.contains(r#""slope_deg":-10.0"#) && text.contains(r#""total_mass":5.0"#), "{text}");
    assert_eq!(serde_json::from_str::<Scenario>(&text).unwrap(), other);
}

/// Every field is bounded, with one line naming it; the bounds' edges are taken or refused.
#[test]
fn a_world_out_of_range_is_refused_with_one_line_naming_the_field() {
    let s = Scenario::with_steps(3.71, 60.0, 10);
    for (field, value, words) in [
        (WorldField::Slope, 90.0, "slope must be a finite angle in degrees strictly between -90 and 90, got 90"),
        (WorldField::Slope, -90.0, "slope must be a finite angle in degrees strictly between -90 and 90, got -90"),
        (WorldField::Slope, f64::NAN, "slope must be a finite angle in degrees strictly between -90 and 90, got NaN"),
        (WorldField::Mu, -1e-9, "friction coefficient mu must be a finite number from 0 to 10, got -1e-9"),
        (WorldField::Mu, f64::INFINITY, "friction coefficient mu must be a finite number from 0 to 10, got inf"),
        (WorldField::TotalMass, 0.0, "total mass must be a finite number of kg from 0.001 to 1000, got 0"),
        (WorldField::TotalMass, 1000.5, "total mass must be a finite number of kg from 0.001 to 1000, got 1000.5"),
        (WorldField::DensityRatio, -4.5, "density ratio must be a finite number from 0.001 to 1000, got -4.5"),
        (WorldField::DensityRatio, f64::NAN, "density ratio must be a finite number from 0.001 to 1000, got NaN"),
        // Issue 35: tiny positive values had passed, and given NaN for every number.
        (WorldField::TotalMass, 5e-324, "total mass must be a finite number of kg from 0.001 to 1000, got 5e-324"),
        (WorldField::DensityRatio, 1e-300, "density ratio must be a finite number from 0.001 to 1000, got 1e-300"),
    ] {
        assert_eq!(s.with_world(field, value).validate().unwrap_err().to_string(), words);
        let settings = spheropod::optimize::TrialSettings::default().with_world(field, value);
        let e = settings.validate().unwrap_err();
        assert_eq!(e.field(), field.key());
        assert!(e.to_string().starts_with(&format!("{} must be", field.key())), "{e}");
    }
    for (field, value) in [
        (WorldField::Slope, 89.999),
        (WorldField::Slope, -89.999),
        (WorldField::Mu, 0.0),
        (WorldField::Mu, 10.0),
        (WorldField::TotalMass, 1e-3),
        (WorldField::TotalMass, 1000.0),
        (WorldField::DensityRatio, 1e-3),
        (WorldField::DensityRatio, 1000.0),
    ] {
        let scenario = s.with_world(field, value);
        scenario.validate().unwrap();
        for model in [Model::Spec, Model::Rigid] {
            let (e, g) = scenario.with_model(model).evaluate_with_gradient(&Design::centre());
            assert!(e.loss.is_finite() && g.raw.iter().all(|x| x.is_finite()), "{model} {field} = {value}: {} {:?}", e.loss, g.raw);
        }
    }
}

/// The masses share out any budget at any ratio, for any design, in both models' robots and
/// in every evaluation.
#[test]
fn the_masses_sum_to_any_budget() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for _ in 0..200 {
        let design = random_design(&mut rng);
        let budget = MassBudget { total_mass: rng.random_range(0.01..1000.0), density_ratio: rng.random_range(0.01..1000.0) };
        let theta = design.theta_spec();
        for mass in [
            Robot::<f64>::from_raw_with(&design.raw, &spheropod::model::Bounds::SPEC, &budget, &Gains::SPEC).mass,
            RigidRobot::<f64>::from_theta_with(&theta, &budget, &Gains::SPEC).mass,
        ] {
            let sum: f64 = mass.iter().sum();
            assert!((sum - budget.total_mass).abs() <= 1e-12 * budget.total_mass, "{budget:?}: {sum}");
            assert!(mass.iter().all(|&m| m > 0.0 && m.is_finite()));
            let density = |j: usize, r: f64| mass[j] / (4.0 / 3.0 * std::f64::consts::PI * r * r * r);
            let ratio = density(0, theta[4]) / density(1, theta[0]);
            assert!((ratio / budget.density_ratio - 1.0).abs() < 1e-12, "{ratio} vs {}", budget.density_ratio);
        }
    }
    let s = in_world(Scenario::with_steps(1.62, 60.0, 20), (25.0, 0.9, 20.0, 4.5));
    for model in [Model::Spec, Model::Rigid] {
        let e = s.with_model(model).evaluate(&Design::centre());
        assert!((e.masses.iter().sum::<f64>() - 20.0).abs() < 1e-12, "{model}: {:?}", e.masses);
    }
}

/// A design whose legs are equal, front and back in phase: mirror-symmetric front to back.
fn symmetric_design(stride: f64) -> Design {
    Design::from_theta_spec([0.12, 0.12, 0.12, 0.12, 0.2, 0.25, 0.2, stride, std::f64::consts::PI, 0.0, std::f64::consts::PI]).unwrap()
}

/// On flat ground (slope 0) nothing pulls a robot along the ground: gravity is normal to it,
/// and the foot paths (`A·sin(alpha)` along x) move only up and down. SPEC's robots keep their
/// place to rounding whatever the design; the rigid model's mirror-symmetric designs too
/// (asymmetric ones may pitch and walk on their own, which is not drift). On the 25° slope
/// the same robots go downhill.
#[test]
fn a_robot_on_flat_ground_has_no_downhill_drift() {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let flat = Scenario::with_steps(9.81, 60.0, 2000).with_world(WorldField::Slope, 0.0);
    let sloped = flat.with_world(WorldField::Slope, SLOPE_ANGLE_DEG);
    let mut worst: f64 = 0.0;
    for k in 0..6 {
        let design = if k < 2 { symmetric_design([0.03, 0.2][k]) } else { random_design(&mut rng) };
        let d_x = flat.evaluate(&design).terms.d_x;
        worst = worst.max(d_x.abs());
        assert!(d_x.abs() < 1e-9, "SPEC's model, design {k}: drift {d_x} m on flat ground");
    }
    for k in 0..2 {
        let design = symmetric_design([0.03, 0.2][k]);
        let d_x = flat.with_model(Model::Rigid).evaluate(&design).terms.d_x;
        worst = worst.max(d_x.abs());
        assert!(d_x.abs() < 1e-9, "the rigid model, design {k}: drift {d_x} m on flat ground");
        // On SPEC's slope the standing design goes downhill under SPEC's friction.
        if k == 0 {
            let down = sloped.evaluate(&design).terms.d_x;
            assert!(down < -0.01, "SPEC's model on the slope: {down}");
        }
    }
    println!("largest |d_x| on flat ground: {worst:.1e} m");
}

/// The rigid robot's feet held still (A = 0) in a world of slope `slope_deg` and friction
/// coefficient `mu` (gravity 9.81, cap 120 N/kg), over 4 s: the centre of mass's displacement
/// along the slope over the last 2 s, its velocity along the slope at 3 s and at 4 s, and the
/// final tilt `1 - R_zz`.
fn rigid_stand(slope_deg: f64, mu: f64) -> (f64, f64, f64, f64) {
    let scenario = Scenario::with_steps(9.81, 120.0, 1920)
        .with_model(Model::Rigid)
        .with_world(WorldField::Slope, slope_deg)
        .with_world(WorldField::Mu, mu);
    scenario.validate().unwrap();
    let mut theta = symmetric_design(0.03).theta_spec();
    theta[7] = 0.0;
    let world = RigidWorld::of(&scenario);
    let robot = RigidRobot::from_theta_with(&theta, &world.budget, &world.gains());
    let mut states = vec![RigidState::initial(&robot)];
    rollout_with(&robot, &world, states[0], scenario.substeps(), |_, _, _, next| states.push(*next));
    let com = |s: usize| states[s].centre_of_mass(&robot);
    let velocity = |s: usize| {
        let mut p = Vec3f::new(0.0, 0.0, 0.0);
        for j in 0..N_SPHERES {
            p += states[s].vel[j].scale(robot.mass[j]);
        }
        p.x / TOTAL_MASS
    };
    (com(7680).x - com(3840).x, velocity(5760), velocity(7680), 1.0 - rigid::upright(&states[7680].quat))
}

/// The rigid model's ground friction is Coulomb's, regularised at `v_eps = 1e-4 m/s`
/// (docs/RIGID.md §5): a standing robot holds on a slope below `atan(mu)` and slides above it.
/// Holding (`r = tan(alpha)/mu` of 0.6 and 0.8), it creeps at the regularisation's
/// `v_eps·r/sqrt(1 - r²)` at most, about 0.1 mm/s; sliding (`r` of 1.2 and 1.5), every foot
/// is at the cone and the robot accelerates at `g·(sin(alpha) - mu·cos(alpha))` (measured:
/// to 3 digits). The margins are 0.2 in `r` on either side of the cone. What is not tested:
/// beyond about 50° (`mu = 1.2`, 55°) the robot held by its feet tumbles instead of sliding.
#[test]
fn the_steepest_slope_a_rigid_robot_holds_is_atan_mu() {
    for mu in [0.5, 0.9, 1.2] {
        let limit = f64::atan(mu).to_degrees();
        for r in [0.6, 0.8] {
            let slope = (r * mu).atan().to_degrees();
            let (moved, _, _, tilt) = rigid_stand(slope, mu);
            println!("mu {mu} (limit {limit:.1}°), slope {slope:.1}° (r = {r}): held, moved {moved:.2e} m in 2 s, tilt {tilt:.1e}");
            let creep = 1e-4 * r / (1.0 - r * r).sqrt();
            assert!(moved.abs() < 2.0 * (2.0 * creep), "mu {mu}, slope {slope:.1}°: moved {moved} m");
            assert!(tilt < 1e-2, "mu {mu}, slope {slope:.1}°: tilt {tilt}");
        }
        if mu > 1.0 {
            continue;
        }
        for r in [1.2, 1.5] {
            let slope = (r * mu).atan().to_degrees();
            let (moved, v3, v4, tilt) = rigid_stand(slope, mu);
            let alpha = slope.to_radians();
            let expected = -9.81 * (alpha.sin() - mu * alpha.cos());
            let acceleration = v4 - v3;
            println!("mu {mu} (limit {limit:.1}°), slope {slope:.1}° (r = {r}): slid {moved:.3} m in 2 s, {acceleration:.3} m/s² (Coulomb: {expected:.3}), tilt {tilt:.1e}");
            assert!(moved < -0.1, "mu {mu}, slope {slope:.1}°: slid only {moved} m");
            assert!((acceleration - expected).abs() < 0.01 * expected.abs(), "mu {mu}, slope {slope:.1}°: {acceleration} vs {expected}");
            assert!(tilt < 1e-2, "mu {mu}, slope {slope:.1}°: tilt {tilt}");
        }
    }
    // Without friction it slides at g·sin(alpha) on any slope.
    let (_, v3, v4, _) = rigid_stand(10.0, 0.0);
    let expected = -9.81 * 10f64.to_radians().sin();
    assert!(((v4 - v3) - expected).abs() < 0.01 * expected.abs(), "{} vs {expected}", v4 - v3);
}

/// SPEC's friction is viscous below the Coulomb limit (`ft = -vt·m/tau_f`): its robots never
/// hold, they creep at `v = M·g·sin(alpha)·tau_f / sum m_legs` on any slope below the cone
/// (what is true of SPEC's model, tests/physics.rs at SPEC's world) — now at other slopes and
/// budgets; and above the cone (`mu` small) every foot slides and the robot accelerates.
#[test]
fn specs_robots_creep_below_the_cone_as_its_friction_law_allows() {
    for (slope_deg, mu, total_mass, density_ratio) in [(10.0, 0.9, 12.0, 4.5), (25.0, 0.9, 20.0, 2.0), (-15.0, 0.6, 8.0, 4.5)] {
        let scenario = in_world(Scenario::new(3.71, 120.0), (slope_deg, mu, total_mass, density_ratio));
        let mut robot = Robot::<f64>::from_raw_with(&Design::centre().raw, &scenario.bounds, &scenario.budget(), &scenario.gains());
        robot.stride_amplitude = 0.0;
        let sys = System::new(robot, World::of(&scenario));
        let mut q = State::initial(&robot);
        for s in 0..8000 {
            q = substep(&sys, s, &q).0;
        }
        let mut p = 0.0;
        for j in 0..N_SPHERES {
            p += q.vel[j].x * robot.mass[j];
        }
        let leg_mass: f64 = robot.mass[1..].iter().sum();
        let creep = -total_mass * 3.71 * slope_deg.to_radians().sin() * FRICTION_TIME / leg_mass;
        let v = p / total_mass;
        assert!((v - creep).abs() < 1e-3 * creep.abs(), "slope {slope_deg}: {v} vs {creep}");
    }
    // mu = 0.1 < tan(25°): the feet slide at the cone, faster and faster.
    let slide = in_world(Scenario::new(3.71, 120.0), (25.0, 0.1, 12.0, 4.5));
    let e = slide.evaluate(&symmetric_design(0.03));
    let creep = Scenario::new(3.71, 120.0).evaluate(&symmetric_design(0.03));
    assert!(e.terms.d_x < 5.0 * creep.terms.d_x && e.terms.d_x < -1.0, "{} vs {}", e.terms.d_x, creep.terms.d_x);
}

/// SPEC's model: the hand-written gradient against dual numbers over the same forward code
/// (exact to rounding) in worlds other than SPEC's, and against central differences on a
/// smooth case.
#[test]
fn specs_gradient_is_exact_in_other_worlds() {
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    for (k, world) in WORLDS[..5].iter().enumerate() {
        for steps in [150, 600] {
            let design = random_design(&mut rng);
            let scenario =
                in_world(Scenario::with_steps([9.81, 1.62, 3.71, 24.8, 1.35][k], [60.0, 30.0, 120.0, 60.0, 30.0][k], steps), *world);
            assert_spec_gradient_is_dual(&scenario, &design, &format!("world {k}"));
        }
    }
    // Central differences: a short horizon from the initial state on a gentle slope with a
    // light robot.
    let scenario = in_world(Scenario::with_steps(3.71, 120.0, 40), (10.0, 0.6, 8.0, 3.0));
    let design = Design::from_raw([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.3, 0.4, 2.0, 3.5, 0.7]).unwrap();
    central_differences(&scenario, &design);
}

/// The rigid model: the hand-written adjoint against dual numbers and against the taped
/// reverse pass on the same states, in worlds other than SPEC's (both controllers), and
/// against central differences on a smooth case.
#[test]
fn the_rigid_gradient_is_exact_in_other_worlds() {
    let mut rng = ChaCha8Rng::seed_from_u64(24);
    for (k, world) in WORLDS[..5].iter().enumerate() {
        let design = random_design(&mut rng);
        let mut scenario =
            in_world(Scenario::with_steps([9.81, 1.62, 3.71, 6.5, 1.35][k], [60.0, 30.0, 120.0, 60.0, 30.0][k], 200), *world)
                .with_model(Model::Rigid);
        if k % 2 == 1 {
            scenario = scenario.with_controller(Controller::Posture);
        }
        let (terms, _) = scenario.loss_and_gradient(&design);
        assert_eq!(rigid::loss_of_raw(&design.raw, &scenario).to_bits(), terms.loss(&scenario.loss_weights()).to_bits(), "same loss");
        assert_rigid_gradient_is_dual_and_tape(&scenario, &design, &format!("world {k}"));
    }
    let scenario = in_world(Scenario::with_steps(3.71, 120.0, 60), (10.0, 0.6, 8.0, 3.0)).with_model(Model::Rigid);
    let design = Design::from_raw([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.3, 0.4, 2.0, 3.5, 0.7]).unwrap();
    central_differences(&scenario, &design);
}

/// `simulate` and `grad` take the world's flags and give the library's numbers; SPEC's world
/// leaves the JSON as it was; a value out of range is one line naming the flag, exit code 2.
#[test]
fn the_command_line_takes_the_world() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("d.json");
    std::fs::write(&file, r#"{"raw": [0,0,0,0,0,0,0,0,3.141592653589793,3.141592653589793,0]}"#).unwrap();
    let file = file.to_str().unwrap();
    let base = ["--design", file, "--gravity", "europa", "--force-cap", "60", "--steps", "50", "--json"];
    let world = ["--slope", "12", "--mu", "0.6", "--total-mass", "20", "--density-ratio", "2"];
    for model in ["spec", "rigid"] {
        let scenario = in_world(Scenario::with_steps(1.315, 60.0, 50), (12.0, 0.6, 20.0, 2.0)).with_model(model.parse().unwrap());
        let (want, grad) = scenario.evaluate_with_gradient(&Design::centre());
        for engine in ["lanes", "scalar"] {
            let out = spheropod(&[&["grad"], &base[..], &world[..], &["--model", model, "--engine", engine]].concat());
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            assert_eq!(
                (v["slope_deg"].as_f64(), v["mu"].as_f64(), v["total_mass"].as_f64(), v["density_ratio"].as_f64()),
                (Some(12.0), Some(0.6), Some(20.0), Some(2.0))
            );
            assert_eq!(v["loss"].as_f64().unwrap().to_bits(), want.loss.to_bits(), "{model} {engine}");
            assert_eq!(v["grad_raw"][3].as_f64().unwrap().to_bits(), grad.raw[3].to_bits());
        }
        let out = spheropod(&[&["simulate"], &base[..], &["--model", model, "--slope", "25", "--mu", "0.9"]].concat());
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        for field in WorldField::ALL {
            assert!(v.get(field.key()).is_none(), "SPEC's {field} given explicitly stays out of the JSON");
        }
    }
    let table = spheropod(&["simulate", "--design", file, "--gravity", "moon", "--force-cap", "60", "--steps", "5", "--slope", "0"]);
    assert!(String::from_utf8_lossy(&table.stdout).lines().next().unwrap().contains("slope_deg 0 (not SPEC's)"));
    for (flag, value, words) in [
        ("--slope", "90", "slope must be a finite angle in degrees strictly between -90 and 90, got 90"),
        ("--slope", "NaN", "slope must be a finite angle"),
        ("--mu", "-0.5", "friction coefficient mu must be a finite number from 0 to 10, got -0.5"),
        ("--total-mass", "0", "total mass must be a finite number of kg from 0.001 to 1000"),
        ("--density-ratio", "lots", "density ratio must be a number, got 'lots'"),
        ("--total-mass", "5e-324", "total mass must be a finite number of kg from 0.001 to 1000, got 5e-324"),
        ("--density-ratio", "1e-300", "density ratio must be a finite number from 0.001 to 1000, got 1e-300"),
    ] {
        for command in ["simulate", "grad", "optimize", "study", "league", "animate"] {
            let mut args = vec![command, flag, value];
            if command != "study" && command != "league" {
                args.extend(["--gravity", "moon", "--force-cap", "60"]);
            }
            let out = spheropod(&args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{command} {flag} {value}: {err}");
            assert_eq!(err.trim().lines().count(), 1, "{err}");
            assert!(err.contains(&format!("'{value}' for '{flag} <")) && err.contains(words), "{command}: {err}");
        }
    }
}

/// A study configuration records the world (absent at SPEC's, so an old one reads as SPEC's
/// world), a trial runs in it, and a store of one world refuses to resume as another.
#[test]
fn a_study_records_its_world_and_refuses_to_resume_in_another() {
    use spheropod::optimize::trial::TrialSpec;
    use spheropod::study::store::Store;
    use spheropod::study::{Overrides, StudyConfig};
    let spec = StudyConfig::resolve(None, &Overrides::default()).unwrap();
    let text = spec.to_toml();
    for field in WorldField::ALL {
        assert_eq!(spec.trial.world(field), field.spec());
        assert!(!text.lines().any(|l| l.starts_with(&format!("{} =", field.key()))), "SPEC's {field} stays out of the text");
    }
    let toml = "slope_deg = 12.0\nmu = 0.6\ntotal_mass = 20.0\ndensity_ratio = 2.0\n";
    let c = StudyConfig::resolve(Some(toml), &Overrides::default()).unwrap();
    assert_eq!((c.trial.slope_deg, c.trial.mu, c.trial.total_mass, c.trial.density_ratio), (12.0, 0.6, 20.0, 2.0));
    assert_eq!(StudyConfig::resolve(Some(&c.to_toml()), &Overrides::default()).unwrap(), c);
    assert_eq!(spec.first_difference(&c).unwrap().0, "density_ratio");
    let trial = TrialSpec { environment: "Mars".into(), gravity: 3.71, force_cap: 60.0, seed: 0 };
    let s = trial.scenario(&c.trial_settings());
    assert_eq!((s.slope_deg, s.mu, s.total_mass, s.density_ratio), (12.0, 0.6, 20.0, 2.0));
    assert!(trial.scenario(&spec.trial_settings()).has_spec_world());
    let e = StudyConfig::resolve(Some("slope_deg = 95.0\n"), &Overrides::default()).unwrap_err().to_string();
    assert!(e.contains("slope_deg must be a finite angle") && !e.contains('\n'), "{e}");
    let e = StudyConfig::resolve(None, &Overrides::default().with("mu", -1.0)).unwrap_err().to_string();
    assert!(e.contains("mu must be a finite number from 0 to 10"), "{e}");

    // A small study in a world of 20 kg on 12°, then resumed.
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("w.sqlite");
    let db = db.to_str().unwrap();
    let study = |extra: &[&str]| {
        let base = [
            "study",
            "--db",
            db,
            "--envs",
            "moon",
            "--caps",
            "60",
            "--seeds",
            "1",
            "--optimizer",
            "adam",
            "--iters",
            "2",
            "--steps",
            "20",
            "--jobs",
            "1",
        ];
        spheropod(&[&base[..], extra].concat())
    };
    let out = study(&["--slope", "12", "--total-mass", "20"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let store = Store::open_read_only(std::path::Path::new(db)).unwrap();
    assert_eq!((store.config().trial.slope_deg, store.config().trial.total_mass), (12.0, 20.0));
    let records = store.records().unwrap();
    assert_eq!(records.len(), 1);
    let r = &records[0];
    assert!((r.masses.iter().sum::<f64>() - 20.0).abs() < 1e-12);
    assert_eq!(r.body_mass_fraction(), r.masses[0] / 20.0);
    let scenario = in_world(Scenario::with_steps(1.62, 60.0, 20), (12.0, 0.9, 20.0, 4.5));
    assert_eq!(scenario.evaluate(&Design::from_raw(r.design_raw).unwrap()).loss.to_bits(), r.final_loss.to_bits());
    drop(store);
    assert!(study(&["--slope", "12", "--total-mass", "20"]).status.success(), "the same world resumes");
    let out = study(&[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("slope_deg") || err.contains("total_mass"), "{err}");
}

/// `grad_world` (`dL/dg`, `dL/d(slope_deg)`, `dL/dmu`) by dual numbers over the forward code,
/// against central differences of the engines' loss, under both models, in SPEC's world and
/// others; its loss is the engines' to rounding.
#[test]
fn the_world_gradient_matches_central_differences() {
    use spheropod::sim::world_gradient;
    let design = Design::from_raw([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.3, 0.4, 2.0, 3.5, 0.7]).unwrap();
    // Short horizons from the initial state, where the loss is smooth in the world; a low mu
    // so that feet reach the Coulomb limit and the loss depends on mu.
    let mut nonzero_mu = 0;
    for (model, steps) in [(Model::Spec, 60), (Model::Rigid, 60)] {
        for world in [(25.0, 0.9, 12.0, 4.5), (10.0, 0.15, 8.0, 3.0), (-5.0, 0.3, 20.0, 4.5)] {
            let scenario = in_world(Scenario::with_steps(3.71, 120.0, steps), world).with_model(model);
            let (loss, w) = world_gradient(&design, &scenario);
            let engines = scenario.evaluate(&design).loss;
            // num-dual divides by a reciprocal: the real parts may differ in the last bits.
            assert!((loss - engines).abs() <= 1e-12 * engines.abs().max(1.0), "{model}: {loss} vs {engines}");
            let fd = |field: WorldField, e: f64| {
                let at = |x: f64| scenario.with_world(field, x).evaluate(&design).loss;
                (at(scenario.world(field) + e) - at(scenario.world(field) - e)) / (2.0 * e)
            };
            let fd_g = {
                let at = |g: f64| Scenario { gravity: g, ..scenario }.evaluate(&design).loss;
                (at(scenario.gravity + 1e-6) - at(scenario.gravity - 1e-6)) / 2e-6
            };
            for (name, exact, approx) in [
                ("gravity", w.gravity, fd_g),
                ("slope_deg", w.slope_deg, fd(WorldField::Slope, 1e-5)),
                ("mu", w.mu, fd(WorldField::Mu, 1e-6)),
            ] {
                println!("{model} {world:?}: dL/d{name} {exact:.6e} (central differences {approx:.6e})");
                assert!((exact - approx).abs() <= 1e-5 * approx.abs() + 1e-9, "{model} {world:?}: dL/d{name} {exact} vs {approx}");
            }
            nonzero_mu += usize::from(w.mu.abs() > 1e-6);
            assert!(w.gravity != 0.0 && w.slope_deg != 0.0);
        }
    }
    assert!(nonzero_mu >= 2, "the friction coefficient matters in some of the cases");
}

/// `grad --json` reports `grad_world` beside `grad_raw`: the library's numbers, bit for bit.
#[test]
fn grad_json_reports_the_world_gradient() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("d.json");
    std::fs::write(&file, r#"{"raw": [0,0,0,0,0,0,0,0,3.141592653589793,3.141592653589793,0]}"#).unwrap();
    for (model, extra) in [("spec", &[][..]), ("rigid", &["--slope", "12", "--mu", "0.6"][..])] {
        let args = [
            "grad",
            "--design",
            file.to_str().unwrap(),
            "--gravity",
            "mars",
            "--force-cap",
            "60",
            "--steps",
            "80",
            "--json",
            "--model",
            model,
        ];
        let out = spheropod(&[&args[..], extra].concat());
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let mut scenario = Scenario::with_steps(3.71, 60.0, 80).with_model(model.parse().unwrap());
        if model == "rigid" {
            scenario = scenario.with_world(WorldField::Slope, 12.0).with_world(WorldField::Mu, 0.6);
        }
        let (_, w) = spheropod::sim::world_gradient(&Design::centre(), &scenario);
        for (key, want) in [("gravity", w.gravity), ("slope_deg", w.slope_deg), ("mu", w.mu)] {
            assert_eq!(v["grad_world"][key].as_f64().unwrap().to_bits(), want.to_bits(), "{model}: {key}");
        }
        assert!(v["grad_raw"].is_array());
    }
}

/// A scenario with the robot's gains: `Kp` (N/m), `Kd` (N·s/m), `h_ref` (m).
fn with_gains(s: Scenario, (kp, kd, h_ref): (f64, f64, f64)) -> Scenario {
    s.with_world(WorldField::Kp, kp).with_world(WorldField::Kd, kd).with_world(WorldField::HRef, h_ref)
}

/// Gains other than SPEC's, each field changed in one of them at least; the last is SPEC's.
const GAINS: [(f64, f64, f64); 5] =
    [(2000.0, 80.0, 0.3), (800.0, 200.0, 0.4), (1500.0, 0.0, 0.34), (1500.0, 120.0, 0.25), (1500.0, 120.0, 0.34)];

/// The lanes give the scalar engine's bits with any gains (batches mixing them, with other
/// worlds, both models, both controllers); each of `kp`, `kd`, `h_ref` changes the loss.
#[test]
fn the_lanes_equal_the_scalar_engine_with_any_gains() {
    let cases = mixed_cases(21, GAINS.len(), 5, |k, n, s| with_gains(in_world(s, WORLDS[(k + n) % 6]), GAINS[k]));
    assert_lanes_equal_scalar(&cases);
    let d = Design::centre();
    for model in [Model::Spec, Model::Rigid] {
        let spec = Scenario::with_steps(3.71, 60.0, 60).with_model(model);
        let (loss, grad) = spec.loss_and_gradient(&d);
        for (field, value) in [(WorldField::Kp, 2000.0), (WorldField::Kd, 80.0), (WorldField::HRef, 0.3)] {
            let (l, g) = spec.with_world(field, value).loss_and_gradient(&d);
            assert_ne!(l.loss(&LossWeights::SPEC), loss.loss(&LossWeights::SPEC), "{model}: {field} changes nothing");
            assert_ne!(g.raw, grad.raw, "{model}: {field} leaves the gradient");
        }
    }
}

/// The hand-written gradient with other gains: SPEC's against dual numbers, the rigid model's
/// against dual numbers and the taped reverse pass; both against central differences.
#[test]
fn the_gradient_is_exact_with_any_gains() {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    for (k, gains) in GAINS[..4].iter().enumerate() {
        let design = random_design(&mut rng);
        let spec = with_gains(in_world(Scenario::with_steps([9.81, 1.62, 3.71, 1.35][k], 60.0, 300), WORLDS[k]), *gains);
        assert_spec_gradient_is_dual(&spec, &design, &format!("spec gains {k}"));
        let mut scenario = Scenario { steps: 200, ..spec.with_model(Model::Rigid) };
        if k % 2 == 1 {
            scenario = scenario.with_controller(Controller::Posture);
        }
        let world = RigidWorld::of(&scenario);
        assert_eq!((world.kp, world.kd, world.h_ref), *gains);
        assert_rigid_gradient_is_dual_and_tape(&scenario, &design, &format!("rigid gains {k}"));
    }
    let design = Design::from_raw([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.3, 0.4, 2.0, 3.5, 0.7]).unwrap();
    let s = with_gains(Scenario::with_steps(3.71, 120.0, 40), (2000.0, 80.0, 0.3));
    central_differences(&s, &design);
    central_differences(&Scenario { steps: 60, ..s.with_model(Model::Rigid) }, &design);
}

/// `kp`, `kd`, `h_ref` are bounded with one line naming each, on the command line, in the
/// scenario and in the trial settings; they reach the JSON and a study's configuration.
#[test]
fn the_gains_are_bounded_and_reach_the_command_line_and_the_study() {
    let s = Scenario::with_steps(3.71, 60.0, 10);
    for (field, value, words) in [
        (WorldField::Kp, 0.0, "position gain kp must be a positive finite number of N/m, at most 1000000, got 0"),
        (WorldField::Kp, f64::NAN, "position gain kp must be a positive finite number of N/m, at most 1000000, got NaN"),
        (WorldField::Kd, -1.0, "velocity gain kd must be a finite number of N·s/m from 0 to 100000, got -1"),
        (WorldField::HRef, 0.0, "reference height h_ref must be a positive finite number of m, at most 10, got 0"),
        (WorldField::HRef, 11.0, "reference height h_ref must be a positive finite number of m, at most 10, got 11"),
    ] {
        assert_eq!(s.with_world(field, value).validate().unwrap_err().to_string(), words);
        let e = spheropod::optimize::TrialSettings::default().with_world(field, value).validate().unwrap_err();
        assert_eq!(e.field(), field.key());
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("d.json");
    std::fs::write(&file, r#"{"raw": [0,0,0,0,0,0,0,0,3.141592653589793,3.141592653589793,0]}"#).unwrap();
    let file = file.to_str().unwrap();
    let base = ["--design", file, "--gravity", "moon", "--force-cap", "60", "--steps", "50", "--json"];
    for model in ["spec", "rigid"] {
        let scenario = with_gains(Scenario::with_steps(1.62, 60.0, 50), (2000.0, 80.0, 0.3)).with_model(model.parse().unwrap());
        let want = scenario.evaluate(&Design::centre()).loss;
        for engine in ["lanes", "scalar"] {
            let out = spheropod(
                &[&["grad"], &base[..], &["--kp", "2000", "--kd", "80", "--h-ref", "0.3", "--model", model, "--engine", engine]].concat(),
            );
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            assert_eq!((v["kp"].as_f64(), v["kd"].as_f64(), v["h_ref"].as_f64()), (Some(2000.0), Some(80.0), Some(0.3)));
            assert_eq!(v["loss"].as_f64().unwrap().to_bits(), want.to_bits(), "{model} {engine}");
        }
    }
    for (flag, value) in [("--kp", "-5"), ("--kd", "nan"), ("--h-ref", "0")] {
        for command in ["simulate", "grad", "optimize", "study", "league", "animate"] {
            let mut args = vec![command, flag, value];
            if command != "study" && command != "league" {
                args.extend(["--gravity", "moon", "--force-cap", "60"]);
            }
            let out = spheropod(&args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{command} {flag} {value}: {err}");
            assert_eq!(err.trim().lines().count(), 1, "{err}");
            assert!(err.contains(&format!("'{value}' for '{flag} <")), "{command}: {err}");
        }
    }
    use spheropod::study::{Overrides, StudyConfig};
    let c = StudyConfig::resolve(Some("kp = 2000.0\nkd = 80.0\nh_ref = 0.3\n"), &Overrides::default()).unwrap();
    assert_eq!((c.trial.kp, c.trial.kd, c.trial.h_ref), (2000.0, 80.0, 0.3));
    assert_eq!(StudyConfig::resolve(Some(&c.to_toml()), &Overrides::default()).unwrap(), c);
    let spec = StudyConfig::resolve(None, &Overrides::default()).unwrap();
    assert_eq!((spec.trial.kp, spec.trial.kd, spec.trial.h_ref), (KP, KD, H_REF), "an old configuration reads as SPEC's gains");
    let e = StudyConfig::resolve(Some("kd = -1.0\n"), &Overrides::default()).unwrap_err().to_string();
    assert!(e.contains("kd must be a finite number") && !e.contains('\n'), "{e}");
}

/// A scenario with the ground's contact stiffness `K_c` (1/s²) and damping `D_c` (1/(s·m)),
/// the CPG's frequency (Hz) and the loss's four weights.
fn with_phys(s: Scenario, p: [f64; 7]) -> Scenario {
    const FIELDS: [WorldField; 7] = [
        WorldField::ContactStiffness,
        WorldField::ContactDamping,
        WorldField::CpgFrequency,
        WorldField::WeightHeight,
        WorldField::WeightPosture,
        WorldField::WeightBounce,
        WorldField::WeightEnergy,
    ];
    FIELDS.into_iter().zip(p).fold(s, |s, (f, v)| s.with_world(f, v))
}

/// Grounds, clocks and weights other than SPEC's, each field changed in one of them at least;
/// the last is SPEC's.
const PHYS: [[f64; 7]; 5] = [
    [60_000.0, 100_000.0, 2.0, 0.5, 0.2, 0.05, 0.01],
    [20_000.0, 300_000.0, 1.5, 0.3, 0.4, 0.10, 0.005],
    [CONTACT_STIFFNESS, 0.0, 1.1, 0.0, 1.0, 0.3, 0.0],
    [CONTACT_STIFFNESS, CONTACT_DAMPING, 3.0, 0.3, 0.4, 0.10, 0.005],
    [CONTACT_STIFFNESS, CONTACT_DAMPING, 1.5, 0.3, 0.4, 0.10, 0.005],
];

/// The lanes give the scalar engine's bits with any ground, CPG frequency and loss weights
/// (batches mixing them, with other worlds and gains, both models, both controllers); each of
/// the seven fields changes the loss and the gradient under both models.
#[test]
fn the_lanes_equal_the_scalar_engine_with_any_ground_clock_and_weights() {
    let cases =
        mixed_cases(31, PHYS.len(), 5, |k, n, s| with_phys(with_gains(in_world(s, WORLDS[(k + n) % 6]), GAINS[(k + 2 * n) % 5]), PHYS[k]));
    assert_lanes_equal_scalar(&cases);
    let d = Design::centre();
    for model in [Model::Spec, Model::Rigid] {
        let spec = Scenario::with_steps(3.71, 60.0, 60).with_model(model);
        let (terms, grad) = spec.loss_and_gradient(&d);
        let loss = terms.loss(&LossWeights::SPEC);
        assert_eq!(loss.to_bits(), spec.evaluate(&d).loss.to_bits());
        for (field, value) in [
            (WorldField::ContactStiffness, 60_000.0),
            (WorldField::ContactDamping, 100_000.0),
            (WorldField::CpgFrequency, 2.0),
            (WorldField::WeightHeight, 0.5),
            (WorldField::WeightPosture, 0.2),
            (WorldField::WeightBounce, 0.05),
            (WorldField::WeightEnergy, 0.01),
        ] {
            let s = spec.with_world(field, value);
            let (t, g) = s.loss_and_gradient(&d);
            let l = t.loss(&s.loss_weights());
            assert_eq!(l.to_bits(), s.evaluate(&d).loss.to_bits(), "{model}: {field}: the evaluation weighs with the scenario's weights");
            assert_ne!(l, loss, "{model}: {field} changes nothing");
            assert_ne!(g.raw, grad.raw, "{model}: {field} leaves the gradient");
        }
    }
}

/// The hand-written gradient with another ground, CPG frequency and loss weights: SPEC's
/// against dual numbers, the rigid model's against dual numbers and the taped reverse pass;
/// both against central differences.
#[test]
fn the_gradient_is_exact_with_any_ground_clock_and_weights() {
    let mut rng = ChaCha8Rng::seed_from_u64(32);
    for (k, phys) in PHYS[..4].iter().enumerate() {
        let design = random_design(&mut rng);
        let spec = with_phys(in_world(Scenario::with_steps([9.81, 1.62, 3.71, 1.35][k], 60.0, 300), WORLDS[k]), *phys);
        assert_spec_gradient_is_dual(&spec, &design, &format!("spec phys {k}"));
        let mut scenario = Scenario { steps: 200, ..spec.with_model(Model::Rigid) };
        if k % 2 == 1 {
            scenario = scenario.with_controller(Controller::Posture);
        }
        let (terms, _) = scenario.loss_and_gradient(&design);
        assert_eq!(rigid::loss_of_raw(&design.raw, &scenario).to_bits(), terms.loss(&scenario.loss_weights()).to_bits());
        let world = RigidWorld::of(&scenario);
        assert_eq!((world.ground_stiffness, world.ground_damping, world.cpg_frequency), (phys[0], phys[1], phys[2]));
        assert_eq!(world.weights, scenario.loss_weights());
        assert_eq!(world.pair_damping, CONTACT_DAMPING, "the sphere–sphere contacts keep SPEC's damping");
        assert_rigid_gradient_is_dual_and_tape(&scenario, &design, &format!("rigid phys {k}"));
    }
    let design = Design::from_raw([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.3, 0.4, 2.0, 3.5, 0.7]).unwrap();
    let s = with_phys(Scenario::with_steps(3.71, 120.0, 40), PHYS[0]);
    central_differences(&s, &design);
    central_differences(&Scenario { steps: 60, ..s.with_model(Model::Rigid) }, &design);
    let s = with_phys(Scenario::with_steps(3.71, 120.0, 40), PHYS[2]);
    central_differences(&s, &design);
    central_differences(&Scenario { steps: 60, ..s.with_model(Model::Rigid) }, &design);
}

/// The seven fields are bounded with one line naming each, in the scenario and in the trial
/// settings and on every simulating command; they reach the JSON and a study's configuration.
#[test]
fn the_ground_clock_and_weights_are_bounded_and_reach_the_command_line_and_the_study() {
    let s = Scenario::with_steps(3.71, 60.0, 10);
    for (field, value, words) in [
        (WorldField::ContactStiffness, 0.0, "contact stiffness must be a positive finite number of 1/s², at most 1000000, got 0"),
        (WorldField::ContactStiffness, 1.5e6, "contact stiffness must be a positive finite number of 1/s², at most 1000000, got 1500000"),
        (WorldField::ContactDamping, -1.0, "contact damping must be a finite number of 1/(s·m) from 0 to 1000000, got -1"),
        (WorldField::CpgFrequency, 0.0, "CPG frequency must be a positive finite number of Hz, at most 50, got 0"),
        (WorldField::CpgFrequency, f64::NAN, "CPG frequency must be a positive finite number of Hz, at most 50, got NaN"),
        (WorldField::WeightHeight, -0.1, "height weight must be a finite number from 0 to 1000, got -0.1"),
        (WorldField::WeightPosture, f64::INFINITY, "posture weight must be a finite number from 0 to 1000, got inf"),
        (WorldField::WeightBounce, 1001.0, "bounce weight must be a finite number from 0 to 1000, got 1001"),
        (WorldField::WeightEnergy, -1.0, "energy weight must be a finite number from 0 to 1000, got -1"),
    ] {
        assert_eq!(s.with_world(field, value).validate().unwrap_err().to_string(), words);
        let e = spheropod::optimize::TrialSettings::default().with_world(field, value).validate().unwrap_err();
        assert_eq!(e.field(), field.key());
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("d.json");
    std::fs::write(&file, r#"{"raw": [0,0,0,0,0,0,0,0,3.141592653589793,3.141592653589793,0]}"#).unwrap();
    let file = file.to_str().unwrap();
    let base = ["--design", file, "--gravity", "moon", "--force-cap", "60", "--steps", "50", "--json"];
    let flags = [
        "--contact-stiffness",
        "60000",
        "--contact-damping",
        "100000",
        "--cpg-frequency",
        "2",
        "--weight-height",
        "0.5",
        "--weight-posture",
        "0.2",
        "--weight-bounce",
        "0.05",
        "--weight-energy",
        "0.01",
    ];
    let keys =
        ["contact_stiffness", "contact_damping", "cpg_frequency", "weight_height", "weight_posture", "weight_bounce", "weight_energy"];
    for model in ["spec", "rigid"] {
        let scenario = with_phys(Scenario::with_steps(1.62, 60.0, 50), PHYS[0]).with_model(model.parse().unwrap());
        let want = scenario.evaluate(&Design::centre()).loss;
        for engine in ["lanes", "scalar"] {
            let out = spheropod(&[&["grad"], &base[..], &flags[..], &["--model", model, "--engine", engine]].concat());
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            for (key, value) in keys.iter().zip(PHYS[0]) {
                assert_eq!(v[key].as_f64(), Some(value), "{key}");
            }
            assert_eq!(v["loss"].as_f64().unwrap().to_bits(), want.to_bits(), "{model} {engine}");
        }
    }
    for (flag, value) in [
        ("--contact-stiffness", "0"),
        ("--contact-damping", "-5"),
        ("--cpg-frequency", "51"),
        ("--weight-height", "nan"),
        ("--weight-posture", "-1"),
        ("--weight-bounce", "1e9"),
        ("--weight-energy", "-0.5"),
    ] {
        for command in ["simulate", "grad", "optimize", "study", "league", "animate"] {
            let mut args = vec![command, flag, value];
            if command != "study" && command != "league" {
                args.extend(["--gravity", "moon", "--force-cap", "60"]);
            }
            let out = spheropod(&args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{command} {flag} {value}: {err}");
            assert_eq!(err.trim().lines().count(), 1, "{err}");
            assert!(err.contains(&format!("'{value}' for '{flag} <")), "{command}: {err}");
        }
    }
    use spheropod::study::{Overrides, StudyConfig};
    let text: String = keys.iter().zip(PHYS[0]).map(|(k, v)| format!("{k} = {v:?}\n")).collect();
    let c = StudyConfig::resolve(Some(&text), &Overrides::default()).unwrap();
    let t = &c.trial;
    assert_eq!(
        [t.contact_stiffness, t.contact_damping, t.cpg_frequency, t.weight_height, t.weight_posture, t.weight_bounce, t.weight_energy],
        PHYS[0]
    );
    assert_eq!(StudyConfig::resolve(Some(&c.to_toml()), &Overrides::default()).unwrap(), c);
    let spec = StudyConfig::resolve(None, &Overrides::default()).unwrap();
    let t = &spec.trial;
    assert_eq!(
        [t.contact_stiffness, t.contact_damping, t.cpg_frequency, t.weight_height, t.weight_posture, t.weight_bounce, t.weight_energy],
        PHYS[4],
        "an old configuration reads as SPEC's"
    );
    assert!(!spec.to_toml().contains("cpg_frequency") && !spec.to_toml().contains("weight_"));
    let e = StudyConfig::resolve(Some("cpg_frequency = 0.0\n"), &Overrides::default()).unwrap_err().to_string();
    assert!(e.contains("cpg_frequency must be a positive finite number") && !e.contains('\n'), "{e}");
}

#[test]
fn a_run_whose_numbers_are_not_finite_is_refused_naming_the_design_and_the_number() {
    // Issue 35: inside the bounds, Earth at 30 N/kg with `--h-ref 0.1 --contact-stiffness 5228`
    // makes the explicit step unstable for the centre design: `grad` printed a gradient of
    // `null`s (NaN) beside a finite loss, with exit 0.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("d.json");
    std::fs::write(&file, r#"{"raw": [0,0,0,0,0,0,0,0,0,0,0]}"#).unwrap();
    let file = file.to_str().unwrap();
    let world = ["--design", file, "--gravity", "earth", "--force-cap", "30", "--h-ref", "0.1", "--contact-stiffness", "5228"];
    for engine in ["lanes", "scalar"] {
        for output in [&["--json"][..], &[]] {
            let out = spheropod(&[&["grad"], &world[..], &["--engine", engine], output].concat());
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{engine} {output:?}: {stderr}");
            assert!(out.stdout.is_empty(), "nothing is printed: {}", String::from_utf8_lossy(&out.stdout));
            assert_eq!(stderr.lines().count(), 1, "{stderr}");
            assert!(
                stderr.starts_with("error: design 0: dL/du[0] (r_FL) is NaN: the explicit step is unstable for this design in this world"),
                "{stderr}"
            );
        }
    }
    // Its forward pass is finite, and `simulate` prints it; a finite gradient still prints.
    assert!(spheropod(&[&["simulate"], &world[..]].concat()).status.success());
    let stable = ["--design", file, "--gravity", "earth", "--force-cap", "30", "--steps", "60", "--json"];
    let out = spheropod(&[&["grad"], &stable[..]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}
