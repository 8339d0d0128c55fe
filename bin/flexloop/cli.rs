//! Command-line syntax (clap derive): the top-level command and what more
//! than one subcommand takes. Each subcommand's arguments are beside it,
//! in its `cmd_*.rs`. Parsing only: checks that need the model (vector
//! lengths for a given NE) happen in the commands.

use clap::{Args, Parser, Subcommand};

/// Real-time control of the Theodore-Ghosal flexible elbow arm.
#[derive(Debug, Parser)]
#[command(
    name = "flexloop",
    version,
    about,
    after_help = "Example:\n  flexloop run            # the main job: paper case 3 on an NE = 8 plant, 1 kHz, 3 s\n  flexloop table2         # the paper's Table 2, offline"
)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
// Parsed once per process: boxing `run`'s flags would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The main job: plant emulator and controller as two processes over
    /// iceoryx2 at the loop rate; tracking and latency summary.
    #[command(
        after_help = "Example:\n  flexloop run --case paper-case1 --duration 2 --out results/case1\n  flexloop run --no-rt --lockstep"
    )]
    Run(crate::cmd_run::RunArgs),
    /// The plant emulator process (what `flexloop run` starts; also the
    /// `flexloop-plant` binary).
    #[command(hide = true)]
    #[command(after_help = "Example:\n  flexloop plant --instance lab1 --out results/lab1")]
    Plant(flexloop::cli_common::process_main::ProcessArgs),
    /// The controller process (also the `flexloop-controller` binary).
    #[command(hide = true)]
    #[command(after_help = "Example:\n  flexloop controller --instance lab1 --wait-for-plant")]
    Controller(flexloop::cli_common::process_main::ProcessArgs),
    /// The recorder process (what `flexloop run` starts; also the
    /// `flexloop-recorder` binary).
    #[command(hide = true)]
    #[command(
        after_help = "Example:\n  flexloop recorder --instance lab1 --out results/lab1/run.mcap"
    )]
    Recorder(flexloop::cli_common::recorder_main::RecorderArgs),
    /// Tables and figures from a recording alone: summary.json,
    /// trajectory.csv, .hgrm files and plots from an MCAP file that
    /// `flexloop run` (or `flexloop-recorder`) wrote, finished or not.
    #[command(
        after_help = "Example:\n  flexloop report results/default/run.mcap --out results/replay"
    )]
    Report(crate::cmd_report::ReportArgs),
    /// A recording for other tools: `export ros2` writes a rosbag2
    /// directory that `ros2 bag play`, RViz and Foxglove read.
    #[command(
        after_help = "Example:\n  flexloop export ros2 results/default/run.mcap --out results/default-ros2"
    )]
    Export(crate::cmd_export::ExportArgs),
    /// The arm as a URDF (links, masses, inertias, joints with their
    /// torque limits; each flexible link a chain of segments on floating
    /// joints), on standard output.
    #[command(after_help = "Example:\n  flexloop urdf --case paper-case1 > arm.urdf")]
    Urdf(crate::cmd_export::UrdfArgs),
    /// Counters and latency percentiles of a run while it goes, redrawn
    /// every interval, read from the recording as it is written (start it
    /// with or after `flexloop run`; it ends when the recorder closes the
    /// file).
    #[command(
        after_help = "Example:\n  flexloop run --out results/lab1 &\n  flexloop top results/lab1"
    )]
    Top(crate::cmd_top::TopArgs),
    /// Latency benchmark: flexloop's loop against the OS timer, a raw
    /// iceoryx2 ping-pong and a Unix socket ping-pong, on the same CPUs in
    /// one run; or, with --scaling, cost and highest rate by element count.
    #[command(
        after_help = "Example:\n  flexloop bench --wake event --duration 3 --out results/bench\n  flexloop bench --scaling --wake event"
    )]
    Bench(crate::cmd_bench::BenchArgs),
    /// One loop of `flexloop bench` (started by it).
    #[command(hide = true)]
    #[command(
        after_help = "Example:\n  flexloop bench-peer timer --period-ns 1000000 --cycles 1000 --cpu 0"
    )]
    BenchPeer(crate::cmd_bench::PeerArgs),
    /// Evaluate the arm model at one state: M, h, c, K, tip, Jacobian,
    /// natural frequencies.
    #[command(
        after_help = "Example:\n  flexloop model --q -0.3,0.5,-1.0 --json\n  flexloop model --elements 1 --q -0.3,0.5,-1.0 --qd -0.1,0,0,0,0,0,0,0,0,0,0"
    )]
    Model(crate::cmd_model::ModelArgs),
    /// Natural frequencies at one configuration for several mesh sizes,
    /// side by side, to show their convergence.
    #[command(after_help = "Example:\n  flexloop modes --q 0,-0.5,1.2 --elements 1,2,4,8")]
    Modes(crate::cmd_modes::ModesArgs),
    /// Simulate one case offline (plant and controller in one process) and
    /// write summary.json, trajectory.csv and plots.
    #[command(after_help = "Example:\n  flexloop sim --case paper-case2 --out results/sim-case2")]
    Sim(crate::cmd_sim::SimArgs),
    /// Run the paper's three cases and print our Table 2 beside the paper's.
    #[command(
        after_help = "Example:\n  flexloop table2 --out results/table2\n  flexloop table2 --plant-elements 8 --out results/table2-fine\n  flexloop table2 --fit   # also the paper-fit presets, the arm that fits best"
    )]
    Table2(crate::cmd_sim::Table2Args),
    /// The paper's section 3.1: is the closed-loop frequency matrix
    /// W - H dW positive definite along the trajectory for a computed model
    /// with these mass and stiffness scales?
    #[command(after_help = "Example:\n  flexloop analyze --mass-scale 0.75 --stiffness-scale 1.25")]
    Analyze(crate::cmd_analyze::AnalyzeArgs),
    /// A grid of model errors (mass x stiffness scales, compensator on and
    /// off): every point simulated offline and analysed (section 3.1), on
    /// every core, resumable; maps and the table of disagreements.
    #[command(
        after_help = "Example:\n  flexloop sweep --mass 0.3:1.7:29 --stiffness 0.5:1.5:21 --compensator both --out results/sweep"
    )]
    Sweep(crate::cmd_sweep::SweepArgs),
    /// The paper's section 5.1 numbers that the model determines (v_i,
    /// lambda_l, lambda_u of M^-1 over the path, alpha0, alpha2's
    /// candidates, lambda(K), frequencies) for a scenario's arm, beside the
    /// paper's.
    #[command(
        after_help = "Example:\n  flexloop fingerprint --case paper-case1\n  flexloop fingerprint --scenario my-arm.toml --elements 4 --json"
    )]
    Fingerprint(crate::cmd_fingerprint::FingerprintArgs),
}

/// `--case` or `--scenario`: whose arm a model tool evaluates.
#[derive(Debug, Args)]
pub struct ArmSource {
    /// A built-in case whose arm to use.
    #[arg(long, conflicts_with = "scenario")]
    pub case: Option<String>,
    /// A scenario TOML file whose arm (`[arm]`) to use.
    #[arg(long)]
    pub scenario: Option<std::path::PathBuf>,
}

/// `--elements`: one of the supported element counts per link.
pub fn parse_elements(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n @ (1 | 2 | 4 | 8)) => Ok(n),
        _ => Err(format!(
            "`{s}` is not a supported element count (1, 2, 4 or 8)"
        )),
    }
}
