//! The validated settings of a bench run.

use super::peer::PeerRole;
use super::pingpong::{MIN_PAYLOAD, STATE_BYTES, TORQUE_BYTES};
use crate::scenario::IntegratorChoice;
use crate::supervise::PeerCommand;
use anyhow::{Result, anyhow, bail};
use flexloop_ipc::WakeStrategy;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// What `flexloop bench` was asked for, before validation.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Loop rate, Hz.
    pub rate: f64,
    /// Length of each measured loop, s.
    pub duration: f64,
    /// Wake-up strategy: spin, event, hybrid, `hybrid:<spin ns>`, or all.
    pub wake: String,
    /// Deadline after each release, µs (default: half the period).
    pub deadline_us: Option<f64>,
    /// Payload of the raw ping-pongs, bytes, both ways (default: the sizes
    /// of flexloop's samples).
    pub payload: Option<usize>,
    /// CPUs PLANT,CONTROLLER.
    pub cpus: Vec<usize>,
    /// SCHED_FIFO priority of every loop; 0: the normal scheduler.
    pub priority: i32,
    /// PM QoS CPU latency target held by every loop, µs; None: no request.
    pub cpu_latency_us: Option<u32>,
    /// Run a CPU and memory load beside the loops.
    pub load: bool,
    /// Print one JSON object instead of the tables.
    pub json: bool,
    /// Keep the files here.
    pub out: Option<PathBuf>,
    /// The scaling study instead.
    pub scaling: bool,
    /// Slices each loop's duration is cut into, run round robin.
    pub rounds: u32,
    /// The plant integrators the scaling study measures, in turn.
    pub integrators: Vec<String>,
}

/// The validated settings of a bench run.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Loop rate, Hz.
    pub rate: f64,
    /// Length of each measured loop, s.
    pub duration: f64,
    /// Periods of each loop.
    pub cycles: u64,
    /// The period, ns.
    pub period_ns: u64,
    /// Deadline after each release, ns.
    pub deadline_ns: u64,
    /// The wake-up strategies measured, in turn.
    pub wakes: Vec<WakeStrategy>,
    /// Ping payload, bytes.
    pub ping_bytes: usize,
    /// Pong payload, bytes.
    pub pong_bytes: usize,
    /// CPUs of the periodic end (plant) and the answering end (controller).
    pub cpus: [usize; 2],
    /// SCHED_FIFO priority; None: the normal scheduler.
    pub priority: Option<i32>,
    /// PM QoS CPU latency target every loop holds, µs; None: no request.
    pub cpu_latency_us: Option<u32>,
    /// Slices per loop, run round robin over the loops.
    pub rounds: u32,
    /// The plant integrators of the scaling study.
    pub integrators: Vec<IntegratorChoice>,
}

impl Plan {
    /// Validates `a`; an error names the option.
    pub fn new(a: &BenchOptions) -> Result<Self> {
        if !(a.rate.is_finite() && (1.0..=100_000.0).contains(&a.rate)) {
            bail!("--rate must be between 1 and 100000 Hz, got {}", a.rate);
        }
        if !(a.duration.is_finite() && a.duration > 0.0 && a.duration <= 600.0) {
            bail!("--duration must be in (0, 600] s, got {}", a.duration);
        }
        let period_us = 1e6 / a.rate;
        let deadline_us = a.deadline_us.unwrap_or(period_us / 2.0);
        if !(deadline_us.is_finite() && deadline_us > 0.0 && deadline_us <= period_us) {
            bail!("--deadline-us must be in (0, {period_us}] µs (one period), got {deadline_us}");
        }
        let wakes = match a.wake.trim().to_ascii_lowercase().as_str() {
            "all" => vec![
                WakeStrategy::Spin,
                WakeStrategy::Event,
                WakeStrategy::HYBRID,
                WakeStrategy::Timed,
            ],
            w => vec![
                w.parse::<WakeStrategy>()
                    .map_err(|e| anyhow!("--wake: {e}, or `all`"))?,
            ],
        };
        if let Some(p) = a.payload
            && !(MIN_PAYLOAD..=1 << 20).contains(&p)
        {
            bail!("--payload must be {MIN_PAYLOAD} to 1048576 bytes, got {p}");
        }
        let cpus: [usize; 2] = a.cpus.as_slice().try_into().map_err(|_| {
            anyhow!(
                "--cpus takes two CPUs, PLANT,CONTROLLER (e.g. 0,1), got {}",
                a.cpus.len()
            )
        })?;
        if !(0..=99).contains(&a.priority) {
            bail!(
                "--priority must be 0 (normal scheduling) or 1-99, got {}",
                a.priority
            );
        }
        if a.integrators.is_empty() {
            bail!("--integrator needs at least one of rk4, generalized-alpha");
        }
        let integrators = a
            .integrators
            .iter()
            .map(|i| {
                i.parse::<IntegratorChoice>()
                    .map_err(|_| anyhow!("--integrator takes rk4 or generalized-alpha, got `{i}`"))
            })
            .collect::<Result<Vec<_>>>()?;
        let cycles = (a.duration * a.rate).round() as u64;
        if cycles < 10 {
            bail!(
                "--duration {} s at {} Hz gives fewer than 10 periods",
                a.duration,
                a.rate
            );
        }
        if !(1..=100).contains(&a.rounds) {
            bail!("--rounds must be 1 to 100, got {}", a.rounds);
        }
        if cycles / u64::from(a.rounds) < 10 {
            bail!(
                "--rounds {}: slices of {} s at {} Hz give fewer than 10 periods each",
                a.rounds,
                a.duration / f64::from(a.rounds),
                a.rate
            );
        }
        Ok(Self {
            rate: a.rate,
            duration: a.duration,
            cycles,
            period_ns: (1e9 / a.rate).round() as u64,
            deadline_ns: (deadline_us * 1e3).round() as u64,
            wakes,
            ping_bytes: a.payload.unwrap_or(STATE_BYTES),
            pong_bytes: a.payload.unwrap_or(TORQUE_BYTES),
            cpus,
            priority: (a.priority > 0).then_some(a.priority),
            cpu_latency_us: a.cpu_latency_us,
            integrators,
            rounds: a.rounds,
        })
    }

    /// One slice of each loop: the duration and periods divided by the
    /// rounds.
    pub fn slice(&self) -> Self {
        let mut p = self.clone();
        let r = u64::from(self.rounds.max(1));
        p.cycles = self.cycles / r;
        p.duration = p.cycles as f64 / self.rate;
        p.rounds = 1;
        p
    }

    /// The same plan at another rate, its deadline half the period.
    pub fn at_rate(&self, rate: f64) -> Self {
        let mut p = self.clone();
        p.rate = rate;
        p.period_ns = (1e9 / rate).round() as u64;
        p.deadline_ns = p.period_ns / 2;
        p.cycles = (self.duration * rate).round() as u64;
        p
    }

    /// The same plan with at least `periods` periods (a longer run).
    pub fn with_at_least(&self, periods: u64) -> Self {
        let mut p = self.clone();
        if p.cycles < periods {
            p.cycles = periods;
            p.duration = periods as f64 / p.rate;
        }
        p
    }

    /// The settings, for the report.
    pub fn settings_json(&self, load: bool) -> Value {
        json!({
            "rate_hz": self.rate,
            "duration_s": self.duration,
            "cycles": self.cycles,
            "deadline_us": self.deadline_ns as f64 / 1e3,
            "wake": self.wakes.iter().map(|w| w.to_string()).collect::<Vec<_>>(),
            "payload_bytes": {"ping": self.ping_bytes, "pong": self.pong_bytes},
            "cpus": self.cpus,
            "priority": self.priority,
            "cpu_latency_us": self.cpu_latency_us,
            "rounds": self.rounds,
            "slice_cycles": self.cycles / u64::from(self.rounds.max(1)),
            "load": load,
            "case": "paper-case3",
        })
    }

    /// The command line of a peer of this plan: `role` on `cpu`, its
    /// services named `name`, writing into `out`.
    pub fn peer(
        &self,
        role: PeerRole,
        cpu: usize,
        name: &str,
        wake: WakeStrategy,
        out: &Path,
    ) -> PeerCommand {
        PeerCommand {
            role,
            name: name.into(),
            period_ns: self.period_ns,
            cycles: self.cycles,
            deadline_ns: self.deadline_ns,
            wake,
            ping_bytes: self.ping_bytes,
            pong_bytes: self.pong_bytes,
            cpu,
            out: out.to_path_buf(),
            priority: self.priority,
            cpu_latency_us: self.cpu_latency_us,
        }
    }
}
