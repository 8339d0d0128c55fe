//! `flexloop export ros2 RUN.mcap --out DIR` and `flexloop urdf`: a run
//! and its arm for ROS 2 tools.

use crate::cli::ArmSource;
use anyhow::Result;
use clap::{Args, Subcommand};
use flexloop::ros2::export::{DEFAULT_TF_RATE_HZ, TfOptions, export};
use flexloop::scenario::Scenario;

/// `flexloop export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// What to export to.
    #[command(subcommand)]
    pub to: ExportTo,
}

/// The export formats.
#[derive(Debug, Subcommand)]
pub enum ExportTo {
    /// A rosbag2 directory (metadata.yaml and an MCAP file in the ros2
    /// profile, CDR messages): /joint_states, the reference, /tf with the
    /// links bent, /robot_description (the URDF), the tip and the events.
    #[command(
        after_help = "Example:\n  flexloop export ros2 results/default/run.mcap --out results/default-ros2\n  ros2 bag play results/default-ros2 --clock"
    )]
    Ros2(Ros2Args),
}

/// `flexloop export ros2`.
#[derive(Debug, Args)]
pub struct Ros2Args {
    /// The recording: an MCAP file, a directory of pieces (run.mcap.d), or
    /// a run's output directory.
    pub recording: std::path::PathBuf,
    /// The bag's directory, which must not exist.
    #[arg(long)]
    pub out: std::path::PathBuf,
    /// /tf messages per second of the run (the links' frames).
    #[arg(long, default_value_t = DEFAULT_TF_RATE_HZ)]
    pub tf_rate: f64,
}

/// `flexloop urdf`.
#[derive(Debug, Args)]
pub struct UrdfArgs {
    /// The arm (default: the default case's).
    #[command(flatten)]
    pub source: ArmSource,
}

pub fn run(args: &ExportArgs) -> Result<()> {
    let ExportTo::Ros2(a) = &args.to;
    let bad = flexloop::BadInput::wrap;
    let tf = TfOptions { rate_hz: a.tf_rate };
    let out = export(&a.recording, &a.out, &tf).map_err(bad)?;
    for note in &out.notes {
        eprintln!("flexloop export: {note}");
    }
    println!("{}: a rosbag2 directory", out.dir.display());
    for (topic, n) in &out.counts {
        println!("  {topic:<32} {n:>8} messages");
    }
    match out.damage {
        Some(d) => Err(anyhow::anyhow!("{d}; the bag holds what came before it")),
        None => Ok(()),
    }
}

pub fn urdf(args: &UrdfArgs) -> Result<()> {
    let s = Scenario::choose(args.source.case.as_deref(), args.source.scenario.as_deref())
        .map_err(flexloop::BadInput::wrap)?;
    print!(
        "{}",
        flexloop::ros2::urdf::urdf(&s).map_err(flexloop::BadInput::wrap)?
    );
    Ok(())
}
