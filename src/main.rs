//! The `spheropod` binary: the command line of [`spheropod::cli`], which the Python package
//! runs too (`python -m spheropod`).

fn main() {
    // A reader that closes the output early (`spheropod grad … --json | head`) ends the process
    // quietly, as it does any Unix tool, rather than making `println!` panic: Rust's runtime
    // ignores SIGPIPE, so its default action is restored here, in the binary only (the Python
    // package runs the same command line inside its interpreter, with Python's handlers).
    #[cfg(unix)]
    // SAFETY: `signal` with a standard signal and `SIG_DFL`, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    std::process::exit(spheropod::cli::run(std::env::args_os()));
}
