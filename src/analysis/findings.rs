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
    /// The numbers the rule read, by name (an environment's, or the rule's statistic's), so
    /// that a resampled study's finding can be set beside this one
    /// ([`crate::analysis::bootstrap`]). A number the store cannot give (no survivors) is absent.
    pub numbers: Vec<Number>,
}

/// One number a finding's rule read.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Number {
    /// What it is: an environment's name for a per-environment value, else the statistic's
    /// name (`ρ`, `spread at g ≥ 8`, `vestigial share`, `least ratio`, `largest |s|`).
    pub name: String,
    /// Its value.
    pub value: f64,
    /// How it is shown.
    pub unit: Unit,
    /// The trials or survivors a per-environment number is over (`None` for a statistic over
    /// environments).
    pub support: Option<usize>,
}

/// How a [`Number`] is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Unit {
    /// A fraction, shown as a percentage.
    Fraction,
    /// A length in metres, shown in centimetres.
    Length,
    /// A plain number (a correlation, a ratio), two decimals.
    Plain,
}

impl Unit {
    /// `x` as the report shows it (`84%`, `26.8 cm`, `0.62`; `–` if not finite).
    pub fn show(self, x: f64) -> String {
        if !x.is_finite() {
            return "–".into();
        }
        match self {
            Unit::Fraction => format!("{:.0}%", 100.0 * x),
            Unit::Length => format!("{:.1} cm", 100.0 * x),
            Unit::Plain => format!("{x:.2}"),
        }
    }
}

impl Number {
    fn new(name: impl Into<String>, value: f64, unit: Unit) -> Number {
        Number { name: name.into(), value, unit, support: None }
    }
    fn over(self, n: usize) -> Number {
        Number { support: Some(n), ..self }
    }
}

fn pct(x: f64) -> String {
    Unit::Fraction.show(x)
}

fn cm(x: f64) -> String {
    Unit::Length.show(x)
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

/// A survivor quantity of one environment at one force cap that a claim gives numbers for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// The mean survivor body radius `r_b`, m (the morphology table).
    BodyRadius,
    /// The mean survivor body mass fraction `m_b / M` (the morphology table).
    BodyMassFraction,
    /// The fraction of survivors with an aerial gait (the gait table's first class).
    AerialFraction,
}

/// What the analysis holds for a quantity in one cell.
enum Lookup {
    /// The cell is not in the store.
    Missing,
    /// The cell has no survivors.
    NoSurvivors,
    /// The mean and the survivors it is over.
    Value(f64, usize),
}

impl Quantity {
    fn lookup(self, a: &Analysis, env: &str, cap: f64) -> Lookup {
        let at = |e: &str, c: f64| e == env && c == cap;
        let (found, value) = match self {
            Quantity::BodyRadius | Quantity::BodyMassFraction => {
                match a.morphology.iter().find(|r| at(&r.cell.environment, r.cell.force_cap)) {
                    None => (false, None),
                    Some(r) => {
                        let mean = if self == Quantity::BodyRadius { r.body_radius.mean } else { r.body_mass_fraction.mean };
                        (true, Some((mean, r.survivors)))
                    }
                }
            }
            Quantity::AerialFraction => match a.gaits.iter().find(|r| at(&r.cell.environment, r.cell.force_cap)) {
                None => (false, None),
                Some(r) => (true, Some((r.class_fractions[0], r.survivors))),
            },
        };
        match (found, value) {
            (_, Some((_, 0))) | (true, None) => Lookup::NoSurvivors,
            (_, Some((v, n))) => Lookup::Value(v, n),
            (false, None) => Lookup::Missing,
        }
    }
    /// How its numbers are shown.
    fn unit(self) -> Unit {
        match self {
            Quantity::BodyRadius => Unit::Length,
            _ => Unit::Fraction,
        }
    }
    /// The value as the report shows it.
    fn show_value(self, x: f64) -> String {
        match self {
            Quantity::BodyRadius => cm(x),
            _ => pct(x),
        }
    }
    /// Ours as the report shows it.
    fn show(self, v: &Lookup) -> String {
        match (self, v) {
            (_, Lookup::Missing) => "no data".to_string(),
            (_, Lookup::NoSurvivors) => "no survivors".to_string(),
            (Quantity::AerialFraction, Lookup::Value(f, n)) => format!("{} of {n} survivors", pct(*f)),
            (_, Lookup::Value(m, n)) => format!("{} (n = {n})", self.show_value(*m)),
        }
    }
    /// A tolerance as the report states it.
    fn show_tolerance(self, tol: f64) -> String {
        match self {
            Quantity::BodyRadius => format!("±{:.0} cm", tol * 100.0),
            _ => format!("±{:.0} points", tol * 100.0),
        }
    }
}

impl Lookup {
    fn pair(&self) -> Option<(f64, usize)> {
        match self {
            Lookup::Value(v, n) => Some((*v, *n)),
            Lookup::NoSurvivors => Some((f64::NAN, 0)),
            Lookup::Missing => None,
        }
    }
}

/// The kind of rule a claim is checked by, with its thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// Our survivor means at `cap` in these environments lie within `tolerance` of the paper's
    /// numbers (`(environment, the paper's value)`, first to last).
    Within {
        /// The quantity compared.
        quantity: Quantity,
        /// The force cap, N/kg.
        cap: f64,
        /// `(environment, the paper's value)`.
        paper: &'static [(&'static str, f64)],
        /// The tolerance, in the quantity's unit.
        tolerance: f64,
    },
    /// Our fraction in one environment at `cap` is above `threshold`.
    Above {
        /// The quantity compared.
        quantity: Quantity,
        /// The environment.
        environment: &'static str,
        /// The force cap, N/kg.
        cap: f64,
        /// The paper's lower bound.
        threshold: f64,
    },
    /// At every force cap, the survivor mean body mass fraction never rises from one
    /// environment to the next heavier one (one finding per cap).
    MonotonicFall,
    /// At every force cap, the fraction of runs with a vestigial leg rises with g (Spearman's
    /// ρ at least `min_spearman`) and the fractions at `g >= plateau_from_g` lie within
    /// `plateau_spread` of one another (one finding per cap).
    RisingToPlateau {
        /// The least rank correlation of a rise.
        min_spearman: f64,
        /// Where the plateau starts, m/s².
        plateau_from_g: f64,
        /// The widest spread of a plateau.
        plateau_spread: f64,
    },
    /// Vestigial legs of survivors carry a negligible share of their robot's leg load
    /// (the contact analysis's threshold).
    NegligibleLoad,
    /// In every environment the largest |normalised morphology gradient| is at least `ratio`
    /// times the largest |normalised control gradient| (one finding per gradient map).
    ComparableGradients {
        /// The least ratio.
        ratio: f64,
    },
    /// |normalised `s_x`| and |`s_y`| at most `limit` in every environment (one finding per
    /// gradient map).
    NearZeroStance {
        /// The largest |normalised gradient| that is near zero.
        limit: f64,
    },
}

impl Rule {
    /// Checked once per gradient map (the maps' findings interleave: both rules for the first
    /// map, then for the next).
    fn per_gradient_map(&self) -> bool {
        matches!(self, Rule::ComparableGradients { .. } | Rule::NearZeroStance { .. })
    }
}

/// One claim of the paper (SPEC 12), as data: where it is, its words, the paper's numbers
/// (in the rule, or as text where the paper gives none) and the rule that checks ours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Claim {
    /// Paper section: `Body mass`, `Vestigial legs`, `Gaits`, `Gradients`.
    pub topic: &'static str,
    /// The claim in the paper's words; `{cap}` stands for the force cap of a per-cap rule.
    pub claim: &'static str,
    /// The paper's numbers as words, for the rules whose numbers are not in the rule.
    pub paper: &'static str,
    /// How ours are checked.
    pub rule: Rule,
}

/// The paper's claims, in the report's order.
pub const CLAIMS: &[Claim] = &[
    Claim {
        topic: "Body mass",
        claim: "At 60 N/kg the mean survivor body radius falls from Titan to Earth.",
        paper: "",
        rule: Rule::Within {
            quantity: Quantity::BodyRadius,
            cap: 60.0,
            paper: &[("Titan", 0.268), ("Earth", 0.187)],
            tolerance: RADIUS_TOLERANCE,
        },
    },
    Claim {
        topic: "Body mass",
        claim: "At 60 N/kg the survivor body mass fraction falls from Titan to Earth.",
        paper: "",
        rule: Rule::Within {
            quantity: Quantity::BodyMassFraction,
            cap: 60.0,
            paper: &[("Titan", 0.84), ("Earth", 0.50)],
            tolerance: FRACTION_TOLERANCE,
        },
    },
    Claim {
        topic: "Body mass",
        claim: "At 120 N/kg the survivor body mass fraction falls from Titan to Earth.",
        paper: "",
        rule: Rule::Within {
            quantity: Quantity::BodyMassFraction,
            cap: 120.0,
            paper: &[("Titan", 0.84), ("Earth", 0.67)],
            tolerance: FRACTION_TOLERANCE,
        },
    },
    Claim {
        topic: "Body mass",
        claim: "The body mass fraction falls monotonically with g at {cap} N/kg.",
        paper: "monotonic at every force cap",
        rule: Rule::MonotonicFall,
    },
    Claim {
        topic: "Vestigial legs",
        claim: "Vestigial legs become more frequent with g and plateau near 8 m/s² ({cap} N/kg).",
        paper: "rising with g, plateau from about 8 m/s²",
        rule: Rule::RisingToPlateau { min_spearman: TREND_MIN_SPEARMAN, plateau_from_g: PLATEAU_FROM_G, plateau_spread: PLATEAU_SPREAD },
    },
    Claim {
        topic: "Vestigial legs",
        claim: "Vestigial legs contribute negligible ground reaction force.",
        paper: "negligible (no number given)",
        rule: Rule::NegligibleLoad,
    },
    Claim {
        topic: "Gaits",
        claim: "At 30 N/kg aerial gaits are common among Moon survivors and absent at Earth.",
        paper: "",
        rule: Rule::Within {
            quantity: Quantity::AerialFraction,
            cap: 30.0,
            paper: &[("Moon", 0.65), ("Earth", 0.0)],
            tolerance: GAIT_TOLERANCE,
        },
    },
    Claim {
        topic: "Gaits",
        claim: "At 120 N/kg aerial gaits persist even at Earth.",
        paper: "above 24% at Earth",
        rule: Rule::Above { quantity: Quantity::AerialFraction, environment: "Earth", cap: 120.0, threshold: 0.24 },
    },
    Claim {
        topic: "Gradients",
        claim: "Morphology gradients are comparable to or larger than control gradients in every environment ({cap} N/kg).",
        paper: "in all nine environments",
        rule: Rule::ComparableGradients { ratio: COMPARABLE_RATIO },
    },
    Claim {
        topic: "Gradients",
        claim: "The stance parameters s_x, s_y have near-zero gradients everywhere ({cap} N/kg).",
        paper: "near zero in all environments",
        rule: Rule::NearZeroStance { limit: NEAR_ZERO },
    },
];

impl Claim {
    fn finding(&self, cap: Option<f64>, paper: String, ours: String, rule: String, ok: Option<bool>, numbers: Vec<Number>) -> Finding {
        let claim = match cap {
            Some(cap) => self.claim.replace("{cap}", &format!("{cap}")),
            None => self.claim.to_string(),
        };
        let numbers = numbers.into_iter().filter(|n| n.value.is_finite()).collect();
        Finding { topic: self.topic.into(), claim, paper, ours, rule, verdict: Verdict::of(ok), numbers }
    }
}

/// Every SPEC 12 finding beside our numbers: each claim of [`CLAIMS`] checked by its rule.
pub fn findings(a: &Analysis) -> Vec<Finding> {
    findings_of(CLAIMS, a)
}

/// The findings of `claims` beside our numbers, in their order (the per-gradient-map claims
/// that follow one another checked map by map).
pub fn findings_of(claims: &[Claim], a: &Analysis) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < claims.len() {
        if claims[i].rule.per_gradient_map() {
            let run = claims[i..].iter().take_while(|c| c.rule.per_gradient_map()).count();
            for map in &a.gradient_maps {
                for c in &claims[i..i + run] {
                    out.push(check_gradients(c, map));
                }
            }
            i += run;
            continue;
        }
        let c = &claims[i];
        match c.rule {
            Rule::Within { quantity, cap, paper, tolerance } => out.push(check_within(c, a, quantity, cap, paper, tolerance)),
            Rule::Above { quantity, environment, cap, threshold } => out.push(check_above(c, a, quantity, environment, cap, threshold)),
            Rule::MonotonicFall => out.extend(check_monotonic(c, a)),
            Rule::RisingToPlateau { min_spearman, plateau_from_g, plateau_spread } => {
                out.extend(check_plateau(c, a, min_spearman, plateau_from_g, plateau_spread))
            }
            Rule::NegligibleLoad => out.extend(check_negligible_load(c, a)),
            Rule::ComparableGradients { .. } | Rule::NearZeroStance { .. } => unreachable!("checked per gradient map above"),
        }
        i += 1;
    }
    out
}

/// The force caps of the morphology table, ascending.
fn caps(a: &Analysis) -> Vec<f64> {
    let mut c: Vec<f64> = a.morphology.iter().map(|r| r.cell.force_cap).collect();
    c.sort_by(f64::total_cmp);
    c.dedup();
    c
}

fn check_within(c: &Claim, a: &Analysis, q: Quantity, cap: f64, paper: &[(&str, f64)], tol: f64) -> Finding {
    let ours: Vec<Lookup> = paper.iter().map(|(env, _)| q.lookup(a, env, cap)).collect();
    let parts: Vec<(Option<(f64, usize)>, f64)> = ours.iter().zip(paper).map(|(o, (_, p))| (o.pair(), *p)).collect();
    let ok = all_within(&parts, tol);
    let numbers = paper
        .iter()
        .zip(&ours)
        .filter_map(|((env, _), o)| match o {
            Lookup::Value(v, n) => Some(Number::new(*env, *v, q.unit()).over(*n)),
            _ => None,
        })
        .collect();
    let join = |f: &dyn Fn(usize) -> String| {
        paper.iter().enumerate().map(|(k, (env, _))| format!("{} ({env})", f(k))).collect::<Vec<_>>().join(" → ")
    };
    c.finding(
        None,
        join(&|k| q.show_value(paper[k].1)),
        join(&|k| q.show(&ours[k])),
        format!("both within {} of the paper's (either outside: differs)", q.show_tolerance(tol)),
        ok,
        numbers,
    )
}

fn check_above(c: &Claim, a: &Analysis, q: Quantity, env: &str, cap: f64, threshold: f64) -> Finding {
    let ours = q.lookup(a, env, cap);
    let (ok, numbers) = match ours {
        Lookup::Value(f, n) => (Some(f > threshold), vec![Number::new(env, f, q.unit()).over(n)]),
        _ => (None, Vec::new()),
    };
    c.finding(
        None,
        c.paper.into(),
        format!("{} ({env})", q.show(&ours)),
        format!("our {env} fraction above {}", pct(threshold)),
        ok,
        numbers,
    )
}

fn check_monotonic(c: &Claim, a: &Analysis) -> Vec<Finding> {
    caps(a)
        .into_iter()
        .map(|cap| {
            let rows: Vec<_> = a.morphology.iter().filter(|r| r.cell.force_cap == cap && r.survivors > 0).collect();
            let series: Vec<(String, f64)> = rows.iter().map(|r| (r.cell.environment.clone(), r.body_mass_fraction.mean)).collect();
            let rises: Vec<String> = series
                .windows(2)
                .filter(|w| w[1].1 > w[0].1)
                .map(|w| format!("{} {} → {} {}", w[0].0, pct(w[0].1), w[1].0, pct(w[1].1)))
                .collect();
            let gs: Vec<f64> = rows.iter().map(|r| r.cell.gravity).collect();
            let rho = spearman(&gs, &series.iter().map(|s| s.1).collect::<Vec<_>>());
            let ok = if series.len() >= 2 { Some(rises.is_empty()) } else { None };
            let ours = if series.len() < 2 {
                "fewer than two environments with survivors".into()
            } else if rises.is_empty() {
                format!("monotonic over {} environments (Spearman ρ = {rho:.2})", series.len())
            } else {
                format!("{} rise(s): {}; Spearman ρ = {rho:.2}", rises.len(), rises.join("; "))
            };
            c.finding(
                Some(cap),
                c.paper.into(),
                ours,
                "the survivor mean never rises from one environment to the next heavier one".into(),
                ok,
                rows.iter()
                    .map(|r| Number::new(r.cell.environment.clone(), r.body_mass_fraction.mean, Unit::Fraction).over(r.survivors))
                    .collect(),
            )
        })
        .collect()
}

fn check_plateau(c: &Claim, a: &Analysis, min_spearman: f64, from_g: f64, max_spread: f64) -> Vec<Finding> {
    caps(a)
        .into_iter()
        .map(|cap| {
            let rows: Vec<_> = a.vestigial.iter().filter(|r| r.cell.force_cap == cap && r.runs > 0).collect();
            let gs: Vec<f64> = rows.iter().map(|r| r.cell.gravity).collect();
            let fr: Vec<f64> = rows.iter().map(|r| r.fraction_runs).collect();
            let rho = spearman(&gs, &fr);
            let high: Vec<f64> = rows.iter().filter(|r| r.cell.gravity >= from_g).map(|r| r.fraction_runs).collect();
            let spread = high.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - high.iter().cloned().fold(f64::INFINITY, f64::min);
            let ok = if rows.len() >= 3 && high.len() >= 2 {
                Some(rho >= min_spearman && spread <= max_spread)
            } else if rows.len() >= 3 && rho.is_finite() && rho < min_spearman {
                Some(false)
            } else {
                None
            };
            let series = rows.iter().map(|r| format!("{} {}", r.cell.environment, pct(r.fraction_runs))).collect::<Vec<_>>().join(", ");
            let ours = format!(
                "{series}; ρ = {}; spread at g ≥ 8: {}",
                if rho.is_finite() { format!("{rho:.2}") } else { "–".into() },
                if high.len() >= 2 { format!("{:.0} points", 100.0 * spread) } else { "–".into() }
            );
            let rule = format!(
                "Spearman ρ(g, fraction of runs) ≥ {min_spearman} and fractions at g ≥ {from_g} within {:.0} points",
                100.0 * max_spread
            );
            let mut numbers: Vec<Number> =
                rows.iter().map(|r| Number::new(r.cell.environment.clone(), r.fraction_runs, Unit::Fraction).over(r.runs)).collect();
            numbers.push(Number::new("ρ", rho, Unit::Plain));
            if high.len() >= 2 {
                numbers.push(Number::new(format!("spread at g ≥ {from_g}"), spread, Unit::Fraction));
            }
            c.finding(Some(cap), c.paper.into(), ours, rule, ok, numbers)
        })
        .collect()
}

fn check_negligible_load(c: &Claim, a: &Analysis) -> Option<Finding> {
    let s = a.contact_summary.first()?;
    let ours = if s.vestigial_legs == 0 {
        "no vestigial legs among survivors".into()
    } else {
        format!(
            "{} vestigial legs of survivors carry {} of their robot's leg load on average (95th percentile {}; functional legs {})",
            s.vestigial_legs,
            pct(s.vestigial_share.mean),
            pct(s.vestigial_share_p95),
            pct(s.functional_share.mean)
        )
    };
    let rule = format!("mean share below {:.0}%", 100.0 * crate::analysis::contact::NEGLIGIBLE_LOAD_SHARE);
    let numbers = if s.vestigial_legs == 0 {
        Vec::new()
    } else {
        vec![Number::new("vestigial share", s.vestigial_share.mean, Unit::Fraction).over(s.vestigial_legs)]
    };
    Some(c.finding(None, c.paper.into(), ours, rule, s.negligible, numbers))
}

fn check_gradients(c: &Claim, map: &crate::analysis::gradient::GradientMap) -> Finding {
    let rows: Vec<_> = map.rows.iter().filter(|r| r.seeds > 0 && r.scale > 0.0).collect();
    let cap = Some(map.force_cap);
    match c.rule {
        Rule::ComparableGradients { ratio } => {
            let ratios: Vec<(String, f64)> = rows
                .iter()
                .map(|r| {
                    let m = r.normalized[..N_MORPHOLOGY].iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
                    let c = r.normalized[N_MORPHOLOGY..].iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
                    (r.environment.clone(), if c > 0.0 { m / c } else { f64::INFINITY })
                })
                .collect();
            let failing: Vec<String> = ratios.iter().filter(|(_, q)| !(*q >= ratio)).map(|(e, q)| format!("{e} {q:.2}")).collect();
            let min_ratio = ratios.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
            let ours = if rows.is_empty() {
                "no gradients".into()
            } else if failing.is_empty() {
                format!("max |morphology| / max |control| ≥ {min_ratio:.2} in all {} environments", rows.len())
            } else {
                format!("ratio below {ratio} in {} of {}: {}", failing.len(), rows.len(), failing.join(", "))
            };
            let rule = format!("in every environment, max |normalised morphology entry| ≥ {ratio} × max |normalised control entry|");
            let numbers = if rows.is_empty() { Vec::new() } else { vec![Number::new("least ratio", min_ratio, Unit::Plain)] };
            c.finding(cap, c.paper.into(), ours, rule, if rows.is_empty() { None } else { Some(failing.is_empty()) }, numbers)
        }
        Rule::NearZeroStance { limit } => {
            let stance: Vec<(String, f64)> = rows
                .iter()
                .map(|r| (r.environment.clone(), r.normalized[STANCE_HALF_LENGTH].abs().max(r.normalized[STANCE_HALF_WIDTH].abs())))
                .collect();
            let big: Vec<String> = stance.iter().filter(|(_, v)| *v > limit).map(|(e, v)| format!("{e} {v:.2}")).collect();
            let worst = stance.iter().map(|s| s.1).fold(0.0f64, f64::max);
            let ours = if rows.is_empty() {
                "no gradients".into()
            } else if big.is_empty() {
                format!("largest |normalised s_x|, |s_y| = {worst:.2}")
            } else {
                format!("above {limit} in {} of {}: {}", big.len(), rows.len(), big.join(", "))
            };
            let rule = format!("|normalised s_x| and |s_y| ≤ {limit} in every environment");
            let numbers = if rows.is_empty() { Vec::new() } else { vec![Number::new("largest |s|", worst, Unit::Plain)] };
            c.finding(cap, c.paper.into(), ours, rule, if rows.is_empty() { None } else { Some(big.is_empty()) }, numbers)
        }
        _ => unreachable!("only the gradient rules are checked per map"),
    }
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
