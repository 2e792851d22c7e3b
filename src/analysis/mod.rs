//! The post-hoc analyses of SPEC 10, as pure functions on `&[TrialRecord]`.
//!
//! - [`survivors`]: who survives under the study's thresholds, and why the others do not.
//! - [`morphology`]: body mass fraction `m_b / M` and body radius `r_b` among survivors.
//! - [`vestigial`]: legs with a radius below 0.07 m: how often, and how many.
//! - [`contact`]: per-leg ground loads; does a vestigial leg carry negligible load?
//! - [`gait`]: gait classes from the final phases, and the airborne fraction beside them.
//! - [`gradient`]: the first-iteration gradient map (paper Fig. 5).
//! - [`coverage`]: what a (partial) store holds compared with the study's configuration.
//! - [`findings`]: the paper's findings (SPEC 12) beside ours, judged from the numbers.
//! - [`bootstrap`]: 90% intervals over seeds for those numbers, and the findings judged by them.
//! - [`terrain`]: a terrain study's cells across worlds and the steepest slope anything climbs.
//!
//! Every table is keyed by a [`Cell`] (environment and force cap), sorted by force cap and
//! then gravity. [`Analysis::compute`] runs them all.

pub mod bootstrap;
pub mod contact;
pub mod coverage;
pub mod findings;
pub mod gait;
pub mod gradient;
pub mod morphology;
pub mod stats;
pub mod survivors;
pub mod terrain;
pub mod vestigial;

use crate::sim::SurvivorCriteria;
use crate::study::TrialRecord;
use serde::Serialize;

/// One environment at one force cap: the unit every table reports on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// Environment name (`Titan`, ..., `Earth`, or a custom name).
    pub environment: String,
    /// Gravity `g`, m/s².
    pub gravity: f64,
    /// Force cap `a_max`, N/kg.
    pub force_cap: f64,
}

/// The records grouped by (force cap, gravity, environment), in that order.
pub fn cells(records: &[TrialRecord]) -> Vec<(Cell, Vec<&TrialRecord>)> {
    let mut out: Vec<(Cell, Vec<&TrialRecord>)> = Vec::new();
    for r in records {
        match out.iter_mut().find(|(c, _)| c.force_cap == r.force_cap && c.gravity == r.gravity && c.environment == r.environment) {
            Some((_, group)) => group.push(r),
            None => out.push((Cell { environment: r.environment.clone(), gravity: r.gravity, force_cap: r.force_cap }, vec![r])),
        }
    }
    out.sort_by(|(a, _), (b, _)| {
        a.force_cap.total_cmp(&b.force_cap).then(a.gravity.total_cmp(&b.gravity)).then(a.environment.cmp(&b.environment))
    });
    for (_, group) in &mut out {
        group.sort_by_key(|r| r.seed);
    }
    out
}

/// The distinct force caps of the records, ascending.
pub fn force_caps(records: &[TrialRecord]) -> Vec<f64> {
    let mut caps: Vec<f64> = records.iter().map(|r| r.force_cap).collect();
    caps.sort_by(f64::total_cmp);
    caps.dedup();
    caps
}

/// The distinct environments `(name, gravity)` of the records, by increasing gravity.
pub fn environments(records: &[TrialRecord]) -> Vec<(String, f64)> {
    let mut envs: Vec<(String, f64)> = Vec::new();
    for r in records {
        if !envs.iter().any(|(n, g)| *n == r.environment && *g == r.gravity) {
            envs.push((r.environment.clone(), r.gravity));
        }
    }
    envs.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    envs
}

/// Every analysis of SPEC 10 over one set of records.
#[derive(Debug, Clone, Serialize)]
pub struct Analysis {
    /// The survivor thresholds used.
    pub criteria: SurvivorCriteria,
    /// Survival per environment and force cap.
    pub survival: Vec<survivors::SurvivalRow>,
    /// Body mass fraction and body radius among survivors.
    pub morphology: Vec<morphology::MorphologyRow>,
    /// Vestigial legs per environment and force cap.
    pub vestigial: Vec<vestigial::VestigialRow>,
    /// Per-leg contact loads among survivors.
    pub contact: Vec<contact::ContactRow>,
    /// Vestigial against functional legs, over all cells.
    pub contact_summary: Vec<contact::LoadSummary>,
    /// Gait classes among survivors.
    pub gaits: Vec<gait::GaitRow>,
    /// Airborne fraction per gait class, per force cap and overall.
    pub airborne: Vec<gait::AirborneAgreement>,
    /// The gradient maps, one per force cap.
    pub gradient_maps: Vec<gradient::GradientMap>,
}

impl Analysis {
    /// Run every analysis with the survivor thresholds `criteria`.
    pub fn compute(records: &[TrialRecord], criteria: &SurvivorCriteria) -> Analysis {
        let survivor = |r: &TrialRecord| survivors::is_survivor(r, criteria);
        Analysis {
            criteria: *criteria,
            survival: survivors::survival_table(records, criteria),
            morphology: morphology::morphology_table(records, &survivor),
            vestigial: vestigial::vestigial_table(records, &survivor),
            contact: contact::contact_table(records, &survivor),
            contact_summary: contact::load_summary(records, &survivor),
            gaits: gait::gait_table(records, &survivor),
            airborne: gait::airborne_agreement(records, &survivor),
            gradient_maps: gradient::gradient_maps(records),
        }
    }
}

/// Synthetic records for the unit tests of the analyses and the report.
#[doc(hidden)]
pub mod synthetic {
    use crate::model::design::{Design, N_PARAMS};
    use crate::model::mass::masses;
    use crate::sim::{LossTerms, Metrics};
    use crate::study::{TrialRecord, TrialStatus};

    /// A finished, surviving record at (environment, g, cap, seed) with physical design `theta`.
    pub fn record(environment: &str, gravity: f64, force_cap: f64, seed: u64, theta: [f64; N_PARAMS]) -> TrialRecord {
        let design = Design::from_theta_spec(theta).expect("synthetic design inside the bounds");
        let radii = [theta[4], theta[0], theta[1], theta[2], theta[3]];
        let m = masses(&radii, &crate::model::mass::MassBudget::SPEC);
        let leg_force: [f64; 4] = std::array::from_fn(|i| m[1 + i] * gravity * 3.0);
        TrialRecord {
            total_mass: crate::model::constants::TOTAL_MASS,
            environment: environment.to_string(),
            gravity,
            force_cap,
            seed,
            optimizer: "adam".into(),
            iters: 3,
            steps: 200,
            status: TrialStatus::Done,
            initial_raw: [0.0; N_PARAMS],
            design_raw: design.raw,
            design_theta: design.theta_spec(),
            masses: m,
            final_loss: -1.0,
            terms: LossTerms { d_x: 1.0, z_bar: 0.3, e_b2: 0.001, vz2: 0.01, energy: 10.0 },
            metrics: Metrics {
                body_contact_frac: 0.0,
                body_pen_max: 0.0,
                leg_overlap_max: -0.05,
                flight_frac: 0.0,
                leg_contact_frac: [0.5; 4],
                leg_normal_force_mean: leg_force,
            },
            survivor: true,
            loss_curve: vec![-0.5, -0.8, -1.0],
            first_grad_raw: [0.0; N_PARAMS],
            first_grad_theta: [0.0; N_PARAMS],
            skipped_updates: 0,
            seconds: 0.1,
            final_design: "last".into(),
            forward_calls: 0,
            gradient_calls: 3,
            budget_spent: 8.7,
            cpu_seconds: 0.1,
            best_curve: vec![(2.9, -0.5), (5.8, -0.8), (8.7, -1.0)],
        }
    }

    /// A small pseudo-random study over the nine environments and three force caps, `seeds`
    /// seeds each, with trends in g loosely like the paper's (deterministic).
    pub fn study(seeds: u64) -> Vec<TrialRecord> {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut out = Vec::new();
        for &cap in &crate::model::FORCE_CAPS {
            for env in &crate::model::ENVIRONMENTS {
                let load = env.gravity / 9.81 * 60.0 / cap;
                for seed in 0..seeds {
                    let r_b = (0.27 - 0.08 * load + 0.03 * (uniform() - 0.5)).clamp(0.11, 0.29);
                    let legs: [f64; 4] = std::array::from_fn(|_| {
                        let v = 0.06 + 0.10 * uniform() + 0.03 * load;
                        if uniform() < 0.35 * load {
                            0.04
                        } else {
                            v.clamp(0.035, 0.21)
                        }
                    });
                    let aerial = uniform() > 0.3 + 0.5 * load;
                    let phases = if aerial {
                        [20.0 * uniform(), 180.0 + 20.0 * uniform(), 180.0 + 20.0 * uniform()]
                    } else if uniform() < 0.5 {
                        [180.0 + 20.0 * uniform(), 180.0 + 20.0 * uniform(), 10.0 * uniform()]
                    } else {
                        [90.0 + 20.0 * uniform(), 180.0, 270.0 + 20.0 * uniform()]
                    };
                    let mut r = record(env.name, env.gravity, cap, seed, theta(legs, r_b, phases));
                    r.terms.d_x = 2.0 * uniform() - 0.2 * load;
                    r.final_loss = -r.terms.d_x;
                    r.metrics.flight_frac = if aerial { 0.1 + 0.2 * uniform() } else { 0.03 * uniform() };
                    r.metrics.body_contact_frac = if uniform() < 0.1 { 0.3 } else { 0.0 };
                    r.survivor = r.terms.d_x > 0.5 && r.metrics.body_contact_frac <= 0.1;
                    for i in 0..4 {
                        r.metrics.leg_contact_frac[i] = if legs[i] < 0.07 { 0.05 * uniform() } else { 0.4 + 0.4 * uniform() };
                    }
                    r.first_grad_theta = std::array::from_fn(|j| match j {
                        5 | 6 => 0.02 * (uniform() - 0.5),
                        8..=10 => 0.5 * (uniform() - 0.5),
                        _ => (uniform() - 0.5) * (1.0 + load),
                    });
                    out.push(r);
                }
            }
        }
        out
    }

    /// A physical design: leg radii, body radius, and phases (FR, BL, BR) in degrees; stance and
    /// amplitude mid-range.
    pub fn theta(legs: [f64; 4], r_b: f64, phases_deg: [f64; 3]) -> [f64; N_PARAMS] {
        [
            legs[0],
            legs[1],
            legs[2],
            legs[3],
            r_b,
            0.275,
            0.225,
            0.135,
            phases_deg[0].to_radians(),
            phases_deg[1].to_radians(),
            phases_deg[2].to_radians(),
        ]
    }
}
