//! The `spheropod` binary: the command line of [`spheropod::cli`], which the Python package
//! runs too (`python -m spheropod`).

fn main() {
    std::process::exit(spheropod::cli::run(std::env::args_os()));
}
