//! A store made through the lanes (trials in lockstep groups) equals one made through the
//! scalar engine, row for row and bit for bit, for every method: a reduced study over every
//! environment at one cap with two seeds and few iterations.

mod study_support;

use study_support::{rows, run_ok};

fn study(db: &std::path::Path, engine: &str, method: &[&str]) {
    let mut args = vec!["study", "--db", db.to_str().unwrap(), "--caps", "60", "--seeds", "2", "--steps", "40"];
    args.extend_from_slice(method);
    args.extend(["--engine", engine, "--jobs", "2"]);
    run_ok(&args);
}

/// Each method's reduced study, once per engine: the stores hold the same `what`.
fn each_method_stores_the_same_rows_on_both_engines(methods: &[&[&str]], what: &str) {
    let dir = tempfile::tempdir().unwrap();
    for (m, method) in methods.iter().enumerate() {
        let (scalar, lanes) = (dir.path().join(format!("s{m}.sqlite")), dir.path().join(format!("l{m}.sqlite")));
        study(&scalar, "scalar", method);
        study(&lanes, "lanes", method);
        let (a, b) = (rows(&scalar), rows(&lanes));
        assert_eq!(a.len(), 18, "every environment, one cap, two seeds");
        assert_eq!(a, b, "{method:?}: the engines stored different {what}");
    }
}

#[test]
fn both_engines_store_identical_rows_for_every_method() {
    let methods: [&[&str]; 5] = [
        &["--optimizer", "adam", "--iters", "3"],
        &["--optimizer", "sgd", "--iters", "3"],
        &["--optimizer", "random", "--budget", "24"],
        &["--optimizer", "cmaes", "--budget", "40"],
        &["--optimizer", "multistart", "--budget", "60"],
    ];
    each_method_stores_the_same_rows_on_both_engines(&methods, "rows");
}

/// The same under the rigid model, whose lanes hold one design each as SPEC's do.
#[test]
fn both_engines_store_identical_rigid_rows() {
    let methods: [&[&str]; 3] = [
        &["--optimizer", "adam", "--iters", "3", "--model", "rigid"],
        &["--optimizer", "cmaes", "--budget", "30", "--model", "rigid"],
        &["--optimizer", "multistart", "--budget", "45", "--model", "rigid"],
    ];
    each_method_stores_the_same_rows_on_both_engines(&methods, "rigid rows");
}
