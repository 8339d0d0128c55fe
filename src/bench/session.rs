//! `flexloop bench`: flexloop's loop against the floors under it, in one
//! invocation and on the same CPUs. Every loop runs in processes of its
//! own, started from this executable: `flexloop bench-peer timer` (the bare
//! timer), `bench-peer iox-ping`/`iox-pong` and `uds-ping`/`uds-pong` (the
//! raw ping-pongs), `flexloop run` (the plant and controller, with the real
//! law and with `--null-law`), and `bench-peer load` for `--load`. Each
//! writes its histograms and a JSON summary into a directory of its own;
//! this reads them back and prints the tables, ratios and targets (or
//! JSON), and with `out` keeps the files and draws every percentile curve
//! on one chart.

use super::cyclictest;
use super::interleave;
use super::plan::{BenchOptions, Plan};
use super::report::{self, Kind, Section};
use super::runner::{Runner, machine, start_load};
use crate::results::write_json;
use anyhow::{Context, Result};
use flexloop_ipc::WakeStrategy;
use serde_json::{Value, json};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Runs the bench (or the scaling study) as `a` asks and prints or
/// writes its report.
pub fn run(a: &BenchOptions) -> Result<()> {
    let plan = Plan::new(a).map_err(crate::BadInput::wrap)?;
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
        let scaling = super::scaling::run(&plan, &mut runner)?;
        drop(load);
        let report = json!({
            "command": format!("flexloop {}", command.join(" ")),
            "machine": machine(),
            "settings": plan.settings_json(a.load),
            "scaling": scaling,
        });
        if a.out.is_some() {
            write_json(&work.path.join("scaling.json"), &report)?;
            super::scaling::plot(&scaling, &work.path)?;
        }
        if a.json {
            println!("{}", serde_json::to_string_pretty(&report)?);
        } else {
            super::scaling::print(&report);
        }
        return Ok(());
    }
    // Every floor and loop in slices, round robin (each round: every
    // wake-up strategy, each of its floors and loops for a slice): on a
    // shared machine the background changes within a minute, and so all
    // of them see the same minutes. Each kind's slices are merged.
    let slice = plan.slice();
    let kinds = [
        Kind::TimerFloor,
        Kind::Cyclictest,
        Kind::Iceoryx2,
        Kind::Uds,
        Kind::Flexloop,
        Kind::FlexloopNullLaw,
    ];
    let mut notes: Vec<String> = Vec::new();
    let mut cyclictest_off = false;
    let mut slices: Vec<(Kind, WakeStrategy, Vec<Section>)> = Vec::new();
    let started = std::time::Instant::now();
    for round in 0..plan.rounds {
        if plan.rounds > 1 {
            runner.say(&format!("round {}/{}", round + 1, plan.rounds));
        }
        for &w in &plan.wakes {
            let tag = w.to_string().replace(':', "-");
            for kind in kinds {
                let sub = if plan.rounds > 1 {
                    format!("slices/{round}/{}-{tag}", interleave::tag(kind))
                } else {
                    format!("slices/{}-{tag}", interleave::tag(kind))
                };
                let steal_before = flexloop_rt::steal_s();
                let mut sec = match kind {
                    Kind::TimerFloor => {
                        let mut t = runner.timer(&slice, &sub)?;
                        t.wake = Some(w.to_string());
                        t
                    }
                    Kind::Cyclictest => {
                        if cyclictest_off {
                            continue;
                        }
                        runner.say("cyclictest");
                        match cyclictest::run(&slice, &work.path, &sub, Some(w))? {
                            cyclictest::Outcome::Row(s) => s,
                            cyclictest::Outcome::Missing(line) => {
                                // Not installed, or failed in a later
                                // slice: no row at all, rather than one of
                                // fewer slices than the others.
                                notes.push(line);
                                cyclictest_off = true;
                                slices.retain(|s| s.0 != Kind::Cyclictest);
                                continue;
                            }
                        }
                    }
                    Kind::Iceoryx2 | Kind::Uds => runner.pingpong(&slice, kind, w, &sub)?,
                    Kind::Flexloop | Kind::FlexloopNullLaw => {
                        runner.flexloop(&slice, w, kind == Kind::FlexloopNullLaw, None, &sub)?
                    }
                };
                sec.steal_ms = flexloop_rt::steal_since_ms(&steal_before).iter().sum();
                match slices.iter_mut().find(|s| s.0 == kind && s.1 == w) {
                    Some(s) => s.2.push(sec),
                    None => slices.push((kind, w, vec![sec])),
                }
            }
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    if slices.iter().any(|s| s.0 == Kind::Cyclictest) {
        notes.push(cyclictest::BUCKETS_NOTE.into());
    }
    let mut sections = Vec::new();
    for &w in &plan.wakes {
        let tag = w.to_string().replace(':', "-");
        for kind in kinds {
            if let Some((_, _, s)) = slices.iter().find(|s| s.0 == kind && s.1 == w) {
                let sub = format!("{}-{tag}", interleave::tag(kind));
                sections.push(interleave::merge(&work.path, s, &sub)?);
            }
        }
    }
    drop(load);
    let ratios = report::ratios(&sections);
    let mut targets = report::targets(&sections);
    // The misses again, over the rounds the hypervisor left alone: on a
    // VM a pause stops every process, and its bursts are too big for the
    // square-root rule (docs/realtime.md, "What the hypervisor takes").
    for &w in &plan.wakes {
        let of = |k: Kind| {
            slices
                .iter()
                .find(|s| s.0 == k && s.1 == w)
                .map(|s| &s.2[..])
        };
        if let (Some(l), Some(f)) = (of(Kind::Flexloop), of(Kind::Cyclictest)) {
            let cpu_ms = slice.cycles as f64 * slice.period_ns as f64 / 1e6 * ncpus() as f64;
            targets.extend(report::quiet_miss_target(l, f, cpu_ms));
        }
    }
    let floors = report::floor_choices(&sections);
    let out = json!({
        "command": format!("flexloop {}", command.join(" ")),
        "machine": machine(),
        "settings": plan.settings_json(a.load),
        "sections": sections,
        "wake_up_floors": floors,
        "notes": notes,
        "measured_s": wall_s,
        "ratios": ratios,
        "targets": targets,
    });
    if a.out.is_some() {
        write_json(&work.path.join("bench.json"), &out)?;
        percentile_plot(&sections, &plan, a.load, &work.path)?;
    }
    if a.json {
        for n in &notes {
            eprintln!("flexloop bench: {n}");
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "flexloop bench: {} Hz, {} s per loop ({} periods{}), deadline {} µs, payload {}/{} B, CPUs {},{}, {}{}; {:.0} s measuring",
        plan.rate,
        plan.duration,
        plan.cycles,
        if plan.rounds > 1 {
            format!(" in {} interleaved slices of {}", plan.rounds, slice.cycles)
        } else {
            String::new()
        },
        plan.deadline_ns as f64 / 1e3,
        plan.ping_bytes,
        plan.pong_bytes,
        plan.cpus[0],
        plan.cpus[1],
        plan.priority
            .map_or("normal scheduling".into(), |p| format!("SCHED_FIFO {p}")),
        if a.load { ", with load" } else { "" },
        wall_s,
    );
    if let Some(s) = sections[0].rt.get("scheduler").and_then(Value::as_str)
        && s.starts_with("REFUSED")
    {
        println!("real-time setup: {s}");
    }
    println!("\n{}", report::latency_table(&sections));
    for n in &notes {
        println!("{n}");
    }
    print!("{}", report::floor_lines(&floors));
    println!();
    let spread = report::spread_table(&sections);
    if !spread.is_empty() {
        println!("{spread}");
    }
    println!("{}", report::ratio_table(&ratios));
    println!("{}", report::steal_table(&sections));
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
                crate::plots::hgrm_points(&text),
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
    crate::plots::latency_figure(&curves, &title, root).map(|_| ())
}

/// The work directory: `--out`, or a temporary one removed at the end.
pub struct WorkDir {
    /// Where the loops write.
    pub path: PathBuf,
    keep: bool,
}

impl WorkDir {
    /// `out` kept, or a fresh temporary directory.
    pub fn new(out: Option<&Path>) -> Result<Self> {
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

/// The machine's CPUs (1 where not known).
fn ncpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
