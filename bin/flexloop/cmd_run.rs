//! `flexloop run`: the main job. Starts the controller and the plant
//! emulator as two processes with the same settings, waits for both, and
//! prints one summary: the Table 2 quantities of the run and the latency
//! of every stage, with summary.json, .hgrm files, trajectory.csv and
//! figures in the output directory.

use crate::cli::RunArgs;
use anyhow::{Context, Result, bail};
use serde_json::Value;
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

/// The child's JSON report, if it wrote one this run.
fn report(dir: &Path, name: &str) -> Option<Value> {
    flexloop::results::read_json(&dir.join(name)).ok()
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
    let summary = flexloop::summary::merge(
        &plant_json,
        &controller_json,
        args.run.lockstep,
        plant_status,
        controller_status,
    );
    flexloop::results::write_json(&dir.join("summary.json"), &summary)?;
    if !args.no_plots {
        let title = format!("{}, {} Hz", scenario.name, scenario.rate_hz);
        flexloop::summary::latency_chart(&summary, &title, dir)?;
    }
    flexloop::summary::print(&summary);
    println!("results in {}", dir.display());
    if !plant_status.success() || !controller_status.success() {
        bail!(
            "{}",
            flexloop::summary::failure(&summary, plant_status, controller_status)
        );
    }
    Ok(())
}
