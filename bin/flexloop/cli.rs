//! Command-line syntax (clap derive). Parsing only: checks that need the
//! model (vector lengths for a given NE) happen in the commands.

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
#[derive(Debug, Subcommand)]
pub enum Command {
    /// The main job: plant emulator and controller as two processes over
    /// iceoryx2 at the loop rate; tracking and latency summary.
    #[command(
        after_help = "Example:\n  flexloop run --case paper-case1 --duration 2 --out results/case1\n  flexloop run --no-rt --lockstep"
    )]
    Run(RunArgs),
    /// The plant emulator process (what `flexloop run` starts; also the
    /// `flexloop-plant` binary).
    #[command(hide = true)]
    #[command(after_help = "Example:\n  flexloop plant --instance lab1 --out results/lab1")]
    Plant(crate::process_main::ProcessArgs),
    /// The controller process (also the `flexloop-controller` binary).
    #[command(hide = true)]
    #[command(after_help = "Example:\n  flexloop controller --instance lab1 --wait-for-plant")]
    Controller(crate::process_main::ProcessArgs),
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
    Model(ModelArgs),
    /// Natural frequencies at one configuration for several mesh sizes,
    /// side by side, to show their convergence.
    #[command(after_help = "Example:\n  flexloop modes --q 0,-0.5,1.2 --elements 1,2,4,8")]
    Modes(ModesArgs),
    /// Simulate one case offline (plant and controller in one process) and
    /// write summary.json, trajectory.csv and plots.
    #[command(after_help = "Example:\n  flexloop sim --case paper-case2 --out results/sim-case2")]
    Sim(SimArgs),
    /// Run the paper's three cases and print our Table 2 beside the paper's.
    #[command(
        after_help = "Example:\n  flexloop table2 --out results/table2\n  flexloop table2 --plant-elements 8 --out results/table2-fine"
    )]
    Table2(Table2Args),
    /// The paper's section 3.1: is the closed-loop frequency matrix
    /// W - H dW positive definite along the trajectory for a computed model
    /// with these mass and stiffness scales?
    #[command(after_help = "Example:\n  flexloop analyze --mass-scale 0.75 --stiffness-scale 1.25")]
    Analyze(AnalyzeArgs),
    /// A grid of model errors (mass x stiffness scales, compensator on and
    /// off): every point simulated offline and analysed (section 3.1), on
    /// every core, resumable; maps and the table of disagreements.
    #[command(
        after_help = "Example:\n  flexloop sweep --mass 0.3:1.7:29 --stiffness 0.5:1.5:21 --compensator both --out results/sweep"
    )]
    Sweep(crate::cmd_sweep::SweepArgs),
}

/// `flexloop sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// A built-in case: paper-case1, paper-case2, paper-case3 or
    /// paper-case3-fine (default: plant NE = 8, model NE = 2).
    #[arg(long, conflicts_with = "scenario")]
    pub case: Option<String>,
    /// A scenario TOML file instead of a built-in case.
    #[arg(long)]
    pub scenario: Option<std::path::PathBuf>,
    /// Output directory (default: results/<case>).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
}

/// `flexloop model`.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Joint angles q1,q2,q3 in radians.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    pub q: Vec<f64>,
    /// Flexible coordinates (8 NE values, order of docs/model.md); zero if
    /// omitted.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub qf: Option<Vec<f64>>,
    /// Generalized velocities (3 + 8 NE values); zero if omitted.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub qd: Option<Vec<f64>>,
    /// Elements per flexible link.
    #[arg(long, default_value_t = 2, value_parser = parse_elements, allow_negative_numbers = true)]
    pub elements: usize,
    /// Print one JSON object (SI units; the interface of docs/model.md).
    #[arg(long)]
    pub json: bool,
}

/// `flexloop modes`.
#[derive(Debug, Args)]
pub struct ModesArgs {
    /// Joint angles q1,q2,q3 in radians (default: the start of the paper's
    /// helix, elbow up).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub q: Option<Vec<f64>>,
    /// Mesh sizes to compare (each one of 1, 2, 4, 8).
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,8", value_parser = parse_elements, allow_hyphen_values = true)]
    pub elements: Vec<usize>,
    /// How many of the lowest modes to list.
    #[arg(long, default_value_t = 8, allow_negative_numbers = true)]
    pub count: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn parse_elements(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n @ (1 | 2 | 4 | 8)) => Ok(n),
        _ => Err(format!(
            "`{s}` is not a supported element count (1, 2, 4 or 8)"
        )),
    }
}

/// `flexloop table2`.
#[derive(Debug, Args)]
pub struct Table2Args {
    /// Output directory (default: results/table2).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// Elements per link of the plant (the emulated arm) in every case; the
    /// controller's model keeps the cases' NE = 2. 2 (default) or 4 or 8.
    #[arg(long, default_value_t = 2, value_parser = parse_elements)]
    pub plant_elements: usize,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
}

/// `flexloop analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// Scale of every mass and inertia in the computed model.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub mass_scale: f64,
    /// Scale of the stiffness in the computed model (> 1: over-estimated,
    /// as finite elements do).
    #[arg(long, default_value_t = 1.25, allow_negative_numbers = true)]
    pub stiffness_scale: f64,
    /// Elements per flexible link.
    #[arg(long, default_value_t = 2, value_parser = parse_elements, allow_negative_numbers = true)]
    pub elements: usize,
    /// Points along the trajectory.
    #[arg(long, default_value_t = 201, allow_negative_numbers = true)]
    pub samples: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `flexloop run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Settings shared with both processes.
    #[command(flatten)]
    pub run: crate::loop_args::LoopArgs,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
    /// Faults to inject into the plant process (the syntax of `--inject`).
    #[arg(long)]
    pub inject_plant: Option<String>,
    /// Faults to inject into the controller process.
    #[arg(long)]
    pub inject_controller: Option<String>,
}
