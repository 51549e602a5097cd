//! The `turfsim` command: parse and dispatch only.
use clap::Parser;

fn main() {
    let cli = turfsim::cli::Cli::parse();
    if let Err(e) = turfsim::cli::run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
