//! Command-line front end: clap definitions turned into option structs and library calls.
//! Each command family lives in its own file; nothing in here is physics.

use clap::{Parser, Subcommand};

pub mod bench;
pub mod campaign;
pub mod scene;
pub mod sweep;
pub mod validate;

/// turfsim: carbon-nanotube turf mechanics as checkpointable campaigns.
#[derive(Debug, Parser)]
#[command(name = "turfsim", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Top-level commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate the elastica core against exact solutions.
    #[command(subcommand)]
    Validate(validate::ValidateCmd),
    /// Benchmarks and the measurements behind numerical choices (tables).
    #[command(subcommand)]
    Bench(bench::BenchCmd),
    /// Single scenes: generate, relax, statistics, compress, measure, plot.
    #[command(subcommand)]
    Scene(scene::SceneCmd),
    /// Plan, run, resume and inspect parameter-sweep campaigns.
    #[command(subcommand)]
    Campaign(campaign::CampaignCmd),
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Validate(c) => validate::run(c),
        Command::Bench(c) => bench::run(c),
        Command::Campaign(c) => campaign::run(c),
        Command::Scene(c) => scene::run(c),
    }
}
