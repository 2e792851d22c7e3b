//! `--world FILE` end to end (issue 20 point 2): a world file gives the same numbers as the
//! flags it stands for, the flags override it, every simulating command takes it, and a bad
//! file is refused with one line naming the file, the table and the key.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn spheropod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spheropod")).args(args).output().unwrap()
}

fn ok(args: &[&str]) -> String {
    let out = spheropod(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// The one line of a refused call (exit code 2).
fn refused(args: &[&str]) -> String {
    let out = spheropod(args);
    assert_eq!(out.status.code(), Some(2), "{args:?} should be refused");
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    err.trim_end().to_string()
}

struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("spheropod-world-file-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Dir(d)
    }
    fn write(&self, name: &str, text: &str) -> String {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const EUROPA: &str = "[world]\ngravity = \"europa\"\nslope_deg = 12\nmu = 0.6\n\n[robot]\ntotal_mass = 20.0\nforce_cap = 60\nkd = 100\n\n[task]\nsteps = 300\n";

fn designs(dir: &Dir) -> String {
    dir.write("designs.json", r#"[{"raw": [0,0,0,0,0,0,0,0,3.14159,3.14159,0]}, {"raw": [0.5,-1,0.2,1.5,-0.3,0.4,-0.8,1.1,1.0,2.0,3.0]}]"#)
}

#[test]
fn a_world_file_gives_the_numbers_of_the_flags_it_stands_for() {
    let dir = Dir::new("same");
    let (world, d) = (dir.write("europa.toml", EUROPA), designs(&dir));
    let flags =
        ["--gravity", "1.315", "--force-cap", "60", "--slope", "12", "--mu", "0.6", "--total-mass", "20", "--kd", "100", "--steps", "300"];
    for model in ["spec", "rigid"] {
        for command in ["simulate", "grad"] {
            let by_file = ok(&[command, "--design", &d, "--world", &world, "--model", model, "--json"]);
            let mut by_flags = vec![command, "--design", &d, "--model", model, "--json"];
            by_flags.extend(flags);
            assert_eq!(by_file, ok(&by_flags), "{command} under {model}");
            assert!(by_file.contains("\"slope_deg\":12.0") && by_file.contains("\"steps\":300"), "{by_file}");
        }
    }
}

#[test]
fn the_flags_override_the_world_file() {
    let dir = Dir::new("override");
    let (world, d) = (dir.write("europa.toml", EUROPA), designs(&dir));
    let over = ok(&["simulate", "--design", &d, "--world", &world, "--mu", "0.8", "--gravity", "mars", "--steps", "200", "--json"]);
    let flags = ok(&[
        "simulate",
        "--design",
        &d,
        "--gravity",
        "mars",
        "--force-cap",
        "60",
        "--slope",
        "12",
        "--mu",
        "0.8",
        "--total-mass",
        "20",
        "--kd",
        "100",
        "--steps",
        "200",
        "--json",
    ]);
    assert_eq!(over, flags);
}

#[test]
fn the_printed_world_is_a_world_file_that_prints_itself() {
    let dir = Dir::new("print");
    let world = dir.write("europa.toml", EUROPA);
    let printed = ok(&["world", "--world", &world]);
    for line in ["[world]", "gravity = 1.315", "slope_deg = 12.0", "[robot]", "force_cap = 60.0", "kp = 1500.0", "[task]", "steps = 300"] {
        assert!(printed.lines().any(|l| l == line), "{line} not in\n{printed}");
    }
    let again = dir.write("printed.toml", &printed);
    assert_eq!(ok(&["world", "--world", &again]), printed);
    // SPEC's world, printed whole, is SPEC's: the same numbers as no file at all.
    let spec = dir.write("spec.toml", &ok(&["world"]));
    let d = designs(&dir);
    let base = ["simulate", "--design", d.as_str(), "--gravity", "earth", "--force-cap", "120", "--steps", "400", "--json"];
    let mut with_file = base.to_vec();
    with_file.extend(["--world", spec.as_str()]);
    assert_eq!(ok(&with_file), ok(&base));
}

#[test]
fn a_study_takes_its_environment_cap_and_settings_from_the_world_file() {
    let dir = Dir::new("study");
    let world = dir.write("europa.toml", EUROPA);
    let config = ok(&["study", "--world", &world, "--seeds", "2", "--print-config"]);
    for line in
        ["slope_deg = 12.0", "mu = 0.6", "total_mass = 20.0", "kd = 100.0", "steps = 300", "force_caps = [60.0]", "name = \"Europa\""]
    {
        assert!(config.lines().any(|l| l.trim() == line), "{line} not in\n{config}");
    }
    // The flags win: another environment and cap.
    let config = ok(&["study", "--world", &world, "--envs", "mars", "--caps", "30", "--mu", "0.5", "--print-config"]);
    assert!(config.contains("name = \"Mars\"") && config.contains("force_caps = [30.0]") && config.contains("mu = 0.5"), "{config}");
    // One trial of it, as optimize runs it.
    let out = ok(&["optimize", "--world", &world, "--seed", "0", "--iters", "2", "--steps", "40"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        (v["gravity"].as_f64(), v["force_cap"].as_f64(), v["slope_deg"].as_f64(), v["steps"].as_u64()),
        (Some(1.315), Some(60.0), Some(12.0), Some(40))
    );
}

#[test]
fn a_bad_world_file_is_refused_with_one_line_naming_the_file_and_key() {
    let dir = Dir::new("bad");
    let d = designs(&dir);
    for (text, says) in [
        ("[world]\nslope_deg = 95\n", "[world] slope_deg must be a finite angle in degrees strictly between -90 and 90, got 95"),
        ("[world]\nmu = -0.1\n", "[world] mu must be a finite number from 0 to 10, got -0.1"),
        ("[robot]\ntotal_mass = nan\n", "[robot] total_mass must be a finite number of kg from 0.001 to 1000"),
        ("[task]\nmu = 0.5\n", "[task] mu: this key belongs under [world]"),
        ("[world]\ngravity = \"vulcan\"\n", "[world] gravity: unknown environment 'vulcan'"),
        ("[ground]\nmu = 0.5\n", "unknown table [ground]"),
        ("[world\n", "line 1, column"),
    ] {
        let world = dir.write("bad.toml", text);
        let line = refused(&["simulate", "--design", &d, "--gravity", "mars", "--force-cap", "60", "--world", &world]);
        assert!(line.starts_with(&format!("error: {world}: {says}")), "{text:?}: {line}");
    }
    let missing = dir.0.join("missing.toml").display().to_string();
    assert!(refused(&["simulate", "--design", &d, "--gravity", "mars", "--force-cap", "60", "--world", &missing]).contains(&missing));
    // Without a gravity anywhere, the line says where to give one.
    let no_gravity = dir.write("flat.toml", "[world]\nslope_deg = 0\n");
    let line = refused(&["simulate", "--design", &d, "--force-cap", "60", "--world", &no_gravity]);
    assert!(line.contains("--gravity <G> is missing") && line.contains("[world] gravity"), "{line}");
    // A terrain study sweeps the slope: a world file's slope is refused, not ignored.
    let sloped = dir.write("sloped.toml", "[world]\nslope_deg = 10\n");
    let line = refused(&["terrain", "--world", &sloped, "--dir", dir.0.join("t").to_str().unwrap()]);
    assert!(line.contains("[world] slope_deg: a terrain study sweeps it"), "{line}");
    assert!(!Path::new(&dir.0.join("t")).exists(), "nothing was run");
}

#[test]
fn a_world_files_type_error_names_the_file_the_key_and_its_place() {
    // Issue 35: a value of the wrong type named no key ("invalid type: string "0.5", expected
    // f64"), where `--config` names field, line and column.
    let dir = Dir::new("types");
    let d = designs(&dir);
    for (text, says) in [
        ("[world]\nslope_deg = 10\nmu = \"0.5\"\n", "[world] field mu (line 3, column 6): invalid type: string \"0.5\", expected f64"),
        ("[robot]\nkp = true\n", "[robot] field kp (line 2, column 6): invalid type: boolean `true`, expected f64"),
        ("[task]\nsteps = 10\n[task.survivor]\nmin_d_x = \"far\"\n", "[task] field survivor.min_d_x (line 4, column 11): invalid type"),
        ("[robot.bounds]\nr_b = \"wide\"\n", "[robot] field bounds.r_b (line 2, column 7): invalid type"),
    ] {
        let world = dir.write("typed.toml", text);
        let line = refused(&["simulate", "--design", &d, "--gravity", "mars", "--force-cap", "60", "--world", &world]);
        assert!(line.starts_with(&format!("error: {world}: {says}")), "{text:?}: {line}");
    }
}

#[test]
fn the_world_command_takes_the_bounds_its_file_holds() {
    // Issue 35: `spheropod world` refused `--bound`, though the file it prints holds bounds.
    let dir = Dir::new("bounds");
    let printed = ok(&["world", "--bound", "r_b=0.15,0.35", "--bound", "A=0,0.1"]);
    let line = printed.lines().find(|l| l.starts_with("bounds = ")).unwrap_or_else(|| panic!("no bounds in\n{printed}"));
    assert!(line.contains("r_b = [0.15, 0.35]") && line.contains("A = [0.0, 0.1]"), "{line}");
    // The file printed gives the numbers of the flags.
    let world = dir.write("bounded.toml", &printed);
    let d = designs(&dir);
    let base = ["simulate", "--design", d.as_str(), "--gravity", "mars", "--force-cap", "60", "--steps", "60", "--json"];
    let with_flags = [&base[..], &["--bound", "r_b=0.15,0.35", "--bound", "A=0,0.1"]].concat();
    assert_eq!(ok(&[&base[..], &["--world", world.as_str()]].concat()), ok(&with_flags));
    // Over a file's bounds, entry by entry; a bad one is the flag's refusal.
    let file = dir.write("r_fl.toml", "[robot.bounds]\nr_FL = [0.05, 0.1]\n");
    let printed = ok(&["world", "--world", &file, "--bound", "r_b=0.15,0.35"]);
    assert!(printed.contains("r_FL = [0.05, 0.1]") && printed.contains("r_b = [0.15, 0.35]"), "{printed}");
    let line = refused(&["world", "--bound", "r_b=0.3,0.2"]);
    assert!(line.contains("'r_b=0.3,0.2' for '--bound <NAME=LO,HI>'"), "{line}");
}

#[test]
fn simulate_judges_survivors_by_the_world_files_thresholds_as_optimize_does() {
    // Issue 35: `simulate --world FILE` judged by SPEC's thresholds, ignoring the file's
    // `[task.survivor]`, while `optimize` with the same file used them.
    let dir = Dir::new("survivor");
    let d = designs(&dir);
    for (thresholds, verdict) in [
        ("min_d_x = -1000.0\nmax_body_contact_frac = 1.0\nmax_body_penetration = 1000.0\nmax_leg_overlap = 1000.0\n", "yes"),
        ("min_d_x = 1000.0\n", "no"),
    ] {
        let world = dir.write(
            "w.toml",
            &format!("[world]\ngravity = \"mars\"\n[robot]\nforce_cap = 60\n[task]\nsteps = 40\n[task.survivor]\n{thresholds}"),
        );
        let table = ok(&["simulate", "--design", &d, "--world", &world]);
        let rows: Vec<&str> = table.lines().skip(2).collect();
        assert_eq!(rows.len(), 2, "{table}");
        for row in rows {
            assert_eq!(row.split_whitespace().last(), Some(verdict), "{thresholds}: {table}");
        }
        let out = ok(&["optimize", "--world", &world, "--seed", "0", "--iters", "1"]);
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["survivor"].as_bool(), Some(verdict == "yes"), "{out}");
    }
}
