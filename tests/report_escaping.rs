//! Issue 11, points 6 and 7: every output escapes text from a store for its format (HTML,
//! JSON in `<script>`, Markdown, CSV, SVG, file names), and every file is written whole.

use spheropod::analysis::synthetic;
use spheropod::report::{write_report, ReportInput};
use spheropod::sim::SurvivorCriteria;
use std::collections::BTreeSet;
use std::path::Path;

/// Names a store written by something else could hold (the configuration refuses most of them).
const HOSTILE: [&str; 6] = [
    "</script><!--<script>alert(1)</script>",
    "=HYPERLINK(\"http://x\")",
    "a b",
    "a_b",
    "bell\u{7}\u{1b}[31m|*_[x](y)`",
    // Longer than any file-name limit once repeated.
    "xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx",
];

fn files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(files(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn hostile_environment_names_are_escaped_in_every_output() {
    // Six environments of the synthetic study renamed; short rollouts for the GIFs.
    let mut records = synthetic::study(2);
    records.retain(|r| r.force_cap == 60.0);
    let names: Vec<String> = spheropod::model::ENVIRONMENTS.iter().map(|e| e.name.to_string()).collect();
    for r in &mut records {
        r.steps = 40;
        if let Some(i) = names.iter().position(|n| *n == r.environment).filter(|&i| i < HOSTILE.len()) {
            r.environment = HOSTILE[i].to_string();
        }
    }
    let input = ReportInput {
        baseline: None,
        records,
        criteria: SurvivorCriteria::default(),
        expected: vec![],
        configuration: "# a configuration with ``` and \u{1b} in it\n".into(),
        provenance: vec![("store".into(), "</td><b>x</b> | *y*".into())],
        motion: true,
        settings: spheropod::optimize::trial::TrialSettings::default(),
        engine: spheropod::sim::Engine::default(),
    };
    let dir = tempfile::tempdir().unwrap();
    let out = write_report(&input, dir.path()).unwrap();

    // HTML: only the page's own two scripts, no comment, and the names shown as text.
    let html = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    assert_eq!(html.matches("<script").count(), 2, "only the page's own scripts");
    assert_eq!(html.matches("</script>").count(), 2);
    assert!(!html.contains("<!--") && !html.contains("<b>x</b>"));
    assert!(html.contains("&lt;/script&gt;&lt;!--&lt;script&gt;alert(1)&lt;/script&gt;"));
    // The player's JSON reads back to the names.
    let start = html.find("id=\"runs-data\"").unwrap();
    let json = &html[start..];
    let json = &json[json.find('>').unwrap() + 1..json.find("</script>").unwrap()];
    let runs: serde_json::Value = serde_json::from_str(json).unwrap();
    assert!(runs.as_array().unwrap().iter().any(|r| r["title"].as_str().unwrap().starts_with(HOSTILE[0])));

    // Files: one GIF per cell, distinct for "a b" and "a_b", every name short and plain.
    assert_eq!(out.gifs.len(), 9);
    let gif_names: BTreeSet<String> = out.gifs.iter().map(|(_, p)| p.file_name().unwrap().to_string_lossy().to_string()).collect();
    assert_eq!(gif_names.len(), 9, "{gif_names:?}");
    for p in files(dir.path()) {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        assert!(name.len() < 120, "{name}");
        assert!(!name.starts_with('.'), "no temporary file left: {name}");
        assert!(name.chars().all(|c| c.is_ascii_alphanumeric() || "._~-".contains(c)), "{name}");
    }

    // CSV: the formula is guarded, every row reads back with the right number of cells.
    let csv_text = std::fs::read_to_string(dir.path().join("tables/survival.csv")).unwrap();
    let mut reader = csv::Reader::from_reader(csv_text.as_bytes());
    let width = reader.headers().unwrap().len();
    let envs: Vec<String> =
        reader.records().map(|r| r.unwrap()).inspect(|r| assert_eq!(r.len(), width)).map(|r| r[0].to_string()).collect();
    assert!(envs.contains(&"'=HYPERLINK(\"http://x\")".to_string()), "{envs:?}");
    assert!(!envs.iter().any(|e| e.starts_with('=')));

    // Markdown: table rows keep their cells, nothing opens a link, emphasis or code.
    let md = std::fs::read_to_string(dir.path().join("summary.md")).unwrap();
    assert!(md.contains("bell\u{FFFD}\u{FFFD}\\[31m\\|\\*\\_\\[x\\](y)\\`"), "{md}");
    assert!(md.contains("\\</td\\>\\<b\\>x\\</b\\> \\| \\*y\\*"), "{md}");
    assert!(md.contains("````toml\n"), "the fence is longer than the configuration's backticks");
    for line in md.lines().filter(|l| l.starts_with("| ")) {
        let cells = line.matches(" | ").count();
        let unescaped = line.matches('|').count() - line.matches("\\|").count();
        assert_eq!(unescaped, cells + 2, "a cell split a Markdown row: {line}");
    }

    // Fig. 2 draws custom environments when Moon and Mars are not there (here: the lightest,
    // a middle and the heaviest), their names escaped for XML.
    let fig2 = std::fs::read_to_string(dir.path().join("figures/fig2_morphology.svg")).unwrap();
    assert!(fig2.contains("&lt;/script&gt;&lt;!--&lt;script&gt;alert(1)&lt;/script&gt; · 60 N/kg"), "custom names in Fig. 2");
    assert!(fig2.contains("Earth · 60 N/kg"));

    // SVG/XML and everything else: no control character but line breaks and tabs.
    for p in files(dir.path()).iter().filter(|p| p.extension().is_some_and(|e| e != "gif" && e != "png")) {
        let text = std::fs::read_to_string(p).unwrap();
        assert!(!text.chars().any(|c| c.is_control() && !"\n\r\t".contains(c)), "{}", p.display());
    }
}

#[test]
fn an_unwritable_report_directory_names_the_file_and_leaves_no_partial_file() {
    let mut records = synthetic::study(1);
    records.truncate(3);
    let input = ReportInput {
        baseline: None,
        records,
        criteria: SurvivorCriteria::default(),
        expected: vec![],
        configuration: String::new(),
        provenance: vec![],
        motion: false,
        settings: spheropod::optimize::trial::TrialSettings::default(),
        engine: spheropod::sim::Engine::default(),
    };
    let dir = tempfile::tempdir().unwrap();
    // index.html is a directory: the page cannot be written, and the error names it.
    std::fs::create_dir_all(dir.path().join("index.html")).unwrap();
    let e = write_report(&input, dir.path()).unwrap_err().to_string();
    assert!(e.contains("index.html") && e.contains("cannot write"), "{e}");
    // A figure that cannot be written: the error names it, and no temporary file stays.
    std::fs::remove_dir(dir.path().join("index.html")).unwrap();
    let _ = std::fs::remove_file(dir.path().join("figures/fig5_gradient_map.svg"));
    std::fs::create_dir_all(dir.path().join("figures/fig5_gradient_map.svg")).unwrap();
    let e = write_report(&input, dir.path()).unwrap_err().to_string();
    assert!(e.contains("fig5_gradient_map.svg") && e.contains("cannot write"), "{e}");
    for p in files(dir.path()) {
        assert!(!p.file_name().unwrap().to_string_lossy().starts_with('.'), "temporary file left: {}", p.display());
    }
}
