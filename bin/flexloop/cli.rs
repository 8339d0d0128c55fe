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
    /// The recorder process (what `flexloop run` starts; also the
    /// `flexloop-recorder` binary).
    #[command(hide = true)]
    #[command(
        after_help = "Example:\n  flexloop recorder --instance lab1 --out results/lab1/run.mcap"
    )]
    Recorder(crate::recorder_main::RecorderArgs),
    /// Tables and figures from a recording alone: summary.json,
    /// trajectory.csv, .hgrm files and plots from an MCAP file that
    /// `flexloop run` (or `flexloop-recorder`) wrote, finished or not.
    #[command(
        after_help = "Example:\n  flexloop report results/default/run.mcap --out results/replay"
    )]
    Report(ReportArgs),
    /// Counters and latency percentiles of a run while it goes, redrawn
    /// every interval, read from the recording as it is written (start it
    /// with or after `flexloop run`; it ends when the recorder closes the
    /// file).
    #[command(
        after_help = "Example:\n  flexloop run --out results/lab1 &\n  flexloop top results/lab1"
    )]
    Top(TopArgs),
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
        after_help = "Example:\n  flexloop table2 --out results/table2\n  flexloop table2 --plant-elements 8 --out results/table2-fine\n  flexloop table2 --fit   # also the paper-fit presets, the arm that fits best"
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
    /// The paper's section 5.1 numbers that the model determines (v_i,
    /// lambda_l, lambda_u of M^-1 over the path, alpha0, alpha2's
    /// candidates, lambda(K), frequencies) for a scenario's arm, beside the
    /// paper's.
    #[command(
        after_help = "Example:\n  flexloop fingerprint --case paper-case1\n  flexloop fingerprint --scenario my-arm.toml --elements 4 --json"
    )]
    Fingerprint(FingerprintArgs),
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

/// `flexloop fingerprint`.
#[derive(Debug, Args)]
pub struct FingerprintArgs {
    /// The arm and helix (default: the default case).
    #[command(flatten)]
    pub source: ArmSource,
    /// Elements per link (default: the scenario's computed model's).
    #[arg(long, value_parser = parse_elements)]
    pub elements: Option<usize>,
    /// Intervals of the path at which M(q) is evaluated.
    #[arg(long, default_value_t = 200)]
    pub samples: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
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
    /// The arm of a case or scenario (default: Table 1, hub 3 coupled).
    #[command(flatten)]
    pub source: ArmSource,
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
    /// The arm (and helix start) of a case or scenario (default: Table 1,
    /// hub 3 coupled, the paper's helix).
    #[command(flatten)]
    pub source: ArmSource,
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
    /// Also run the `paper-fit-case1|2|3` presets (the arm that fits the
    /// paper best, docs/results.md) and print both tables.
    #[arg(long)]
    pub fit: bool,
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
    /// Do not start the recorder (no run.mcap; tables and figures come
    /// from the processes' own records, as long as the plant finishes).
    #[arg(long, conflicts_with = "live")]
    pub no_record: bool,
    /// The recorder's file may grow to this many bytes; writes beyond fail
    /// as on a full disk (to try that failure).
    #[arg(long, hide = true, conflicts_with = "no_record")]
    pub record_max_bytes: Option<u64>,
    /// The live view (served by the recorder, so not with --no-record).
    #[command(flatten)]
    pub live: crate::recorder_main::LiveArgs,
    /// The recording's 3D scene.
    #[command(flatten)]
    pub scene: crate::recorder_main::SceneArgs,
}

/// `flexloop top`.
#[derive(Debug, Args)]
pub struct TopArgs {
    /// The recording (an MCAP file, or a run's output directory holding
    /// run.mcap).
    #[arg(default_value = "results/run.mcap")]
    pub recording: std::path::PathBuf,
    /// Redraw every this many seconds.
    #[arg(long, default_value_t = 1.0, value_parser = positive_s)]
    pub interval_s: f64,
    /// Give up when the file does not appear, or stops growing while
    /// unfinished, for this many seconds.
    #[arg(long, default_value_t = 10.0, value_parser = positive_s)]
    pub idle_s: f64,
}

fn positive_s(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 3600.0 => Ok(v),
        _ => Err(format!("`{s}` is not a time in (0, 3600] s")),
    }
}

/// `flexloop report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The recording (an MCAP file).
    pub recording: std::path::PathBuf,
    /// Output directory (default: the recording's directory).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
}
