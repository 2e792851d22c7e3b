//! `spheropod report` and `spheropod animate` from the real binary on tiny real studies:
//! every output is written, every relative link in the page resolves, a partial store says
//! what is missing, and an empty, foreign or missing file is one line of error with exit 2.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spheropod"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

fn ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(out.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// One line on stderr starting `error: `, exit code 2.
fn one_line_error(args: &[&str]) -> String {
    let out = run(args);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: not one line: {err}");
    assert!(err.starts_with("error: "), "{err}");
    err
}

/// A tiny study: Moon and Earth at 60 N/kg, 2 seeds, 3 iterations of 50 steps.
fn tiny_study(dir: &Path, extra: &[&str]) -> PathBuf {
    let db = dir.join("tiny.sqlite");
    let db_s = db.to_str().unwrap();
    let mut args = vec!["study", "--envs", "moon,earth", "--caps", "60", "--seeds", "2", "--iters", "3", "--steps", "50", "--db", db_s];
    args.extend_from_slice(extra);
    ok(&args);
    db
}

/// Every `href="..."` / `src="..."` that is a relative path resolves to a file under `dir`.
fn relative_links_resolve(dir: &Path, html: &str) -> usize {
    let mut n = 0;
    for attr in ["href=\"", "src=\""] {
        for piece in html.split(attr).skip(1) {
            let target = &piece[..piece.find('"').unwrap()];
            if target.starts_with('#') || target.starts_with("data:") || target.contains("://") {
                continue;
            }
            assert!(dir.join(target).is_file(), "broken link in index.html: {target}");
            n += 1;
        }
    }
    n
}

#[test]
fn report_on_a_tiny_study_writes_everything() {
    let tmp = tempfile::tempdir().unwrap();
    let db = tiny_study(tmp.path(), &[]);
    let out = tmp.path().join("report");
    let stdout = ok(&["report", "--db", db.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(stdout.contains("report of 4 trials"), "{stdout}");
    for f in [
        "index.html",
        "summary.md",
        "tables/findings.csv",
        "tables/survival.csv",
        "tables/gradient_map.csv",
        "tables/trials.csv",
        "motion/Moon-60.gif",
        "motion/Earth-60.gif",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    for stem in
        ["fig2_morphology", "fig3_vestigial", "fig4_gaits", "fig5_gradient_map", "survival_rate", "body_mass_fraction", "body_radius"]
    {
        for ext in ["png", "svg"] {
            let p = out.join("figures").join(format!("{stem}.{ext}"));
            assert!(std::fs::metadata(&p).map(|m| m.len() > 1000).unwrap_or(false), "{} missing or empty", p.display());
        }
    }
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(html.matches("<img ").count(), 7, "seven figures embedded");
    assert_eq!(html.matches("src=\"data:image/png;base64,").count(), 7);
    assert!(relative_links_resolve(&out, &html) >= 14 + 10 + 2, "figure, table and GIF links");
    for section in ["id=\"findings\"", "id=\"motion\"", "id=\"configuration\"", "<canvas id=\"stage\"", "id=\"runs-data\"", "min_d_x"] {
        assert!(html.contains(section), "index.html lacks {section}");
    }
    assert!(html.contains("made by") && html.contains("spheropod 0.2.0"), "code version shown");
    assert!(html.contains("Complete: all 4 trials"), "complete store says so");
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("## The paper's findings beside ours") && md.contains("## Survivors") && md.contains("```toml"), "{md}");
    let survival = std::fs::read_to_string(out.join("tables/survival.csv")).unwrap();
    assert!(survival.starts_with("environment,g (m/s²),force cap (N/kg),trials,"), "{survival}");
    assert_eq!(survival.lines().count(), 3, "header and two cells");
}

#[test]
fn a_partial_store_reports_what_is_missing() {
    let tmp = tempfile::tempdir().unwrap();
    // Shard 1 of 2 of a study of Moon and Earth at 30 and 60 N/kg, 2 seeds: half the trials.
    let db = tmp.path().join("half.sqlite");
    ok(&[
        "study",
        "--envs",
        "moon,earth",
        "--caps",
        "30,60",
        "--seeds",
        "2",
        "--iters",
        "2",
        "--steps",
        "40",
        "--shard",
        "1/2",
        "--db",
        db.to_str().unwrap(),
    ]);
    let out = tmp.path().join("report");
    let stdout = ok(&["report", "--db", db.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-motion"]);
    assert!(stdout.contains("partial: The store holds 4 of the 8 trials"), "{stdout}");
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("Partial store") && html.contains("missing seeds"), "the page names what is missing");
    assert!(html.contains("shard 1/2"), "the page says it is a shard");
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("**Partial store**") && md.contains("4 of the 8 trials"), "{md}");
    for stem in ["fig2_morphology", "fig4_gaits", "fig5_gradient_map"] {
        assert!(out.join("figures").join(format!("{stem}.png")).is_file(), "{stem} still renders");
    }
    assert!(!out.join("motion").exists(), "--no-motion writes no GIFs");
}

#[test]
fn a_baseline_store_is_shown_beside_the_study() {
    let tmp = tempfile::tempdir().unwrap();
    let ours = tiny_study(tmp.path(), &[]);
    let adam = tmp.path().join("adam.sqlite");
    let adam_s = adam.to_str().unwrap();
    ok(&[
        "study",
        "--envs",
        "moon,earth",
        "--caps",
        "60",
        "--seeds",
        "2",
        "--optimizer",
        "adam",
        "--iters",
        "3",
        "--steps",
        "50",
        "--db",
        adam_s,
    ]);
    let out = tmp.path().join("report");
    ok(&["report", "--db", ours.to_str().unwrap(), "--baseline", adam_s, "--out", out.to_str().unwrap(), "--no-motion"]);
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    for title in ["The paper's findings, beside adam", "Survival and body mass, beside adam", "Gaits and phases, beside adam"] {
        assert!(md.contains(title), "{title}");
    }
    assert!(md.contains("**baseline**") && md.contains("adam.sqlite (adam)"), "the provenance names the baseline");
    let cells = std::fs::read_to_string(out.join("tables").join("baseline_cells.csv")).unwrap();
    assert_eq!(cells.lines().count(), 3, "a header and the two cells: {cells}");
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("beside adam"));
    // Without --baseline there is no comparison; a missing baseline is a one-line error.
    let plain = tmp.path().join("plain");
    ok(&["report", "--db", ours.to_str().unwrap(), "--out", plain.to_str().unwrap(), "--no-motion"]);
    assert!(!plain.join("tables").join("baseline_cells.csv").exists());
    let e = one_line_error(&[
        "report",
        "--db",
        ours.to_str().unwrap(),
        "--baseline",
        tmp.path().join("nope.sqlite").to_str().unwrap(),
        "--out",
        plain.to_str().unwrap(),
    ]);
    assert!(e.contains("nope.sqlite"), "{e}");
}

#[test]
fn a_rigid_study_reports_and_animates_under_its_model_and_beside_specs() {
    let tmp = tempfile::tempdir().unwrap();
    let rigid = tmp.path().join("rigid.sqlite");
    let rigid_s = rigid.to_str().unwrap();
    // 400 steps: long enough for the two models to move the robot differently.
    ok(&["study", "--model", "rigid", "--envs", "mars", "--caps", "60", "--seeds", "1", "--iters", "2", "--steps", "400", "--db", rigid_s]);
    let out = tmp.path().join("r");
    ok(&["report", "--db", rigid_s, "--out", out.to_str().unwrap()]);
    assert!(std::fs::read_to_string(out.join("summary.md")).unwrap().contains("model = \"rigid\""), "the configuration says which model");
    assert!(
        out.join("motion").read_dir().unwrap().any(|e| e.unwrap().path().extension().is_some_and(|x| x == "gif")),
        "a GIF of the best run"
    );
    // The animation re-simulates under the study's model: its d_x is the stored (rigid) one.
    let store = spheropod::Store::open_read_only(&rigid).unwrap();
    let record = store.records().unwrap().remove(0);
    let png = tmp.path().join("still.png");
    let stdout = ok(&["animate", "--db", rigid_s, "--trial", "Mars/60/0", "--out", png.to_str().unwrap()]);
    assert!(stdout.contains(&format!("d_x = {:.3} m", record.d_x())), "{stdout} against the stored d_x {}", record.d_x());
    let design = spheropod::Design::from_raw(record.design_raw).unwrap();
    let spec_dx = spheropod::Scenario::with_steps(3.71, 60.0, 400).evaluate(&design).terms.d_x;
    assert_ne!(format!("{spec_dx:.3}"), format!("{:.3}", record.d_x()), "SPEC's model would move it differently");
    // A rigid study as the baseline of a SPEC study's report, motion and all.
    let spec = tmp.path().join("spec.sqlite");
    ok(&["study", "--envs", "mars", "--caps", "60", "--seeds", "1", "--iters", "2", "--steps", "40", "--db", spec.to_str().unwrap()]);
    let both = tmp.path().join("both");
    ok(&["report", "--db", spec.to_str().unwrap(), "--baseline", rigid_s, "--out", both.to_str().unwrap()]);
    assert!(std::fs::read_to_string(both.join("summary.md")).unwrap().contains("beside multistart, rigid model"));
}

#[test]
fn empty_foreign_and_missing_files_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let empty = tmp.path().join("empty.sqlite");
    std::fs::write(&empty, b"").unwrap();
    let foreign = tmp.path().join("notes.sqlite");
    std::fs::write(&foreign, "these are not the trials you are looking for\n").unwrap();
    let out = tmp.path().join("r");
    let out_s = out.to_str().unwrap();
    let e = one_line_error(&["report", "--db", empty.to_str().unwrap(), "--out", out_s]);
    assert!(e.contains("empty.sqlite"), "{e}");
    let e = one_line_error(&["report", "--db", foreign.to_str().unwrap(), "--out", out_s]);
    assert!(e.contains("notes.sqlite"), "{e}");
    let e = one_line_error(&["report", "--db", tmp.path().join("nope.sqlite").to_str().unwrap(), "--out", out_s]);
    assert!(e.contains("no such store"), "{e}");
    assert!(!out.join("index.html").exists(), "nothing written on error");
}

#[test]
fn animate_a_stored_trial_and_a_design_file() {
    let tmp = tempfile::tempdir().unwrap();
    let db = tiny_study(tmp.path(), &[]);
    let db_s = db.to_str().unwrap();
    let gif = tmp.path().join("moon.gif");
    ok(&["animate", "--db", db_s, "--trial", "moon/60/1", "--out", gif.to_str().unwrap()]);
    assert_eq!(&std::fs::read(&gif).unwrap()[..6], b"GIF89a");
    let design = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/centre.json");
    let gif2 = tmp.path().join("sub/centre.gif");
    ok(&["animate", "--design", design, "--gravity", "mars", "--force-cap", "120", "--steps", "60", "--out", gif2.to_str().unwrap()]);
    assert_eq!(&std::fs::read(&gif2).unwrap()[..6], b"GIF89a");
    let e = one_line_error(&["animate", "--db", db_s, "--trial", "Moon/60/7", "--out", gif.to_str().unwrap()]);
    assert!(e.contains("no trial Moon/60/7"), "{e}");
    let e = one_line_error(&["animate", "--db", db_s, "--trial", "Moon-60-1", "--out", gif.to_str().unwrap()]);
    assert!(e.contains("ENVIRONMENT/FORCE_CAP/SEED"), "{e}");
    one_line_error(&["animate", "--out", gif.to_str().unwrap()]);
    one_line_error(&["animate", "--design", design, "--out", gif.to_str().unwrap()]);
}

#[test]
fn both_engines_animate_the_same_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let db = tiny_study(tmp.path(), &[]);
    let mut pages = Vec::new();
    for engine in ["scalar", "lanes"] {
        let out = tmp.path().join(format!("report-{engine}"));
        ok(&["report", "--db", db.to_str().unwrap(), "--out", out.to_str().unwrap(), "--engine", engine]);
        let gifs: Vec<Vec<u8>> =
            ["Moon-60.gif", "Earth-60.gif"].iter().map(|f| std::fs::read(out.join("motion").join(f)).unwrap()).collect();
        let html = std::fs::read_to_string(out.join("index.html")).unwrap();
        let player = html.split("id=\"runs-data\"").nth(1).unwrap().split("</script>").next().unwrap().to_string();
        let still = tmp.path().join(format!("still-{engine}.png"));
        ok(&["animate", "--db", db.to_str().unwrap(), "--trial", "Earth/60/1", "--out", still.to_str().unwrap(), "--engine", engine]);
        pages.push((gifs, player, std::fs::read(&still).unwrap()));
    }
    assert!(pages[0] == pages[1], "the engines animate different frames");
}

#[test]
fn compare_sets_studies_side_by_side_and_refuses_bad_input_in_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tiny_study(tmp.path(), &[]);
    // A second study of the same cells at another study seed, in a directory of its own.
    let other = tmp.path().join("other");
    std::fs::create_dir(&other).unwrap();
    let b = tiny_study(&other, &["--study-seed", "1"]);
    let (a_s, b_s) = (a.to_str().unwrap(), b.to_str().unwrap());
    let out = tmp.path().join("cmp");
    let out_s = out.to_str().unwrap();
    let stdout = ok(&["compare", a_s, b_s, "--label", "one", "--label", "two", "--resamples", "50", "--out", out_s]);
    assert!(stdout.contains("comparison of 2 studies"), "{stdout}");
    assert!(stdout.contains("  one: ") && stdout.contains("  two: "), "{stdout}");
    for f in ["index.html", "compare.md", "tables/compare_verdicts.csv", "tables/compare_findings.csv", "tables/compare_survival.csv"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    for stem in ["compare_survival", "compare_body_mass"] {
        assert!(out.join(format!("figures/{stem}.png")).is_file() && out.join(format!("figures/{stem}.svg")).is_file(), "{stem}");
    }
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(relative_links_resolve(&out, &html) >= 5, "the CSVs and SVGs are linked");
    // The same seed gives the same intervals; unnamed studies of one kind get their file's name.
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    let again = tmp.path().join("again");
    ok(&["compare", a_s, b_s, "--label", "one", "--label", "two", "--resamples", "50", "--out", again.to_str().unwrap()]);
    let md_again = std::fs::read_to_string(again.join("compare.md")).unwrap();
    let body = |m: &str| m.lines().filter(|l| !l.starts_with("- ")).collect::<Vec<_>>().join("\n");
    assert_eq!(body(&md), body(&md_again));
    let named = tmp.path().join("named");
    ok(&["compare", a_s, b_s, "--resamples", "20", "--out", named.to_str().unwrap()]);
    assert!(std::fs::read_to_string(named.join("compare.md")).unwrap().contains("multistart (tiny.sqlite)"));

    let e = one_line_error(&["compare", a_s, b_s, "--label", "one", "--out", out_s]);
    assert!(e.contains("--label") && e.contains("1 names for 2 stores"), "{e}");
    let e = one_line_error(&["compare", a_s, tmp.path().join("nope.sqlite").to_str().unwrap(), "--out", out_s]);
    assert!(e.contains("nope.sqlite"), "{e}");
    let e = one_line_error(&["compare", a_s, "--resamples", "0", "--out", out_s]);
    assert!(e.contains("--resamples"), "{e}");
    let e = one_line_error(&["compare", a_s, "--resamples", "NaN", "--out", out_s]);
    assert!(e.contains("--resamples"), "{e}");
    let empty = tmp.path().join("empty.sqlite");
    std::fs::write(&empty, b"").unwrap();
    let e = one_line_error(&["compare", a_s, empty.to_str().unwrap(), "--out", tmp.path().join("none").to_str().unwrap()]);
    assert!(e.contains("empty.sqlite"), "{e}");
    assert!(!tmp.path().join("none").exists(), "nothing written on error");
}

#[test]
fn terrain_runs_one_study_per_world_resumes_and_refuses_bad_input_in_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("terrain");
    let dir_s = dir.to_str().unwrap();
    let args = [
        "terrain",
        "--slopes",
        "0,25",
        "--mus",
        "0.9,0.5",
        "--envs",
        "moon,earth",
        "--caps",
        "60",
        "--seeds",
        "2",
        "--iters",
        "3",
        "--steps",
        "50",
        "--optimizer",
        "adam",
        "--dir",
        dir_s,
    ];
    let stdout = ok(&args);
    assert!(stdout.contains("terrain study of 4 worlds"), "{stdout}");
    // One line per environment, force cap and ground.
    assert_eq!(stdout.lines().filter(|l| l.starts_with("  ")).count(), 4, "{stdout}");
    for world in ["slope-0-mu-0.9", "slope-25-mu-0.9", "slope-0-mu-0.5", "slope-25-mu-0.5"] {
        let store = spheropod::Store::open_read_only(dir.join(format!("{world}.sqlite"))).unwrap();
        assert_eq!(store.records().unwrap().len(), 4, "{world}");
    }
    let store = spheropod::Store::open_read_only(dir.join("slope-25-mu-0.5.sqlite")).unwrap();
    assert_eq!((store.config().trial.slope_deg, store.config().trial.mu), (25.0, 0.5), "each store records its world");
    for f in ["report/index.html", "report/terrain.md", "report/tables/terrain_limits.csv", "report/tables/terrain_cells.csv"] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    for stem in ["terrain_survival", "terrain_body_mass", "terrain_body_radius", "terrain_leg_radius"] {
        assert!(dir.join(format!("report/figures/{stem}.png")).is_file(), "{stem}");
    }
    let html = std::fs::read_to_string(dir.join("report/index.html")).unwrap();
    assert!(relative_links_resolve(&dir.join("report"), &html) >= 5, "the limits CSV and the four SVGs");
    // On flat ground nothing climbs (no stride along the ground).
    let cells = std::fs::read_to_string(dir.join("report/tables/terrain_cells.csv")).unwrap();
    assert!(cells.lines().filter(|l| l.starts_with("0,")).all(|l| l.split(',').nth(6) == Some("0")), "{cells}");
    // Run again: every store resumes with nothing to run, and the same tables.
    let again = ok(&args);
    assert_eq!(again, stdout);

    let e = one_line_error(&["terrain", "--slope", "10", "--dir", dir_s]);
    assert!(e.contains("--slopes"), "{e}");
    let e = one_line_error(&["terrain", "--mu", "0.5", "--dir", dir_s]);
    assert!(e.contains("--mus"), "{e}");
    let e = one_line_error(&["terrain", "--slopes", "10,10", "--dir", dir_s]);
    assert!(e.contains("listed twice"), "{e}");
    let e = one_line_error(&["terrain", "--slopes", "90", "--dir", dir_s]);
    assert!(e.contains("slope"), "{e}");
    let e = one_line_error(&["terrain", "--mus", "NaN", "--dir", dir_s]);
    assert!(e.contains("mu"), "{e}");
    // A store of another study in the world's place is refused, and left as it was.
    let other = tmp.path().join("other");
    std::fs::create_dir(&other).unwrap();
    let tiny = tiny_study(&other, &[]);
    std::fs::copy(&tiny, other.join("slope-0-mu-0.9.sqlite")).unwrap();
    let before = std::fs::read(other.join("slope-0-mu-0.9.sqlite")).unwrap();
    let e =
        one_line_error(&["terrain", "--slopes", "0", "--envs", "moon", "--caps", "60", "--seeds", "1", "--dir", other.to_str().unwrap()]);
    assert!(e.contains("slope-0-mu-0.9.sqlite"), "{e}");
    assert_eq!(std::fs::read(other.join("slope-0-mu-0.9.sqlite")).unwrap(), before);
}

#[test]
fn a_study_in_another_world_is_reported_and_animated_in_its_world() {
    let tmp = tempfile::tempdir().unwrap();
    let db = tiny_study(tmp.path(), &["--slope", "10", "--mu", "0.6", "--total-mass", "20"]);
    let db_s = db.to_str().unwrap();
    let store = spheropod::Store::open_read_only(&db).unwrap();
    let record = store.records().unwrap().into_iter().find(|r| r.environment == "Moon").unwrap();
    // The animation re-simulates under the stored world: its d_x is the stored one.
    let png = tmp.path().join("still.png");
    let stdout = ok(&["animate", "--db", db_s, "--trial", &format!("Moon/60/{}", record.seed), "--out", png.to_str().unwrap()]);
    assert!(stdout.contains(&format!("d_x = {:.3} m", record.d_x())), "{stdout} against the stored d_x {}", record.d_x());
    // The report's player draws the run on its slope.
    let out = tmp.path().join("r");
    ok(&["report", "--db", db_s, "--out", out.to_str().unwrap()]);
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("\"slope_deg\":10.0"), "the player's runs carry their slope");
    assert!(!html.contains("\"slope_deg\":25.0"));
}

/// The bytes of every file under `dir` that hold a control character XML does not allow (all
/// but tab, line feed and carriage return), by file.
fn files_with_raw_controls(dir: &Path) -> Vec<String> {
    let mut bad = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            bad.extend(files_with_raw_controls(&path));
        } else if ["svg", "html", "md", "csv"].contains(&path.extension().and_then(|e| e.to_str()).unwrap_or("")) {
            let text = String::from_utf8_lossy(&std::fs::read(&path).unwrap()).into_owned();
            if text.chars().any(|c| c.is_control() && !matches!(c, '\t' | '\n' | '\r')) {
                bad.push(path.display().to_string());
            }
        }
    }
    bad
}

#[test]
fn compare_cleans_control_characters_from_labels_and_file_names() {
    // Issue 35: a raw control character from a label or a store's file name went into the
    // SVGs (not well-formed XML) and the page, where `report` replaces them.
    let tmp = tempfile::tempdir().unwrap();
    let a = tiny_study(tmp.path(), &[]);
    let odd = tmp.path().join("odd\u{1}name.sqlite");
    std::fs::copy(&a, &odd).unwrap();
    let (a_s, odd_s) = (a.to_str().unwrap(), odd.to_str().unwrap());
    for (k, extra) in [vec![], vec!["--label", "one\u{7}", "--label", "two\u{1b}[2J"]].into_iter().enumerate() {
        let out = tmp.path().join(format!("cmp{k}"));
        let mut args = vec!["compare", a_s, odd_s, "--resamples", "20", "--out", out.to_str().unwrap()];
        args.extend(extra);
        let stdout = ok(&args);
        assert!(!stdout.chars().any(|c| c.is_control() && c != '\n'), "{stdout:?}");
        assert_eq!(files_with_raw_controls(&out), Vec::<String>::new());
        let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
        assert!(md.contains('\u{FFFD}'), "the control characters are replaced, as report replaces them: {md}");
    }
}

#[test]
fn compare_gives_every_study_a_column_of_its_own() {
    // Issue 35: stores of one configuration with one file name in different folders, or one
    // `--label` given twice, made columns of one name.
    let tmp = tempfile::tempdir().unwrap();
    let a = tiny_study(tmp.path(), &[]);
    let mut stores = vec![a.clone()];
    for sub in ["b", "c"] {
        std::fs::create_dir(tmp.path().join(sub)).unwrap();
        let copy = tmp.path().join(sub).join("tiny.sqlite");
        std::fs::copy(&a, &copy).unwrap();
        stores.push(copy);
    }
    // And the first store again.
    stores.push(a.clone());
    let out = tmp.path().join("cmp");
    let mut args: Vec<&str> = vec!["compare", "--resamples", "20", "--out", out.to_str().unwrap()];
    args.extend(stores.iter().map(|p| p.to_str().unwrap()));
    ok(&args);
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    let header = md.lines().find(|l| l.starts_with("| topic | claim |")).unwrap();
    let columns: Vec<&str> = header.trim_matches('|').split(" | ").map(str::trim).collect();
    let studies = &columns[2..columns.len() - 1];
    assert_eq!(studies.len(), 4, "{header}");
    for (i, c) in studies.iter().enumerate() {
        assert!(!studies[..i].contains(c), "two columns named {c}: {header}");
    }
    // One name given twice is refused, naming the flag.
    let e = one_line_error(&["compare", stores[0].to_str().unwrap(), stores[1].to_str().unwrap(), "--label", "x", "--label", "x"]);
    assert!(e.contains("--label 2") && e.contains("'x'") && e.contains("its own name"), "{e}");
}

#[test]
fn terrain_names_its_own_flags_limits_and_store_names() {
    let tmp = tempfile::tempdir().unwrap();
    // Issue 35: a store of another study in a world's place was refused with "use another
    // --db", a flag terrain does not have.
    let other = tmp.path().join("other");
    std::fs::create_dir(&other).unwrap();
    let tiny = tiny_study(&other, &[]);
    std::fs::copy(&tiny, other.join("slope-0-mu-0.9.sqlite")).unwrap();
    let e =
        one_line_error(&["terrain", "--slopes", "0", "--envs", "moon", "--caps", "60", "--seeds", "1", "--dir", other.to_str().unwrap()]);
    assert!(e.contains("slope-0-mu-0.9.sqlite") && e.contains("another --dir") && !e.contains("--db"), "{e}");
    // 200 slopes of the default study: twice the work limit of any study, refused at once.
    let dir = tmp.path().join("t");
    let slopes: Vec<String> = (0..200).map(|k| format!("{}", -45.0 + 0.4 * k as f64)).collect();
    let started = std::time::Instant::now();
    let e = one_line_error(&["terrain", "--slopes", &slopes.join(","), "--dir", dir.to_str().unwrap()]);
    assert!(e.contains("1.080e11 step-iterations") && e.contains("limit of 5.4e10") && e.contains("--slopes"), "{e}");
    assert!(started.elapsed().as_secs() < 10 && !dir.exists(), "nothing was run");
    // A tiny slope names its store and its world short.
    let stdout = ok(&[
        "terrain",
        "--slopes",
        "1e-300",
        "--envs",
        "moon",
        "--caps",
        "60",
        "--seeds",
        "1",
        "--iters",
        "1",
        "--steps",
        "5",
        "--dir",
        dir.to_str().unwrap(),
    ]);
    assert!(dir.join("slope-1e-300-mu-0.9.sqlite").is_file(), "{stdout}");
    assert!(stdout.lines().all(|l| l.len() < 200), "{stdout}");
}

#[test]
fn compare_takes_a_label_that_starts_with_a_dash() {
    // Issue 35: `--label -x` was clap's `unexpected argument '-x' found`, naming no flag.
    let tmp = tempfile::tempdir().unwrap();
    let a = tiny_study(tmp.path(), &[]);
    let out = tmp.path().join("cmp");
    let a = a.to_str().unwrap();
    ok(&["compare", a, a, "--label", "-x", "--label", "--y", "--resamples", "20", "--out", out.to_str().unwrap()]);
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    let header = md.lines().find(|l| l.starts_with("| topic | claim |")).unwrap();
    assert!(header.contains("| -x |") && header.contains("| --y |"), "{header}");
}
