//! Command-line front end: clap definitions turned into option structs and library calls.
//! Each command family lives in its own file; nothing in here is physics.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, CommandFactory, Parser, Subcommand};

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
    /// Shell completions on standard output (bash: `turfsim completions bash >
    /// ~/.local/share/bash-completion/completions/turfsim`).
    Completions(CompletionsArgs),
    /// Manual pages in roff: turfsim.1 on standard output, or one page per command into a
    /// folder (`turfsim man --out DIR`, then `man -l DIR/turfsim-campaign-run.1`).
    Man(ManArgs),
}

/// Options of `completions`.
#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell.
    pub shell: clap_complete::Shell,
}

/// Options of `man`.
#[derive(Debug, Args)]
pub struct ManArgs {
    /// Folder for turfsim.1 and a page per subcommand (turfsim-scene-sweep.1, ...).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Write the page of `cmd` (named `name`) and of each of its subcommands into `dir`;
/// returns how many were written.
fn write_man_pages(cmd: &clap::Command, name: &str, dir: &Path) -> anyhow::Result<usize> {
    let cmd = cmd.clone().name(name.to_string());
    let mut buf = Vec::new();
    clap_mangen::Man::new(cmd.clone()).render(&mut buf)?;
    let path = dir.join(format!("{name}.1"));
    std::fs::write(&path, buf).with_context(|| format!("writing {}", path.display()))?;
    let mut n = 1;
    for sub in cmd.get_subcommands().filter(|s| s.get_name() != "help") {
        n += write_man_pages(sub, &format!("{name}-{}", sub.get_name()), dir)?;
    }
    Ok(n)
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Validate(c) => validate::run(c),
        Command::Bench(c) => bench::run(c),
        Command::Campaign(c) => campaign::run(c),
        Command::Scene(c) => scene::run(c),
        Command::Completions(a) => {
            let mut buf = Vec::new();
            clap_complete::generate(a.shell, &mut Cli::command(), "turfsim", &mut buf);
            out!("{}", String::from_utf8_lossy(&buf));
            Ok(())
        }
        Command::Man(a) => match a.out {
            None => {
                let mut buf = Vec::new();
                clap_mangen::Man::new(Cli::command()).render(&mut buf)?;
                out!("{}", String::from_utf8_lossy(&buf));
                Ok(())
            }
            Some(dir) => {
                std::fs::create_dir_all(&dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
                let n = write_man_pages(&Cli::command(), "turfsim", &dir)?;
                eprintln!("{n} manual pages written to {}", dir.display());
                Ok(())
            }
        },
    }
}
