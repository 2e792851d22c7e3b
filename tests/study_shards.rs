//! `--shard K/N` and `spheropod merge`: N shard stores merged equal one unsharded run, and a
//! merge refuses mismatched configurations and duplicate trials without writing anything.

mod study_support;

use study_support::{bytes, count, rows, run_err, run_ok, small_study};

#[test]
fn three_shards_merged_equal_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole.sqlite");
    small_study(&whole, &["--jobs", "2"]);
    let mut shards = Vec::new();
    for k in 1..=3 {
        let p = dir.path().join(format!("shard{k}.sqlite"));
        small_study(&p, &["--shard", &format!("{k}/3"), "--jobs", "1"]);
        assert_eq!(count(&p), 4, "12 trials in 3 shards");
        shards.push(p);
    }
    let merged = dir.path().join("merged.sqlite");
    let mut args = vec!["merge", merged.to_str().unwrap()];
    args.extend(shards.iter().map(|p| p.to_str().unwrap()));
    let out = run_ok(&args);
    assert!(String::from_utf8_lossy(&out.stdout).contains("holds 12 of the study's 12 trials"));
    assert_eq!(rows(&merged), rows(&whole));
    // The merged store is the whole study: running it again has nothing to do.
    let again = small_study(&merged, &[]);
    assert!(String::from_utf8_lossy(&again.stdout).contains("0 run now"));
}

#[test]
fn a_missing_shard_is_finished_by_the_study() {
    let dir = tempfile::tempdir().unwrap();
    let s1 = dir.path().join("s1.sqlite");
    small_study(&s1, &["--shard", "1/2"]);
    let merged = dir.path().join("merged.sqlite");
    run_ok(&["merge", merged.to_str().unwrap(), s1.to_str().unwrap()]);
    assert_eq!(count(&merged), 6);
    small_study(&merged, &[]);
    let whole = dir.path().join("whole.sqlite");
    small_study(&whole, &[]);
    assert_eq!(rows(&merged), rows(&whole));
}

#[test]
fn merge_refuses_duplicates_and_mismatches() {
    let dir = tempfile::tempdir().unwrap();
    let (s1, s2) = (dir.path().join("s1.sqlite"), dir.path().join("s2.sqlite"));
    small_study(&s1, &["--shard", "1/2"]);
    small_study(&s2, &["--shard", "2/2"]);
    let other = dir.path().join("other.sqlite");
    small_study(&other, &["--shard", "2/2", "--study-seed", "5"]);
    let out = dir.path().join("out.sqlite");
    let p = |x: &std::path::Path| x.to_str().unwrap().to_string();

    let e = run_err(&["merge", &p(&out), &p(&s1), &p(&s1)]);
    assert!(e.contains("is in both") && e.contains("refusing to merge"), "{e}");
    assert!(!out.exists(), "a refused merge creates nothing");

    let e = run_err(&["merge", &p(&out), &p(&s1), &p(&other)]);
    assert!(e.contains("configurations differ in study_seed"), "{e}");
    assert!(!out.exists());

    run_ok(&["merge", &p(&out), &p(&s1)]);
    let before = rows(&out);
    let e = run_err(&["merge", &p(&out), &p(&s1), &p(&s2)]);
    assert!(e.contains("is in both"), "{e}");
    assert_eq!(rows(&out), before, "nothing written");
    let e = run_err(&["merge", &p(&out), &p(&other)]);
    assert!(e.contains("different configuration") && e.contains("study_seed"), "{e}");
    run_ok(&["merge", &p(&out), &p(&s2)]);
    assert_eq!(count(&out), 12);
    let shard_bytes = bytes(&s1);
    let e = run_err(&["merge", &p(&s1), &p(&s1)]);
    assert!(e.contains("also one of the inputs"), "{e}");
    assert_eq!(bytes(&s1), shard_bytes);
}

#[test]
fn a_shard_store_refuses_another_shard() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("s.sqlite");
    small_study(&s, &["--shard", "1/2"]);
    let mut args = vec!["study", "--db", s.to_str().unwrap()];
    args.extend_from_slice(&study_support::SMALL);
    let e = run_err(&[args.as_slice(), &["--shard", "2/2"]].concat());
    assert!(e.contains("holds shard 1/2, not shard 2/2"), "{e}");
    let e = run_err(&args);
    assert!(e.contains("holds shard 1/2"), "{e}");
}
