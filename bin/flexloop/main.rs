//! `flexloop`: the command-line front end (model tools now; the launcher,
//! simulations and benchmarks as they land).

mod cli;
mod cmd_analyze;
mod cmd_bench;
mod cmd_export;
mod cmd_fingerprint;
mod cmd_model;
mod cmd_modes;
mod cmd_report;
mod cmd_run;
mod cmd_sim;
mod cmd_sweep;
mod cmd_top;

// Counts allocations: `flexloop plant` and `flexloop controller` report
// those made inside their loops.
#[global_allocator]
static ALLOC: flexloop_rt::CountingAllocator = flexloop_rt::CountingAllocator;
use flexloop::cli_common::{parse, process_main, recorder_main};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = match parse::parse_or_exit::<cli::Cli>("") {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    let result = match cli.command {
        cli::Command::Run(args) => cmd_run::run(&args),
        cli::Command::Plant(args) => process_main::plant(&args),
        cli::Command::Controller(args) => process_main::controller(&args),
        cli::Command::Recorder(args) => recorder_main::recorder(&args),
        cli::Command::Report(args) => cmd_report::run(&args),
        cli::Command::Export(args) => cmd_export::run(&args),
        cli::Command::Urdf(args) => cmd_export::urdf(&args),
        cli::Command::Top(args) => cmd_top::run(&args),
        cli::Command::Bench(args) => cmd_bench::run(&args),
        cli::Command::BenchPeer(args) => cmd_bench::peer(&args),
        // Their only failures are refused arguments.
        cli::Command::Model(args) => cmd_model::run(&args).map_err(flexloop::BadInput::wrap),
        cli::Command::Modes(args) => cmd_modes::run(&args).map_err(flexloop::BadInput::wrap),
        cli::Command::Sim(args) => cmd_sim::run_sim(&args),
        cli::Command::Table2(args) => cmd_sim::run_table2(&args),
        cli::Command::Analyze(args) => cmd_analyze::run(&args),
        cli::Command::Sweep(args) => cmd_sweep::run(&args),
        cli::Command::Fingerprint(args) => cmd_fingerprint::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line, the whole chain of causes.
            eprintln!("error: {e:#}");
            ExitCode::from(flexloop::exit_code(&e))
        }
    }
}
