//! The `turfsim` command: parse and dispatch only.
use clap::Parser;

fn main() {
    // A closed pipe (`turfsim ... | head`) ends the program quietly, as for any Unix tool,
    // instead of a panic in the next `println!`.
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to the default, before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = turfsim::cli::Cli::parse();
    if let Err(e) = turfsim::cli::run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
