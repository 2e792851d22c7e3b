//! What a store holds compared with the study's configuration: which environments, force caps
//! and seeds are missing (a study still running, or one run on a subset), and which records
//! lie outside the configuration. The report states this at the top, and every figure renders
//! with what is there.

use crate::study::TrialRecord;
use serde::Serialize;

/// One (environment, force cap) the configuration asks for, with its seed indices `0..seeds`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExpectedCell {
    /// Environment name.
    pub environment: String,
    /// Gravity, m/s².
    pub gravity: f64,
    /// Force cap, N/kg.
    pub force_cap: f64,
    /// Seeds `0..seeds`.
    pub seeds: u64,
}

/// A configured cell that is only partly present.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellGap {
    /// Environment name.
    pub environment: String,
    /// Force cap, N/kg.
    pub force_cap: f64,
    /// Seeds present.
    pub present: u64,
    /// Seeds configured.
    pub expected: u64,
    /// The missing seed indices, as ranges (`"3-7, 12"`).
    pub missing_seeds: String,
}

/// The store's coverage of the configuration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Coverage {
    /// Trials the configuration asks for.
    pub expected_trials: u64,
    /// Of those, trials present.
    pub present_trials: u64,
    /// Configured cells with no trial at all: `(environment, force cap)`.
    pub missing_cells: Vec<(String, f64)>,
    /// Configured cells with some trials missing.
    pub partial_cells: Vec<CellGap>,
    /// Records outside the configuration (another environment, cap, or seed index).
    pub unexpected: usize,
}

impl Coverage {
    /// Every configured trial is present.
    pub fn complete(&self) -> bool {
        self.present_trials == self.expected_trials
    }

    /// Human-readable lines: empty when complete and nothing unexpected.
    pub fn describe(&self) -> Vec<String> {
        let mut lines = Vec::new();
        if !self.complete() {
            lines.push(format!(
                "The store holds {} of the {} trials the study's configuration asks for ({:.0}%).",
                self.present_trials,
                self.expected_trials,
                100.0 * self.present_trials as f64 / self.expected_trials.max(1) as f64
            ));
        }
        if !self.missing_cells.is_empty() {
            // Group by force cap for readability.
            let mut caps: Vec<f64> = self.missing_cells.iter().map(|c| c.1).collect();
            caps.sort_by(f64::total_cmp);
            caps.dedup();
            for cap in caps {
                let envs: Vec<&str> = self.missing_cells.iter().filter(|c| c.1 == cap).map(|c| c.0.as_str()).collect();
                lines.push(format!("Missing entirely at {cap} N/kg: {}.", envs.join(", ")));
            }
        }
        for gap in &self.partial_cells {
            lines.push(format!(
                "{} at {} N/kg: {} of {} seeds (missing seeds {}).",
                gap.environment, gap.force_cap, gap.present, gap.expected, gap.missing_seeds
            ));
        }
        if self.unexpected > 0 {
            lines.push(format!("{} stored trials lie outside the configuration; they are analysed too.", self.unexpected));
        }
        lines
    }
}

/// Seed indices as compact ranges: `[0,1,2,5,7,8]` → `"0-2, 5, 7-8"`.
pub(crate) fn ranges(seeds: &[u64]) -> String {
    let mut parts = Vec::new();
    let mut k = 0;
    while k < seeds.len() {
        let mut j = k;
        while j + 1 < seeds.len() && seeds[j + 1] == seeds[j] + 1 {
            j += 1;
        }
        parts.push(if j == k { seeds[k].to_string() } else { format!("{}-{}", seeds[k], seeds[j]) });
        k = j + 1;
    }
    parts.join(", ")
}

/// Compare the records with the configured cells.
pub fn coverage(records: &[TrialRecord], expected: &[ExpectedCell]) -> Coverage {
    let mut out = Coverage { expected_trials: 0, present_trials: 0, missing_cells: Vec::new(), partial_cells: Vec::new(), unexpected: 0 };
    for cell in expected {
        out.expected_trials += cell.seeds;
        let mut present: Vec<u64> = records
            .iter()
            .filter(|r| r.force_cap == cell.force_cap && r.environment == cell.environment && r.seed < cell.seeds)
            .map(|r| r.seed)
            .collect();
        present.sort_unstable();
        present.dedup();
        let n = present.len() as u64;
        out.present_trials += n;
        if n == 0 {
            out.missing_cells.push((cell.environment.clone(), cell.force_cap));
        } else if n < cell.seeds {
            let missing: Vec<u64> = (0..cell.seeds).filter(|s| present.binary_search(s).is_err()).collect();
            out.partial_cells.push(CellGap {
                environment: cell.environment.clone(),
                force_cap: cell.force_cap,
                present: n,
                expected: cell.seeds,
                missing_seeds: ranges(&missing),
            });
        }
    }
    out.unexpected = records
        .iter()
        .filter(|r| !expected.iter().any(|c| c.force_cap == r.force_cap && c.environment == r.environment && r.seed < c.seeds))
        .count();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::synthetic::{record, theta};

    #[test]
    fn names_what_is_missing() {
        let t = theta([0.1; 4], 0.2, [0.0; 3]);
        let cell = |e: &str, g, a| ExpectedCell { environment: e.into(), gravity: g, force_cap: a, seeds: 4 };
        let expected = vec![cell("Moon", 1.62, 30.0), cell("Earth", 9.81, 30.0), cell("Moon", 1.62, 60.0)];
        let recs = vec![
            record("Moon", 1.62, 30.0, 0, t),
            record("Moon", 1.62, 30.0, 1, t),
            record("Moon", 1.62, 30.0, 3, t),
            record("Moon", 1.62, 60.0, 0, t),
            record("Moon", 1.62, 60.0, 1, t),
            record("Moon", 1.62, 60.0, 2, t),
            record("Moon", 1.62, 60.0, 3, t),
            record("Mars", 3.71, 60.0, 0, t),
        ];
        let c = coverage(&recs, &expected);
        assert_eq!((c.expected_trials, c.present_trials), (12, 7));
        assert!(!c.complete());
        assert_eq!(c.missing_cells, vec![("Earth".to_string(), 30.0)]);
        assert_eq!(c.partial_cells.len(), 1);
        assert_eq!(c.partial_cells[0].missing_seeds, "2");
        assert_eq!(c.unexpected, 1);
        let text = c.describe().join("\n");
        assert!(text.contains("7 of the 12") && text.contains("Earth") && text.contains("missing seeds 2"), "{text}");
        assert_eq!(ranges(&[0, 1, 2, 5, 7, 8]), "0-2, 5, 7-8");
    }
}
