//! The bodies of the two processes, shared by their own binaries
//! (`flexloop-plant`, `flexloop-controller`) and by `flexloop plant` /
//! `flexloop controller`, which the launcher starts (so that `cargo run --
//! run` needs no other binary built).

use super::loop_args::LoopArgs;
use anyhow::Result;
use clap::Args;

/// What either process takes.
#[derive(Debug, Clone, Args)]
pub struct ProcessArgs {
    /// Settings shared by both processes.
    #[command(flatten)]
    pub run: LoopArgs,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
}

/// The plant emulator process.
pub fn plant(cli: &ProcessArgs) -> Result<()> {
    let (scenario, cfg) = cli.run.run_config()?;
    let settings = cli.run.settings(cfg.period, 0)?;
    crate::process::plant(&scenario, &cfg, &settings, &cli.run.out, !cli.no_plots)
}

/// The controller process.
pub fn controller(cli: &ProcessArgs) -> Result<()> {
    let (scenario, cfg) = cli.run.run_config()?;
    let settings = cli.run.settings(cfg.period, 1)?;
    crate::process::controller(&scenario, &cfg, &settings, &cli.run.out)
}
