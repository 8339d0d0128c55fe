//! `flexloop-controller`: the controller process. Waits for state k,
//! runs one control step, publishes torque k.

use clap::Parser;
use flexloop::cli_common::{parse, process_main};
use std::process::ExitCode;

// Counts allocations, so the run can report those made inside its loop.
#[global_allocator]
static ALLOC: flexloop_rt::CountingAllocator = flexloop_rt::CountingAllocator;

/// The controller process.
#[derive(Debug, Parser)]
#[command(
    name = "flexloop-controller",
    version,
    about,
    after_help = "Example:\n  flexloop-controller --instance lab1 --wait-for-plant"
)]
struct Cli {
    #[command(flatten)]
    args: process_main::ProcessArgs,
}

fn main() -> ExitCode {
    parse::main_of("flexloop-controller", |cli: Cli| {
        process_main::controller(&cli.args)
    })
}
