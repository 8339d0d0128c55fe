//! `flexloop bench` and `flexloop bench-peer`: their arguments; the bench
//! itself is `flexloop::bench`.

use anyhow::Result;
use clap::Args;
use flexloop::bench::peer::{PeerOptions, PeerRole};
use flexloop::bench::pingpong::{STATE_BYTES, TORQUE_BYTES};
use flexloop::bench::{BenchOptions, DEFAULT_DURATION_S};
use flexloop_ipc::WakeStrategy;
use std::path::PathBuf;

/// `flexloop bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Loop rate, Hz (e.g. 1000, 2000, 5000, 10000).
    #[arg(long, default_value_t = 1000.0, allow_negative_numbers = true)]
    pub rate: f64,
    /// Length of each measured loop, s.
    #[arg(long, default_value_t = DEFAULT_DURATION_S, allow_negative_numbers = true)]
    pub duration: f64,
    /// Wake-up strategy: spin, event, hybrid, hybrid:<spin ns>, timed, or
    /// all (spin, event, hybrid and timed in turn).
    #[arg(long, default_value = "all")]
    pub wake: String,
    /// Deadline after each release, µs (default: half the period, which is
    /// `flexloop run`'s 500 µs at 1 kHz).
    #[arg(long, allow_negative_numbers = true)]
    pub deadline_us: Option<f64>,
    /// Payload of the raw ping-pongs, bytes, both ways (default: the sizes
    /// of flexloop's state and torque samples).
    #[arg(long, allow_negative_numbers = true)]
    pub payload: Option<usize>,
    /// CPUs PLANT,CONTROLLER: the timer floor, pings and plant on the
    /// first, pongs and controller on the second.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0,1",
        allow_hyphen_values = true
    )]
    pub cpus: Vec<usize>,
    /// SCHED_FIFO priority of every loop (with mlockall), where permitted;
    /// 0: the normal scheduler.
    #[arg(long, default_value_t = 80, allow_negative_numbers = true)]
    pub priority: i32,
    /// PM QoS CPU latency target every loop holds, µs, or `off` (as
    /// cyclictest does) [default: 0].
    #[arg(long, value_parser = flexloop::cli_common::loop_args::parse_cpu_latency, allow_negative_numbers = true)]
    pub cpu_latency_us: Option<flexloop::cli_common::loop_args::CpuLatency>,
    /// Run a CPU and memory load on each of the CPUs beside the loops
    /// (started and stopped by the bench).
    #[arg(long)]
    pub load: bool,
    /// Print one JSON object instead of the tables.
    #[arg(long)]
    pub json: bool,
    /// Keep the .hgrm files, bench.json and the percentile plot here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Measure cost and the highest rate for NE = 1, 2, 4, 8 instead.
    #[arg(long)]
    pub scaling: bool,
    /// Cut each loop's duration into this many slices, run round robin
    /// over the floors and loops (histograms merged, spread reported); 1:
    /// each loop in one piece, one after the other.
    #[arg(long, default_value_t = 5, allow_negative_numbers = true)]
    pub rounds: u32,
    /// Plant integrators the scaling study measures, in turn.
    #[arg(long, value_delimiter = ',', default_value = "rk4,generalized-alpha")]
    pub integrator: Vec<String>,
}

/// `flexloop bench-peer` (hidden; started by `flexloop bench`).
#[derive(Debug, Args)]
pub struct PeerArgs {
    /// The loop to run: timer, iox-ping, iox-pong, uds-ping, uds-pong or
    /// load.
    pub role: PeerRole,
    /// Names the ping-pong's services or sockets (unique per run).
    #[arg(long, default_value = "default")]
    pub name: String,
    /// Period, ns.
    #[arg(long, default_value_t = 1_000_000, allow_negative_numbers = true)]
    pub period_ns: u64,
    /// Periods, the handshake included.
    #[arg(long, default_value_t = 1000, allow_negative_numbers = true)]
    pub cycles: u64,
    /// Deadline after each release, ns.
    #[arg(long, default_value_t = 500_000, allow_negative_numbers = true)]
    pub deadline_ns: u64,
    /// Wake-up strategy.
    #[arg(long, default_value = "event")]
    pub wake: WakeStrategy,
    /// Ping payload, bytes.
    #[arg(long, default_value_t = STATE_BYTES, allow_negative_numbers = true)]
    pub ping_bytes: usize,
    /// Pong payload, bytes.
    #[arg(long, default_value_t = TORQUE_BYTES, allow_negative_numbers = true)]
    pub pong_bytes: usize,
    /// Pin to this CPU.
    #[arg(long, allow_negative_numbers = true)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority.
    #[arg(long, allow_negative_numbers = true)]
    pub priority: Option<i32>,
    /// PM QoS CPU latency target, µs.
    #[arg(long, allow_negative_numbers = true)]
    pub cpu_latency_us: Option<u32>,
    /// Where to write peer.json and the .hgrm files.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Memory the load streams through, MiB.
    #[arg(long, default_value_t = 64, allow_negative_numbers = true)]
    pub load_mb: usize,
}

/// `flexloop bench`.
pub fn run(a: &BenchArgs) -> Result<()> {
    flexloop::bench::run(&BenchOptions {
        rate: a.rate,
        duration: a.duration,
        wake: a.wake.clone(),
        deadline_us: a.deadline_us,
        payload: a.payload,
        cpus: a.cpus.clone(),
        priority: a.priority,
        cpu_latency_us: match a.cpu_latency_us {
            Some(flexloop::cli_common::loop_args::CpuLatency::Off) => None,
            Some(flexloop::cli_common::loop_args::CpuLatency::Us(us)) => Some(us),
            None => Some(flexloop_rt::DEFAULT_CPU_LATENCY_US),
        },
        load: a.load,
        json: a.json,
        out: a.out.clone(),
        scaling: a.scaling,
        integrators: a.integrator.clone(),
        rounds: a.rounds,
    })
}

/// `flexloop bench-peer`.
pub fn peer(a: &PeerArgs) -> Result<()> {
    flexloop::bench::peer::run(&PeerOptions {
        role: a.role,
        name: a.name.clone(),
        period_ns: a.period_ns,
        cycles: a.cycles,
        deadline_ns: a.deadline_ns,
        wake: a.wake,
        ping_bytes: a.ping_bytes,
        pong_bytes: a.pong_bytes,
        cpu: a.cpu,
        priority: a.priority,
        cpu_latency_us: a.cpu_latency_us,
        out: a.out.clone(),
        load_mb: a.load_mb,
    })
}
