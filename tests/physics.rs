//! The physics by invariants: the mass budget, the force cap, a free fall against its closed
//! form, a robot whose legs are held still creeping down the slope exactly as SPEC's
//! regularised friction allows, and the loss terms recomputed by hand from a trajectory.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spheropod::math::Vec3f;
use spheropod::model::constants::*;
use spheropod::model::Design;
use spheropod::sim::spec::robot::Robot;
use spheropod::sim::spec::rollout::{rollout, Each};
use spheropod::sim::spec::substep::{substep, State, SubstepRecord, System, World};
use spheropod::sim::Scenario;

fn random_design(rng: &mut ChaCha8Rng) -> Design {
    let raw = std::array::from_fn(|j| if j < 8 { rng.random_range(-2.0..2.0) } else { rng.random_range(0.0..6.3) });
    Design::from_raw(raw).unwrap()
}

fn centre_of_mass(robot: &Robot<f64>, q: &State<f64>) -> Vec3f {
    q.centre_of_mass(robot)
}

#[test]
fn masses_sum_to_twelve_kilograms_for_any_design() {
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    for _ in 0..1000 {
        let robot = Robot::<f64>::from_raw(&random_design(&mut rng).raw);
        let sum: f64 = robot.mass.iter().sum();
        assert!((sum - TOTAL_MASS).abs() < 1e-12, "{sum}");
        assert!(robot.mass.iter().all(|&m| m > 0.0));
    }
}

#[test]
fn the_force_cap_is_never_exceeded_over_whole_trajectories() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..8 {
        let design = random_design(&mut rng);
        let robot = Robot::<f64>::from_raw(&design.raw);
        for (gravity, force_cap) in [(1.62, 30.0), (9.81, 30.0), (9.81, 120.0)] {
            let mut worst: f64 = 0.0;
            let mut capped = 0usize;
            let scenario = Scenario::with_steps(gravity, force_cap, 2000);
            rollout(
                &System::new(robot, World::of(&scenario)),
                scenario.substeps(),
                &mut Each(|_, _: &State<f64>, rec: &SubstepRecord<f64>, _: &State<f64>| {
                    for (i, a) in rec.actuator.iter().enumerate() {
                        let ratio = a.force.norm() / (force_cap * robot.mass[1 + i]);
                        worst = worst.max(ratio);
                        capped += a.capped as usize;
                    }
                }),
            );
            assert!(worst <= 1.0 + 1e-12, "|F|/cap reached {worst}");
            if force_cap == 30.0 {
                assert!(capped > 0, "a tight cap should bind somewhere");
            }
        }
    }
}

#[test]
fn free_fall_matches_the_closed_form() {
    // Far above the ground the spheres feel only gravity and the internal actuators, so the
    // centre of mass falls exactly as semi-implicit Euler integrates g_vec:
    // v_n = n·h·g_vec, p_n = p_0 + h²·g_vec·n(n+1)/2, within h·|g|·t of p_0 + g_vec·t²/2.
    let robot = Robot::<f64>::from_raw(&Design::centre().raw);
    for gravity in [1.35, 9.81] {
        let world = World::new(gravity, 60.0);
        let sys = System::new(robot, world);
        let mut q = State::initial(&robot);
        for p in q.pos.iter_mut() {
            p.z += 200.0;
        }
        let c0 = centre_of_mass(&robot, &q);
        let g = gravity_vector(gravity);
        let n = 8000;
        for s in 0..n {
            let (next, rec) = substep(&sys, s, &q);
            assert!(rec.contact.iter().all(|c| !c.active));
            q = next;
        }
        let c = centre_of_mass(&robot, &q);
        let nf = n as f64;
        let discrete = c0 + g.scale(H * H * nf * (nf + 1.0) / 2.0);
        assert!((c - discrete).norm() < 1e-9 * (1.0 + discrete.norm()), "{c:?} vs {discrete:?}");
        let t = nf * H;
        let continuous = c0 + g.scale(t * t / 2.0);
        assert!((c - continuous).norm() <= H * gravity * t * 0.5 * (1.0 + 1e-9));
        let mut momentum = Vec3f::new(0.0, 0.0, 0.0);
        for j in 0..N_SPHERES {
            momentum += q.vel[j].scale(robot.mass[j]);
        }
        let expected = g.scale(TOTAL_MASS * t);
        assert!((momentum - expected).norm() < 1e-9 * expected.norm());
    }
}

#[test]
fn a_robot_with_legs_held_still_creeps_down_the_slope_as_the_friction_law_allows() {
    // With no stride (A = 0) the feet stand still relative to the body. SPEC's friction is
    // viscous below the Coulomb limit, ft = -vt·m_i/tau_f, so on a 25° slope (tan 25° < mu)
    // the robot does not stick but creeps at the speed where the legs' friction balances the
    // whole robot's weight along the slope:  v = M·g·sin(alpha)·tau_f / sum_i m_i.
    let light_legs = Design::from_theta_spec([0.08, 0.15, 0.12, 0.2, 0.25, 0.3, 0.2, 0.1, 0.0, 0.0, 0.0]).unwrap();
    let cases = [
        (9.81, Design::centre(), FRICTION_TIME),
        (1.62, Design::centre(), FRICTION_TIME),
        (3.71, light_legs, FRICTION_TIME),
        // The `--friction-time` alternative: the creep shrinks in proportion to tau_f.
        (9.81, Design::centre(), H),
        (3.71, light_legs, H),
    ];
    for (gravity, design, friction_time) in cases {
        let mut robot = Robot::<f64>::from_raw(&design.raw);
        robot.stride_amplitude = 0.0;
        let scenario = Scenario::new(gravity, 120.0).with_friction_time(friction_time);
        let world = World::of(&scenario);
        let sys = System::new(robot, world);
        let mut q = State::initial(&robot);
        let leg_mass: f64 = robot.mass[1..].iter().sum();
        let creep = -TOTAL_MASS * gravity * SLOPE_ANGLE.sin() * friction_time / leg_mass;
        let mut body_heights = Vec::new();
        for s in 0..8000 {
            let (next, rec) = substep(&sys, s, &q);
            if s > 4000 {
                for i in 0..N_LEGS {
                    assert!(rec.contact[1 + i].active, "every foot stays on the ground");
                }
                assert!(!rec.contact[BODY].active);
                body_heights.push(next.pos[BODY].z);
            }
            q = next;
        }
        let mut momentum = Vec3f::new(0.0, 0.0, 0.0);
        for j in 0..N_SPHERES {
            momentum += q.vel[j].scale(robot.mass[j]);
        }
        let v = momentum.scale(1.0 / TOTAL_MASS);
        // At tau_f = h the viscous step removes the tangential velocity within one substep and
        // the discrete steady state sits a fraction of a percent from the continuous one.
        let tolerance = if friction_time == FRICTION_TIME { 1e-3 } else { 1e-2 };
        assert!(
            (v.x - creep).abs() < tolerance * creep.abs(),
            "g = {gravity}, tau_f = {friction_time}: creep {} vs closed form {creep}",
            v.x
        );
        assert!(v.y.abs() < 1e-9 && v.z.abs() < 1e-6, "{v:?}");
        let (lo, hi) = body_heights.iter().fold((f64::MAX, f64::MIN), |(a, b), &z| (a.min(z), b.max(z)));
        assert!(hi - lo < 1e-5, "the body holds its height: {lo}..{hi}");
        assert!(hi < H_REF, "the body sags under its weight");
    }
}

#[test]
fn loss_terms_match_a_hand_computation_on_a_short_trajectory() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for _ in 0..4 {
        let design = random_design(&mut rng);
        let robot = Robot::<f64>::from_raw(&design.raw);
        let scenario = Scenario::with_steps(5.0, 60.0, 40);
        let mut states = vec![State::initial(&robot)];
        let mut power = Vec::new();
        let mut normal = [0.0; N_LEGS];
        let mut contacts = [0usize; N_LEGS];
        let observe = |_, q: &State<f64>, rec: &SubstepRecord<f64>, next: &State<f64>| {
            let mut p = 0.0;
            for i in 0..N_LEGS {
                let f = rec.actuator[i].force;
                let v = q.vel[1 + i];
                p += (f.x * f.x + f.y * f.y + f.z * f.z).sqrt() * (v.x * v.x + v.y * v.y + v.z * v.z).sqrt();
                if rec.contact[1 + i].force.z != 0.0 {
                    contacts[i] += 1;
                    normal[i] += rec.contact[1 + i].force.z;
                }
            }
            power.push(p);
            states.push(*next);
        };
        let terms = rollout(&System::new(robot, World::of(&scenario)), scenario.substeps(), &mut Each(observe));
        let metrics = scenario.evaluate(&design).metrics;
        let s = scenario.substeps();
        assert_eq!(states.len(), s + 1);
        let com = |q: &State<f64>| {
            let (mut x, mut z) = (0.0, 0.0);
            for j in 0..N_SPHERES {
                x += robot.mass[j] * q.pos[j].x;
                z += robot.mass[j] * q.pos[j].z;
            }
            (x / TOTAL_MASS, z / TOTAL_MASS)
        };
        let d_x = com(&states[s]).0 - com(&states[0]).0;
        let z_bar = states[1..].iter().map(|q| com(q).1).sum::<f64>() / s as f64;
        let e_b2 = states[1..].iter().map(|q| (q.pos[BODY].z - H_REF).powi(2)).sum::<f64>() / s as f64;
        let vz2 = states[1..].iter().map(|q| q.vel[BODY].z.powi(2)).sum::<f64>() / s as f64;
        let energy = power.iter().sum::<f64>() / s as f64;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());
        assert!(close(terms.d_x, d_x) && close(terms.z_bar, z_bar) && close(terms.e_b2, e_b2));
        assert!(close(terms.vz2, vz2) && close(terms.energy, energy), "{terms:?}");
        let loss = -d_x - 0.3 * z_bar + 0.4 * e_b2 + 0.10 * vz2 + 0.005 * energy;
        assert!(close(terms.loss(&spheropod::sim::LossWeights::SPEC), loss));
        for i in 0..N_LEGS {
            assert!(close(metrics.leg_contact_frac[i], contacts[i] as f64 / s as f64));
            assert!(close(metrics.leg_normal_force_mean[i], normal[i] / s as f64));
        }
    }
}

#[test]
fn a_robot_with_legs_held_still_stays_put_where_gravity_has_no_downhill_part() {
    // The same robot with gravity along the slope normal only (as on level ground): nothing
    // pushes it sideways, so it settles onto its feet and stays where it is.
    let mut robot = Robot::<f64>::from_raw(&Design::centre().raw);
    robot.stride_amplitude = 0.0;
    let world = World::with_gravity_vector(Vec3f::new(0.0, 0.0, -9.81), 120.0);
    let sys = System::new(robot, world);
    let mut q = State::initial(&robot);
    let start = q.centre_of_mass(&robot);
    for s in 0..8000 {
        q = substep(&sys, s, &q).0;
    }
    let end = q.centre_of_mass(&robot);
    assert!((end.x - start.x).abs() < 1e-12 && (end.y - start.y).abs() < 1e-12, "{start:?} -> {end:?}");
    for j in 0..N_SPHERES {
        assert!(q.vel[j].norm() < 1e-6, "sphere {j} still moves: {:?}", q.vel[j]);
    }
    assert!(end.z < start.z, "it sags onto its feet");
}
