//! The report on synthetic records: every figure, table and page is written and well formed.

use spheropod::analysis::synthetic;
use spheropod::analysis::{environments, force_caps, Analysis};
use spheropod::report::figures::{write_figures, BestRun, FigureData};
use spheropod::sim::SurvivorCriteria;
use std::path::PathBuf;

fn out_dir(name: &str) -> (Option<tempfile::TempDir>, PathBuf) {
    match std::env::var_os("REPORT_TEST_OUT") {
        Some(base) => {
            let p = PathBuf::from(base).join(name);
            std::fs::create_dir_all(&p).unwrap();
            (None, p)
        }
        None => {
            let t = tempfile::tempdir().unwrap();
            let p = t.path().to_path_buf();
            (Some(t), p)
        }
    }
}

#[test]
fn figures_render_as_png_and_svg() {
    let records = synthetic::study(6);
    let criteria = SurvivorCriteria::default();
    let analysis = Analysis::compute(&records, &criteria);
    let mut best = Vec::new();
    for (env, _) in environments(&records) {
        for cap in force_caps(&records) {
            let b = spheropod::analysis::survivors::best_run(&records, &env, cap, &criteria)
                .map(|(record, survivor)| BestRun { record, survivor });
            best.push((env.clone(), cap, b));
        }
    }
    let data = FigureData { analysis: &analysis, force_caps: force_caps(&records), environments: environments(&records), best };
    let (_keep, dir) = out_dir("figures");
    let figs = write_figures(&data, &dir).unwrap();
    assert_eq!(figs.len(), 7);
    for f in &figs {
        let png = std::fs::read(&f.png).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{}", f.png.display());
        let svg = std::fs::read_to_string(&f.svg).unwrap();
        assert!(svg.contains("<svg"), "{}", f.svg.display());
    }
}

#[test]
fn write_report_on_synthetic_records_with_partial_coverage() {
    use spheropod::analysis::coverage::ExpectedCell;
    use spheropod::report::{write_report, ReportInput};
    let mut records = synthetic::study(3);
    // Drop Earth at 120 N/kg entirely and one seed of Mars at 30 N/kg.
    records.retain(|r| {
        !(r.environment == "Earth" && r.force_cap == 120.0) && !(r.environment == "Mars" && r.force_cap == 30.0 && r.seed == 1)
    });
    // Keep the animations short.
    for r in &mut records {
        r.steps = 120;
    }
    let expected: Vec<ExpectedCell> = spheropod::model::FORCE_CAPS
        .iter()
        .flat_map(|&cap| {
            spheropod::model::ENVIRONMENTS.iter().map(move |e| ExpectedCell {
                environment: e.name.into(),
                gravity: e.gravity,
                force_cap: cap,
                seeds: 3,
            })
        })
        .collect();
    let input = ReportInput {
        baseline: None,
        records,
        criteria: SurvivorCriteria::default(),
        expected,
        configuration: "# synthetic\n".into(),
        provenance: vec![("store".into(), "synthetic records".into())],
        motion: true,
        settings: spheropod::optimize::trial::TrialSettings::default(),
        engine: spheropod::sim::Engine::default(),
    };
    let (_keep, dir) = out_dir("report");
    let outcome = write_report(&input, &dir).unwrap();
    assert_eq!(outcome.figures.len(), 7);
    assert_eq!(outcome.gifs.len(), 26, "one GIF per environment and cap present");
    assert!(!outcome.coverage.complete());
    let text = outcome.coverage.describe().join("\n");
    assert!(
        text.contains("Missing entirely at 120 N/kg: Earth") && text.contains("Mars at 30 N/kg: 2 of 3 seeds (missing seeds 1)"),
        "{text}"
    );
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    assert!(html.contains("Missing entirely at 120 N/kg: Earth"));
    // Findings are computed, not typed: every verdict is one of the three labels.
    // radius, 2 body mass fractions, monotonic x 3 caps, vestigial x 3, load, 2 gait, 2 gradient x 3.
    assert_eq!(outcome.findings.len(), 18);
    let csv = std::fs::read_to_string(dir.join("tables/findings.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + outcome.findings.len());
}
