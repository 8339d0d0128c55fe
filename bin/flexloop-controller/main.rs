//! `flexloop-controller`: the controller process. Waits for state k,
//! runs one control step, publishes torque k.

#[path = "../common/loop_args.rs"]
mod loop_args;

use anyhow::{Context, Result};
use clap::Parser;
use flexloop::results::write_json;
use flexloop::results::{latency_map, rt_json, write_hgrms};
use loop_args::LoopArgs;
use std::process::ExitCode;

// Counts allocations, so the run can report those made inside its loop.
#[global_allocator]
static ALLOC: flexloop_rt::CountingAllocator = flexloop_rt::CountingAllocator;

/// The controller process.
#[derive(Debug, Parser)]
#[command(name = "flexloop-controller", version, about)]
struct Cli {
    #[command(flatten)]
    run: LoopArgs,
    /// Skip the figures.
    #[arg(long)]
    no_plots: bool,
}

fn run(cli: &Cli) -> Result<()> {
    let (_, cfg) = cli.run.run_config()?;
    let settings = cli.run.settings(cfg.period, 1)?;
    flexloop_ipc::quiet_iceoryx2_logs();
    flexloop_rt::install_stop_handler();
    let out = flexloop::process::run_controller(&cfg, &settings)?;
    for w in out.rt.warnings() {
        eprintln!("flexloop-controller: warning: {w}");
    }
    let dir = &cli.run.out;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    write_hgrms(dir, &out.histograms)?;
    let latency = latency_map(&out.histograms);
    let report = serde_json::json!({
        "cycles": out.cycles,
        "latency_us": latency,
        "allocations_in_loop": out.allocations_in_loop,
        "rt": rt_json(&out.rt),
    });
    write_json(&dir.join("controller.json"), &report)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("flexloop-controller: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
