//! Issue 11, point 8: `examples/slurm/study.sbatch` end to end on a real single-node Slurm
//! cluster (Debian's slurm-wlm and munge, started by `.ci/slurm-up`, which `.ci/run` calls):
//! a sharded study whose flags contain commas, on a node smaller than the script's default
//! CPUs per task, merged by the dependent job; the merged store equals a single-process run
//! bit for bit.
//!
//! Without a cluster (`sinfo` fails) the test says so and passes, unless `SPHEROPOD_SLURM=1`
//! (set by `.ci/run`), where a missing cluster is a failure.

mod study_support;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};
use study_support::rows;

fn output(cmd: &mut Command) -> (bool, String) {
    match cmd.output() {
        Ok(o) => (o.status.success(), format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))),
        Err(e) => (false, e.to_string()),
    }
}

/// Everything Slurm wrote for the jobs, for a failure message.
fn job_logs(dir: &Path) -> String {
    let mut out = String::new();
    for e in std::fs::read_dir(dir.join("results")).into_iter().flatten().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "out") {
            out.push_str(&format!("--- {}\n{}\n", p.display(), std::fs::read_to_string(&p).unwrap_or_default()));
        }
    }
    out
}

#[test]
fn the_sbatch_script_runs_a_sharded_study_whose_merge_equals_one_run() {
    let required = std::env::var("SPHEROPOD_SLURM").is_ok_and(|v| v == "1");
    let (up, info) = output(Command::new("sinfo").args(["-h", "-o", "%T %c"]));
    if !up || info.trim().is_empty() {
        assert!(!required, "SPHEROPOD_SLURM=1 but no Slurm cluster answers (sinfo: {info}); start one with: eval \"$(bash .ci/slurm-up)\"");
        eprintln!("skipped: no Slurm cluster (start one with: eval \"$(bash .ci/slurm-up)\")");
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/slurm/study.sbatch");
    let bin = env!("CARGO_BIN_EXE_spheropod");
    let dir = tempfile::tempdir().unwrap();
    // Commas in the flags: `sbatch --export=STUDY_FLAGS=...` used to cut them.
    let flags = "--envs moon,earth --caps 30,120 --seeds 3 --iters 4 --steps 60";
    let (ok, said) = output(
        Command::new("bash")
            .arg(&script)
            .current_dir(dir.path())
            .env("N_SHARDS", "3")
            .env("STUDY_FLAGS", flags)
            .env("OUT", "results/merged.sqlite")
            .env("BIN", bin)
            .env("SKIP_BUILD", "1")
            // More than this 2-CPU node has: the script must ask for what the node has.
            .env("CPUS_PER_TASK", "64"),
    );
    assert!(ok, "submitting failed: {said}");
    assert!(said.contains("submitted 3 shards"), "{said}");
    let jobs: Vec<&str> = said.split("(job ").skip(1).filter_map(|s| s.split(|c: char| !c.is_ascii_digit()).next()).collect();
    assert_eq!(jobs.len(), 2, "{said}");
    let deadline = Instant::now() + Duration::from_secs(600);
    loop {
        let (_, queue) = output(Command::new("squeue").args(["-h", "-o", "%i %T %r", "-j", &jobs.join(",")]));
        if queue.trim().is_empty() || queue.contains("Invalid job id") {
            break;
        }
        assert!(!queue.contains("DependencyNeverSatisfied"), "a shard failed: {queue}\n{}", job_logs(dir.path()));
        assert!(Instant::now() < deadline, "the jobs did not finish in 10 minutes: {queue}\n{}", job_logs(dir.path()));
        std::thread::sleep(Duration::from_millis(500));
    }
    let merged = dir.path().join("results/merged.sqlite");
    assert!(merged.is_file(), "no merged store\n{}", job_logs(dir.path()));
    let logs = job_logs(dir.path());
    assert!(logs.contains("12 of 12") || logs.contains("it holds 12 of the study's 12 trials"), "{logs}");

    // The same study in one process.
    let single = dir.path().join("single.sqlite");
    let mut args = vec!["study", "--db", single.to_str().unwrap()];
    args.extend(flags.split_whitespace());
    study_support::run_ok(&args);
    let (a, b) = (rows(&merged), rows(&single));
    assert_eq!(a.len(), 12);
    assert_eq!(a, b, "the merged shards equal one run, bit for bit");
}
