//! `flexloop bench`: flexloop's loop against the floors under it, in one
//! invocation and on the same CPUs. Every loop runs in processes of its
//! own, started from this executable: `flexloop bench-peer timer` (the bare
//! timer), `bench-peer iox-ping`/`iox-pong` and `uds-ping`/`uds-pong` (the
//! raw ping-pongs), `flexloop run` (the plant and controller, with the real
//! law and with `--null-law`), and `bench-peer load` for `--load`. Each
//! writes its histograms and a JSON summary into a directory of its own;
//! this command reads them back and prints the tables, ratios and targets
//! (or `--json`), and with `--out` keeps the files and draws every
//! percentile curve on one chart.
//!
//! `flexloop bench --scaling`: control step and plant period cost for
//! NE = 1, 2, 4, 8, and the highest loop rate at which the loop misses
//! deadlines no more often than the bare timer wakes up late.

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, ValueEnum};
use flexloop::bench::pingpong::{
    self, IoxPing, IoxPong, MIN_PAYLOAD, PeriodicSettings, STATE_BYTES, TORQUE_BYTES, UdsPing,
    UdsPong,
};
use flexloop::bench::report::{self, Kind, Pct, Section};
use flexloop::results::{latency_map, rt_json, write_hgrms, write_json};
use flexloop::scenario::Scenario;
use flexloop_ipc::WakeStrategy;
use flexloop_rt::RtRequest;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Seconds each loop runs by default: 15 loops with `--wake all` (about
/// 45 s with start-up), within the minute the issue asks for.
const DEFAULT_DURATION_S: f64 = 2.5;
/// Rates the scaling study tries, Hz, lowest first.
const SCALING_RATES: [f64; 6] = [250.0, 500.0, 1000.0, 2000.0, 5000.0, 10_000.0];
/// Seconds a peer waits for its partner.
const LIVENESS_S: f64 = 5.0;

/// `flexloop bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Loop rate, Hz (e.g. 1000, 2000, 5000, 10000).
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// Length of each measured loop, s.
    #[arg(long, default_value_t = DEFAULT_DURATION_S)]
    pub duration: f64,
    /// Wake-up strategy: spin, event, hybrid, hybrid:<spin ns>, or all
    /// (spin, event and hybrid in turn).
    #[arg(long, default_value = "all")]
    pub wake: String,
    /// Deadline after each release, µs (default: half the period, which is
    /// `flexloop run`'s 500 µs at 1 kHz).
    #[arg(long)]
    pub deadline_us: Option<f64>,
    /// Payload of the raw ping-pongs, bytes, both ways (default: the sizes
    /// of flexloop's state and torque samples).
    #[arg(long)]
    pub payload: Option<usize>,
    /// CPUs PLANT,CONTROLLER: the timer floor, pings and plant on the
    /// first, pongs and controller on the second.
    #[arg(long, value_delimiter = ',', default_value = "0,1")]
    pub cpus: Vec<usize>,
    /// SCHED_FIFO priority of every loop (with mlockall), where permitted;
    /// 0: the normal scheduler.
    #[arg(long, default_value_t = 80)]
    pub priority: i32,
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
}

/// Which loop a `bench-peer` process runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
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

/// `flexloop bench-peer` (hidden; started by `flexloop bench`).
#[derive(Debug, Args)]
pub struct PeerArgs {
    /// The loop to run.
    #[arg(value_enum)]
    pub role: PeerRole,
    /// Names the ping-pong's services or sockets (unique per run).
    #[arg(long, default_value = "default")]
    pub name: String,
    /// Period, ns.
    #[arg(long, default_value_t = 1_000_000)]
    pub period_ns: u64,
    /// Periods, the handshake included.
    #[arg(long, default_value_t = 1000)]
    pub cycles: u64,
    /// Deadline after each release, ns.
    #[arg(long, default_value_t = 500_000)]
    pub deadline_ns: u64,
    /// Wake-up strategy.
    #[arg(long, default_value = "event")]
    pub wake: WakeStrategy,
    /// Ping payload, bytes.
    #[arg(long, default_value_t = STATE_BYTES)]
    pub ping_bytes: usize,
    /// Pong payload, bytes.
    #[arg(long, default_value_t = TORQUE_BYTES)]
    pub pong_bytes: usize,
    /// Pin to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority.
    #[arg(long)]
    pub priority: Option<i32>,
    /// Where to write peer.json and the .hgrm files.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Memory the load streams through, MiB.
    #[arg(long, default_value_t = 64)]
    pub load_mb: usize,
}

/// `flexloop bench-peer`: one loop, its results written to `--out`.
pub fn peer(a: &PeerArgs) -> Result<()> {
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
            cpu_latency_us: None,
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

fn pingpong_free_load(a: &PeerArgs) {
    let _ = flexloop_rt::apply(&RtRequest {
        cpu: a.cpu,
        ..RtRequest::default()
    });
    flexloop::bench::run_load(a.load_mb);
}

// ------------------------------------------------------------ the plan

/// The validated settings of a bench run.
#[derive(Debug, Clone)]
struct Plan {
    rate: f64,
    duration: f64,
    cycles: u64,
    period_ns: u64,
    deadline_ns: u64,
    wakes: Vec<WakeStrategy>,
    ping_bytes: usize,
    pong_bytes: usize,
    cpus: [usize; 2],
    priority: Option<i32>,
}

impl Plan {
    fn new(a: &BenchArgs) -> Result<Self> {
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
        let cycles = (a.duration * a.rate).round() as u64;
        if cycles < 10 {
            bail!(
                "--duration {} s at {} Hz gives fewer than 10 periods",
                a.duration,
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
        })
    }

    /// The same plan at another rate, its deadline half the period.
    fn at_rate(&self, rate: f64) -> Self {
        let mut p = self.clone();
        p.rate = rate;
        p.period_ns = (1e9 / rate).round() as u64;
        p.deadline_ns = p.period_ns / 2;
        p.cycles = (self.duration * rate).round() as u64;
        p
    }

    fn settings_json(&self, load: bool) -> Value {
        json!({
            "rate_hz": self.rate,
            "duration_s": self.duration,
            "cycles": self.cycles,
            "deadline_us": self.deadline_ns as f64 / 1e3,
            "wake": self.wakes.iter().map(|w| w.to_string()).collect::<Vec<_>>(),
            "payload_bytes": {"ping": self.ping_bytes, "pong": self.pong_bytes},
            "cpus": self.cpus,
            "priority": self.priority,
            "load": load,
            "case": "paper-case3",
        })
    }

    /// The peer's command line.
    fn peer_words(
        &self,
        role: &str,
        cpu: usize,
        name: &str,
        wake: WakeStrategy,
        out: &Path,
    ) -> Vec<String> {
        let mut w: Vec<String> = vec![
            "bench-peer".into(),
            role.into(),
            "--name".into(),
            name.into(),
            "--period-ns".into(),
            self.period_ns.to_string(),
            "--cycles".into(),
            self.cycles.to_string(),
            "--deadline-ns".into(),
            self.deadline_ns.to_string(),
            "--wake".into(),
            wake.to_string(),
            "--ping-bytes".into(),
            self.ping_bytes.to_string(),
            "--pong-bytes".into(),
            self.pong_bytes.to_string(),
            "--cpu".into(),
            cpu.to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        if let Some(p) = self.priority {
            w.extend(["--priority".into(), p.to_string()]);
        }
        w
    }
}

// ------------------------------------------------------------ children

/// Children that are killed if this process gives up on them.
struct Children(Vec<Child>);

impl Children {
    /// Stops them politely (SIGTERM), then for good.
    fn stop(&mut self) {
        for c in &mut self.0 {
            // SAFETY: kill with our child's pid and SIGTERM.
            #[allow(unsafe_code)]
            unsafe {
                libc::kill(c.id() as libc::pid_t, libc::SIGTERM);
            }
        }
        let until = Instant::now() + Duration::from_secs(2);
        for c in &mut self.0 {
            while Instant::now() < until {
                if let Ok(Some(_)) = c.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
        self.0.clear();
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.stop();
    }
}

fn spawn(words: &[String]) -> Result<Child> {
    let exe = std::env::current_exe().context("cannot locate this executable")?;
    Command::new(exe)
        .args(words)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .with_context(|| format!("cannot start `flexloop {}`", words[..2].join(" ")))
}

/// As [`spawn`], with stderr (the run's own progress and safe-mode
/// messages) into `log`, so that the bench's output stays its tables.
fn spawn_logged(words: &[String], log: &Path) -> Result<Child> {
    let exe = std::env::current_exe().context("cannot locate this executable")?;
    let file =
        std::fs::File::create(log).with_context(|| format!("cannot create {}", log.display()))?;
    Command::new(exe)
        .args(words)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(file)
        .spawn()
        .with_context(|| format!("cannot start `flexloop {}`", words[..2].join(" ")))
}

/// Waits for `child` up to `limit`, then kills it.
fn wait_for(child: &mut Child, limit: Duration, what: &str) -> Result<ExitStatus> {
    let until = Instant::now() + limit;
    loop {
        if let Some(s) = child.try_wait()? {
            return Ok(s);
        }
        if Instant::now() > until {
            let _ = child.kill();
            let _ = child.wait();
            bail!(
                "{what} did not finish within {:.0} s and was stopped",
                limit.as_secs_f64()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn read_json(path: &Path) -> Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not valid JSON", path.display()))
}

fn section_from(kind: Kind, wake: Option<WakeStrategy>, v: &Value, dir: &str) -> Result<Section> {
    let count = |k: &str| v[k].as_u64().unwrap_or(0);
    let latency_us: BTreeMap<String, Pct> = serde_json::from_value(v["latency_us"].clone())
        .context("the loop's summary has no latency histograms")?;
    Ok(Section {
        kind,
        wake: wake.map(|w| w.to_string()),
        cycles: count("cycles"),
        deadline_misses: count("deadline_misses"),
        skipped_periods: count("skipped_periods"),
        stale: count("stale").max(count("stale_samples")),
        latency_us,
        rt: v["rt"].clone(),
        dir: dir.to_string(),
    })
}

/// Runs the loops, each to its end.
struct Runner {
    root: PathBuf,
    tty: bool,
    serial: u32,
}

impl Runner {
    fn say(&self, what: &str) {
        if self.tty {
            eprintln!("bench: {what}");
        }
    }

    fn unique(&mut self, tag: &str) -> String {
        self.serial += 1;
        format!("bench-{}-{tag}-{}", std::process::id(), self.serial)
    }

    fn limit(plan: &Plan) -> Duration {
        Duration::from_secs_f64(plan.duration * 1.5 + LIVENESS_S + 20.0)
    }

    fn timer(&mut self, plan: &Plan, sub: &str) -> Result<Section> {
        self.say(&format!("OS timer floor at {} Hz", plan.rate));
        let dir = self.root.join(sub);
        let words = plan.peer_words("timer", plan.cpus[0], "timer", WakeStrategy::Event, &dir);
        let mut child = Children(vec![spawn(&words)?]);
        let status = wait_for(&mut child.0[0], Self::limit(plan), "the timer floor")?;
        child.0.clear();
        if !status.success() {
            bail!("the timer floor failed ({status}; its message is above)");
        }
        section_from(
            Kind::TimerFloor,
            None,
            &read_json(&dir.join("peer.json"))?,
            sub,
        )
    }

    fn pingpong(&mut self, plan: &Plan, kind: Kind, wake: WakeStrategy) -> Result<Section> {
        let (tag, ping, pong) = match kind {
            Kind::Iceoryx2 => ("iceoryx2", "iox-ping", "iox-pong"),
            _ => ("uds", "uds-ping", "uds-pong"),
        };
        self.say(&format!("{} [{wake}]", kind.label()));
        let sub = format!("{tag}-{wake}").replace(':', "-");
        let dir = self.root.join(&sub);
        let name = self.unique(tag);
        let mut kids = Children(vec![spawn(&plan.peer_words(
            pong,
            plan.cpus[1],
            &name,
            wake,
            &dir,
        ))?]);
        kids.0.push(spawn(&plan.peer_words(
            ping,
            plan.cpus[0],
            &name,
            wake,
            &dir,
        ))?);
        let ping_status = wait_for(&mut kids.0[1], Self::limit(plan), "the ping")?;
        let pong_status = wait_for(
            &mut kids.0[0],
            Duration::from_secs_f64(LIVENESS_S + 2.0),
            "the pong",
        );
        kids.0.clear();
        if !ping_status.success() {
            bail!(
                "the {} failed ({ping_status}; its message is above)",
                kind.label()
            );
        }
        pong_status?;
        section_from(kind, Some(wake), &read_json(&dir.join("peer.json"))?, &sub)
    }

    /// `flexloop run` with the bench's settings; `scenario` replaces the
    /// default case (paper case 3).
    fn flexloop(
        &mut self,
        plan: &Plan,
        wake: WakeStrategy,
        null_law: bool,
        scenario: Option<&Path>,
        sub: &str,
    ) -> Result<Section> {
        let kind = if null_law {
            Kind::FlexloopNullLaw
        } else {
            Kind::Flexloop
        };
        self.say(&format!("{} [{wake}] at {} Hz", kind.label(), plan.rate));
        let dir = self.root.join(sub);
        let mut words: Vec<String> = vec!["run".into()];
        match scenario {
            Some(p) => words.extend(["--scenario".into(), p.display().to_string()]),
            None => words.extend(["--case".into(), "paper-case3".into()]),
        }
        words.extend([
            "--duration".into(),
            plan.duration.to_string(),
            "--rate".into(),
            plan.rate.to_string(),
            "--deadline-us".into(),
            (plan.deadline_ns as f64 / 1e3).to_string(),
            "--wake".into(),
            wake.to_string(),
            "--instance".into(),
            self.unique("loop"),
            "--liveness-s".into(),
            LIVENESS_S.to_string(),
            "--cpus".into(),
            format!("{},{}", plan.cpus[0], plan.cpus[1]),
            "--out".into(),
            dir.display().to_string(),
            "--no-plots".into(),
        ]);
        if let Some(p) = plan.priority {
            words.extend(["--priority".into(), p.to_string()]);
        }
        if null_law {
            words.push("--null-law".into());
        }
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let log = dir.join("stderr.log");
        let mut kid = Children(vec![spawn_logged(&words, &log)?]);
        let status = wait_for(&mut kid.0[0], Self::limit(plan), "flexloop run")?;
        kid.0.clear();
        if !status.success() {
            let text = std::fs::read_to_string(&log).unwrap_or_default();
            let last = text
                .lines()
                .rev()
                .find(|l| l.contains("error"))
                .unwrap_or("");
            bail!(
                "{} failed ({status}): {last} (all in {})",
                kind.label(),
                log.display()
            );
        }
        section_from(
            kind,
            Some(wake),
            &read_json(&dir.join("summary.json"))?,
            sub,
        )
    }
}

fn machine() -> Value {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into());
    let rt_kernel = std::fs::read_to_string("/sys/kernel/realtime")
        .map(|s| s.trim() == "1")
        .unwrap_or(false);
    json!({
        "cpu_model": model,
        "cpus": std::thread::available_parallelism().map_or(0, |n| n.get()),
        "kernel": kernel,
        "preempt_rt": rt_kernel,
        "unix_time": std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
    })
}

/// The work directory: `--out`, or a temporary one removed at the end.
struct WorkDir {
    path: PathBuf,
    keep: bool,
}

impl WorkDir {
    fn new(out: Option<&Path>) -> Result<Self> {
        let (path, keep) = match out {
            Some(p) => (p.to_path_buf(), true),
            None => (
                std::env::temp_dir().join(format!("flexloop-bench-{}", std::process::id())),
                false,
            ),
        };
        std::fs::create_dir_all(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        Ok(Self { path, keep })
    }
}

impl Drop for WorkDir {
    fn drop(&mut self) {
        if !self.keep {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

fn start_load(plan: &Plan, root: &Path) -> Result<Children> {
    let mut kids = Children(Vec::new());
    let mut cpus = plan.cpus.to_vec();
    cpus.dedup();
    for cpu in cpus {
        let mut words = plan.peer_words("load", cpu, "load", WakeStrategy::Event, root);
        // The load runs at normal priority beside the loops.
        if let Some(i) = words.iter().position(|w| w == "--priority") {
            words.drain(i..i + 2);
        }
        kids.0.push(spawn(&words)?);
    }
    Ok(kids)
}

pub fn run(a: &BenchArgs) -> Result<()> {
    let plan = Plan::new(a)?;
    flexloop_ipc::quiet_iceoryx2_logs();
    if let Err(e) = flexloop_ipc::cleanup_stale_nodes() {
        eprintln!("flexloop bench: warning: {e}");
    }
    let work = WorkDir::new(a.out.as_deref())?;
    let mut runner = Runner {
        root: work.path.clone(),
        tty: std::io::stderr().is_terminal(),
        serial: 0,
    };
    let command: Vec<String> = std::env::args().skip(1).collect();
    let load = if a.load {
        Some(start_load(&plan, &work.path)?)
    } else {
        None
    };
    if a.scaling {
        let scaling = scaling(&plan, &mut runner)?;
        drop(load);
        let report = json!({
            "command": format!("flexloop {}", command.join(" ")),
            "machine": machine(),
            "settings": plan.settings_json(a.load),
            "scaling": scaling,
        });
        if a.out.is_some() {
            write_json(&work.path.join("scaling.json"), &report)?;
            scaling_plot(&scaling, &work.path)?;
        }
        if a.json {
            println!("{}", serde_json::to_string_pretty(&report)?);
        } else {
            print_scaling(&report);
        }
        return Ok(());
    }
    // Each strategy's loops right after a timer floor of their own: on a
    // shared machine the background changes within a minute, and each
    // loop is compared with the floor measured closest to it.
    let mut sections = Vec::new();
    for &w in &plan.wakes {
        let tag = w.to_string().replace(':', "-");
        let mut timer = runner.timer(&plan, &format!("timer-floor-{tag}"))?;
        timer.wake = Some(w.to_string());
        sections.push(timer);
        sections.push(runner.pingpong(&plan, Kind::Iceoryx2, w)?);
        sections.push(runner.pingpong(&plan, Kind::Uds, w)?);
        sections.push(runner.flexloop(&plan, w, false, None, &format!("flexloop-{tag}"))?);
        sections.push(runner.flexloop(
            &plan,
            w,
            true,
            None,
            &format!("flexloop-null-law-{tag}"),
        )?);
    }
    drop(load);
    let ratios = report::ratios(&sections);
    let targets = report::targets(&sections);
    let out = json!({
        "command": format!("flexloop {}", command.join(" ")),
        "machine": machine(),
        "settings": plan.settings_json(a.load),
        "sections": sections,
        "ratios": ratios,
        "targets": targets,
    });
    if a.out.is_some() {
        write_json(&work.path.join("bench.json"), &out)?;
        percentile_plot(&sections, &plan, a.load, &work.path)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "flexloop bench: {} Hz, {} s per loop ({} periods), deadline {} µs, payload {}/{} B, CPUs {},{}, {}{}",
        plan.rate,
        plan.duration,
        plan.cycles,
        plan.deadline_ns as f64 / 1e3,
        plan.ping_bytes,
        plan.pong_bytes,
        plan.cpus[0],
        plan.cpus[1],
        plan.priority
            .map_or("normal scheduling".into(), |p| format!("SCHED_FIFO {p}")),
        if a.load { ", with load" } else { "" },
    );
    if let Some(s) = sections[0].rt.get("scheduler").and_then(Value::as_str)
        && s.starts_with("REFUSED")
    {
        println!("real-time setup: {s}");
    }
    println!("\n{}", report::latency_table(&sections));
    println!("{}", report::ratio_table(&ratios));
    println!("targets\n{}", report::target_table(&targets));
    if let Some(dir) = &a.out {
        println!("results in {}", dir.display());
    }
    Ok(())
}

fn percentile_plot(sections: &[Section], plan: &Plan, load: bool, root: &Path) -> Result<()> {
    let mut curves = Vec::new();
    let mut add = |sec: &Section, stem: &str, what: &str| -> Result<()> {
        let path = root.join(&sec.dir).join(format!("{stem}.hgrm"));
        if path.exists() {
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            curves.push((
                format!("{} {what}", sec.title()),
                flexloop::plots::hgrm_points(&text),
            ));
        }
        Ok(())
    };
    for sec in sections {
        if sec.kind == Kind::TimerFloor {
            add(sec, "wakeup", "wake-up")?;
        } else {
            add(sec, "round_trip", "round trip")?;
        }
    }
    for sec in sections.iter().filter(|s| s.kind == Kind::Flexloop) {
        add(sec, "plant_wakeup", "plant wake-up")?;
    }
    let title = format!(
        "flexloop bench, {} Hz, deadline {} µs{}",
        plan.rate,
        plan.deadline_ns as f64 / 1e3,
        if load { ", with load" } else { "" }
    );
    flexloop::plots::latency_figure(&curves, &title, root).map(|_| ())
}

// ------------------------------------------------------------ scaling

/// Misses of a loop run counted for the scaling rule: deadline misses plus
/// periods skipped after overruns.
fn missed(s: &Section) -> u64 {
    s.deadline_misses + s.skipped_periods
}

/// The scaling rule: whether loop run `l` missed deadlines no more often
/// than the timer `floor` woke up late; with the periods and both ratios.
fn passes(l: &Section, floor: &Section) -> (bool, u64, f64, f64) {
    let periods = (l.cycles + l.skipped_periods).max(1);
    let loop_ratio = missed(l) as f64 / periods as f64;
    let floor_ratio = missed(floor) as f64 / floor.cycles.max(1) as f64;
    // One miss of grace: a short run cannot resolve ratios finer than one
    // period in `periods`.
    let pass = loop_ratio <= floor_ratio + 1.0 / periods as f64;
    (pass, periods, loop_ratio, floor_ratio)
}

/// [`flexloop::bench::measure_costs`] on a thread pinned to `cpu`.
fn pinned_costs(
    cpu: usize,
    cfg: &flexloop_node::RunConfig,
    budget: Duration,
) -> Result<flexloop::bench::StepCosts> {
    std::thread::scope(|s| {
        s.spawn(|| {
            let _ = flexloop_rt::apply(&RtRequest {
                cpu: Some(cpu),
                ..RtRequest::default()
            });
            flexloop::bench::measure_costs(cfg, budget)
        })
        .join()
        .map_err(|_| anyhow!("the cost measurement panicked"))?
    })
}

fn scaling(plan: &Plan, runner: &mut Runner) -> Result<Value> {
    let wake = plan.wakes.first().copied().unwrap_or(WakeStrategy::Event);
    let wake = if plan.wakes.len() > 1 {
        WakeStrategy::Event
    } else {
        wake
    };
    let mut floors: BTreeMap<u64, Section> = BTreeMap::new();
    let mut rows = Vec::new();
    for ne in [1usize, 2, 4, 8] {
        let mut sc = Scenario::preset("paper-case3")?;
        sc.elements = ne;
        sc.rate_hz = plan.rate;
        sc.duration_s = plan.duration;
        let cfg = sc.to_config()?;
        runner.say(&format!("costs at NE = {ne}"));
        let costs = pinned_costs(plan.cpus[0], &cfg, Duration::from_millis(400))?;
        let mut tried = Vec::new();
        let mut best: Option<f64> = None;
        for rate in SCALING_RATES {
            let p = plan.at_rate(rate);
            let key = rate as u64;
            if let std::collections::btree_map::Entry::Vacant(e) = floors.entry(key) {
                e.insert(runner.timer(&p, &format!("scaling/timer-{key}"))?);
            }
            let floor = &floors[&key];
            let mut s = sc.clone();
            s.rate_hz = rate;
            // A rate whose control step and plant period alone take longer
            // than the period cannot pass: not run.
            let c = pinned_costs(plan.cpus[0], &s.to_config()?, Duration::from_millis(50))?;
            let busy_us = c.control_step.p50 + c.plant_period.p50;
            if busy_us > 1e6 / rate {
                tried.push(json!({"rate_hz": rate, "pass": false,
                    "error": format!("not run: control step + plant period take {busy_us:.0} µs, more than the period")}));
                break;
            }
            let path = runner.root.join(format!("scaling/ne{ne}-{key}.toml"));
            std::fs::create_dir_all(path.parent().unwrap_or(Path::new(".")))?;
            std::fs::write(&path, toml::to_string(&s).context("scenario to TOML")?)?;
            let sub = format!("scaling/ne{ne}-{key}");
            let mut result = runner.flexloop(&p, wake, false, Some(&path), &sub);
            // A failure is confirmed by a second run: one stall of the VM
            // should not decide the rate.
            if result.as_ref().is_ok_and(|l| !passes(l, floor).0) {
                result = runner.flexloop(&p, wake, false, Some(&path), &sub);
            }
            let (pass, entry) = match result {
                Ok(l) => {
                    let (pass, periods, loop_ratio, floor_ratio) = passes(&l, floor);
                    (
                        pass,
                        json!({"rate_hz": rate, "deadline_us": p.deadline_ns as f64 / 1e3,
                            "loop_misses": missed(&l), "loop_periods": periods,
                            "floor_late": missed(floor), "floor_periods": floor.cycles,
                            "loop_miss_ratio": loop_ratio, "floor_miss_ratio": floor_ratio,
                            "round_trip_us": l.round_trip(), "pass": pass}),
                    )
                }
                Err(e) => (
                    false,
                    json!({"rate_hz": rate, "pass": false, "error": format!("{e:#}")}),
                ),
            };
            tried.push(entry);
            // Every rate is tried: on a shared VM a low rate can fail on a
            // noisy moment while a higher one passes; the highest that
            // passed is reported, with every try.
            if pass {
                best = Some(rate);
            }
        }
        rows.push(json!({
            "elements": ne,
            "control_step_us": pct_json(&costs.control_step),
            "plant_period_us": pct_json(&costs.plant_period),
            "plant_substeps": costs.substeps,
            "max_rate_hz": best,
            "tried": tried,
        }));
    }
    Ok(json!({
        "wake": wake.to_string(),
        "cost_rate_hz": plan.rate,
        "rates_hz": SCALING_RATES,
        "rule": "a rate passes when (deadline misses + skipped periods) / periods <= the bare timer's (wake-ups later than the deadline) / wake-ups at the same rate and deadline (half the period), plus one miss of grace; a failing run is repeated once; every rate is tried and the highest that passed is reported; a rate whose control step + plant period exceed the period is not run (nor any higher one)",
        "rows": rows,
    }))
}

fn pct_json(p: &flexloop_rt::Percentiles) -> Value {
    json!({"p50": p.p50, "p90": p.p90, "p99": p.p99, "p99.9": p.p999, "p99.99": p.p9999, "max": p.max, "count": p.count})
}

fn print_scaling(report: &Value) {
    let s = &report["scaling"];
    println!(
        "flexloop bench --scaling: cost at {} Hz; highest rate with the {} wake-up\n",
        s["cost_rate_hz"],
        s["wake"].as_str().unwrap_or("?")
    );
    println!(
        "{:>3} {:>9} {:>16} {:>16} {:>16} {:>16} {:>14}",
        "NE",
        "substeps",
        "control p50 µs",
        "control p99 µs",
        "plant p50 µs",
        "plant p99 µs",
        "max rate Hz"
    );
    for r in s["rows"].as_array().into_iter().flatten() {
        let g = |a: &str, b: &str| r[a][b].as_f64().unwrap_or(f64::NAN);
        let rate = r["max_rate_hz"]
            .as_f64()
            .map_or("none passed".to_string(), |v| format!("{v}"));
        println!(
            "{:>3} {:>9} {:>16.1} {:>16.1} {:>16.1} {:>16.1} {:>14}",
            r["elements"].to_string(),
            r["plant_substeps"].to_string(),
            g("control_step_us", "p50"),
            g("control_step_us", "p99"),
            g("plant_period_us", "p50"),
            g("plant_period_us", "p99"),
            rate
        );
    }
    println!("\nrates tried (loop misses / periods vs timer late / wake-ups):");
    for r in s["rows"].as_array().into_iter().flatten() {
        let parts: Vec<String> = r["tried"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|t| match t.get("error") {
                Some(e) => format!("{} Hz failed: {}", t["rate_hz"], e.as_str().unwrap_or("?")),
                None => format!(
                    "{} Hz {}/{} vs {}/{} {}",
                    t["rate_hz"],
                    t["loop_misses"],
                    t["loop_periods"],
                    t["floor_late"],
                    t["floor_periods"],
                    if t["pass"].as_bool() == Some(true) {
                        "pass"
                    } else {
                        "FAIL"
                    }
                ),
            })
            .collect();
        println!("NE = {}: {}", r["elements"], parts.join("; "));
    }
    println!("\nrule: {}", s["rule"].as_str().unwrap_or(""));
}

fn scaling_plot(s: &Value, root: &Path) -> Result<()> {
    let rows: Vec<flexloop::plots::ScalingPoint> = s["rows"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|r| flexloop::plots::ScalingPoint {
            elements: r["elements"].as_u64().unwrap_or(0) as usize,
            control_step_us: r["control_step_us"]["p50"].as_f64().unwrap_or(f64::NAN),
            plant_period_us: r["plant_period_us"]["p50"].as_f64().unwrap_or(f64::NAN),
            max_rate_hz: r["max_rate_hz"].as_f64(),
        })
        .collect();
    let title = format!(
        "cost at {} Hz, highest rate with the {} wake-up",
        s["cost_rate_hz"],
        s["wake"].as_str().unwrap_or("?")
    );
    flexloop::plots::scaling_figure(&rows, &title, root).map(|_| ())
}
