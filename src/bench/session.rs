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

use super::children::WorkDir;
use super::cyclictest;
use super::plan::{BenchOptions, Plan};
use super::report::{self, Kind, Section};
use super::runner::{Runner, machine, start_load};
use crate::results::write_json;
use anyhow::{Context, Result};
use serde_json::{Value, json};
use std::io::IsTerminal;
use std::path::Path;

/// Runs the bench (or the scaling study) as `a` asks and prints or
/// writes its report.
pub fn run(a: &BenchOptions) -> Result<()> {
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
    // Each strategy's loops right after a timer floor of their own: on a
    // shared machine the background changes within a minute, and each
    // loop is compared with the floor measured closest to it.
    let mut sections = Vec::new();
    let mut notes: Vec<String> = Vec::new();
    for &w in &plan.wakes {
        let tag = w.to_string().replace(':', "-");
        let mut timer = runner.timer(&plan, &format!("timer-floor-{tag}"))?;
        timer.wake = Some(w.to_string());
        sections.push(timer);
        // cyclictest right after the timer floor, with its settings.
        runner.say("cyclictest");
        match cyclictest::run(
            &plan,
            &work.path,
            &format!("cyclictest-{tag}"),
            Some(w.to_string()),
        )? {
            cyclictest::Outcome::Row(s) => {
                if !notes.iter().any(|n| n == cyclictest::BUCKETS_NOTE) {
                    notes.push(cyclictest::BUCKETS_NOTE.into());
                }
                sections.push(s);
            }
            cyclictest::Outcome::Missing(line) => {
                if !notes.contains(&line) {
                    notes.push(line);
                }
            }
        }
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
    let floors = report::floor_choices(&sections);
    let out = json!({
        "command": format!("flexloop {}", command.join(" ")),
        "machine": machine(),
        "settings": plan.settings_json(a.load),
        "sections": sections,
        "wake_up_floors": floors,
        "notes": notes,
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
    for n in &notes {
        println!("{n}");
    }
    print!("{}", report::floor_lines(&floors));
    println!();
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
