//! The application side of the two processes: run one loop
//! (`flexloop-node`), say what happened, and write its files. Shared by
//! the process binaries (`flexloop-plant`, `flexloop-controller`) and by
//! `flexloop plant` / `flexloop controller`, which the launcher starts.

use crate::record_stream::RecordStream;
use crate::results::{latency_map, rt_json, write_hgrms, write_json};
use crate::scenario::Scenario;
use anyhow::{Context, Result, bail};
use flexloop_node::safety::Transition;
use flexloop_node::{ControllerEnd, LoopSettings, RunConfig};
use std::path::Path;

/// Removes what processes killed on this machine left in iceoryx2's
/// shared memory and /tmp, and says so as `who`; a failure here (another
/// process may be cleaning the same node) is only a warning.
pub fn clean_stale(who: &str) {
    match flexloop_ipc::cleanup_stale_nodes() {
        Ok(0) => {}
        Ok(n) => eprintln!(
            "{who}: cleaned up the resources of {n} dead process(es) left by an earlier run"
        ),
        // The ports' creation says it, as the one error of the process.
        Err(flexloop_ipc::IpcError::RuntimeDir { .. }) => {}
        Err(e) => eprintln!("{who}: warning: {e}"),
    }
}

/// `settings` with the run's configuration to announce to the recorder
/// (what a report from the recording alone needs: the case, rate, timing,
/// meshes).
fn announcing(
    scenario: &Scenario,
    cfg: &RunConfig,
    settings: &LoopSettings,
    role: &str,
) -> LoopSettings {
    let config = serde_json::json!({
        "role": role,
        "case": scenario.name,
        "description": scenario.description,
        "rate_hz": scenario.rate_hz,
        "duration_s": scenario.duration_s,
        "period_s": cfg.period,
        "cycles": cfg.cycles,
        "plant_elements": cfg.plant_elements,
        "controller_elements": cfg.controller_elements,
        "lockstep": settings.lockstep,
        "deadline_us": settings.deadline_ns as f64 / 1e3,
        "wake": settings.wake.to_string(),
        "instance": settings.instance,
        "provenance": crate::provenance::json(),
        // Whole, overrides applied: the recorder draws the arm from it.
        "scenario": scenario,
    });
    LoopSettings {
        announce: config.to_string(),
        ..settings.clone()
    }
}

/// The plant emulator process (`flexloop-plant`, or `flexloop plant`):
/// runs its loop, says what happened, writes plant.json, trajectory.csv,
/// its .hgrm files and (with `plots`) the tracking figures into `dir`.
pub fn plant(
    scenario: &Scenario,
    cfg: &RunConfig,
    settings: &LoopSettings,
    dir: &Path,
    plots: bool,
) -> Result<()> {
    let started = std::time::Instant::now();
    flexloop_ipc::quiet_iceoryx2_logs();
    flexloop_rt::install_stop_handler();
    clean_stale("flexloop-plant");
    let settings = &announcing(scenario, cfg, settings, "plant");
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // The records stream to trajectory.csv (and cycles.csv) as the run
    // goes, on a thread of their own; the loop keeps none.
    let stream = RecordStream::of_loops_in(dir, scenario.cycle_s(), plots)?;
    flexloop_rt::one_malloc_arena();
    let (mut sink, writer) = crate::record_writer::start(stream, settings.lockstep)?;
    let mark = crate::results::CpuMark::loop_starts(started);
    let out = flexloop_node::run_plant(cfg, settings, &mut sink);
    let cpu = crate::results::cpu_json(&mark);
    let written = writer.finish(sink);
    let out = out?;
    let (streamed, records_lost) = written?;
    for w in out.rt.warnings() {
        eprintln!("flexloop-plant: warning: {w}");
    }
    for e in &out.events {
        let what = match e.kind {
            Transition::SafeMode => {
                "no acceptable torque for too long: safe mode (the plant holds the arm)"
            }
            Transition::Resume => "a controller answered: taking over from safe mode",
            Transition::Resumed => "the controller's torque is fully slewed in: normal control",
        };
        eprintln!(
            "flexloop-plant: period {} (t = {:.3} s): {what}",
            e.cycle, e.t
        );
    }
    if out.stopped_early {
        eprintln!(
            "flexloop-plant: stopped by a signal after {} periods; writing what was recorded",
            out.periods
        );
    }
    if let Some(e) = &streamed.file_error {
        eprintln!("flexloop-plant: warning: {e}; the run went on, its measures are whole");
    }
    if records_lost > 0 {
        eprintln!(
            "flexloop-plant: warning: {records_lost} records did not reach trajectory.csv (its writer fell behind)"
        );
    }
    write_hgrms(dir, &out.histograms)?;
    let latency = latency_map(&out.histograms);
    let report = serde_json::json!({
        "case": scenario.name,
        "rate_hz": scenario.rate_hz,
        "duration_s": scenario.duration_s,
        "cycles": out.periods,
        "lockstep": settings.lockstep,
        "deadline_us": settings.deadline_ns as f64 / 1e3,
        "wake": settings.wake.to_string(),
        "stopped_early": out.stopped_early,
        "deadline_misses": out.counters.deadline_misses,
        "stale_samples": out.counters.stale_samples,
        "skipped_periods": out.skipped_periods,
        "safe_mode_entries": out.counters.guard.safe_mode_entries,
        "counters": out.counters,
        "events": out.events,
        "errors": streamed.errors,
        "repeat": streamed.cycles,
        "latency_windows": streamed.windows,
        "trajectory_rows_lost": records_lost,
        "file_error": streamed.file_error,
        "latency_us": latency,
        "allocations_in_loop": out.allocations.total,
        "allocations": out.allocations,
        "rt": rt_json(&out.rt),
        "wait": crate::results::wait_json(settings.wake, &out.wait),
        "release_lead": out.release_lead.as_ref().map(crate::results::lead_json),
        "cpu": cpu,
        "memory": crate::results::memory_json(),
    });
    write_json(&dir.join("plant.json"), &report)?;
    if plots && !streamed.figure_records.is_empty() {
        let title = format!(
            "{} ({}, two processes)",
            scenario.name, scenario.description
        );
        crate::plots::tracking_figures(&streamed.figure_records, &title, dir)?;
        if streamed.window_rows.len() > 1 {
            crate::plots::latency_over_time_figure(&streamed.window_rows, &title, dir)?;
        }
    }
    Ok(())
}

/// The controller process (`flexloop-controller`, or `flexloop
/// controller`): runs its loop, writes controller.json and its .hgrm
/// files into `dir`; an error if the plant went away.
pub fn controller(
    scenario: &Scenario,
    cfg: &RunConfig,
    settings: &LoopSettings,
    dir: &Path,
) -> Result<()> {
    let started = std::time::Instant::now();
    flexloop_ipc::quiet_iceoryx2_logs();
    flexloop_rt::install_stop_handler();
    clean_stale("flexloop-controller");
    let settings = &announcing(scenario, cfg, settings, "controller");
    let mark = crate::results::CpuMark::loop_starts(started);
    let out = flexloop_node::run_controller(cfg, settings)?;
    let cpu = crate::results::cpu_json(&mark);
    for w in out.rt.warnings() {
        eprintln!("flexloop-controller: warning: {w}");
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    write_hgrms(dir, &out.histograms)?;
    let latency = latency_map(&out.histograms);
    let report = serde_json::json!({
        "cycles": out.counters.answered,
        "ended": out.ended,
        "counters": out.counters,
        "latency_us": latency,
        "allocations_in_loop": out.allocations.total,
        "allocations": out.allocations,
        "rt": rt_json(&out.rt),
        "wait": crate::results::wait_json(settings.wake, &out.wait),
        "cpu": cpu,
        "memory": crate::results::memory_json(),
    });
    write_json(&dir.join("controller.json"), &report)?;
    match out.ended {
        ControllerEnd::Finished => Ok(()),
        ControllerEnd::Stopped => {
            eprintln!(
                "flexloop-controller: stopped by a signal after {} answers; wrote what was recorded",
                out.counters.answered
            );
            Ok(())
        }
        ControllerEnd::PlantGone => bail!(
            "the plant is gone: no state on instance `{}` for {:.1} s (last: {}); wrote what was recorded to {}",
            settings.instance,
            settings.liveness_ns as f64 / 1e9,
            match out.counters.last_state {
                Some((_, k, t)) => format!("period {k}, t = {t:.3} s"),
                None => "none ever came".into(),
            },
            dir.display()
        ),
    }
}
