//! `flexloop run`: the main job. Starts the controller and the plant
//! emulator as two processes with the same settings, waits for both, and
//! prints one summary: the Table 2 quantities of the run and the latency
//! of every stage, with summary.json, .hgrm files, trajectory.csv and
//! figures in the output directory.

use crate::cli::RunArgs;
use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use std::io::IsTerminal;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Starts this executable again as `flexloop <role> ...`: the same build,
/// so the processes always agree on the sample layout.
fn spawn(role: &str, args: &[String]) -> Result<Child> {
    let exe = std::env::current_exe().context("cannot locate this executable")?;
    Command::new(exe)
        .arg(role)
        .args(args)
        .stdin(Stdio::null())
        .spawn()
        .with_context(|| format!("cannot start the {role} process"))
}

fn read_json(path: &Path) -> Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not valid JSON", path.display()))
}

/// The child's JSON report, if it wrote one this run.
fn report(dir: &Path, name: &str) -> Option<Value> {
    read_json(&dir.join(name)).ok()
}

fn check_inject(flag: &str, spec: &Option<String>) -> Result<()> {
    if let Some(s) = spec {
        s.parse::<flexloop_node::inject::FaultSpec>()
            .map_err(|e| flexloop::BadInput::wrap(e.context(flag.to_string())))?;
    }
    Ok(())
}

pub fn run(args: &RunArgs) -> Result<()> {
    let (scenario, cfg) = args.run.run_config()?;
    args.run.settings(cfg.period, 0)?;
    if args.run.inject.is_some() {
        return Err(flexloop::BadInput::wrap(anyhow::anyhow!(
            "`flexloop run` takes --inject-plant or --inject-controller, not --inject"
        )));
    }
    check_inject("--inject-plant", &args.inject_plant)?;
    check_inject("--inject-controller", &args.inject_controller)?;
    flexloop_ipc::quiet_iceoryx2_logs();
    // Leftovers of a killed run.
    flexloop::process::clean_stale("flexloop");
    let dir = &args.run.out;
    // A report left by an earlier run must not pass for this run's.
    for name in ["plant.json", "controller.json", "summary.json"] {
        let _ = std::fs::remove_file(dir.join(name));
    }
    let mut words = args.run.to_args();
    if args.no_plots {
        words.push("--no-plots".into());
    }
    let with = |spec: &Option<String>| {
        let mut w = words.clone();
        if let Some(s) = spec {
            w.extend(["--inject".into(), s.clone()]);
        }
        w
    };
    // Ctrl-C (or SIGTERM) stops both children at a period boundary; they
    // write what they recorded and this prints the summary of that.
    flexloop_rt::install_stop_handler();
    let mut controller = spawn("controller", &with(&args.inject_controller))?;
    let mut plant = spawn("plant", &with(&args.inject_plant))?;
    let started = Instant::now();
    let mut forwarded = false;
    let tty = std::io::stderr().is_terminal();
    let mut controller_status = None;
    let plant_status = loop {
        if flexloop_rt::stop_requested() && !forwarded {
            // A SIGTERM sent to us alone: pass it on (a terminal's Ctrl-C
            // reaches the children directly).
            let children = [
                Some(&plant),
                controller_status.is_none().then_some(&controller),
            ];
            for child in children.into_iter().flatten() {
                // SAFETY: kill with a child's pid and SIGTERM.
                #[allow(unsafe_code)]
                unsafe {
                    libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
                }
            }
            forwarded = true;
        }
        if let Some(p) = plant.try_wait()? {
            break p;
        }
        if controller_status.is_none()
            && let Some(c) = controller.try_wait()?
        {
            if !c.success() {
                // The plant's watchdog holds the arm; let it run on.
                if tty {
                    eprintln!();
                }
                eprintln!(
                    "flexloop: the controller ended ({c}) after {:.1} s; the plant holds the arm in safe mode and runs on",
                    started.elapsed().as_secs_f64()
                );
            }
            controller_status = Some(c);
        }
        if tty {
            eprint!(
                "\rrunning {}: {:.1} / {:.1} s",
                scenario.name,
                started.elapsed().as_secs_f64(),
                scenario.duration_s
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    if tty {
        eprintln!();
    }
    let controller_status = match controller_status {
        Some(c) => c,
        None => {
            // The controller ends after the last period, or, if the plant
            // died, once its watchdog gives up; give it that long.
            let deadline = Instant::now() + Duration::from_secs_f64(args.run.liveness_s + 2.0);
            loop {
                if let Some(c) = controller.try_wait()? {
                    break c;
                }
                if Instant::now() > deadline {
                    let _ = controller.kill();
                    break controller.wait()?;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    };
    let plant_json = report(dir, "plant.json");
    let controller_json = report(dir, "controller.json");
    let Some(plant_json) = plant_json else {
        let seen = controller_json
            .as_ref()
            .and_then(|c| c["counters"]["last_state"].as_array().cloned())
            .map_or("nothing".to_string(), |l| {
                format!("period {} at t = {} s", l[1], l[2])
            });
        bail!(
            "the plant ended ({plant_status}) without writing its results; the controller ({controller_status}) last saw {seen}"
        );
    };
    let controller_json = controller_json.unwrap_or(Value::Null);
    let mut latency = plant_json["latency_us"]
        .as_object()
        .cloned()
        .unwrap_or_default();
    if let Some(c) = controller_json["latency_us"].as_object() {
        latency.extend(c.clone());
    }
    let summary = json!({
        "case": plant_json["case"],
        "mode": if args.run.lockstep { "lockstep" } else { "real-time" },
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
    });
    flexloop::results::write_json(&dir.join("summary.json"), &summary)?;
    if !args.no_plots {
        // Every histogram's percentile curve on one chart.
        let mut curves = Vec::new();
        for name in latency.keys() {
            let path = dir.join(format!("{name}.hgrm"));
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            curves.push((name.clone(), flexloop::plots::hgrm_points(&text)));
        }
        let title = format!("{}, {} Hz", scenario.name, scenario.rate_hz);
        flexloop::plots::latency_figure(&curves, &title, dir)?;
    }
    print_summary(&summary);
    println!("results in {}", dir.display());
    if !plant_status.success() || !controller_status.success() {
        let first = |kind: &str| {
            summary["events"]
                .as_array()
                .and_then(|e| e.iter().find(|e| e["kind"] == kind))
                .map(|e| format!("period {} (t = {} s)", e["cycle"], e["t"]))
        };
        let seen = match (first("safe_mode"), first("resume")) {
            (Some(stop), Some(back)) => {
                format!(
                    "the plant went to safe mode at {stop} and a controller took over at {back}"
                )
            }
            (Some(stop), None) => {
                format!("the plant went to safe mode at {stop} and held the arm to the end")
            }
            _ => format!(
                "the plant last accepted a torque for period {}",
                plant_json["counters"]["last_accepted_cycle"]
            ),
        };
        bail!(
            "the run had a failure: plant {plant_status}, controller {controller_status}; {seen} (messages above; results written)"
        );
    }
    Ok(())
}

fn print_summary(s: &Value) {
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
    match serde_json::from_value::<flexloop::results::TrackingErrors>(s["errors"].clone()) {
        Ok(e) => crate::cmd_sim::print_errors(&e),
        Err(e) => println!("(no tracking errors in the summary: {e})"),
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
