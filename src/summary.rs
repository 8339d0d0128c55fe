//! The summary of a two-process run: the plant's and the controller's
//! reports merged into summary.json, the latency chart of every
//! histogram, and the tables `flexloop run` prints; and the summary.json
//! of an offline run ([`offline`]), which `flexloop sim` and the Python
//! package share.

use crate::record_stream::Streamed;
use crate::results::{PeakFinal, TrackingErrors};
use crate::scenario::Scenario;
use crate::sim::SimStats;
use anyhow::{Context, Result};
use serde_json::{Value, json};
use std::path::Path;
use std::process::ExitStatus;

/// summary.json of an offline run of `s` (`flexloop sim`, `flexloop
/// table2`'s cases, Python's `simulate_with_summary`): the scenario, the
/// meshes, the plant's guard, the controller's figures and the tracking
/// errors.
pub fn offline(s: &Scenario, out: &SimStats, records: &Streamed) -> Value {
    json!({
        "case": s.name,
        "description": s.description,
        "mode": "offline",
        "elements_per_link": s.elements,
        "plant_elements": s.meshes().0,
        "controller_elements": s.meshes().1,
        "plant_integrator": s.plant.integrator,
        "rate_hz": s.rate_hz,
        "duration_s": s.duration_s,
        "cycles": out.periods,
        "plant_substeps": out.substeps,
        "plant_omega_max_rad_s": out.omega_max,
        // The plant's guard, as in a run's plant.json: the offline run is
        // the plant process's period, guard included.
        "safe_mode_entries": out.guard.safe_mode_entries,
        "guard": out.guard,
        "controller": {
            "mass_scale": s.controller.mass_scale,
            "stiffness_scale": s.controller.stiffness_scale,
            "robust": s.robust.enabled,
            "robust_layer": if s.robust.enabled { s.robust.layer.name() } else { "none" },
            "phi_max_rad_s2": out.phi_max,
            "boundary_layer_width": out.layer_width,
            "delta_u_max_rad_s2": out.delta_u_max,
            "step_flags": out.flags,
        },
        "errors": records.errors,
        "repeat": records.cycles,
        "provenance": crate::provenance::json(),
        "scenario": s,
    })
}

/// [`offline`] of a run whose records were kept (Python's
/// `simulate_with_summary`): the records through the same stream as a
/// run's files, none written.
pub fn offline_kept(s: &Scenario, out: &crate::sim::SimOutput) -> Result<Value> {
    let opts = crate::record_stream::StreamOptions {
        cycle: s.cycle_s().map(|c| (c, None)),
        ..Default::default()
    };
    let mut stream = crate::record_stream::RecordStream::new(&opts)?;
    for r in &out.samples {
        stream.push(r)?;
    }
    Ok(offline(s, &out.stats, &stream.finish()?))
}

/// summary.json from the two reports (`controller` is `Null` if the
/// controller wrote none) and the exit statuses.
pub fn merge(
    plant_json: &Value,
    controller_json: &Value,
    lockstep: bool,
    plant_status: ExitStatus,
    controller_status: ExitStatus,
) -> Value {
    let mut latency = plant_json["latency_us"]
        .as_object()
        .cloned()
        .unwrap_or_default();
    if let Some(c) = controller_json["latency_us"].as_object() {
        latency.extend(c.clone());
    }
    json!({
        "case": plant_json["case"],
        "mode": if lockstep { "lockstep" } else { "real-time" },
        "rate_hz": plant_json["rate_hz"],
        "duration_s": plant_json["duration_s"],
        "cycles": plant_json["cycles"],
        "deadline_us": plant_json["deadline_us"],
        "wake": plant_json["wake"],
        "deadline_misses": plant_json["deadline_misses"],
        "stale_samples": plant_json["stale_samples"],
        "skipped_periods": plant_json["skipped_periods"],
        "safe_mode_entries": plant_json["safe_mode_entries"],
        "stopped_early": plant_json["stopped_early"],
        "exit": {
            "plant": plant_status.to_string(),
            "controller": controller_status.to_string(),
        },
        "counters": {
            "plant": plant_json["counters"],
            "controller": controller_json["counters"],
        },
        "events": plant_json["events"],
        "errors": plant_json["errors"],
        "repeat": plant_json["repeat"],
        "latency_windows": plant_json["latency_windows"],
        "file_error": plant_json["file_error"],
        "latency_us": latency,
        "allocations_in_loop": {
            "plant": plant_json["allocations_in_loop"],
            "controller": controller_json["allocations_in_loop"],
        },
        "allocations": {
            "plant": plant_json["allocations"],
            "controller": controller_json["allocations"],
        },
        "rt": {"plant": plant_json["rt"], "controller": controller_json["rt"]},
        "memory": {"plant": plant_json["memory"], "controller": controller_json["memory"]},
        "cpu": {"plant": plant_json["cpu"], "controller": controller_json["cpu"]},
        "wait": {"plant": plant_json["wait"], "controller": controller_json["wait"]},
        "release_lead": plant_json["release_lead"],
        "provenance": crate::provenance::json(),
    })
}

/// Every histogram of `summary` (its .hgrm file in `dir`) as one chart of
/// percentile curves.
pub fn latency_chart(summary: &Value, title: &str, dir: &Path) -> Result<()> {
    let mut curves = Vec::new();
    for name in summary["latency_us"]
        .as_object()
        .into_iter()
        .flatten()
        .map(|(k, _)| k)
    {
        let path = dir.join(format!("{name}.hgrm"));
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        curves.push((name.clone(), crate::plots::hgrm_points(&text)));
    }
    crate::plots::latency_figure(&curves, title, dir).map(|_| ())
}

/// What went wrong in a run that did not end well, in one sentence: who
/// stopped, and what the plant did about it.
pub fn failure(summary: &Value, plant_status: ExitStatus, controller_status: ExitStatus) -> String {
    let first = |kind: &str| {
        summary["events"]
            .as_array()
            .and_then(|e| e.iter().find(|e| e["kind"] == kind))
            .map(|e| format!("period {} (t = {} s)", e["cycle"], e["t"]))
    };
    let seen = match (first("safe_mode"), first("resume")) {
        (Some(stop), Some(back)) => {
            format!("the plant went to safe mode at {stop} and a controller took over at {back}")
        }
        (Some(stop), None) => {
            format!("the plant went to safe mode at {stop} and held the arm to the end")
        }
        _ => format!(
            "the plant last accepted a torque for period {}",
            summary["counters"]["plant"]["last_accepted_cycle"]
        ),
    };
    format!(
        "the run had a failure: plant {plant_status}, controller {controller_status}; {seen} (messages above; results written)"
    )
}

/// The Table 2 quantities of one run, peak and final per axis.
pub fn print_errors(e: &TrackingErrors) {
    println!(
        "{:<26} {:>30} {:>30}",
        "", "peak (1, 2, 3 / x, y, z)", "final"
    );
    let row = |name: &str, p: &PeakFinal, prec: usize| {
        let f = |v: &[f64; 3]| format!("{:>9.prec$} {:>9.prec$} {:>9.prec$}", v[0], v[1], v[2]);
        println!("{name:<26} {:>30} {:>30}", f(&p.peak), f(&p.r#final));
    };
    row("joint pos. error (deg)", &e.joint_pos_deg, 3);
    row("joint vel. error (deg/s)", &e.joint_vel_deg_s, 3);
    row("tip pos. error (m)", &e.tip_pos_m, 4);
    row("tip vel. error (m/s)", &e.tip_vel_m_s, 4);
}

/// Prints a repeated helix's cycles: how many, and the worst of them.
pub fn print_cycles(c: &crate::record_stream::CycleSummary) {
    println!(
        "repeated helix: {} complete cycles of {} s (per cycle: cycles.csv)",
        c.complete, c.length_s
    );
    if let Some(w) = &c.worst {
        println!("the worst cycle's measures, each on its own:");
        print_errors(w);
    }
}

/// Prints a long run's windows: the one with the most misses, the one
/// with the slowest round trip, the last.
pub fn print_windows(w: &crate::record_stream::WindowSummary) {
    println!(
        "\nby window of {} s ({} windows; each in latency_windows.csv):",
        w.length_s, w.windows
    );
    let rows = [
        ("most misses", w.most_misses),
        ("slowest round trip", w.worst_round_trip_p99),
        ("last", w.last),
    ];
    for (what, row) in rows {
        if let Some(r) = row {
            println!(
                "{what:<20} window {:>5} (t = {:>9.1} s): misses {:>5} of {:>6}, round trip p50 {:>7.1} p99 {:>7.1} max {:>8.1} µs, wake-up p99 {:>7.1} µs",
                r.window,
                r.t_start,
                r.misses,
                r.periods,
                r.round_trip_p50_us,
                r.round_trip_p99_us,
                r.round_trip_max_us,
                r.wakeup_p99_us
            );
        }
    }
}

/// One line per loop: its CPU share and how its waits got their
/// samples (for a timed wait, its margin too).
fn print_cpu_and_wait(s: &Value) {
    for who in ["plant", "controller"] {
        let (cpu, w) = (&s["cpu"][who], &s["wait"][who]);
        let Some(cores) = cpu["loop_cores"].as_f64() else {
            continue;
        };
        let mut line = format!(
            "  {who}: loop CPU {:.1} % of a core (process {:.1} %)",
            cores * 100.0,
            cpu["cores"].as_f64().unwrap_or(f64::NAN) * 100.0
        );
        if w["strategy"] == "timed" {
            line += &format!(
                ", timed wait: margin {:.1} µs, on time {}, ready {}, early {}, late {}, learning {}",
                w["margin_us"].as_f64().unwrap_or(f64::NAN),
                w["on_time"],
                w["ready"],
                w["early"],
                w["late"],
                w["unplanned"]
            );
        }
        if who == "plant" && s["release_lead"].is_object() {
            let l = &s["release_lead"];
            line += &format!(
                "; its timer leads by {:.1} µs (on time {}, late {})",
                l["lead_us"].as_f64().unwrap_or(f64::NAN),
                l["early"],
                l["late"]
            );
        }
        println!("{line}");
    }
    // Both processes see the same CPUs; the plant's loop spans the run.
    if let Some(steal) = s["cpu"]["plant"]["steal_ms"].as_array() {
        let ms: Vec<String> = steal
            .iter()
            .enumerate()
            .map(|(n, v)| format!("CPU {n} {} ms", v.as_f64().unwrap_or(f64::NAN)))
            .collect();
        if !ms.is_empty() {
            println!(
                "  stolen by the hypervisor during the loop: {}",
                ms.join(", ")
            );
        }
    }
}

/// Prints the run's tables: counts, tracking errors, latency.
pub fn print(s: &Value) {
    println!(
        "{} ({}), {} cycles at {} Hz, wake-up: {}, deadline {} µs",
        s["case"].as_str().unwrap_or("?"),
        s["mode"].as_str().unwrap_or("?"),
        s["cycles"],
        s["rate_hz"],
        s["wake"].as_str().unwrap_or("?"),
        s["deadline_us"]
    );
    println!(
        "deadline misses {}, stale samples {}, skipped periods {}, allocations in loop: plant {}, controller {}",
        s["deadline_misses"],
        s["stale_samples"],
        s["skipped_periods"],
        s["allocations_in_loop"]["plant"],
        s["allocations_in_loop"]["controller"]
    );
    for who in ["plant", "controller"] {
        // Where a loop allocated, so that it can be found (0 expected).
        if let Some([cycle, section]) = s["allocations"][who]["first"]
            .as_array()
            .map(|v| [&v[0], &v[1]])
        {
            println!("  {who}: first allocation in loop at cycle {cycle}, in {section}");
        }
    }
    print_cpu_and_wait(s);
    let pc = &s["counters"]["plant"];
    println!(
        "safe mode entries {}, resumes {}, torques rejected {}, limited {}, out of order {}, repeated {}",
        s["safe_mode_entries"],
        pc["resumes"],
        pc["rejected_torques"],
        pc["limited_torques"],
        pc["out_of_order_samples"],
        pc["repeated_samples"]
    );
    let stop = s["events"]
        .as_array()
        .and_then(|e| e.iter().find(|e| e["kind"] == "safe_mode"));
    match stop {
        Some(e) => println!(
            "\ntracking (Table 2 quantities; the path was abandoned at t = {:.3} s, safe mode, and the arm held from there)",
            e["t"].as_f64().unwrap_or(f64::NAN)
        ),
        None => println!("\ntracking (Table 2 quantities)"),
    }
    match serde_json::from_value::<TrackingErrors>(s["errors"].clone()) {
        Ok(e) => print_errors(&e),
        Err(e) => println!("(no tracking errors in the summary: {e})"),
    }
    if let Ok(c) = serde_json::from_value::<crate::record_stream::CycleSummary>(s["repeat"].clone())
    {
        print_cycles(&c);
    }
    if let Ok(w) =
        serde_json::from_value::<crate::record_stream::WindowSummary>(s["latency_windows"].clone())
        && w.windows > 1
    {
        print_windows(&w);
    }
    println!(
        "\nlatency (µs)              {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "p50", "p90", "p99", "p99.9", "p99.99", "max", "count"
    );
    if let Some(map) = s["latency_us"].as_object() {
        for (name, v) in map {
            let g = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
            println!(
                "{name:<26}{:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>8}",
                g("p50"),
                g("p90"),
                g("p99"),
                g("p99.9"),
                g("p99.99"),
                g("max"),
                v["count"]
            );
        }
    }
}
