//! The numbers the documents quote, rerun and compared at the precision they are quoted.
//!
//! A model number in README.md or docs/*.md (a loss, a gradient, a count; not a timing) sits in
//! a passage with a *citation*: an HTML comment, invisible on the rendered page, on its own
//! line(s) directly above or below the text that quotes it (no blank line in between):
//!
//! ```text
//! <!-- check: spheropod grad --design examples/centre.json --gravity mars --force-cap 60 --steps 250 --model rigid --json
//!      | .loss = 0.0613 | .grad_theta[5] = -0.419 -->
//! <!-- check-study: sql results/spheropod.sqlite | SELECT sum(survivor) FROM trials = 703 -->
//! ```
//!
//! The first part, up to the first ` | `, is the *source*; each further part is `WHAT = VALUE`,
//! split at its last ` = `:
//!
//! - source `spheropod ARGS`: the release binary, run from the repository root (`check`) or from
//!   the stores' directory (`check-study`); `{tmp}` in ARGS is a fresh temporary directory.
//!   `WHAT` is a JSON path into its output (`.metrics.flight_frac`, `[2].loss`: `[k]` first
//!   picks the k-th line when it prints one JSON object a line), or a text pattern in double
//!   quotes with `{}` where the number stands (`"findings: {} of 18 agree"`).
//! - source `sql STORE` (`check-study` only): `WHAT` is an SQL query of one value on the study
//!   store `STORE`, opened read only.
//!
//! `VALUE` is written as the text writes it: `0.0613`, `−0.419`, `+0.88`, `17%` (the number
//! times 100), `1.2e-3`, `703`, `true`. A number matches when it is within half a unit of its
//! last quoted digit (so `0.0613` accepts 0.06125..0.06135): a change in the last bits of the
//! simulator does not move it, a change in a quoted digit does. Every `VALUE` must also appear
//! in the passage's text (the lines around the comment up to the blank lines), so that the
//! citation and the text cannot drift apart.
//!
//! `check` citations are cheap (`simulate`, `grad`, one `optimize`: seconds) and run in the
//! normal test suite. `check-study` citations need the stores of the full studies (minutes to
//! hours); they run in the ignored test, given the directory the studies were run in:
//!
//! ```sh
//! SPHEROPOD_STORES=/path/to/checkout cargo test --release --test docs -- --ignored
//! ```
//!
//! (store paths such as `results/spheropod.sqlite` are taken relative to it; a citation whose
//! store is absent is listed and skipped). In the normal suite they are only parsed, and their
//! values looked up in their passages.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// README.md and every docs/*.md, in a fixed order.
fn documents() -> Vec<PathBuf> {
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    docs.insert(0, root().join("README.md"));
    docs
}

#[derive(Clone, Copy, PartialEq, Debug)]
enum Kind {
    /// Cheap: runs in the normal suite.
    Check,
    /// Needs a full study's store: runs in the ignored test.
    Study,
}

#[derive(Debug)]
struct Citation {
    /// `docs/RIGID.md:331`
    place: String,
    kind: Kind,
    source: String,
    checks: Vec<(String, String)>,
}

const OPEN: [(&str, Kind); 2] = [("<!-- check-study:", Kind::Study), ("<!-- check:", Kind::Check)];

/// Every citation of one document, each with the text of its passage (comments removed),
/// checking that every quoted value appears in that text.
fn parse(path: &Path) -> Result<Vec<Citation>, Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let name = path.strip_prefix(root()).unwrap().display().to_string();
    let lines: Vec<&str> = text.lines().collect();
    let (mut citations, mut errors) = (Vec::new(), Vec::new());
    let mut i = 0;
    while i < lines.len() {
        let Some((open, kind)) = OPEN.iter().find(|(o, _)| lines[i].trim_start().starts_with(o)) else {
            // (one written in backticks is an example in the text, not a citation)
            if lines[i].match_indices("<!-- check").any(|(at, _)| !lines[i][..at].ends_with('`')) {
                errors.push(format!("{name}:{}: a citation must start its line: {}", i + 1, lines[i]));
            }
            i += 1;
            continue;
        };
        let first = i;
        let mut body = lines[i].trim_start()[open.len()..].to_string();
        while !body.contains("-->") {
            i += 1;
            if i == lines.len() {
                errors.push(format!("{name}:{}: unclosed citation", first + 1));
                return Err(errors);
            }
            body.push(' ');
            body.push_str(lines[i].trim());
        }
        let place = format!("{name}:{}", first + 1);
        let (inner, after) = body.split_once("-->").unwrap();
        if !after.trim().is_empty() {
            errors.push(format!("{place}: text after the citation's `-->`"));
        }
        let mut parts = inner.split(" | ").map(str::trim);
        let source = parts.next().unwrap().to_string();
        let mut checks = Vec::new();
        for part in parts {
            match part.rsplit_once(" = ") {
                Some((what, value)) if !what.trim().is_empty() && !value.trim().is_empty() => {
                    checks.push((what.trim().to_string(), value.trim().to_string()))
                }
                _ => errors.push(format!("{place}: `{part}` is not `WHAT = VALUE`")),
            }
        }
        if checks.is_empty() {
            errors.push(format!("{place}: a citation without a `WHAT = VALUE`"));
        }
        let known = source.starts_with("spheropod ") || (*kind == Kind::Study && source.starts_with("sql "));
        if !known {
            errors.push(format!("{place}: unknown source `{source}` (`spheropod ARGS`, or in check-study `sql STORE`)"));
        }
        // The passage: the run of non-blank lines around the comment, without comments.
        let (mut start, mut end) = (first, i);
        while start > 0 && !lines[start - 1].trim().is_empty() {
            start -= 1;
        }
        while end + 1 < lines.len() && !lines[end + 1].trim().is_empty() {
            end += 1;
        }
        let passage = strip_comments(&lines[start..=end].join("\n")).replace('−', "-");
        if passage.trim().is_empty() {
            errors.push(format!("{place}: the citation is not next to any text (no blank line between them)"));
        }
        for (_, value) in &checks {
            if !appears(&passage, &value.replace('−', "-")) {
                errors.push(format!("{place}: `{value}` is not in the passage the citation stands in"));
            }
        }
        citations.push(Citation { place, kind: *kind, source, checks });
        i += 1;
    }
    if errors.is_empty() {
        Ok(citations)
    } else {
        Err(errors)
    }
}

fn strip_comments(text: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(a) = rest.find("<!--") {
        out.push_str(&rest[..a]);
        rest = rest[a..].find("-->").map_or("", |b| &rest[a + b + 3..]);
    }
    out.push_str(rest);
    out
}

/// `value` occurs in `text` as a whole number: not inside a longer one (`703` is not in `1703`
/// nor in `703.5`; a sentence's full stop after it is fine).
fn appears(text: &str, value: &str) -> bool {
    let is_num = |c: char| c.is_ascii_digit();
    text.match_indices(value).any(|(at, _)| {
        let before = text[..at].chars().next_back();
        let mut after = text[at + value.len()..].chars();
        let (a1, a2) = (after.next(), after.next());
        let starts_number = value.starts_with(|c: char| c.is_ascii_digit());
        let ok_before = !(starts_number && before.is_some_and(|c| is_num(c) || c == '.'));
        let ok_after = !(a1.is_some_and(is_num) || (a1 == Some('.') && a2.is_some_and(is_num)));
        ok_before && ok_after
    })
}

fn all_citations() -> Vec<Citation> {
    let (mut all, mut errors) = (Vec::new(), Vec::new());
    for doc in documents() {
        match parse(&doc) {
            Ok(c) => all.extend(c),
            Err(e) => errors.extend(e),
        }
    }
    assert!(errors.is_empty(), "malformed citations:\n{}", errors.join("\n"));
    all
}

/// A quoted value: the number it states and half a unit of its last digit, or a word.
enum Quoted {
    Number { value: f64, tolerance: f64, percent: bool },
    Word(String),
}

fn quoted(text: &str) -> Quoted {
    let t = text.replace('−', "-");
    let (t, percent) = match t.strip_suffix('%') {
        Some(t) => (t.to_string(), true),
        None => (t, false),
    };
    let t = t.strip_prefix('+').unwrap_or(&t).to_string();
    let Ok(value) = t.parse::<f64>() else { return Quoted::Word(text.to_string()) };
    let (mantissa, exponent) = match t.split_once(['e', 'E']) {
        Some((m, e)) => (m, e.parse::<i32>().unwrap()),
        None => (t.as_str(), 0),
    };
    let decimals = mantissa.split_once('.').map_or(0, |(_, d)| d.len() as i32);
    Quoted::Number { value, tolerance: 0.5 * 10f64.powi(exponent - decimals), percent }
}

/// Compare what the command gave with the quoted value; the error says both.
fn compare(actual: &serde_json::Value, expected: &str) -> Result<(), String> {
    match quoted(expected) {
        Quoted::Number { value, tolerance, percent } => {
            let Some(a) = actual.as_f64() else { return Err(format!("{actual} is not a number")) };
            let a = if percent { 100.0 * a } else { a };
            // Half a unit of the last digit, and a hair more for the decimal representation.
            if (a - value).abs() <= tolerance * (1.0 + 1e-9) {
                Ok(())
            } else {
                Err(format!("got {a}, which is not {expected} at its precision"))
            }
        }
        Quoted::Word(w) => {
            let a = actual.as_str().map_or(actual.to_string(), str::to_string);
            if a == w {
                Ok(())
            } else {
                Err(format!("got {a}"))
            }
        }
    }
}

/// Run `spheropod ARGS` in `dir` (`{tmp}` replaced), once per distinct command.
fn run(cache: &mut HashMap<String, Result<String, String>>, dir: &Path, source: &str) -> Result<String, String> {
    cache
        .entry(source.to_string())
        .or_insert_with(|| {
            let tmp = tempfile::tempdir().unwrap();
            let args: Vec<String> = source.split_whitespace().skip(1).map(|a| a.replace("{tmp}", tmp.path().to_str().unwrap())).collect();
            let out = Command::new(env!("CARGO_BIN_EXE_spheropod")).args(&args).current_dir(dir).output().unwrap();
            if out.status.success() {
                Ok(String::from_utf8(out.stdout).unwrap())
            } else {
                Err(format!("exit {:?}: {}", out.status.code(), String::from_utf8_lossy(&out.stderr).trim()))
            }
        })
        .clone()
}

/// The number or word `what` picks from a command's output.
fn extract(output: &str, what: &str) -> Result<serde_json::Value, String> {
    if let Some(pattern) = what.strip_prefix('"').and_then(|w| w.strip_suffix('"')) {
        let (prefix, suffix) = pattern.split_once("{}").ok_or("a text pattern needs `{}`")?;
        for (at, _) in output.match_indices(prefix) {
            let rest = &output[at + prefix.len()..];
            let len = rest.find(|c: char| !(c.is_ascii_digit() || "+-.eE".contains(c))).unwrap_or(rest.len());
            if rest[len..].starts_with(suffix) {
                if let Ok(x) = rest[..len].parse::<f64>() {
                    return Ok(x.into());
                }
            }
        }
        return Err(format!("`{pattern}` not in the output"));
    }
    let json: serde_json::Value = serde_json::from_str(output)
        .or_else(|_| output.lines().map(serde_json::from_str).collect::<Result<Vec<serde_json::Value>, _>>().map(serde_json::Value::Array))
        .map_err(|e| format!("the output is not JSON: {e}"))?;
    let mut v = &json;
    let mut rest = what;
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix('[') {
            let (index, r) = r.split_once(']').ok_or("unclosed [")?;
            let index: usize = index.parse().map_err(|_| format!("bad index [{index}]"))?;
            v = v.get(index).ok_or(format!("no entry [{index}]"))?;
            rest = r;
        } else if let Some(r) = rest.strip_prefix('.') {
            let len = r.find(['.', '[']).unwrap_or(r.len());
            v = v.get(&r[..len]).ok_or(format!("no key {}", &r[..len]))?;
            rest = &r[len..];
        } else {
            return Err(format!("bad path `{what}`"));
        }
    }
    Ok(v.clone())
}

fn sql(store: &Path, query: &str) -> Result<serde_json::Value, String> {
    use rusqlite::{types::ValueRef, Connection, OpenFlags};
    // As the store's own readers do: immutable when no study has it open, else through its log.
    let wal = store.with_file_name(format!("{}-wal", store.file_name().unwrap().to_string_lossy()));
    let uri = format!("file:{}?{}", store.display(), if wal.exists() { "mode=ro" } else { "immutable=1" });
    let con = Connection::open_with_flags(uri, OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_URI).map_err(|e| e.to_string())?;
    con.query_row(query, [], |row| {
        Ok(match row.get_ref(0)? {
            ValueRef::Integer(i) => i.into(),
            ValueRef::Real(x) => x.into(),
            ValueRef::Text(t) => String::from_utf8_lossy(t).into_owned().into(),
            _ => serde_json::Value::Null,
        })
    })
    .map_err(|e| e.to_string())
}

/// Check every citation of `kind`, sources run from `dir`; the failures, and the citations
/// skipped because a store they name is not in `dir`.
fn check(kind: Kind, dir: &Path) -> (usize, Vec<String>, Vec<String>) {
    let mut cache = HashMap::new();
    let (mut checked, mut failures, mut skipped) = (0, Vec::new(), Vec::new());
    for c in all_citations().into_iter().filter(|c| c.kind == kind) {
        let words: Vec<&str> = c.source.split_whitespace().collect();
        let stores: Vec<&str> = if words[0] == "sql" {
            words.get(1).into_iter().copied().collect()
        } else if words.get(1) == Some(&"compare") {
            // `spheropod compare STORE... --flags`: the stores are its positional arguments.
            words[2..].iter().copied().filter(|w| w.ends_with(".sqlite")).collect()
        } else {
            words.windows(2).filter(|w| w[0] == "--db" || w[0] == "--baseline").map(|w| w[1]).collect()
        };
        if kind == Kind::Study {
            if let Some(missing) = stores.iter().find(|s| !dir.join(s).is_file()) {
                skipped.push(format!("{}: no {missing}", c.place));
                continue;
            }
        }
        for (what, value) in &c.checks {
            let got = if words[0] == "sql" {
                sql(&dir.join(stores[0]), what)
            } else {
                run(&mut cache, dir, &c.source).and_then(|out| extract(&out, what))
            };
            checked += 1;
            if let Err(e) = got.and_then(|v| compare(&v, value)) {
                failures.push(format!("{}: `{}` | {what} = {value}: {e}", c.place, c.source));
            }
        }
    }
    (checked, failures, skipped)
}

#[test]
fn every_citation_is_well_formed_and_its_values_are_in_its_text() {
    let all = all_citations();
    assert!(all.iter().any(|c| c.kind == Kind::Check), "no citation found");
}

#[test]
fn every_cheap_cited_number_is_what_its_command_gives() {
    let (checked, failures, _) = check(Kind::Check, &root());
    println!("{checked} numbers checked");
    assert!(failures.is_empty(), "{} of {checked} quoted numbers differ:\n{}", failures.len(), failures.join("\n"));
}

#[test]
#[ignore = "needs the full studies' stores: SPHEROPOD_STORES=DIR cargo test --release --test docs -- --ignored"]
fn every_study_number_is_what_its_store_gives() {
    let dir = std::env::var_os("SPHEROPOD_STORES").expect("SPHEROPOD_STORES: the directory the studies were run in");
    let (checked, failures, skipped) = check(Kind::Study, Path::new(&dir));
    println!("{checked} numbers checked; skipped, their store missing:\n{}", skipped.join("\n"));
    assert!(checked > 0, "no store found in {dir:?}");
    assert!(failures.is_empty(), "{} of {checked} quoted numbers differ:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn the_comparison_is_at_the_quoted_precision() {
    let ok = |a: f64, q: &str| compare(&a.into(), q).is_ok();
    assert!(ok(0.0612705548417188, "0.0613") && !ok(0.0612705548417188, "0.0612") && !ok(0.06136, "0.0613"));
    assert!(ok(-0.4191627804754844, "−0.419") && ok(-0.4191627804754844, "-0.419") && !ok(0.419, "-0.419"));
    assert!(ok(0.1735, "17%") && !ok(0.1735, "18%") && ok(703.0, "703") && !ok(702.0, "703"));
    assert!(ok(-6670.3, "-6.67e3") && !ok(-6690.0, "-6.67e3") && ok(0.88, "+0.88"));
    assert!(ok(0.0612705548417188 * (1.0 + 1e-15), "0.0613"), "the last bits do not move a quoted number");
    assert!(compare(&serde_json::Value::Bool(true), "true").is_ok());
    assert!(appears("losses 0.0613, 0.1250.", "0.1250") && !appears("1703 trials", "703") && !appears("703.5", "703"));
    let out = "{\"a\": [1, {\"b\": 2.5}]}";
    assert_eq!(extract(out, ".a[1].b").unwrap(), 2.5);
    assert_eq!(extract("{\"x\": 1}\n{\"x\": 2}\n", "[1].x").unwrap(), 2);
    assert_eq!(extract("findings: 11 of 18 agree", "\"findings: {} of 18\"").unwrap(), 11.0);
}
