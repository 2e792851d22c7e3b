//! The `simulate` and `grad` commands from the real binary: output formats, and every bad
//! input ending in one line naming the file or the field, with exit code 2.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn spheropod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spheropod")).args(args).output().expect("run spheropod")
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const CENTRE: &str = r#"{"raw": [0,0,0,0,0,0,0,0,3.141592653589793,3.141592653589793,0]}"#;

/// The command fails with exit code 2 and a single stderr line containing every `needle`.
fn assert_fails(out: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.starts_with("error: "), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "'{n}' missing from: {stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn grad_json_has_every_field_and_one_line_per_design_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let f =
        write(dir.path(), "two.json", r#"[{"raw": [0,0,0,0,0,0,0,0,3.14,3.14,0]}, {"theta": [0.05,0.2,0.1,0.15,0.25,0.3,0.2,0.1,1,2,3]}]"#);
    let out = spheropod(&["grad", "--design", f.to_str().unwrap(), "--gravity", "Mars", "--force-cap", "60", "--steps", "50", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2);
    for (k, v) in lines.iter().enumerate() {
        assert_eq!(v["design"], k);
        assert_eq!(v["gravity"], 3.71);
        for key in ["loss", "dx", "terms", "metrics", "grad_raw", "grad_theta", "masses", "raw", "theta"] {
            assert!(!v[key].is_null(), "missing {key}");
        }
        for t in ["d_x", "z_bar", "e_b2", "vz2", "E"] {
            assert!(v["terms"][t].is_f64(), "missing term {t}");
        }
        for m in ["body_contact_frac", "body_pen_max", "leg_overlap_max", "flight_frac", "leg_contact_frac", "leg_normal_force_mean"] {
            assert!(!v["metrics"][m].is_null(), "missing metric {m}");
        }
        assert_eq!(v["grad_raw"].as_array().unwrap().len(), 11);
        assert_eq!(v["grad_theta"].as_array().unwrap().len(), 11);
    }
    assert!((lines[1]["theta"][0].as_f64().unwrap() - 0.05).abs() < 1e-12, "input order is kept");
}

#[test]
fn simulate_prints_a_table_and_writes_a_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "c.json", CENTRE);
    let traj = dir.path().join("traj.csv");
    let out = spheropod(&[
        "simulate",
        "--design",
        f.to_str().unwrap(),
        "--gravity",
        "earth",
        "--force-cap",
        "30",
        "--steps",
        "100",
        "--trajectory",
        traj.to_str().unwrap(),
        "--stride",
        "8",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(table.contains("loss") && table.contains("survivor"), "{table}");
    let csv = std::fs::read_to_string(traj).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 1 + 400 / 8);
    assert!(rows[0].starts_with("substep,time,pos_body_x"));
    assert_eq!(rows[0].split(',').count(), rows[1].split(',').count());
}

#[test]
fn the_json_loss_matches_the_golden_case() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "c.json", CENTRE);
    let out =
        spheropod(&["simulate", "--design", f.to_str().unwrap(), "--gravity", "3.71", "--force-cap", "60", "--steps", "200", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let loss = v["loss"].as_f64().unwrap();
    assert!((loss - -0.012397297726089482).abs() < 1e-9 * 0.0124, "{loss}");
}

#[test]
fn bad_design_files_name_the_file_and_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str, &[&str])] = &[
        ("short.json", r#"{"raw": [0,0,0]}"#, &["short.json", "field raw", "found 3"]),
        ("text.json", r#"{"raw": [0,0,"zero",0,0,0,0,0,1,2,3]}"#, &["text.json", "raw[2]"]),
        ("nan.json", r#"{"raw": [NaN,0,0,0,0,0,0,0,1,2,3]}"#, &["nan.json", "not valid JSON"]),
        ("inf.json", r#"{"raw": [0,1e999,0,0,0,0,0,0,1,2,3]}"#, &["inf.json"]),
        ("bounds.json", r#"{"theta": [0.1,0.1,0.1,0.1,0.2,0.5,0.2,0.1,1,2,3]}"#, &["bounds.json", "theta[5]", "s_x"]),
        (
            "second.json",
            r#"[{"raw": [0,0,0,0,0,0,0,0,1,2,3]}, {"theta": [0.1,0.1,0.1,0.1,0.2,0.2,0.2,0.01,1,2,3]}]"#,
            &["second.json", "design 1", "theta[7]"],
        ),
        ("neither.json", r#"{"design": [0]}"#, &["neither.json", "design"]),
        ("empty.json", "", &["empty.json", "not valid JSON"]),
    ];
    for (name, text, needles) in cases {
        let f = write(dir.path(), name, text);
        for cmd in ["simulate", "grad"] {
            let out = spheropod(&[cmd, "--design", f.to_str().unwrap(), "--gravity", "1.62", "--force-cap", "60", "--steps", "10"]);
            assert_fails(&out, needles);
        }
    }
    let missing = dir.path().join("missing.json");
    let out = spheropod(&["simulate", "--design", missing.to_str().unwrap(), "--gravity", "1.62", "--force-cap", "60"]);
    assert_fails(&out, &["missing.json", "cannot read"]);
}

#[test]
fn a_missing_option_is_named_on_the_one_line() {
    let out = spheropod(&["simulate", "--gravity", "earth", "--force-cap", "60"]);
    assert_fails(&out, &["--design"]);
}

#[test]
fn bad_conditions_name_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "c.json", CENTRE);
    let f = f.to_str().unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (&["--gravity", "0", "--force-cap", "60"], &["--gravity"]),
        (&["--gravity", "-9.81", "--force-cap", "60"], &["--gravity"]),
        (&["--gravity", "vulcan", "--force-cap", "60"], &["--gravity", "vulcan"]),
        (&["--gravity", "nan", "--force-cap", "60"], &["--gravity"]),
        (&["--gravity", "earth", "--force-cap", "0"], &["--force-cap"]),
        (&["--gravity", "earth", "--force-cap", "-30"], &["--force-cap"]),
        (&["--gravity", "earth", "--force-cap", "inf"], &["--force-cap"]),
        (&["--gravity", "earth", "--force-cap", "60", "--steps", "0"], &["--steps"]),
        (&["--gravity", "earth", "--force-cap", "60", "--steps", "-5"], &["--steps"]),
        (&["--gravity", "earth", "--force-cap", "60", "--steps", "ten"], &["--steps"]),
        (&["--gravity", "earth", "--force-cap", "60", "--friction-time", "0.0001"], &["--friction-time"]),
        (&["--gravity", "earth", "--force-cap", "60", "--friction-time", "-1"], &["--friction-time"]),
    ];
    for (args, needles) in cases {
        for cmd in ["simulate", "grad"] {
            let mut all = vec![cmd, "--design", f];
            all.extend_from_slice(args);
            assert_fails(&spheropod(&all), needles);
        }
    }
}

#[test]
fn both_engines_print_the_same_bytes_for_simulate_and_grad() {
    let dir = tempfile::tempdir().unwrap();
    // 11 designs: more than one lane batch and not a multiple of any lane width.
    let designs: Vec<String> = (0..11)
        .map(|k| {
            let u: Vec<String> = (0..11).map(|j| format!("{}", ((k * 7 + j * 3) % 13) as f64 * 0.25 - 1.5)).collect();
            format!("{{\"raw\": [{}]}}", u.join(","))
        })
        .collect();
    let f = write(dir.path(), "many.json", &format!("[{}]", designs.join(",")));
    for command in ["simulate", "grad"] {
        for format in [&["--json"][..], &[][..]] {
            let run = |engine: &str| {
                let mut args = vec![command, "--design", f.to_str().unwrap(), "--gravity", "Earth", "--force-cap", "30"];
                args.extend(["--steps", "300", "--engine", engine]);
                args.extend(format);
                let out = spheropod(&args);
                assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
                out.stdout
            };
            let (scalar, lanes) = (run("scalar"), run("lanes"));
            assert!(!scalar.is_empty());
            assert_eq!(scalar, lanes, "{command} {format:?}: engines differ");
        }
    }
    // Trajectories too: design k's file from each engine, byte for byte.
    let mut files = Vec::new();
    for engine in ["scalar", "lanes"] {
        let out_path = dir.path().join(format!("{engine}.csv"));
        let out = spheropod(&[
            "simulate",
            "--design",
            f.to_str().unwrap(),
            "--gravity",
            "Moon",
            "--force-cap",
            "60",
            "--steps",
            "120",
            "--stride",
            "3",
            "--engine",
            engine,
            "--trajectory",
            out_path.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        files.push((0..11).map(|k| std::fs::read(dir.path().join(format!("{engine}-{k}.csv"))).unwrap()).collect::<Vec<_>>());
    }
    assert_eq!(files[0], files[1], "trajectory files differ between engines");
    assert_fails(
        &spheropod(&["grad", "--design", f.to_str().unwrap(), "--gravity", "1", "--force-cap", "1", "--engine", "gpu"]),
        &["--engine", "gpu"],
    );
}

#[test]
fn a_reader_that_closes_the_output_early_ends_the_command_quietly() {
    // `spheropod grad … --json | head -c 100`: the command ends without a panic's backtrace.
    use std::io::Read;
    use std::process::Stdio;
    // 2000 designs: far more output than a pipe holds, so the command is still writing.
    let designs = std::env::temp_dir().join(format!("spheropod-closed-pipe-{}.json", std::process::id()));
    let one = r#"{"raw": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 2.0, 3.0]}"#;
    std::fs::write(&designs, format!("[{}]", vec![one; 2000].join(","))).expect("write the designs");
    let mut child = Command::new(env!("CARGO_BIN_EXE_spheropod"))
        .args([
            "grad",
            "--design",
            designs.to_str().expect("a UTF-8 path"),
            "--gravity",
            "earth",
            "--force-cap",
            "60",
            "--steps",
            "1",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run spheropod");
    let mut first = [0u8; 100];
    child.stdout.take().expect("stdout").read_exact(&mut first).expect("the first 100 bytes");
    // The read end is dropped here, before the command has written its 64 designs.
    let out = child.wait_with_output().expect("wait for spheropod");
    std::fs::remove_file(&designs).ok();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked") && !stderr.contains("Broken pipe"), "{stderr}");
}

#[test]
fn a_value_that_starts_with_a_dash_or_is_not_utf8_is_refused_naming_its_flag() {
    // Issue 35: clap's `unexpected argument '-x' found` and `invalid UTF-8 was detected in one
    // or more arguments` named no flag.
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().unwrap();
    let design = write(dir.path(), "d.json", CENTRE);
    let design = design.to_str().unwrap();
    let run = ["--gravity", "moon", "--force-cap", "60", "--steps", "5"];
    for (flag, value) in [("--design", "-x"), ("--world", "-w.toml"), ("--model", "-r"), ("--engine", "-e"), ("--controller", "-c")] {
        let args: Vec<&str> = if flag == "--design" {
            [&["simulate", flag, value][..], &run[..]].concat()
        } else {
            [&["simulate", "--design", design][..], &run[..], &[flag, value]].concat()
        };
        assert_fails(
            &spheropod(&args),
            &[&format!("{flag} takes a value and '{value}' starts with '-'"), &format!("write {flag}={value}")],
        );
    }
    for (args, says) in [
        (vec!["report", "--db", "-x"], "--db takes a value and '-x' starts with '-'"),
        (vec!["terrain", "--dir", "-d"], "--dir takes a value and '-d' starts with '-'"),
    ] {
        assert_fails(&spheropod(&args), &[says]);
    }
    // A genuinely unknown flag keeps clap's words.
    assert_fails(&spheropod(&["simulate", "--design", design, "--bogus"]), &["unexpected argument '--bogus'"]);
    // Not UTF-8: the flag is named, given apart or with `=`.
    let bad = OsStr::from_bytes(b"x\xffy");
    let mut inline = b"--engine=".to_vec();
    inline.extend(b"\xff");
    for args in [
        vec![OsStr::new("simulate"), OsStr::new("--design"), OsStr::new(design), OsStr::new("--engine"), bad],
        vec![OsStr::new("simulate"), OsStr::new("--design"), OsStr::new(design), OsStr::from_bytes(&inline)],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_spheropod")).args(&args).output().unwrap();
        assert_fails(&out, &["--engine: its value is not UTF-8 text ('"]);
    }
}

#[test]
fn every_lane_width_prints_the_same_bytes_and_a_width_the_cpu_lacks_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let designs = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/designs64.json")).unwrap();
    let designs: Vec<serde_json::Value> = serde_json::from_str(&designs).unwrap();
    // 11 designs: a full batch of every width and a partial one.
    let file = write(dir.path(), "d.json", &serde_json::to_string(&designs[..11]).unwrap());
    let file = file.to_str().unwrap();
    let out_file = dir.path().join("optimize.json");
    let out_file = out_file.to_str().unwrap();
    let runs: [&[&str]; 4] = [
        &["grad", "--design", file, "--gravity", "mars", "--force-cap", "60", "--steps", "150", "--json"],
        &["grad", "--design", file, "--gravity", "earth", "--force-cap", "120", "--steps", "150", "--model", "rigid", "--json"],
        &[
            "simulate",
            "--design",
            file,
            "--gravity",
            "g6.5",
            "--force-cap",
            "120",
            "--steps",
            "150",
            "--model",
            "rigid",
            "--controller",
            "traction",
            "--json",
        ],
        &["optimize", "--gravity", "moon", "--force-cap", "60", "--steps", "80", "--budget", "30", "--seed", "2", "--out", out_file],
    ];
    // What a run printed or wrote, but for the times it took.
    let result = |args: &[&str], out: &Output| -> Vec<u8> {
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        if args[0] != "optimize" {
            return out.stdout.clone();
        }
        let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out_file).unwrap()).unwrap();
        for time in ["seconds", "cpu_seconds"] {
            doc.as_object_mut().unwrap().remove(time).expect("the record's times");
        }
        doc.to_string().into_bytes()
    };
    for args in runs {
        let widest = result(args, &spheropod(args));
        for w in spheropod::simd::native_lane_widths() {
            let w = w.to_string();
            let mut with = args.to_vec();
            with.extend(["--lanes", &w]);
            assert_eq!(result(&with, &spheropod(&with)), widest, "--lanes {w}: {args:?}");
        }
    }
    // A value that is no width, and a width the CPU lacks (8 where there is no AVX-512).
    assert_fails(
        &spheropod(&["simulate", "--design", file, "--gravity", "mars", "--force-cap", "60", "--lanes", "3"]),
        &["--lanes", "expected 1, 2, 4 or 8, got '3'"],
    );
    if !spheropod::simd::native_lane_widths().contains(&8) {
        assert_fails(
            &spheropod(&["simulate", "--design", file, "--gravity", "mars", "--force-cap", "60", "--lanes", "8"]),
            &["--lanes: this CPU runs lanes of", "not 8"],
        );
    }
}
