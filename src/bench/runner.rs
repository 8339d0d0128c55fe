//! Runs each loop of the bench in processes of its own and reads back
//! what they wrote.

use super::LIVENESS_S;
use super::peer::PeerRole;
use super::plan::Plan;
use super::report::{Kind, Pct, Section};
use crate::results::read_json;
use crate::supervise::{ChildCommand, Children, RunCommand, spawn, spawn_logged, wait_for};
use anyhow::{Context, Result, bail};
use flexloop_ipc::WakeStrategy;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

/// Starts a peer, its stdout to nowhere (its messages on stderr).
fn spawn_quiet(peer: &dyn ChildCommand) -> Result<std::process::Child> {
    spawn(peer, Stdio::null(), Stdio::inherit())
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
        spread: BTreeMap::new(),
        steal_ms: 0.0,
    })
}

/// Runs the loops, each to its end.
pub struct Runner {
    /// Where each loop writes its directory.
    pub root: PathBuf,
    /// Progress lines go to a terminal.
    pub tty: bool,
    /// Makes service and instance names unique.
    pub serial: u32,
}

impl Runner {
    /// A progress line (on a terminal only).
    pub fn say(&self, what: &str) {
        if self.tty {
            eprintln!("bench: {what}");
        }
    }

    /// A name no other loop of this run has.
    pub fn unique(&mut self, tag: &str) -> String {
        self.serial += 1;
        format!("bench-{}-{tag}-{}", std::process::id(), self.serial)
    }

    fn limit(plan: &Plan) -> Duration {
        Duration::from_secs_f64(plan.duration * 1.5 + LIVENESS_S + 20.0)
    }

    /// The bare timer floor.
    pub fn timer(&mut self, plan: &Plan, sub: &str) -> Result<Section> {
        self.say(&format!("OS timer floor at {} Hz", plan.rate));
        let dir = self.root.join(sub);
        let peer = plan.peer(
            PeerRole::Timer,
            plan.cpus[0],
            "timer",
            WakeStrategy::Event,
            &dir,
        );
        let mut child = Children(vec![spawn_quiet(&peer)?]);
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

    /// A raw ping-pong.
    pub fn pingpong(
        &mut self,
        plan: &Plan,
        kind: Kind,
        wake: WakeStrategy,
        sub: &str,
    ) -> Result<Section> {
        let (tag, ping, pong) = match kind {
            Kind::Iceoryx2 => ("iceoryx2", PeerRole::IoxPing, PeerRole::IoxPong),
            _ => ("uds", PeerRole::UdsPing, PeerRole::UdsPong),
        };
        self.say(&format!("{} [{wake}]", kind.label()));
        let dir = self.root.join(sub);
        let name = self.unique(tag);
        let mut kids = Children(vec![spawn_quiet(&plan.peer(
            pong,
            plan.cpus[1],
            &name,
            wake,
            &dir,
        ))?]);
        kids.0.push(spawn_quiet(&plan.peer(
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
        section_from(kind, Some(wake), &read_json(&dir.join("peer.json"))?, sub)
    }

    /// `flexloop run` with the bench's settings; `scenario` replaces the
    /// default case (paper case 3).
    pub fn flexloop(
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
        let run = RunCommand {
            scenario: scenario.map(Path::to_path_buf),
            duration_s: plan.duration,
            rate_hz: plan.rate,
            deadline_us: plan.deadline_ns as f64 / 1e3,
            wake,
            instance: self.unique("loop"),
            liveness_s: LIVENESS_S,
            cpus: plan.cpus,
            out: dir.clone(),
            no_plots: true,
            // The same real-time setup as the floors: the priority (0 is
            // the normal scheduler) and the CPU latency request, or none.
            priority: plan.priority.unwrap_or(0),
            cpu_latency_us: plan.cpu_latency_us,
            null_law,
        };
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let log = dir.join("stderr.log");
        let mut kid = Children(vec![spawn_logged(&run, &log)?]);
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

/// What machine this is, for the report.
pub fn machine() -> Value {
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

/// Starts the load beside the loops, one process per CPU of the plan.
pub fn start_load(plan: &Plan, root: &Path) -> Result<Children> {
    let mut kids = Children(Vec::new());
    let mut cpus = plan.cpus.to_vec();
    cpus.dedup();
    for cpu in cpus {
        let mut load = plan.peer(PeerRole::Load, cpu, "load", WakeStrategy::Event, root);
        // The load runs at normal priority beside the loops, and asks
        // for no CPU latency.
        load.priority = None;
        load.cpu_latency_us = None;
        kids.0.push(spawn_quiet(&load)?);
    }
    Ok(kids)
}
