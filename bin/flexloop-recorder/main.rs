//! `flexloop-recorder`: the recorder process. Subscribes to a run's
//! records, torques and events and writes them to an MCAP file as the run
//! goes, never slowing the loops (docs/recording.md).

use clap::Parser;
use flexloop::cli_common::{parse, recorder_main};
use std::process::ExitCode;

/// The recorder process.
#[derive(Debug, Parser)]
#[command(
    name = "flexloop-recorder",
    version,
    about,
    after_help = "Example:\n  flexloop-recorder --instance lab1 --out results/lab1/run.mcap"
)]
struct Cli {
    #[command(flatten)]
    args: recorder_main::RecorderArgs,
}

fn main() -> ExitCode {
    parse::main_of("flexloop-recorder", |cli: Cli| {
        recorder_main::recorder(&cli.args)
    })
}
