//! How much of a study's answer is the seeds it drew: 90% bootstrap intervals over seeds for
//! every number the paper's findings read, and for survival and body mass per cell, and each
//! finding judged *inconclusive* where its interval straddles the rule's threshold.
//!
//! **Resampling.** A replicate draws, in every cell (environment × force cap) of `n` trials,
//! `n` trials with replacement from that cell's (a stratified bootstrap: every replicate has
//! every cell, at its own size). Every analysis and every finding's rule then runs on the
//! replicate exactly as on the study ([`Analysis::compute`], [`findings`]). Replicate `k` draws
//! from ChaCha8 seeded with the settings' seed on stream `k`, so the result does not depend on
//! how many threads share the work.
//!
//! **Intervals.** A number's 90% interval is the 5th to the 95th percentile of its values over
//! the replicates in which it exists (the percentile bootstrap; [`percentile`]'s linear
//! interpolation). A mean over survivors does not exist in a replicate that drew none.
//!
//! **Judgement.** A finding *agrees* when its rule agrees in at least 95% of all replicates,
//! *differs* when it differs in at least 95%, has *no data* when the study itself gives no
//! verdict, and is *inconclusive* otherwise. For a rule that compares one statistic with a
//! threshold this is the interval rule: the rule agrees in a replicate exactly when the
//! statistic is on the agreeing side, so at least 95% agree exactly when the 5th (or 95th)
//! percentile, and with it the whole 90% interval, is on that side (up to the interpolation
//! between the two replicates next to that percentile). A rule over several numbers
//! (all within a tolerance, never rising) is the same rule on its deciding statistic, the worst
//! of them. A replicate whose rule has no verdict counts for neither side.

use crate::analysis::findings::{findings, Finding, Number, Verdict};
use crate::analysis::stats::percentile;
use crate::analysis::{cells, Analysis, Cell};
use crate::sim::SurvivorCriteria;
use crate::study::TrialRecord;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

/// Replicates by default.
pub const RESAMPLES: usize = 1000;
/// The interval's coverage.
pub const LEVEL: f64 = 0.90;
/// The share of replicates that decides a verdict: `(1 + LEVEL) / 2`.
pub const DECISIVE_SHARE: f64 = (1.0 + LEVEL) / 2.0;
/// A number over fewer trials or survivors than this is shown with its count.
pub const FEW: usize = 5;
/// The random seed by default (any fixed number: the intervals are reproducible).
pub const SEED: u64 = 2026;

/// How to resample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Settings {
    /// Replicates.
    pub resamples: usize,
    /// ChaCha8's seed.
    pub seed: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings { resamples: RESAMPLES, seed: SEED }
    }
}

/// A 90% interval over the replicates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// The 5th percentile.
    pub lo: f64,
    /// The 95th percentile.
    pub hi: f64,
    /// The replicates in which the number exists.
    pub replicates: usize,
}

impl Interval {
    /// The interval of `values` (`None` if empty).
    pub fn of(values: &[f64]) -> Option<Interval> {
        let tail = (1.0 - LEVEL) / 2.0;
        (!values.is_empty()).then(|| Interval {
            lo: percentile(values, tail),
            hi: percentile(values, 1.0 - tail),
            replicates: values.len(),
        })
    }
}

/// How a finding stands once the seeds are resampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Judgement {
    /// The rule agrees in at least 95% of the replicates.
    Agrees,
    /// The rule differs in at least 95% of the replicates.
    Differs,
    /// Neither: the interval straddles the rule's threshold.
    Inconclusive,
    /// The study gives no verdict.
    NoData,
}

impl Judgement {
    /// `agrees`, `differs`, `inconclusive`, `no data`.
    pub fn label(self) -> &'static str {
        match self {
            Judgement::Agrees => "agrees",
            Judgement::Differs => "differs",
            Judgement::Inconclusive => "inconclusive",
            Judgement::NoData => "no data",
        }
    }
    fn of(point: Verdict, agreeing: f64, differing: f64) -> Judgement {
        if point == Verdict::NoData {
            Judgement::NoData
        } else if agreeing >= DECISIVE_SHARE {
            Judgement::Agrees
        } else if differing >= DECISIVE_SHARE {
            Judgement::Differs
        } else {
            Judgement::Inconclusive
        }
    }
}

/// A number of a finding with its interval.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JudgedNumber {
    /// The study's number.
    pub number: Number,
    /// Its interval over the replicates (`None` if no replicate has it).
    pub interval: Option<Interval>,
}

impl JudgedNumber {
    /// `Titan 84% [80%, 88%]`, and `(n = 3)` after a number over fewer than [`FEW`] trials or
    /// survivors, whose interval says little (one survivor's is a point).
    pub fn show(&self) -> String {
        let unit = self.number.unit;
        let few = match self.number.support {
            Some(n) if n < FEW => format!(" (n = {n})"),
            _ => String::new(),
        };
        match self.interval {
            Some(i) => format!("{} {} [{}, {}]{few}", self.number.name, unit.show(self.number.value), unit.show(i.lo), unit.show(i.hi)),
            None => format!("{} {}{few}", self.number.name, unit.show(self.number.value)),
        }
    }
}

/// A finding of the study with its numbers' intervals and its judgement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JudgedFinding {
    /// The finding on the study's own records.
    pub finding: Finding,
    /// Its numbers, each with its interval.
    pub numbers: Vec<JudgedNumber>,
    /// The share of replicates in which the rule agrees.
    pub agreeing: f64,
    /// The share in which it differs.
    pub differing: f64,
    /// The judgement.
    pub judgement: Judgement,
}

impl JudgedFinding {
    /// The numbers with their intervals, `; `-separated (`–` for none).
    pub fn show_numbers(&self) -> String {
        if self.numbers.is_empty() {
            "–".into()
        } else {
            self.numbers.iter().map(JudgedNumber::show).collect::<Vec<_>>().join("; ")
        }
    }
}

/// Survival and body mass of one cell with their intervals.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JudgedCell {
    /// The cell.
    pub cell: Cell,
    /// Trials.
    pub runs: usize,
    /// Survivors.
    pub survivors: usize,
    /// `survivors / runs`.
    pub survival: f64,
    /// Its interval.
    pub survival_interval: Option<Interval>,
    /// The survivors' mean body mass fraction (NaN without survivors).
    pub body_mass_fraction: f64,
    /// Its interval, over the replicates that drew a survivor.
    pub body_mass_fraction_interval: Option<Interval>,
}

/// A study's findings and cells, resampled.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Resampled {
    /// How it was resampled.
    pub settings: Settings,
    /// The findings, in the study's order.
    pub findings: Vec<JudgedFinding>,
    /// The cells, in the analysis's order.
    pub cells: Vec<JudgedCell>,
}

/// What one replicate yields: its findings, and per cell (in `cells` order) the survival and
/// the survivors' mean body mass fraction.
struct Replicate {
    findings: Vec<Finding>,
    cells: Vec<(f64, f64)>,
}

fn replicate(a: &Analysis) -> Replicate {
    let cells = a
        .survival
        .iter()
        .map(|s| {
            let m = a.morphology.iter().find(|m| m.cell == s.cell && m.survivors > 0).map_or(f64::NAN, |m| m.body_mass_fraction.mean);
            (s.rate, m)
        })
        .collect();
    Replicate { findings: findings(a), cells }
}

/// Replicates drawn at once (in parallel) before they are tallied.
const CHUNK: usize = 1024;

/// What the judgement reads of the replicates, gathered one replicate at a time in their
/// order: per finding of the study, the replicates whose rule agrees and differs and the
/// values of each of its numbers (in the replicates that have the finding and the number);
/// per cell, the finite survival rates and body mass fractions.
struct Tally {
    agreeing: Vec<usize>,
    differing: Vec<usize>,
    values: Vec<Vec<Vec<f64>>>,
    cells: Vec<(Vec<f64>, Vec<f64>)>,
}

impl Tally {
    fn new(study: &Replicate, cells: usize) -> Tally {
        Tally {
            agreeing: vec![0; study.findings.len()],
            differing: vec![0; study.findings.len()],
            values: study.findings.iter().map(|f| vec![Vec::new(); f.numbers.len()]).collect(),
            cells: vec![(Vec::new(), Vec::new()); cells],
        }
    }

    fn add(&mut self, study: &Replicate, r: &Replicate) {
        for (i, f) in study.findings.iter().enumerate() {
            let Some(g) = r.findings.iter().find(|g| g.claim == f.claim) else { continue };
            match g.verdict {
                Verdict::Agrees => self.agreeing[i] += 1,
                Verdict::Differs => self.differing[i] += 1,
                _ => {}
            }
            for (num, values) in f.numbers.iter().zip(&mut self.values[i]) {
                if let Some(m) = g.numbers.iter().find(|m| m.name == num.name) {
                    values.push(m.value);
                }
            }
        }
        for (c, (survival, body)) in self.cells.iter_mut().enumerate() {
            let (s, b) = r.cells[c];
            if s.is_finite() {
                survival.push(s);
            }
            if b.is_finite() {
                body.push(b);
            }
        }
    }
}

/// Resample `records` (one study, analysed with `criteria`) and judge its findings.
/// `tick` is called once per finished replicate (a progress bar).
pub fn resample(records: &[TrialRecord], criteria: &SurvivorCriteria, settings: Settings, tick: &(dyn Fn() + Sync)) -> Resampled {
    // The analyses read neither loss curve: the replicates copy records without them.
    let lean: Vec<TrialRecord> =
        records.iter().map(|r| TrialRecord { loss_curve: Vec::new(), best_curve: Vec::new(), ..r.clone() }).collect();
    let groups: Vec<Vec<&TrialRecord>> = cells(&lean).into_iter().map(|(_, g)| g).collect();
    let analysis = Analysis::compute(&lean, criteria);
    let study = replicate(&analysis);
    // The replicates are drawn in chunks and each is reduced at once to what the judgement
    // reads (its verdicts, the values of the study's numbers, its cells' two numbers), in
    // replicate order: a replicate's findings are kilobytes, and at the bound of
    // `--resamples` all of them kept had exhausted memory (issue 35).
    let draw = |k: usize| {
        let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
        rng.set_stream(k as u64);
        let drawn: Vec<TrialRecord> =
            groups.iter().flat_map(|g| (0..g.len()).map(|_| g[rng.random_range(0..g.len())].clone()).collect::<Vec<_>>()).collect();
        let r = replicate(&Analysis::compute(&drawn, criteria));
        tick();
        r
    };
    let mut tally = Tally::new(&study, analysis.survival.len());
    for start in (0..settings.resamples).step_by(CHUNK) {
        let chunk: Vec<Replicate> = (start..(start + CHUNK).min(settings.resamples)).into_par_iter().map(draw).collect();
        for r in &chunk {
            tally.add(&study, r);
        }
    }
    let n = settings.resamples.max(1) as f64;
    let findings = study
        .findings
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let (agreeing, differing) = (tally.agreeing[i] as f64 / n, tally.differing[i] as f64 / n);
            let numbers = f
                .numbers
                .iter()
                .zip(&tally.values[i])
                .map(|(num, values)| JudgedNumber { number: num.clone(), interval: Interval::of(values) })
                .collect();
            JudgedFinding { finding: f.clone(), numbers, agreeing, differing, judgement: Judgement::of(f.verdict, agreeing, differing) }
        })
        .collect();
    // The study's own survival table, computed once above.
    let cells = analysis
        .survival
        .iter()
        .enumerate()
        .map(|(c, s)| JudgedCell {
            cell: s.cell.clone(),
            runs: s.runs,
            survivors: s.survivors,
            survival: s.rate,
            survival_interval: Interval::of(&tally.cells[c].0),
            body_mass_fraction: study.cells[c].1,
            body_mass_fraction_interval: Interval::of(&tally.cells[c].1),
        })
        .collect();
    Resampled { settings, findings, cells }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::synthetic::{record, study, theta};

    fn quiet() {}

    #[test]
    fn intervals_hold_the_study_and_are_reproducible() {
        let recs = study(12);
        let criteria = SurvivorCriteria::default();
        let settings = Settings { resamples: 200, seed: 7 };
        let a = resample(&recs, &criteria, settings, &quiet);
        let b = resample(&recs, &criteria, settings, &quiet);
        assert_eq!(a, b, "the same seed gives the same intervals");
        assert_eq!(a.findings.len(), findings(&Analysis::compute(&recs, &criteria)).len());
        for c in &a.cells {
            let i = c.survival_interval.expect("every replicate has every cell");
            assert_eq!(i.replicates, 200);
            assert!(0.0 <= i.lo && i.lo <= i.hi && i.hi <= 1.0, "{c:?}");
        }
        // Some cell's seeds disagree, so some interval has width.
        assert!(a.cells.iter().any(|c| c.survival_interval.is_some_and(|i| i.hi > i.lo)));
        let other = resample(&recs, &criteria, Settings { resamples: 200, seed: 8 }, &quiet);
        assert_ne!(a.cells, other.cells, "another seed draws other replicates");
    }

    #[test]
    fn a_cell_of_identical_trials_has_a_point_interval() {
        let recs: Vec<TrialRecord> = (0..10).map(|s| record("Earth", 9.81, 60.0, s, theta([0.1; 4], 0.2, [0.0; 3]))).collect();
        let r = resample(&recs, &SurvivorCriteria::default(), Settings { resamples: 50, seed: 1 }, &quiet);
        let c = &r.cells[0];
        assert_eq!((c.runs, c.survivors, c.survival), (10, 10, 1.0));
        let i = c.survival_interval.unwrap();
        assert_eq!((i.lo, i.hi), (1.0, 1.0));
        let m = c.body_mass_fraction_interval.unwrap();
        assert_eq!((m.lo, m.hi), (c.body_mass_fraction, c.body_mass_fraction));
    }

    #[test]
    fn a_finding_is_inconclusive_where_the_seeds_straddle_its_threshold() {
        // "At 120 N/kg aerial gaits persist even at Earth": above 24% of survivors.
        let pronk = theta([0.1; 4], 0.2, [0.0, 0.0, 0.0]);
        let walk = theta([0.1; 4], 0.2, [90.0, 180.0, 270.0]);
        let earth = |aerial: u64, n: u64| -> Vec<TrialRecord> {
            (0..n).map(|s| record("Earth", 9.81, 120.0, s, if s < aerial { pronk } else { walk })).collect()
        };
        let judge = |recs: &[TrialRecord]| {
            let r = resample(recs, &SurvivorCriteria::default(), Settings { resamples: 400, seed: 3 }, &quiet);
            r.findings.into_iter().find(|f| f.finding.claim.contains("persist")).unwrap()
        };
        // 60 of 100: far above; 0 of 100: far below; 6 of 20 (30%): the interval holds 24%.
        let clear = judge(&earth(60, 100));
        assert_eq!((clear.finding.verdict, clear.judgement), (Verdict::Agrees, Judgement::Agrees), "{clear:?}");
        let none = judge(&earth(0, 100));
        assert_eq!(none.judgement, Judgement::Differs, "{none:?}");
        let close = judge(&earth(6, 20));
        assert_eq!(close.finding.verdict, Verdict::Agrees);
        assert_eq!(close.judgement, Judgement::Inconclusive, "{close:?}");
        let i = close.numbers[0].interval.unwrap();
        assert!(i.lo < 0.24 && 0.24 < i.hi, "the interval straddles the threshold: {i:?}");
        assert!(close.show_numbers().starts_with("Earth 30% ["), "{}", close.show_numbers());
    }

    #[test]
    fn the_share_rule_is_the_interval_rule() {
        // For a one-number rule, "agrees in at least 95% of replicates" and "the 90% interval
        // lies above the threshold" are the same decision.
        let walk = theta([0.1; 4], 0.2, [90.0, 180.0, 270.0]);
        let pronk = theta([0.1; 4], 0.2, [0.0, 0.0, 0.0]);
        for aerial in [4u64, 6, 8, 9, 10, 12] {
            let recs: Vec<TrialRecord> = (0..24).map(|s| record("Earth", 9.81, 120.0, s, if s < aerial { pronk } else { walk })).collect();
            let r = resample(&recs, &SurvivorCriteria::default(), Settings { resamples: 300, seed: 11 }, &quiet);
            let f = r.findings.iter().find(|f| f.finding.claim.contains("persist")).unwrap();
            let i = f.numbers[0].interval.unwrap();
            assert_eq!(f.judgement == Judgement::Agrees, i.lo > 0.24, "aerial {aerial}: {f:?}");
            assert_eq!(f.judgement == Judgement::Differs, i.hi <= 0.24, "aerial {aerial}: {f:?}");
        }
    }
}
