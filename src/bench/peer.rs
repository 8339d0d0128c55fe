//! One loop of the bench in a process of its own (`flexloop bench-peer`,
//! which `flexloop bench` starts): the bare timer, one end of a raw
//! ping-pong, or the load. Each writes peer.json and its .hgrm files.

use super::LIVENESS_S;
use super::pingpong::{
    self, IoxPing, IoxPong, PeriodicSettings, STATE_BYTES, TORQUE_BYTES, UdsPing, UdsPong,
};
use crate::results::{latency_map, rt_json, write_hgrms, write_json};
use anyhow::{Context, Result, bail};
use flexloop_ipc::WakeStrategy;
use flexloop_rt::RtRequest;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// Which loop a `bench-peer` process runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerRole {
    /// The bare periodic timer.
    Timer,
    /// The periodic end of the raw iceoryx2 ping-pong.
    IoxPing,
    /// Its answering end.
    IoxPong,
    /// The periodic end of the Unix socket ping-pong.
    UdsPing,
    /// Its answering end.
    UdsPong,
    /// A CPU and memory load.
    Load,
}

impl PeerRole {
    /// Every role, with its command-line name.
    pub const ALL: [(PeerRole, &'static str); 6] = [
        (PeerRole::Timer, "timer"),
        (PeerRole::IoxPing, "iox-ping"),
        (PeerRole::IoxPong, "iox-pong"),
        (PeerRole::UdsPing, "uds-ping"),
        (PeerRole::UdsPong, "uds-pong"),
        (PeerRole::Load, "load"),
    ];
}

impl std::str::FromStr for PeerRole {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> Result<Self> {
        match Self::ALL.iter().find(|(_, n)| *n == s) {
            Some((r, _)) => Ok(*r),
            None => bail!("unknown bench peer `{s}`"),
        }
    }
}

/// What a `bench-peer` process runs.
#[derive(Debug, Clone)]
pub struct PeerOptions {
    /// The loop to run.
    pub role: PeerRole,
    /// Names the ping-pong's services or sockets (unique per run).
    pub name: String,
    /// Period, ns.
    pub period_ns: u64,
    /// Periods, the handshake included.
    pub cycles: u64,
    /// Deadline after each release, ns.
    pub deadline_ns: u64,
    /// Wake-up strategy.
    pub wake: WakeStrategy,
    /// Ping payload, bytes.
    pub ping_bytes: usize,
    /// Pong payload, bytes.
    pub pong_bytes: usize,
    /// Pin to this CPU.
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority.
    pub priority: Option<i32>,
    /// PM QoS CPU latency target held for the loop, µs.
    pub cpu_latency_us: Option<u32>,
    /// Where to write peer.json and the .hgrm files.
    pub out: Option<PathBuf>,
    /// Memory the load streams through, MiB.
    pub load_mb: usize,
}

impl Default for PeerOptions {
    fn default() -> Self {
        Self {
            role: PeerRole::Timer,
            name: "default".into(),
            period_ns: 1_000_000,
            cycles: 1000,
            deadline_ns: 500_000,
            wake: WakeStrategy::Event,
            ping_bytes: STATE_BYTES,
            pong_bytes: TORQUE_BYTES,
            cpu: None,
            priority: None,
            cpu_latency_us: None,
            out: None,
            load_mb: 64,
        }
    }
}

/// Runs one bench loop and writes its results to `a.out`.
pub fn run(a: &PeerOptions) -> Result<()> {
    let set = PeriodicSettings {
        period_ns: a.period_ns.max(1),
        cycles: a.cycles.max(2),
        deadline_ns: a.deadline_ns,
        wake: a.wake,
        liveness_ns: (LIVENESS_S * 1e9) as u64,
        rt: RtRequest {
            lock_memory: a.priority.is_some(),
            prefault_stack: 256 * 1024,
            cpu: a.cpu,
            fifo_priority: a.priority,
            cpu_latency_us: a.cpu_latency_us,
        },
    };
    let write = |hists: &[flexloop_rt::LatencyHistogram], summary: Value| -> Result<()> {
        let dir = a.out.as_deref().unwrap_or(Path::new("."));
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        write_hgrms(dir, hists)?;
        write_json(&dir.join("peer.json"), &summary)
    };
    match a.role {
        PeerRole::Load => {
            pingpong_free_load(a);
            Ok(())
        }
        PeerRole::Timer => {
            flexloop_rt::install_stop_handler();
            let out = pingpong::run_timer_floor(&set);
            let hists = [out.wakeup];
            write(
                &hists,
                json!({
                    "cycles": out.cycles,
                    "deadline_misses": out.late,
                    "skipped_periods": out.skipped_periods,
                    "stale": 0,
                    "latency_us": latency_map(&hists),
                    "rt": rt_json(&out.rt),
                }),
            )
        }
        PeerRole::IoxPing | PeerRole::UdsPing => {
            let out = if a.role == PeerRole::IoxPing {
                let mut side = IoxPing::create(&a.name, a.ping_bytes, a.pong_bytes)?;
                flexloop_rt::install_stop_handler();
                pingpong::run_ping(&mut side, &set)?
            } else {
                let mut side = UdsPing::create(&a.name, a.ping_bytes, a.pong_bytes)?;
                flexloop_rt::install_stop_handler();
                pingpong::run_ping(&mut side, &set)?
            };
            write(
                &out.histograms,
                json!({
                    "cycles": out.cycles,
                    "deadline_misses": out.deadline_misses,
                    "skipped_periods": out.skipped_periods,
                    "stale": out.stale,
                    "latency_us": latency_map(&out.histograms),
                    "rt": rt_json(&out.rt),
                }),
            )
        }
        PeerRole::IoxPong => {
            let mut side = IoxPong::create(&a.name, a.ping_bytes, a.pong_bytes)?;
            flexloop_rt::install_stop_handler();
            pingpong::run_pong(&mut side, &set).map(|_| ())
        }
        PeerRole::UdsPong => {
            let mut side = UdsPong::create(&a.name, a.ping_bytes, a.pong_bytes)?;
            flexloop_rt::install_stop_handler();
            pingpong::run_pong(&mut side, &set).map(|_| ())
        }
    }
}

fn pingpong_free_load(a: &PeerOptions) {
    let _ = flexloop_rt::apply(&RtRequest {
        cpu: a.cpu,
        ..RtRequest::default()
    });
    super::run_load(a.load_mb);
}
