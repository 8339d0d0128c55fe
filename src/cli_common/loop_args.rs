//! Arguments both processes take (the launcher passes the same to each).

use crate::BadInput;
use crate::scenario::Scenario;
use anyhow::{Result, bail};
use clap::Args;
use flexloop_ipc::WakeStrategy;
use flexloop_node::LoopSettings;
use flexloop_node::RunConfig;
use flexloop_node::inject::FaultSpec;
use flexloop_rt::RtRequest;
use std::path::PathBuf;

/// Settings of a two-process run.
#[derive(Debug, Clone, Args)]
pub struct LoopArgs {
    /// A built-in case: paper-case1, paper-case2, paper-case3 or
    /// paper-case3-fine (default: plant NE = 8, model NE = 2).
    #[arg(long, conflicts_with = "scenario")]
    pub case: Option<String>,
    /// A scenario TOML file instead of a built-in case.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Run length, s (overrides the scenario's).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Loop rate, Hz (overrides the scenario's).
    #[arg(long, allow_negative_numbers = true)]
    pub rate: Option<f64>,
    /// The plant waits for each torque this long after the release, µs.
    #[arg(long, default_value_t = 500.0, allow_negative_numbers = true)]
    pub deadline_us: f64,
    /// How each process waits for the other: spin, event, hybrid,
    /// `hybrid:<spin ns>` or timed (default: timed with the real-time setup
    /// on two CPUs; event without it, with `--pil`, or where both loops
    /// share one CPU under SCHED_FIFO, which refuses the polling ones;
    /// docs/realtime.md).
    #[arg(long)]
    pub wake: Option<WakeStrategy>,
    /// No deadline: the plant waits for every torque (deterministic).
    #[arg(long)]
    pub lockstep: bool,
    /// iceoryx2 instance name: services live under `flexloop/<instance>/`.
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// Seconds either process waits for its peer before giving up.
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    pub liveness_s: f64,
    /// Pin the loops to these CPUs: PLANT,CONTROLLER [default: the first
    /// two CPUs this process may use, if it may use two].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub cpus: Option<Vec<usize>>,
    /// SCHED_FIFO priority (1-99) of both loops, where permitted; 0: the
    /// normal scheduler [default: 80].
    #[arg(long, allow_negative_numbers = true)]
    pub priority: Option<i32>,
    /// PM QoS CPU latency target held on /dev/cpu_dma_latency for the run,
    /// µs, or `off` (as cyclictest does; keeps the CPUs out of deep idle
    /// states) [default: 0].
    #[arg(long, value_parser = parse_cpu_latency, allow_negative_numbers = true)]
    pub cpu_latency_us: Option<CpuLatency>,
    /// Ask for no real-time setup at all (no SCHED_FIFO, memory lock,
    /// pinning or CPU latency request).
    #[arg(long, conflicts_with_all = ["cpus", "priority", "cpu_latency_us"])]
    pub no_rt: bool,
    /// Time without an acceptable torque after which the plant holds the
    /// arm itself, ms, whatever the rate (overrides the scenario's
    /// `plant.watchdog_ms`/`plant.watchdog_misses`) [default: 20].
    #[arg(
        long,
        conflicts_with = "watchdog_misses",
        allow_negative_numbers = true
    )]
    pub watchdog_ms: Option<f64>,
    /// Instead of `--watchdog-ms`: missed periods in a row after which the
    /// plant holds the arm itself (overrides the scenario's watchdog).
    #[arg(long, allow_negative_numbers = true)]
    pub watchdog_misses: Option<u32>,
    /// Controller: when the plant is gone, wait for a new one instead of
    /// exiting with an error.
    #[arg(long)]
    pub wait_for_plant: bool,
    /// Faults to inject into what this process publishes, e.g.
    /// `drop=0.1,delay=0.05:2ms,nan=0.01,stall=1s:300ms,exit=1500`
    /// (docs/reliability.md). Off by default.
    #[arg(long)]
    pub inject: Option<String>,
    /// Output directory.
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// The controller sends zero torque instead of running its law
    /// (`flexloop bench` measures the loop without the law's cost).
    #[arg(long, hide = true)]
    pub null_law: bool,
    /// Run the controller's law as firmware on an emulated board over a
    /// serial link (processor in the loop): cortex-m7 (the f64 law) or
    /// cortex-m4 (f32). Needs qemu-system-arm and the image
    /// (docs/embedding.md).
    #[arg(long, value_name = "BOARD", conflicts_with = "null_law")]
    pub pil: Option<String>,
    /// The firmware image for --pil [default: the build tree's, beside
    /// this program's target directory].
    #[arg(long, value_name = "ELF", requires = "pil")]
    pub pil_image: Option<PathBuf>,
    /// A fault for tests of --pil: the probability (0 to 1) that a frame
    /// on the serial link, either way, has one byte changed.
    #[arg(long, value_name = "P", requires = "pil", default_value_t = 0.0)]
    pub pil_corrupt: f64,
}

/// How long the board goes without a state before its own watchdog holds,
/// µs.
pub const PIL_WATCHDOG_US: u32 = 1_000_000;

/// Where a build puts `board`'s firmware image, beside the target
/// directory this program runs from (`target/release/flexloop` →
/// `target/cortex-m7/thumbv7em-none-eabihf/release/flexloop-firmware`).
pub fn default_firmware(board: flexloop_node::task::pil::Board) -> Option<PathBuf> {
    use flexloop_node::task::pil::Board;
    let exe = std::env::current_exe().ok()?;
    let target = exe.parent()?.parent()?;
    let thumb = "thumbv7em-none-eabihf/release/flexloop-firmware";
    Some(match board {
        Board::CortexM7 => target.join("cortex-m7").join(thumb),
        Board::CortexM4 => target.join(thumb),
    })
}

/// `--cpu-latency-us`: a target, or no request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CpuLatency {
    /// Hold the request at this many µs.
    Us(u32),
    /// Make no request.
    Off,
}

/// Parses `--cpu-latency-us`.
pub fn parse_cpu_latency(s: &str) -> Result<CpuLatency, String> {
    match s {
        "off" => Ok(CpuLatency::Off),
        _ => s
            .parse::<u32>()
            .ok()
            .filter(|v| *v <= i32::MAX as u32)
            .map(CpuLatency::Us)
            .ok_or_else(|| format!("expected µs (0 to {}) or `off`, got `{s}`", i32::MAX)),
    }
}

impl LoopArgs {
    /// The scenario, with the overrides applied and validated; an error is
    /// [`BadInput`].
    pub fn run_config(&self) -> Result<(Scenario, RunConfig)> {
        let build = || -> Result<(Scenario, RunConfig)> {
            let mut s = Scenario::choose(self.case.as_deref(), self.scenario.as_deref())?;
            if let Some(d) = self.duration {
                s.duration_s = d;
            }
            if let Some(r) = self.rate {
                s.rate_hz = r;
            }
            if let Some(ms) = self.watchdog_ms {
                s.plant.watchdog_ms = Some(ms);
                s.plant.watchdog_misses = None;
            }
            if let Some(w) = self.watchdog_misses {
                s.plant.watchdog_misses = Some(w);
                s.plant.watchdog_ms = None;
            }
            let cfg = s.to_config()?;
            Ok((s, cfg))
        };
        build().map_err(BadInput::wrap)
    }

    /// The loop settings, validated (an error is [`BadInput`]); `role` 0 is
    /// the plant, 1 the controller (which of `--cpus` to take).
    pub fn settings(&self, period_s: f64, role: usize) -> Result<LoopSettings> {
        self.checked_settings(period_s, role)
            .map_err(BadInput::wrap)
    }

    fn checked_settings(&self, period_s: f64, role: usize) -> Result<LoopSettings> {
        if !(self.deadline_us.is_finite()
            && self.deadline_us > 0.0
            && self.deadline_us * 1e-6 <= period_s)
        {
            bail!(
                "--deadline-us must be in (0, {}] µs (one period), got {}",
                period_s * 1e6,
                self.deadline_us
            );
        }
        // An hour at most: a peer silent for longer is gone, and the
        // time stays far from overflowing a clock reading.
        if !(self.liveness_s.is_finite() && self.liveness_s > 0.0 && self.liveness_s <= 3600.0) {
            bail!(
                "--liveness-s must be in (0, 3600] s, got {}",
                self.liveness_s
            );
        }
        if let Some(c) = &self.cpus
            && c.len() != 2
        {
            bail!(
                "--cpus takes two CPUs, PLANT,CONTROLLER (e.g. 0,1), got {}",
                c.len()
            );
        }
        if let Some(p) = self.priority
            && !(0..=99).contains(&p)
        {
            bail!("--priority must be 0 (normal scheduling) or 1-99, got {p}");
        }
        if let Some(w) = self.wake
            && w != WakeStrategy::Event
            && self.share_a_fifo_cpu()
        {
            bail!(
                "--wake {w} polls, and both loops would run on one CPU under SCHED_FIFO: the polling one would keep the other from running; use --wake event there (or --priority 0, or two CPUs)"
            );
        }
        let inject = match &self.inject {
            Some(spec) => spec.parse::<FaultSpec>()?,
            None => FaultSpec::default(),
        };
        Ok(LoopSettings {
            inject,
            wait_for_plant: self.wait_for_plant,
            instance: self.instance.clone(),
            deadline_ns: (self.deadline_us * 1e3) as u64,
            wake: self.wake(),
            lockstep: self.lockstep,
            liveness_ns: (self.liveness_s * 1e9) as u64,
            rt: self.rt_request(role),
            null_law: self.null_law,
            announce: String::new(),
            pil: self.pil_settings((self.deadline_us * 1e3) as u64)?,
        })
    }

    /// The processor-in-the-loop settings `--pil` asks for.
    fn pil_settings(
        &self,
        deadline_ns: u64,
    ) -> Result<Option<flexloop_node::task::pil::PilSettings>> {
        let Some(name) = &self.pil else {
            return Ok(None);
        };
        let board = flexloop_node::task::pil::Board::parse(name)?;
        let image = match &self.pil_image {
            Some(p) => p.clone(),
            None => default_firmware(board)
                .ok_or_else(|| anyhow::anyhow!("no default firmware path: give --pil-image"))?,
        };
        if !(0.0..=1.0).contains(&self.pil_corrupt) {
            bail!(
                "--pil-corrupt must be a probability from 0 to 1, not {}",
                self.pil_corrupt
            );
        }
        let dir = flexloop_ipc::runtime_dir::runtime_dir().map_err(|e| anyhow::anyhow!(e))?;
        let answer = match self.lockstep {
            true => flexloop_node::task::pil::LOCKSTEP_ANSWER,
            false => std::time::Duration::from_nanos(deadline_ns),
        };
        Ok(Some(flexloop_node::task::pil::PilSettings {
            board,
            image,
            dir,
            watchdog_us: PIL_WATCHDOG_US,
            answer,
            corrupt: self.pil_corrupt,
            resend: self
                .lockstep
                .then_some(flexloop_node::task::pil::LOCKSTEP_RESEND),
        }))
    }

    /// The wake strategy: the one asked for, else [`WakeStrategy::default`]
    /// (timed) where the loops run the real-time setup on CPUs of their
    /// own, and the event elsewhere: on a shared CPU, or under the normal
    /// scheduler (`--no-rt`, `--priority 0`: unpinned, or preempted only
    /// every few ms), a waiter that polls keeps its peer from running.
    /// With `--pil` too: the emulator's threads need the CPUs a polling
    /// waiter takes (at 20 Hz timed missed 41 deadlines in 200, event none;
    /// docs/embedding.md).
    pub fn wake(&self) -> WakeStrategy {
        match self.wake {
            Some(w) => w,
            None if self.no_rt
                || self.priority == Some(0)
                || self.share_a_fifo_cpu()
                || self.pil.is_some() =>
            {
                WakeStrategy::Event
            }
            None => WakeStrategy::default(),
        }
    }

    /// Both loops pinned to one CPU (asked for, or the only one there is)
    /// at a SCHED_FIFO priority.
    fn share_a_fifo_cpu(&self) -> bool {
        if self.no_rt || self.priority == Some(0) {
            return false;
        }
        match &self.cpus {
            Some(c) => c.first() == c.get(1),
            None => flexloop_rt::default_loop_cpus().is_none(),
        }
    }

    /// The real-time setup `role` asks for: the documented default
    /// (`RtRequest::realtime`) with the options applied, or nothing with
    /// `--no-rt`.
    fn rt_request(&self, role: usize) -> RtRequest {
        if self.no_rt {
            return RtRequest::none();
        }
        let cpus = match &self.cpus {
            Some(c) => c.get(role).copied(),
            None => flexloop_rt::default_loop_cpus().map(|c| c[role]),
        };
        let mut req = RtRequest::realtime(cpus);
        if let Some(p) = self.priority {
            req.fifo_priority = (p > 0).then_some(p);
        }
        match self.cpu_latency_us {
            Some(CpuLatency::Off) => req.cpu_latency_us = None,
            Some(CpuLatency::Us(us)) => req.cpu_latency_us = Some(us),
            None => {}
        }
        req
    }

    /// The same settings as command-line words, for the launcher. Without
    /// `--inject`: the launcher gives each process its own.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(c) = &self.case {
            a.extend(["--case".into(), c.clone()]);
        }
        if let Some(s) = &self.scenario {
            a.extend(["--scenario".into(), s.display().to_string()]);
        }
        if let Some(d) = self.duration {
            a.extend(["--duration".into(), d.to_string()]);
        }
        if let Some(r) = self.rate {
            a.extend(["--rate".into(), r.to_string()]);
        }
        a.extend(["--deadline-us".into(), self.deadline_us.to_string()]);
        a.extend(["--wake".into(), self.wake().to_string()]);
        if self.lockstep {
            a.push("--lockstep".into());
        }
        a.extend(["--instance".into(), self.instance.clone()]);
        a.extend(["--liveness-s".into(), self.liveness_s.to_string()]);
        if let Some(c) = &self.cpus {
            let list: Vec<String> = c.iter().map(|v| v.to_string()).collect();
            a.extend(["--cpus".into(), list.join(",")]);
        }
        if let Some(p) = self.priority {
            a.extend(["--priority".into(), p.to_string()]);
        }
        match self.cpu_latency_us {
            Some(CpuLatency::Us(us)) => a.extend(["--cpu-latency-us".into(), us.to_string()]),
            Some(CpuLatency::Off) => a.extend(["--cpu-latency-us".into(), "off".into()]),
            None => {}
        }
        if self.no_rt {
            a.push("--no-rt".into());
        }
        if let Some(ms) = self.watchdog_ms {
            a.extend(["--watchdog-ms".into(), ms.to_string()]);
        }
        if let Some(w) = self.watchdog_misses {
            a.extend(["--watchdog-misses".into(), w.to_string()]);
        }
        if self.wait_for_plant {
            a.push("--wait-for-plant".into());
        }
        a.extend(["--out".into(), self.out.display().to_string()]);
        if self.null_law {
            a.push("--null-law".into());
        }
        if let Some(b) = &self.pil {
            a.extend(["--pil".into(), b.clone()]);
        }
        if let Some(p) = &self.pil_image {
            a.extend(["--pil-image".into(), p.display().to_string()]);
        }
        if self.pil_corrupt > 0.0 {
            a.extend(["--pil-corrupt".into(), self.pil_corrupt.to_string()]);
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        a: LoopArgs,
    }

    fn args(words: &[&str]) -> LoopArgs {
        Cli::try_parse_from([&["t"][..], words].concat()).unwrap().a
    }

    #[test]
    fn the_wait_is_timed_unless_both_loops_share_a_cpu_under_fifo_where_polling_is_refused() {
        let wake = |w: &[&str]| args(w).wake();
        assert_eq!(wake(&["--cpus", "0,1"]), WakeStrategy::Timed);
        // Without the real-time setup, the event (asked for, anything).
        assert_eq!(wake(&["--no-rt"]), WakeStrategy::Event);
        assert_eq!(wake(&["--priority", "0"]), WakeStrategy::Event);
        assert_eq!(wake(&["--no-rt", "--wake", "timed"]), WakeStrategy::Timed);
        assert_eq!(
            wake(&["--cpus", "0,1", "--pil", "cortex-m7"]),
            WakeStrategy::Event
        );
        let asked = ["--cpus", "0,1", "--pil", "cortex-m7", "--wake", "timed"];
        assert_eq!(wake(&asked), WakeStrategy::Timed);
        // One CPU for both at SCHED_FIFO: the event, and a polling wait
        // refused in one line.
        assert_eq!(wake(&["--cpus", "1,1"]), WakeStrategy::Event);
        for w in ["timed", "spin", "hybrid"] {
            let e = args(&["--cpus", "1,1", "--wake", w])
                .settings(1e-3, 0)
                .unwrap_err()
                .to_string();
            assert!(e.contains("one CPU under SCHED_FIFO"), "{e}");
        }
        assert!(
            args(&["--cpus", "1,1", "--wake", "event"])
                .settings(1e-3, 0)
                .is_ok()
        );
        // The normal scheduler lets the peer run: anything goes.
        let normal = args(&["--cpus", "1,1", "--priority", "0", "--wake", "spin"]);
        assert_eq!(normal.wake(), WakeStrategy::Spin);
        assert!(normal.settings(1e-3, 0).is_ok());
        assert_eq!(
            args(&["--cpus", "0,1", "--wake", "spin"])
                .settings(1e-3, 1)
                .unwrap()
                .wake,
            WakeStrategy::Spin
        );
    }

    #[test]
    fn the_board_and_its_image_reach_the_controller_process_and_a_bad_board_is_refused() {
        let a = args(&["--pil", "cortex-m4", "--pil-image", "/x/fw.elf", "--no-rt"]);
        let words = a.to_args();
        let w: Vec<&str> = words.iter().map(String::as_str).collect();
        let at = w.iter().position(|x| *x == "--pil").unwrap();
        assert_eq!(
            &w[at..at + 4],
            ["--pil", "cortex-m4", "--pil-image", "/x/fw.elf"]
        );
        let again = args(&w);
        let pil = again.settings(1e-3, 1).unwrap().pil.unwrap();
        assert_eq!(pil.board, flexloop_node::task::pil::Board::CortexM4);
        assert_eq!(pil.image, std::path::PathBuf::from("/x/fw.elf"));
        assert!(args(&["--no-rt"]).settings(1e-3, 1).unwrap().pil.is_none());
        let e = args(&["--pil", "cortex-m0", "--no-rt"])
            .settings(1e-3, 1)
            .err()
            .unwrap();
        assert!(e.to_string().contains("cortex-m7 or cortex-m4"), "{e}");
        assert!(
            Cli::try_parse_from(["t", "--pil-image", "/x"]).is_err(),
            "an image needs --pil"
        );
    }
}
