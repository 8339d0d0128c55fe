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

pub fn run(args: &RunArgs) -> Result<()> {
    let (scenario, cfg) = args.run.run_config()?;
    args.run.settings(cfg.period, 0)?;
    flexloop_ipc::quiet_iceoryx2_logs();
    // Leftovers of a killed run: clean them, but a failure here (another
    // process may be cleaning the same node) must not stop this run.
    match flexloop_ipc::cleanup_stale_nodes() {
        Ok(0) => {}
        Ok(n) => eprintln!(
            "flexloop: cleaned up the resources of {n} dead process(es) left by an earlier run"
        ),
        Err(e) => eprintln!("flexloop: warning: {e}"),
    }
    let mut words = args.run.to_args();
    if args.no_plots {
        words.push("--no-plots".into());
    }
    // Ctrl-C (or SIGTERM) stops both children at a period boundary; they
    // write what they recorded and this prints the summary of that.
    flexloop_rt::install_stop_handler();
    let mut controller = spawn("controller", &words)?;
    let mut plant = spawn("plant", &words)?;
    let started = Instant::now();
    let mut forwarded = false;
    let tty = std::io::stderr().is_terminal();
    let (plant_status, controller_status) = loop {
        if flexloop_rt::stop_requested() && !forwarded {
            // A SIGTERM sent to us alone: pass it on (a terminal's Ctrl-C
            // reaches the children directly).
            for child in [&plant, &controller] {
                // SAFETY: kill with a child's pid and SIGTERM.
                #[allow(unsafe_code)]
                unsafe {
                    libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
                }
            }
            forwarded = true;
        }
        if let Some(p) = plant.try_wait()? {
            // The controller ends after the last period; give it a moment.
            let deadline = Instant::now() + Duration::from_secs_f64(args.run.liveness_s + 1.0);
            let c = loop {
                if let Some(c) = controller.try_wait()? {
                    break c;
                }
                if Instant::now() > deadline {
                    let _ = controller.kill();
                    break controller.wait()?;
                }
                std::thread::sleep(Duration::from_millis(10));
            };
            break (p, c);
        }
        if let Some(c) = controller.try_wait()?
            && !c.success()
        {
            let _ = plant.kill();
            break (plant.wait()?, c);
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
    if !plant_status.success() || !controller_status.success() {
        bail!(
            "the run failed: plant {plant_status}, controller {controller_status} (their messages are above)"
        );
    }
    let dir = &args.run.out;
    let plant_json = read_json(&dir.join("plant.json"))?;
    let controller_json = read_json(&dir.join("controller.json"))?;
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
        "safe_mode_entries": 0,
        "stopped_early": plant_json["stopped_early"],
        "errors": plant_json["errors"],
        "latency_us": latency,
        "allocations_in_loop": {
            "plant": plant_json["allocations_in_loop"],
            "controller": controller_json["allocations_in_loop"],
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
    println!("\ntracking (Table 2 quantities)");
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
