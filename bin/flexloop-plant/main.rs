//! `flexloop-plant`: the plant emulator process, the loop's clock master.
//! Publishes state k at each release, waits for torque k until the
//! deadline (holding the last torque on a miss), integrates one period.

#[path = "../common/loop_args.rs"]
mod loop_args;

use anyhow::{Context, Result};
use clap::Parser;
use flexloop::results::{TrackingErrors, write_json, write_trajectory_csv};
use flexloop::results::{latency_map, rt_json, write_hgrms};
use loop_args::LoopArgs;
use std::process::ExitCode;

// Counts allocations, so the run can report those made inside its loop.
#[global_allocator]
static ALLOC: flexloop_rt::CountingAllocator = flexloop_rt::CountingAllocator;

/// The plant emulator process.
#[derive(Debug, Parser)]
#[command(name = "flexloop-plant", version, about)]
struct Cli {
    #[command(flatten)]
    run: LoopArgs,
    /// Skip the figures.
    #[arg(long)]
    no_plots: bool,
}

fn run(cli: &Cli) -> Result<()> {
    let (scenario, cfg) = cli.run.run_config()?;
    let settings = cli.run.settings(cfg.period, 0)?;
    flexloop_ipc::quiet_iceoryx2_logs();
    flexloop_rt::install_stop_handler();
    let out = flexloop::process::run_plant(&cfg, &settings)?;
    for w in out.rt.warnings() {
        eprintln!("flexloop-plant: warning: {w}");
    }
    if out.stopped_early {
        eprintln!(
            "flexloop-plant: stopped by a signal after {} periods; writing what was recorded",
            out.samples.len()
        );
    }
    let dir = &cli.run.out;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    write_trajectory_csv(&dir.join("trajectory.csv"), &out.samples)?;
    write_hgrms(dir, &out.histograms)?;
    let latency = latency_map(&out.histograms);
    let report = serde_json::json!({
        "case": scenario.name,
        "rate_hz": scenario.rate_hz,
        "duration_s": scenario.duration_s,
        "cycles": out.samples.len(),
        "lockstep": settings.lockstep,
        "deadline_us": settings.deadline_ns as f64 / 1e3,
        "wake": settings.wake.to_string(),
        "stopped_early": out.stopped_early,
        "deadline_misses": out.deadline_misses,
        "stale_samples": out.stale_samples,
        "skipped_periods": out.skipped_periods,
        "errors": TrackingErrors::of(&out.samples),
        "latency_us": latency,
        "allocations_in_loop": out.allocations_in_loop,
        "rt": rt_json(&out.rt),
    });
    write_json(&dir.join("plant.json"), &report)?;
    if !cli.no_plots {
        let title = format!(
            "{} ({}, two processes)",
            scenario.name, scenario.description
        );
        flexloop::plots::tracking_figures(&out.samples, &title, dir)?;
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("flexloop-plant: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
