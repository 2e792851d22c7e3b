//! The report's tables: one [`Table`] per analysis, written as CSV (full precision, fractions
//! as fractions, lengths in metres) and shown in `summary.md` and `index.html` (rounded,
//! fractions as percentages).

use crate::analysis::coverage::Coverage;
use crate::analysis::findings::Finding;
use crate::analysis::gait::{gait_of, GaitClass, GaitPattern};
use crate::analysis::stats::Spread;
use crate::analysis::survivors::is_survivor;
use crate::analysis::vestigial::vestigial_count;
use crate::analysis::Analysis;
use crate::model::constants::LEG_NAMES;
use crate::model::design::{BODY_RADIUS, PARAM_NAMES};
use crate::study::{TrialRecord, TrialStatus};
use std::path::Path;

/// One table cell.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// Text.
    Text(String),
    /// A count.
    Count(usize),
    /// A number, shown with this many decimals.
    Num(f64, usize),
    /// A number the user gave (a slope, a ground's `mu`), shown with at least this many
    /// decimals and as many as it has, so that two values given never read as one (`0.901`
    /// and `0.904`, not `0.90` twice); beyond 12 decimals, short in exponent form (`1e-300`).
    Given(f64, usize),
    /// A fraction, shown as a percentage.
    Frac(f64),
}

impl Value {
    /// The CSV form: full precision, NaN as empty.
    pub fn csv(&self) -> String {
        match self {
            Value::Text(t) => t.clone(),
            Value::Count(n) => n.to_string(),
            Value::Num(v, _) | Value::Given(v, _) | Value::Frac(v) => {
                if v.is_finite() {
                    format!("{v}")
                } else {
                    String::new()
                }
            }
        }
    }
    /// The display form: rounded, NaN as `–`.
    pub fn display(&self) -> String {
        match self {
            Value::Text(t) => t.clone(),
            Value::Count(n) => n.to_string(),
            Value::Num(v, d) => {
                if v.is_finite() {
                    format!("{v:.d$}", d = *d)
                } else {
                    "–".into()
                }
            }
            Value::Given(v, least) => {
                let decimals = format!("{v}").split('.').nth(1).map_or(0, str::len);
                if !v.is_finite() {
                    "–".into()
                } else if decimals <= 12 {
                    format!("{v:.d$}", d = decimals.max(*least))
                } else {
                    crate::number::short(*v).to_string()
                }
            }
            Value::Frac(v) => {
                if v.is_finite() {
                    format!("{:.0}%", 100.0 * v)
                } else {
                    "–".into()
                }
            }
        }
    }
}

fn t(s: impl Into<String>) -> Value {
    Value::Text(s.into())
}

impl Value {
    /// A gravity, m/s², with two decimals as the paper writes its nine (`2.50`), or as many as
    /// it has, up to six (a destination's `1.315`, `0.113`): a table never rounds a named
    /// gravity into another.
    pub fn gravity(g: f64) -> Value {
        let decimals = if g.is_finite() { format!("{g}").split('.').nth(1).map_or(0, str::len) } else { 0 };
        Value::Num(g, decimals.clamp(2, 6))
    }
}

/// A table with a file name, a title and a note on how to read it.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// CSV file name (`survival.csv`).
    pub file: String,
    /// Title.
    pub title: String,
    /// How to read it.
    pub note: String,
    /// Column headers.
    pub headers: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<Value>>,
    /// Shown in summary.md and index.html (false: CSV only, e.g. the per-trial table).
    pub shown: bool,
}

impl Table {
    /// The CSV text (the `csv` crate's quoting; `\n` line ends). Text cells that a spreadsheet
    /// would run as a formula get a leading `'`; number cells are written as numbers.
    pub fn to_csv(&self) -> String {
        let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
        let header: Vec<String> = self.headers.iter().map(|h| super::text::csv_text(&super::text::clean(h))).collect();
        w.write_record(&header).expect("writing to memory");
        for row in &self.rows {
            let cells: Vec<String> = row
                .iter()
                .map(|v| match v {
                    Value::Text(t) => super::text::csv_text(&super::text::clean(t)),
                    other => other.csv(),
                })
                .collect();
            w.write_record(&cells).expect("writing to memory");
        }
        String::from_utf8(w.into_inner().expect("writing to memory")).expect("UTF-8 in, UTF-8 out")
    }

    /// A Markdown table; every cell escaped for Markdown.
    pub fn to_markdown(&self) -> String {
        let esc = super::text::markdown;
        let mut out = format!("| {} |\n", self.headers.iter().map(|h| esc(h)).collect::<Vec<_>>().join(" | "));
        out.push_str(&format!("|{}\n", "---|".repeat(self.headers.len())));
        for row in &self.rows {
            out.push_str(&format!("| {} |\n", row.iter().map(|v| esc(&v.display())).collect::<Vec<_>>().join(" | ")));
        }
        out
    }

    /// Write the CSV into `dir` (atomically).
    pub fn write_csv(&self, dir: &Path) -> Result<(), crate::files::FileError> {
        crate::files::write_atomic(&dir.join(&self.file), self.to_csv().as_bytes())
    }
}

fn spread_cols(prefix: &str, unit: &str) -> Vec<String> {
    ["mean", "sd", "min", "max"].iter().map(|s| format!("{prefix} {s}{unit}")).collect()
}

fn spread_vals(s: &Spread, frac: bool, decimals: usize) -> Vec<Value> {
    [s.mean, s.sd, s.min, s.max].iter().map(|&v| if frac { Value::Frac(v) } else { Value::Num(v, decimals) }).collect()
}

fn cell_vals(c: &crate::analysis::Cell) -> Vec<Value> {
    vec![t(&c.environment), Value::gravity(c.gravity), Value::Num(c.force_cap, 0)]
}

fn cell_cols() -> Vec<String> {
    vec!["environment".into(), "g (m/s²)".into(), "force cap (N/kg)".into()]
}

/// Every table of the report, in the order the report shows them.
pub fn all_tables(records: &[TrialRecord], a: &Analysis, findings: &[Finding]) -> Vec<Table> {
    let mut out = vec![findings_table(findings), survival_table(a), morphology_table(a), vestigial_table(a)];
    out.push(contact_summary_table(a));
    out.push(contact_table(a));
    out.push(gait_table(a));
    out.push(airborne_table(a));
    out.push(gradient_table(a));
    out.push(trials_table(records, a));
    out
}

fn findings_table(findings: &[Finding]) -> Table {
    Table {
        file: "findings.csv".into(),
        title: "The paper's findings beside ours".into(),
        note: "Each verdict is computed from our numbers by the rule given.".into(),
        headers: ["topic", "claim", "paper", "ours", "rule", "verdict"].map(String::from).to_vec(),
        rows: findings.iter().map(|f| vec![t(&f.topic), t(&f.claim), t(&f.paper), t(&f.ours), t(&f.rule), t(f.verdict.label())]).collect(),
        shown: true,
    }
}

fn survival_table(a: &Analysis) -> Table {
    let mut headers = cell_cols();
    headers.extend(
        ["trials", "failed", "survivors", "survival rate", "d_x too short", "body dragged", "body sank", "legs collided"].map(String::from),
    );
    Table {
        file: "survival.csv".into(),
        title: "Survivors".into(),
        note: format!(
            "A survivor climbs d_x > {} m, its body is on the ground in at most {:.0}% of substeps and never sinks deeper than {} m, \
             and no two legs overlap by more than {} m. A trial can fail several criteria.",
            a.criteria.min_d_x,
            100.0 * a.criteria.max_body_contact_frac,
            a.criteria.max_body_penetration,
            a.criteria.max_leg_overlap
        ),
        headers,
        rows: a
            .survival
            .iter()
            .map(|r| {
                let mut v = cell_vals(&r.cell);
                v.extend([
                    Value::Count(r.runs),
                    Value::Count(r.failed),
                    Value::Count(r.survivors),
                    Value::Frac(r.rate),
                    Value::Count(r.too_short),
                    Value::Count(r.body_dragged),
                    Value::Count(r.body_sank),
                    Value::Count(r.legs_collided),
                ]);
                v
            })
            .collect(),
        shown: true,
    }
}

fn morphology_table(a: &Analysis) -> Table {
    let mut headers = cell_cols();
    headers.push("survivors".into());
    headers.extend(spread_cols("body mass fraction", ""));
    headers.extend(spread_cols("r_b", " (m)"));
    headers.push("body mass fraction, all finished runs, mean".into());
    Table {
        file: "morphology.csv".into(),
        title: "Body mass fraction and body radius among survivors".into(),
        note: "Body mass fraction m_b/M (M = 12 kg) and body radius r_b; sd is the sample standard deviation.".into(),
        headers,
        rows: a
            .morphology
            .iter()
            .map(|r| {
                let mut v = cell_vals(&r.cell);
                v.push(Value::Count(r.survivors));
                v.extend(spread_vals(&r.body_mass_fraction, true, 0));
                v.extend(spread_vals(&r.body_radius, false, 3));
                v.push(Value::Frac(r.body_mass_fraction_all.mean));
                v
            })
            .collect(),
        shown: true,
    }
}

fn vestigial_table(a: &Analysis) -> Table {
    let mut headers = cell_cols();
    headers.extend(
        ["finished runs", "with vestigial leg", "fraction of runs", "survivors", "survivors with vestigial leg", "fraction of survivors"]
            .map(String::from),
    );
    headers.extend((0..=4).map(|k| format!("runs with {k} vestigial")));
    headers.extend((0..=4).map(|k| format!("survivors with {k} vestigial")));
    headers.extend(LEG_NAMES.iter().map(|n| format!("{n} vestigial (runs)")));
    Table {
        file: "vestigial.csv".into(),
        title: "Vestigial legs (radius below 7 cm)".into(),
        note: "Finished runs and survivors with at least one vestigial leg, how many legs, and which.".into(),
        headers,
        rows: a
            .vestigial
            .iter()
            .map(|r| {
                let mut v = cell_vals(&r.cell);
                v.extend([
                    Value::Count(r.runs),
                    Value::Count(r.runs_with_vestigial),
                    Value::Frac(r.fraction_runs),
                    Value::Count(r.survivors),
                    Value::Count(r.survivors_with_vestigial),
                    Value::Frac(r.fraction_survivors),
                ]);
                v.extend(r.legs_histogram_runs.iter().map(|&n| Value::Count(n)));
                v.extend(r.legs_histogram_survivors.iter().map(|&n| Value::Count(n)));
                v.extend(r.per_leg_runs.iter().map(|&n| Value::Count(n)));
                v
            })
            .collect(),
        shown: true,
    }
}

fn contact_summary_table(a: &Analysis) -> Table {
    Table {
        file: "contact_summary.csv".into(),
        title: "Do vestigial legs carry negligible load?".into(),
        note: format!(
            "Pooled over every environment and force cap: each leg's mean normal ground force over the trajectory, its share of \
             the four legs' total, its fraction of substeps in contact, and its share of the legs' mass. \"Negligible\": a mean \
             share below {:.0}%.",
            100.0 * crate::analysis::contact::NEGLIGIBLE_LOAD_SHARE
        ),
        headers: [
            "population",
            "vestigial legs",
            "functional legs",
            "vestigial load share mean",
            "vestigial load share p95",
            "functional load share mean",
            "vestigial normal force mean (N)",
            "functional normal force mean (N)",
            "vestigial contact fraction",
            "functional contact fraction",
            "vestigial mass share",
            "negligible",
        ]
        .map(String::from)
        .to_vec(),
        rows: a
            .contact_summary
            .iter()
            .map(|s| {
                vec![
                    t(&s.population),
                    Value::Count(s.vestigial_legs),
                    Value::Count(s.functional_legs),
                    Value::Frac(s.vestigial_share.mean),
                    Value::Frac(s.vestigial_share_p95),
                    Value::Frac(s.functional_share.mean),
                    Value::Num(s.vestigial_force.mean, 2),
                    Value::Num(s.functional_force.mean, 2),
                    Value::Frac(s.vestigial_contact_frac.mean),
                    Value::Frac(s.functional_contact_frac.mean),
                    Value::Frac(s.vestigial_mass_share.mean),
                    t(match s.negligible {
                        Some(true) => "yes",
                        Some(false) => "no",
                        None => "no vestigial legs",
                    }),
                ]
            })
            .collect(),
        shown: true,
    }
}

fn contact_table(a: &Analysis) -> Table {
    let mut headers = cell_cols();
    headers.push("survivors".into());
    for n in LEG_NAMES {
        headers.push(format!("{n} normal force (N)"));
        headers.push(format!("{n} share"));
        headers.push(format!("{n} in contact"));
    }
    headers.extend(["vestigial legs", "vestigial share", "functional share"].map(String::from));
    Table {
        file: "contact_loads.csv".into(),
        title: "Contact loads per leg among survivors".into(),
        note: "Means over survivors of each leg's mean normal ground force (over all substeps, zero off the ground), its share of \
               the four legs' total, and its fraction of substeps in contact."
            .into(),
        headers,
        rows: a
            .contact
            .iter()
            .map(|r| {
                let mut v = cell_vals(&r.cell);
                v.push(Value::Count(r.survivors));
                for i in 0..4 {
                    v.push(Value::Num(r.normal_force[i].mean, 1));
                    v.push(Value::Frac(r.share[i].mean));
                    v.push(Value::Frac(r.contact_frac[i].mean));
                }
                v.extend([Value::Count(r.vestigial_legs), Value::Frac(r.vestigial_share.mean), Value::Frac(r.functional_share.mean)]);
                v
            })
            .collect(),
        shown: true,
    }
}

fn gait_table(a: &Analysis) -> Table {
    let mut headers = cell_cols();
    headers.push("survivors".into());
    headers.extend(GaitClass::ALL.iter().map(|c| format!("{} share", c.name())));
    headers.extend(GaitPattern::ALL.iter().map(|p| p.name().to_string()));
    Table {
        file: "gaits.csv".into(),
        title: "Gait classes among survivors".into(),
        note: "From the final phases (0, φ_FR, φ_BL, φ_BR) mod 2π, single-linkage clusters on the circle with 45° tolerance: one \
               cluster pronk, antiphase front/hind pairs bound (both aerial), diagonal pairs trot, lateral pairs pace (both \
               trot/pace), anything else walk. Counts per pattern follow the shares."
            .into(),
        headers,
        rows: a
            .gaits
            .iter()
            .map(|r| {
                let mut v = cell_vals(&r.cell);
                v.push(Value::Count(r.survivors));
                v.extend(r.class_fractions.iter().map(|&f| Value::Frac(f)));
                v.extend(r.pattern_counts.iter().map(|&n| Value::Count(n)));
                v
            })
            .collect(),
        shown: true,
    }
}

fn airborne_table(a: &Analysis) -> Table {
    let mut rows = Vec::new();
    for ag in &a.airborne {
        let cap = ag.force_cap.map_or("all".to_string(), |c| format!("{c}"));
        for class in GaitClass::ALL {
            let k = class.index();
            rows.push(vec![
                t(&cap),
                t(class.name()),
                Value::Count(ag.survivors[k]),
                Value::Frac(ag.flight_frac[k].mean),
                Value::Frac(ag.flight_frac[k].median),
                Value::Count(ag.with_flight[k]),
                Value::Frac(ag.agreement),
            ]);
        }
    }
    Table {
        file: "airborne.csv".into(),
        title: "Time airborne by gait class".into(),
        note: format!(
            "Fraction of substeps with no foot on the ground, among survivors of each phase-based class. A survivor has a \
             flight phase when it is airborne in at least {:.0}% of substeps; \"agreement\" is the share of survivors whose \
             class is aerial exactly when they have a flight phase (per force cap).",
            100.0 * crate::analysis::gait::FLIGHT_THRESHOLD
        ),
        headers: ["force cap (N/kg)", "class", "survivors", "airborne mean", "airborne median", "with flight phase", "agreement"]
            .map(String::from)
            .to_vec(),
        rows,
        shown: true,
    }
}

fn gradient_table(a: &Analysis) -> Table {
    let mut headers =
        vec!["force cap (N/kg)".to_string(), "environment".into(), "g (m/s²)".into(), "seeds".into(), "row scale (p95 |mean|)".into()];
    headers.extend(PARAM_NAMES.iter().map(|n| n.to_string()));
    headers.extend(PARAM_NAMES.iter().map(|n| format!("mean dL/d{n}")));
    let mut rows = Vec::new();
    for map in &a.gradient_maps {
        for r in &map.rows {
            let mut v = vec![
                Value::Num(map.force_cap, 0),
                t(&r.environment),
                Value::gravity(r.gravity),
                Value::Count(r.seeds),
                Value::Num(r.scale, 3),
            ];
            v.extend(r.normalized.iter().map(|&x| Value::Num(x, 2)));
            v.extend(r.mean.iter().map(|&x| Value::Num(x, 3)));
            rows.push(v);
        }
    }
    Table {
        file: "gradient_map.csv".into(),
        title: "Gradient map (Fig. 5)".into(),
        note: "Physical gradient dL/dθ at the first iteration, mean over seeds; the parameter columns hold the mean divided by the \
               row's 95th percentile of absolute values, then the raw means (units of loss per unit of the parameter: m or rad)."
            .into(),
        headers,
        rows,
        shown: true,
    }
}

fn trials_table(records: &[TrialRecord], a: &Analysis) -> Table {
    let mut headers = [
        "environment",
        "g (m/s²)",
        "force cap (N/kg)",
        "seed",
        "optimizer",
        "status",
        "survivor",
        "final loss",
        "d_x (m)",
        "body mass fraction",
        "r_b (m)",
        "vestigial legs",
        "gait",
        "gait class",
        "airborne fraction",
    ]
    .map(String::from)
    .to_vec();
    headers.extend(PARAM_NAMES.iter().map(|n| format!("theta {n}")));
    let rows = records
        .iter()
        .map(|r| {
            let status = match &r.status {
                TrialStatus::Done => "done".to_string(),
                TrialStatus::Failed(why) => format!("failed: {why}"),
            };
            let g = gait_of(r);
            let mut v = vec![
                t(&r.environment),
                Value::gravity(r.gravity),
                Value::Num(r.force_cap, 0),
                Value::Count(r.seed as usize),
                t(&r.optimizer),
                t(status),
                t(if is_survivor(r, &a.criteria) { "yes" } else { "no" }),
                Value::Num(r.final_loss, 4),
                Value::Num(r.d_x(), 3),
                Value::Frac(r.body_mass_fraction()),
                Value::Num(r.design_theta[BODY_RADIUS], 3),
                Value::Count(vestigial_count(r)),
                t(g.name()),
                t(g.class().name()),
                Value::Frac(r.metrics.flight_frac),
            ];
            v.extend(r.design_theta.iter().map(|&x| Value::Num(x, 4)));
            v
        })
        .collect();
    Table {
        file: "trials.csv".into(),
        title: "Every trial".into(),
        note: "One row per stored trial, with its final design.".into(),
        headers,
        rows,
        shown: false,
    }
}

/// The coverage as a short Markdown list (empty when complete).
pub(crate) fn coverage_markdown(c: &Coverage) -> String {
    c.describe().iter().map(|l| format!("- {}\n", super::text::markdown(l))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quotes_and_empties_nan() {
        let table = Table {
            file: "x.csv".into(),
            title: "x".into(),
            note: String::new(),
            headers: vec!["a".into(), "b, c".into()],
            rows: vec![vec![Value::Num(f64::NAN, 2), Value::Text("say \"hi\"".into())], vec![Value::Frac(0.25), Value::Count(3)]],
            shown: true,
        };
        assert_eq!(table.to_csv(), "a,\"b, c\"\n,\"say \"\"hi\"\"\"\n0.25,3\n");
        let md = table.to_markdown();
        assert!(md.contains("| – | say \"hi\" |") && md.contains("| 25% | 3 |"), "{md}");
    }

    #[test]
    fn csv_guards_formulas_in_text_but_not_numbers_and_markdown_escapes() {
        let table = Table {
            file: "x.csv".into(),
            title: "x".into(),
            note: String::new(),
            headers: vec!["environment".into(), "value".into()],
            rows: vec![
                vec![Value::Text("=cmd|' /C calc'!A0".into()), Value::Num(-0.5, 2)],
                vec![Value::Text("@SUM(1)".into()), Value::Count(3)],
                vec![Value::Text("a|b\nc".into()), Value::Num(1.0, 0)],
            ],
            shown: true,
        };
        let csv = table.to_csv();
        let mut r = csv::ReaderBuilder::new().from_reader(csv.as_bytes());
        let rows: Vec<Vec<String>> = r.records().map(|x| x.unwrap().iter().map(String::from).collect()).collect();
        assert_eq!(rows[0], ["'=cmd|' /C calc'!A0", "-0.5"]);
        assert_eq!(rows[1], ["'@SUM(1)", "3"]);
        assert_eq!(rows[2], ["a|b\u{FFFD}c", "1"], "a control character does not split the row");
        let md = table.to_markdown();
        assert!(md.contains("| a\\|b\u{FFFD}c | 1 |"), "{md}");
        assert_eq!(md.lines().count(), 5);
    }

    #[test]
    fn a_gravity_shows_the_nine_as_before_and_a_destination_unrounded() {
        let shown = |g: f64| Value::gravity(g).display();
        let nine: Vec<String> = crate::model::ENVIRONMENTS.iter().map(|e| shown(e.gravity)).collect();
        assert_eq!(nine, ["1.35", "1.62", "2.50", "3.71", "5.00", "6.50", "8.00", "8.87", "9.81"]);
        let seven: Vec<String> = crate::model::DESTINATIONS.iter().map(|e| shown(e.gravity)).collect();
        assert_eq!(seven, ["0.113", "0.28", "0.62", "1.235", "1.315", "1.796", "3.70"]);
        assert_eq!((shown(4.2), shown(1.0 / 3.0), shown(f64::NAN)), ("4.20".into(), "0.333333".into(), "–".into()));
    }
}
