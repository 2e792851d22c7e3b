//! The paper's findings (SPEC 12) beside ours. Each finding's verdict is computed from our
//! numbers by a stated rule, never typed in; a finding whose data are absent (a partial
//! store) is marked *no data*.
//!
//! Rules (our choices, stated beside each verdict in the report):
//! - a comparison of several numbers differs as soon as one of ours is outside the tolerance,
//!   agrees when all are inside, and has no verdict when one is missing and none is outside;
//! - a body radius agrees within ±2 cm ([`RADIUS_TOLERANCE`]), a body mass fraction within ±10
//!   percentage points ([`FRACTION_TOLERANCE`]), a gait fraction within ±15 points
//!   ([`GAIT_TOLERANCE`]);
//! - "monotonic in g": the survivor mean never rises from one environment to the next heavier
//!   one (environments without survivors skipped);
//! - "more frequent with g and a plateau near 8 m/s²": Spearman's rank correlation of the
//!   fraction of runs with g is at least 0.5, and the fractions at g >= 8 m/s² lie within 10
//!   points of one another;
//! - "morphology gradients comparable to or larger than control gradients": in every
//!   environment the largest |normalised| morphology entry is at least half the largest
//!   control entry;
//! - "stance gradients near zero": |normalised| `s_x` and `s_y` at most 0.1 everywhere.

use crate::analysis::stats::spearman;
use crate::analysis::Analysis;
use crate::model::design::{N_MORPHOLOGY, STANCE_HALF_LENGTH, STANCE_HALF_WIDTH};
use serde::Serialize;

/// A body radius agrees within this, m.
pub const RADIUS_TOLERANCE: f64 = 0.02;
/// A body mass fraction agrees within this (absolute).
pub const FRACTION_TOLERANCE: f64 = 0.10;
/// A gait-class fraction agrees within this (absolute).
pub const GAIT_TOLERANCE: f64 = 0.15;
/// A rising trend needs at least this rank correlation.
pub const TREND_MIN_SPEARMAN: f64 = 0.5;
/// A plateau: fractions within this of one another.
pub const PLATEAU_SPREAD: f64 = 0.10;
/// The plateau starts here, m/s².
pub const PLATEAU_FROM_G: f64 = 8.0;
/// "Comparable": the morphology maximum is at least this times the control maximum.
pub const COMPARABLE_RATIO: f64 = 0.5;
/// "Near zero": |normalised gradient| at most this.
pub const NEAR_ZERO: f64 = 0.1;

/// How our numbers compare with a finding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Verdict {
    /// Our numbers satisfy the rule.
    Agrees,
    /// They do not.
    Differs,
    /// The data the rule needs are not in the store.
    NoData,
}

impl Verdict {
    /// `agrees`, `differs`, `no data`.
    pub fn label(self) -> &'static str {
        match self {
            Verdict::Agrees => "agrees",
            Verdict::Differs => "differs",
            Verdict::NoData => "no data",
        }
    }
    fn of(ok: Option<bool>) -> Verdict {
        match ok {
            Some(true) => Verdict::Agrees,
            Some(false) => Verdict::Differs,
            None => Verdict::NoData,
        }
    }
}

/// One finding of the paper, beside ours.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finding {
    /// Paper section: `Body mass`, `Vestigial legs`, `Gaits`, `Gradients`.
    pub topic: String,
    /// The claim, in the paper's words.
    pub claim: String,
    /// The paper's numbers.
    pub paper: String,
    /// Our numbers.
    pub ours: String,
    /// How the verdict is decided.
    pub rule: String,
    /// The verdict.
    pub verdict: Verdict,
}

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{:.0}%", 100.0 * x)
    } else {
        "–".into()
    }
}

fn cm(x: f64) -> String {
    if x.is_finite() {
        format!("{:.1} cm", 100.0 * x)
    } else {
        "–".into()
    }
}

/// Compare several of our values `(mean, n)` with the paper's within `tol`: any value outside
/// decides "differs"; all present and inside, "agrees"; otherwise (a value missing or from no
/// survivors) there is no verdict.
fn all_within(parts: &[(Option<(f64, usize)>, f64)], tol: f64) -> Option<bool> {
    let mut all = true;
    for (ours, paper) in parts {
        match ours {
            Some((v, n)) if *n > 0 && v.is_finite() => {
                if (v - paper).abs() > tol {
                    return Some(false);
                }
            }
            _ => all = false,
        }
    }
    if all {
        Some(true)
    } else {
        None
    }
}

/// Every SPEC 12 finding beside our numbers.
pub fn findings(a: &Analysis) -> Vec<Finding> {
    let mut out = Vec::new();
    let morph = |env: &str, cap: f64| a.morphology.iter().find(|r| r.cell.environment == env && r.cell.force_cap == cap);

    // Body radius at 60 N/kg, Titan -> Earth.
    {
        let (t, e) = (morph("Titan", 60.0), morph("Earth", 60.0));
        let val = |r: Option<&crate::analysis::morphology::MorphologyRow>| r.map(|r| (r.body_radius.mean, r.survivors));
        let (tv, ev) = (val(t), val(e));
        let show = |v: Option<(f64, usize)>| match v {
            None => "no data".to_string(),
            Some((_, 0)) => "no survivors".to_string(),
            Some((m, n)) => format!("{} (n = {n})", cm(m)),
        };
        let ok = all_within(&[(tv, 0.268), (ev, 0.187)], RADIUS_TOLERANCE);
        out.push(Finding {
            topic: "Body mass".into(),
            claim: "At 60 N/kg the mean survivor body radius falls from Titan to Earth.".into(),
            paper: "26.8 cm (Titan) → 18.7 cm (Earth)".into(),
            ours: format!("{} (Titan) → {} (Earth)", show(tv), show(ev)),
            rule: format!("both within ±{:.0} cm of the paper's (either outside: differs)", RADIUS_TOLERANCE * 100.0),
            verdict: Verdict::of(ok),
        });
    }
    // Body mass fraction at 60 and 120 N/kg, Titan -> Earth.
    for (cap, paper_hi, paper_lo) in [(60.0, 0.84, 0.50), (120.0, 0.84, 0.67)] {
        let (t, e) = (morph("Titan", cap), morph("Earth", cap));
        let val = |r: Option<&crate::analysis::morphology::MorphologyRow>| r.map(|r| (r.body_mass_fraction.mean, r.survivors));
        let (tv, ev) = (val(t), val(e));
        let show = |v: Option<(f64, usize)>| match v {
            None => "no data".to_string(),
            Some((_, 0)) => "no survivors".to_string(),
            Some((m, n)) => format!("{} (n = {n})", pct(m)),
        };
        let ok = all_within(&[(tv, paper_hi), (ev, paper_lo)], FRACTION_TOLERANCE);
        out.push(Finding {
            topic: "Body mass".into(),
            claim: format!("At {cap} N/kg the survivor body mass fraction falls from Titan to Earth."),
            paper: format!("{} (Titan) → {} (Earth)", pct(paper_hi), pct(paper_lo)),
            ours: format!("{} (Titan) → {} (Earth)", show(tv), show(ev)),
            rule: format!("both within ±{:.0} points of the paper's (either outside: differs)", FRACTION_TOLERANCE * 100.0),
            verdict: Verdict::of(ok),
        });
    }
    // Monotonic fall at every cap.
    let caps: Vec<f64> = {
        let mut c: Vec<f64> = a.morphology.iter().map(|r| r.cell.force_cap).collect();
        c.sort_by(f64::total_cmp);
        c.dedup();
        c
    };
    for &cap in &caps {
        let series: Vec<(String, f64)> = a
            .morphology
            .iter()
            .filter(|r| r.cell.force_cap == cap && r.survivors > 0)
            .map(|r| (r.cell.environment.clone(), r.body_mass_fraction.mean))
            .collect();
        let rises: Vec<String> = series
            .windows(2)
            .filter(|w| w[1].1 > w[0].1)
            .map(|w| format!("{} {} → {} {}", w[0].0, pct(w[0].1), w[1].0, pct(w[1].1)))
            .collect();
        let gs: Vec<f64> = a.morphology.iter().filter(|r| r.cell.force_cap == cap && r.survivors > 0).map(|r| r.cell.gravity).collect();
        let rho = spearman(&gs, &series.iter().map(|s| s.1).collect::<Vec<_>>());
        let ok = if series.len() >= 2 { Some(rises.is_empty()) } else { None };
        out.push(Finding {
            topic: "Body mass".into(),
            claim: format!("The body mass fraction falls monotonically with g at {cap} N/kg."),
            paper: "monotonic at every force cap".into(),
            ours: if series.len() < 2 {
                "fewer than two environments with survivors".into()
            } else if rises.is_empty() {
                format!("monotonic over {} environments (Spearman ρ = {rho:.2})", series.len())
            } else {
                format!("{} rise(s): {}; Spearman ρ = {rho:.2}", rises.len(), rises.join("; "))
            },
            rule: "the survivor mean never rises from one environment to the next heavier one".into(),
            verdict: Verdict::of(ok),
        });
    }
    // Vestigial legs: rising with g, plateau near 8 m/s².
    for &cap in &caps {
        let rows: Vec<_> = a.vestigial.iter().filter(|r| r.cell.force_cap == cap && r.runs > 0).collect();
        let gs: Vec<f64> = rows.iter().map(|r| r.cell.gravity).collect();
        let fr: Vec<f64> = rows.iter().map(|r| r.fraction_runs).collect();
        let rho = spearman(&gs, &fr);
        let high: Vec<f64> = rows.iter().filter(|r| r.cell.gravity >= PLATEAU_FROM_G).map(|r| r.fraction_runs).collect();
        let spread = high.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - high.iter().cloned().fold(f64::INFINITY, f64::min);
        let ok = if rows.len() >= 3 && high.len() >= 2 {
            Some(rho >= TREND_MIN_SPEARMAN && spread <= PLATEAU_SPREAD)
        } else if rows.len() >= 3 && rho.is_finite() && rho < TREND_MIN_SPEARMAN {
            Some(false)
        } else {
            None
        };
        let series = rows.iter().map(|r| format!("{} {}", r.cell.environment, pct(r.fraction_runs))).collect::<Vec<_>>().join(", ");
        out.push(Finding {
            topic: "Vestigial legs".into(),
            claim: format!("Vestigial legs become more frequent with g and plateau near 8 m/s² ({cap} N/kg)."),
            paper: "rising with g, plateau from about 8 m/s²".into(),
            ours: format!(
                "{series}; ρ = {}; spread at g ≥ 8: {}",
                if rho.is_finite() { format!("{rho:.2}") } else { "–".into() },
                if high.len() >= 2 { format!("{:.0} points", 100.0 * spread) } else { "–".into() }
            ),
            rule: format!(
                "Spearman ρ(g, fraction of runs) ≥ {TREND_MIN_SPEARMAN} and fractions at g ≥ {PLATEAU_FROM_G} within {:.0} points",
                100.0 * PLATEAU_SPREAD
            ),
            verdict: Verdict::of(ok),
        });
    }
    // Vestigial legs carry negligible load.
    if let Some(s) = a.contact_summary.first() {
        out.push(Finding {
            topic: "Vestigial legs".into(),
            claim: "Vestigial legs contribute negligible ground reaction force.".into(),
            paper: "negligible (no number given)".into(),
            ours: if s.vestigial_legs == 0 {
                "no vestigial legs among survivors".into()
            } else {
                format!(
                    "{} vestigial legs of survivors carry {} of their robot's leg load on average (95th percentile {}; functional legs {})",
                    s.vestigial_legs,
                    pct(s.vestigial_share.mean),
                    pct(s.vestigial_share_p95),
                    pct(s.functional_share.mean)
                )
            },
            rule: format!("mean share below {:.0}%", 100.0 * crate::analysis::contact::NEGLIGIBLE_LOAD_SHARE),
            verdict: Verdict::of(s.negligible),
        });
    }
    // Gaits.
    let aerial = |env: &str, cap: f64| {
        a.gaits.iter().find(|r| r.cell.environment == env && r.cell.force_cap == cap).filter(|r| r.survivors > 0).map(|r| (r.class_fractions[0], r.survivors))
    };
    let has_cell = |env: &str, cap: f64| a.gaits.iter().any(|r| r.cell.environment == env && r.cell.force_cap == cap);
    let show = |v: Option<(f64, usize)>, env: &str, cap: f64| match v {
        Some((f, n)) => format!("{} of {n} survivors", pct(f)),
        None if has_cell(env, cap) => "no survivors".to_string(),
        None => "no data".to_string(),
    };
    {
        let (m, e) = (aerial("Moon", 30.0), aerial("Earth", 30.0));
        let ok = all_within(&[(m, 0.65), (e, 0.0)], GAIT_TOLERANCE);
        out.push(Finding {
            topic: "Gaits".into(),
            claim: "At 30 N/kg aerial gaits are common among Moon survivors and absent at Earth.".into(),
            paper: "65% (Moon) → 0% (Earth)".into(),
            ours: format!("{} (Moon) → {} (Earth)", show(m, "Moon", 30.0), show(e, "Earth", 30.0)),
            rule: format!("both within ±{:.0} points of the paper's (either outside: differs)", 100.0 * GAIT_TOLERANCE),
            verdict: Verdict::of(ok),
        });
    }
    {
        let e = aerial("Earth", 120.0);
        out.push(Finding {
            topic: "Gaits".into(),
            claim: "At 120 N/kg aerial gaits persist even at Earth.".into(),
            paper: "above 24% at Earth".into(),
            ours: format!("{} (Earth)", show(e, "Earth", 120.0)),
            rule: "our Earth fraction above 24%".into(),
            verdict: Verdict::of(e.map(|(f, _)| f > 0.24)),
        });
    }
    // Gradients.
    for map in &a.gradient_maps {
        let rows: Vec<_> = map.rows.iter().filter(|r| r.seeds > 0 && r.scale > 0.0).collect();
        let ratios: Vec<(String, f64)> = rows
            .iter()
            .map(|r| {
                let m = r.normalized[..N_MORPHOLOGY].iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
                let c = r.normalized[N_MORPHOLOGY..].iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
                (r.environment.clone(), if c > 0.0 { m / c } else { f64::INFINITY })
            })
            .collect();
        let failing: Vec<String> =
            ratios.iter().filter(|(_, q)| !(*q >= COMPARABLE_RATIO)).map(|(e, q)| format!("{e} {q:.2}")).collect();
        let min_ratio = ratios.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
        out.push(Finding {
            topic: "Gradients".into(),
            claim: format!("Morphology gradients are comparable to or larger than control gradients in every environment ({} N/kg).", map.force_cap),
            paper: "in all nine environments".into(),
            ours: if rows.is_empty() {
                "no gradients".into()
            } else if failing.is_empty() {
                format!("max |morphology| / max |control| ≥ {min_ratio:.2} in all {} environments", rows.len())
            } else {
                format!("ratio below {COMPARABLE_RATIO} in {} of {}: {}", failing.len(), rows.len(), failing.join(", "))
            },
            rule: format!("in every environment, max |normalised morphology entry| ≥ {COMPARABLE_RATIO} × max |normalised control entry|"),
            verdict: Verdict::of(if rows.is_empty() { None } else { Some(failing.is_empty()) }),
        });
        let stance: Vec<(String, f64)> = rows
            .iter()
            .map(|r| (r.environment.clone(), r.normalized[STANCE_HALF_LENGTH].abs().max(r.normalized[STANCE_HALF_WIDTH].abs())))
            .collect();
        let big: Vec<String> = stance.iter().filter(|(_, v)| *v > NEAR_ZERO).map(|(e, v)| format!("{e} {v:.2}")).collect();
        let worst = stance.iter().map(|s| s.1).fold(0.0f64, f64::max);
        out.push(Finding {
            topic: "Gradients".into(),
            claim: format!("The stance parameters s_x, s_y have near-zero gradients everywhere ({} N/kg).", map.force_cap),
            paper: "near zero in all environments".into(),
            ours: if rows.is_empty() {
                "no gradients".into()
            } else if big.is_empty() {
                format!("largest |normalised s_x|, |s_y| = {worst:.2}")
            } else {
                format!("above {NEAR_ZERO} in {} of {}: {}", big.len(), rows.len(), big.join(", "))
            },
            rule: format!("|normalised s_x| and |s_y| ≤ {NEAR_ZERO} in every environment"),
            verdict: Verdict::of(if rows.is_empty() { None } else { Some(big.is_empty()) }),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::synthetic::{record, theta};
    use crate::sim::SurvivorCriteria;

    #[test]
    fn verdicts_follow_the_numbers() {
        // 60 N/kg: Titan body 0.27 m, Earth 0.19 m -> radius finding agrees.
        let mut recs = vec![
            record("Titan", 1.35, 60.0, 0, theta([0.1; 4], 0.27, [0.0; 3])),
            record("Earth", 9.81, 60.0, 0, theta([0.1; 4], 0.19, [0.0; 3])),
        ];
        let a = Analysis::compute(&recs, &SurvivorCriteria::default());
        let f = findings(&a);
        let radius = f.iter().find(|f| f.claim.contains("body radius")).unwrap();
        assert_eq!(radius.verdict, Verdict::Agrees, "{radius:?}");
        let mono = f.iter().find(|f| f.claim.contains("monotonically") && f.claim.contains("60")).unwrap();
        assert_eq!(mono.verdict, Verdict::Agrees);
        // No 30 N/kg data: the gait finding has no data.
        let gait = f.iter().find(|f| f.claim.contains("At 30 N/kg")).unwrap();
        assert_eq!(gait.verdict, Verdict::NoData);
        // A heavier Earth body: radius and monotonicity differ.
        recs[1] = record("Earth", 9.81, 60.0, 0, theta([0.1; 4], 0.29, [0.0; 3]));
        let f = findings(&Analysis::compute(&recs, &SurvivorCriteria::default()));
        assert_eq!(f.iter().find(|f| f.claim.contains("body radius")).unwrap().verdict, Verdict::Differs);
        assert_eq!(f.iter().find(|f| f.claim.contains("monotonically")).unwrap().verdict, Verdict::Differs);
    }

    #[test]
    fn one_number_outside_decides_even_when_another_is_missing() {
        assert_eq!(all_within(&[(Some((0.0, 6)), 0.65), (None, 0.0)], 0.15), Some(false));
        assert_eq!(all_within(&[(Some((0.6, 6)), 0.65), (Some((f64::NAN, 0)), 0.0)], 0.15), None);
        assert_eq!(all_within(&[(Some((0.6, 6)), 0.65), (Some((0.1, 3)), 0.0)], 0.15), Some(true));
    }

    #[test]
    fn gait_and_gradient_findings() {
        let pronk = theta([0.1; 4], 0.2, [0.0, 0.0, 0.0]);
        let walk = theta([0.1; 4], 0.2, [90.0, 180.0, 270.0]);
        let mut recs = Vec::new();
        for s in 0..20 {
            recs.push(record("Moon", 1.62, 30.0, s, if s < 13 { pronk } else { walk }));
            recs.push(record("Earth", 9.81, 30.0, s, walk));
        }
        for r in &mut recs {
            // Morphology entries dominate, stance near zero.
            r.first_grad_theta = [1.0, -1.0, 1.0, -1.0, 2.0, 0.01, -0.01, 0.5, 0.3, -0.3, 0.2];
        }
        let f = findings(&Analysis::compute(&recs, &SurvivorCriteria::default()));
        let gait = f.iter().find(|f| f.claim.contains("At 30 N/kg")).unwrap();
        assert_eq!(gait.verdict, Verdict::Agrees, "{gait:?}");
        let comparable = f.iter().find(|f| f.claim.contains("comparable")).unwrap();
        assert_eq!(comparable.verdict, Verdict::Agrees, "{comparable:?}");
        let stance = f.iter().find(|f| f.claim.contains("stance")).unwrap();
        assert_eq!(stance.verdict, Verdict::Agrees, "{stance:?}");
        for r in &mut recs {
            r.first_grad_theta[6] = 1.5;
        }
        let f = findings(&Analysis::compute(&recs, &SurvivorCriteria::default()));
        assert_eq!(f.iter().find(|f| f.claim.contains("stance")).unwrap().verdict, Verdict::Differs);
    }
}
