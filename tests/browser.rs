//! The report page in a real browser: headless Chromium (Debian's `chromium`, installed by
//! `.ci/run`) opens `index.html` of a report on a tiny real study. The test fails if any image
//! does not load, if the console shows anything (the page logs nothing when well), or if the
//! player does not advance and paint; it plays the animation (the page's self-check calls the
//! player) and saves a screenshot under the target directory.
//!
//! Without Chromium the test is skipped with a message, unless the environment variable `CI`
//! is set: under CI a missing browser is a failure.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn chromium() -> Option<PathBuf> {
    let candidates = ["chromium", "chromium-browser", "google-chrome"];
    for name in candidates {
        for dir in std::env::var_os("PATH").map(|p| std::env::split_paths(&p).collect::<Vec<_>>()).unwrap_or_default() {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"].iter().map(PathBuf::from).find(|p| p.is_file())
}

fn under_ci() -> bool {
    std::env::var("CI").map(|v| !v.is_empty() && v != "0" && v.to_lowercase() != "false").unwrap_or(false)
}

/// Run the browser with a hang guard (a browser that never exits must not hang the suite).
fn browse(browser: &Path, profile: &Path, args: &[String]) -> (String, String) {
    let mut cmd = Command::new(browser);
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--enable-logging=stderr",
        "--v=0",
    ])
    .arg(format!("--user-data-dir={}", profile.display()))
    .args(args)
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    let child = cmd.spawn().expect("chromium starts");
    let id = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    let start = Instant::now();
    loop {
        match rx.recv_timeout(Duration::from_secs(1)) {
            Ok(out) => {
                let out = out.expect("chromium ran");
                return (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned());
            }
            Err(_) if start.elapsed() > Duration::from_secs(180) => {
                let _ = Command::new("kill").arg("-9").arg(id.to_string()).status();
                panic!("chromium did not finish within 180 s");
            }
            Err(_) => {}
        }
    }
}

fn console_lines(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.contains(":CONSOLE")).collect()
}

fn self_check(dom: &str) -> (String, String) {
    let at = dom.find("id=\"selftest\"").expect("the page has its self-check element");
    let tail = &dom[at..];
    let status = tail.split("data-status=\"").nth(1).and_then(|s| s.split('"').next()).unwrap_or("").to_string();
    let text = tail.split('>').nth(1).and_then(|s| s.split('<').next()).unwrap_or("").to_string();
    (status, text)
}

fn make_report(dir: &Path) -> PathBuf {
    let bin = env!("CARGO_BIN_EXE_spheropod");
    let db = dir.join("tiny.sqlite");
    let study = Command::new(bin)
        .args(["study", "--envs", "moon,earth", "--caps", "60", "--seeds", "2", "--iters", "3", "--steps", "60", "--db"])
        .arg(&db)
        .output()
        .unwrap();
    assert!(study.status.success(), "{}", String::from_utf8_lossy(&study.stderr));
    let out = dir.join("report");
    let report = Command::new(bin).args(["report", "--db"]).arg(&db).arg("--out").arg(&out).output().unwrap();
    assert!(report.status.success(), "{}", String::from_utf8_lossy(&report.stderr));
    out.join("index.html")
}

fn url(p: &Path) -> String {
    format!("file://{}", p.canonicalize().unwrap().display())
}

#[test]
fn the_report_page_loads_plays_and_logs_nothing_in_chromium() {
    let Some(browser) = chromium() else {
        if under_ci() {
            panic!("CI is set but Chromium is not installed (.ci/run installs Debian's chromium)");
        }
        println!("SKIPPED: the browser test needs Chromium (apt-get install chromium); set CI=true to make its absence a failure");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let index = make_report(tmp.path());

    // 1. The page's verdict after load: images decoded, player advanced and painted, no errors.
    let (dom, stderr) =
        browse(&browser, &tmp.path().join("profile1"), &["--virtual-time-budget=8000".into(), "--dump-dom".into(), url(&index)]);
    let (status, text) = self_check(&dom);
    println!("{text}");
    let console = console_lines(&stderr);
    assert!(console.is_empty(), "the console shows messages:\n{}", console.join("\n"));
    assert_eq!(status, "ok", "page self-check: {text}");
    assert!(text.contains("\"images\":7") && text.contains("\"advanced\":true") && text.contains("\"painted\":true"), "{text}");

    // 2. A screenshot of the page with the player drawn.
    let shots = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("browser");
    std::fs::create_dir_all(&shots).unwrap();
    let shot = shots.join("report-screenshot.png");
    let _ = std::fs::remove_file(&shot);
    let (_, stderr) = browse(
        &browser,
        &tmp.path().join("profile2"),
        &[
            "--virtual-time-budget=8000".into(),
            "--hide-scrollbars".into(),
            "--window-size=1280,2400".into(),
            format!("--screenshot={}", shot.display()),
            url(&index),
        ],
    );
    let console = console_lines(&stderr);
    assert!(console.is_empty(), "the console shows messages:\n{}", console.join("\n"));
    let png = std::fs::read(&shot).expect("chromium saved the screenshot");
    assert_eq!(&png[1..4], b"PNG");
    assert!(png.len() > 20_000, "the screenshot is suspiciously small ({} bytes)", png.len());
    println!("screenshot: {}", shot.display());
}

#[test]
fn the_self_check_notices_a_broken_image() {
    let Some(browser) = chromium() else {
        if under_ci() {
            panic!("CI is set but Chromium is not installed (.ci/run installs Debian's chromium)");
        }
        println!("SKIPPED: the browser test needs Chromium (apt-get install chromium)");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let index = make_report(tmp.path());
    // Break one embedded figure: the page must report it.
    let html = std::fs::read_to_string(&index).unwrap();
    let broken = html.replacen("src=\"data:image/png;base64,", "src=\"figures/no-such-figure.png\" data-was=\"", 1);
    let bad = index.with_file_name("broken.html");
    std::fs::write(&bad, broken).unwrap();
    let (dom, _) = browse(&browser, &tmp.path().join("profile"), &["--virtual-time-budget=8000".into(), "--dump-dom".into(), url(&bad)]);
    let (status, text) = self_check(&dom);
    assert_eq!(status, "fail", "a missing image must fail the self-check: {text}");
    assert!(text.contains("\"broken\":[\"Fig. 2"), "{text}");
}
