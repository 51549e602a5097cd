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
    let result = turfsim::cli::run(cli);
    // Output that could not be written (`> /dev/full`) is an error, never a panic.
    let lost = turfsim::io::stdout::finish();
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
    if let Some(why) = lost {
        eprintln!("error: cannot write to standard output: {why}");
        std::process::exit(1);
    }
}
