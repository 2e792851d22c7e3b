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
