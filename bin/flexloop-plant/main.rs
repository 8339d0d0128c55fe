//! `flexloop-plant`: the plant emulator process, the loop's clock master.
//! Publishes state k at each release, waits for torque k until the
//! deadline (holding the last torque on a miss), integrates one period.

use clap::Parser;
use flexloop::cli_common::{parse, process_main};
use std::process::ExitCode;

// Counts allocations, so the run can report those made inside its loop.
#[global_allocator]
static ALLOC: flexloop_rt::CountingAllocator = flexloop_rt::CountingAllocator;

/// The plant process.
#[derive(Debug, Parser)]
#[command(
    name = "flexloop-plant",
    version,
    about,
    after_help = "Example:\n  flexloop-plant --instance lab1 --out results/lab1"
)]
struct Cli {
    #[command(flatten)]
    args: process_main::ProcessArgs,
}

fn main() -> ExitCode {
    parse::main_of("flexloop-plant", |cli: Cli| process_main::plant(&cli.args))
}
