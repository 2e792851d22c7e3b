//! Pins the code version at build time: `git describe` of the source tree the binary was built
//! from, so that every stored result names the code that made it (not the tree's state when the
//! binary happens to run).

use std::path::Path;
use std::process::Command;

fn main() {
    let describe = Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=12"])
        // Never take the index lock (others may be committing in the same tree).
        .env("GIT_OPTIONAL_LOCKS", "0")
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    println!("cargo:rustc-env=SPHEROPOD_GIT_DESCRIBE={describe}");
    // Rebuild when the sources change (dirty or not) or when a commit moves HEAD.
    for path in ["src", "crates", "tests", "benches", "examples", "Cargo.toml", "build.rs"] {
        println!("cargo:rerun-if-changed={path}");
    }
    for path in [".git/HEAD", ".git/index", ".git/refs/heads"] {
        if Path::new(path).exists() {
            println!("cargo:rerun-if-changed={path}");
        }
    }
}
