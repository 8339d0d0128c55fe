//! `flexloop run`: the main job. Its arguments; the supervisor that starts
//! the controller, the plant emulator and the recorder and prints the
//! run's summary is `flexloop::supervise::run`.

use anyhow::Result;
use clap::Args;
use flexloop::cli_common::loop_args::LoopArgs;
use flexloop::cli_common::recorder_main::{LiveArgs, SceneArgs, SplitArgs};
use flexloop::supervise::run::RunOptions;

/// `flexloop run`. `--duration inf` runs until Ctrl-C or SIGTERM, which
/// end it cleanly (exit 0, the summary written).
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Settings shared with both processes.
    #[command(flatten)]
    pub run: LoopArgs,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
    /// Faults to inject into the plant process (the syntax of `--inject`).
    #[arg(long)]
    pub inject_plant: Option<String>,
    /// Faults to inject into the controller process.
    #[arg(long)]
    pub inject_controller: Option<String>,
    /// Do not start the recorder (no run.mcap; tables and figures come
    /// from the processes' own records, as long as the plant finishes).
    #[arg(long, conflicts_with_all = [
        "live", "encoding", "split_bytes", "split_seconds", "keep_pieces", "keep_bytes",
    ])]
    pub no_record: bool,
    /// The recorder's file may grow to this many bytes; writes beyond fail
    /// as on a full disk (to try that failure).
    #[arg(long, hide = true, conflicts_with = "no_record")]
    pub record_max_bytes: Option<u64>,
    /// The live view (served by the recorder, so not with --no-record).
    #[command(flatten)]
    pub live: LiveArgs,
    /// The recording's 3D scene.
    #[command(flatten)]
    pub scene: SceneArgs,
    /// A soak's verdict: more deadline misses than this and the run exits
    /// non-zero (3), its summary written as always.
    #[arg(long, value_name = "N")]
    pub max_misses: Option<u64>,
    /// The recording in pieces (run.mcap.d), and which to keep.
    #[command(flatten)]
    pub split: SplitArgs,
}

/// `flexloop run`.
pub fn run(a: &RunArgs) -> Result<()> {
    let (record_split, record_keep) = a.split.options()?;
    flexloop::supervise::run::run(&RunOptions {
        run: a.run.clone(),
        no_plots: a.no_plots,
        inject_plant: a.inject_plant.clone(),
        inject_controller: a.inject_controller.clone(),
        no_record: a.no_record,
        record_max_bytes: a.record_max_bytes,
        live: a.live.clone(),
        scene: a.scene.clone(),
        max_misses: a.max_misses,
        record_split,
        record_keep,
    })
}
