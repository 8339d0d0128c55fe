//! `flexloop run`'s supervisor: starts the controller and the plant
//! emulator as two processes with the same settings (and the recorder,
//! which writes run.mcap as the run goes, unless `no_record`), watches
//! them, passes a SIGTERM on, stops the others when one dies, and writes
//! and prints one summary: the Table 2 quantities of the run and the
//! latency of every stage, with summary.json, .hgrm files, trajectory.csv
//! and figures in the output directory. The tables and figures are made
//! from the recording when the plant died without writing its own.

use super::{
    LoopCommand, LoopRole, RecorderCommand, sigterm, spawn, start_recorder, terminate, wait_or_kill,
};
use crate::cli_common::loop_args::LoopArgs;
use crate::cli_common::recorder_main::{LiveArgs, SceneArgs};
use anyhow::{Result, bail};
use serde_json::Value;
use std::io::IsTerminal;
use std::path::Path;
use std::process::{ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// What `flexloop run` takes (its command-line options).
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Settings passed on to both processes.
    pub run: LoopArgs,
    /// Skip the figures.
    pub no_plots: bool,
    /// Faults to inject into the plant process (the syntax of `--inject`).
    pub inject_plant: Option<String>,
    /// Faults to inject into the controller process.
    pub inject_controller: Option<String>,
    /// Do not start the recorder.
    pub no_record: bool,
    /// The recorder's file may grow to this many bytes.
    pub record_max_bytes: Option<u64>,
    /// When the recording starts a new piece (default: one file, or
    /// [`flexloop_recorder::Split::UNBOUNDED_RUN`] for a run with no end or
    /// longer than a piece: [`recording_split`]).
    pub record_split: flexloop_recorder::Split,
    /// Which pieces the recording keeps.
    pub record_keep: flexloop_recorder::Keep,
    /// The live view (served by the recorder).
    pub live: LiveArgs,
    /// The recording's 3D scene.
    pub scene: SceneArgs,
    /// More deadline misses than this fail the run ([`TooManyMisses`]).
    pub max_misses: Option<u64>,
}

/// A run that missed more deadlines than `--max-misses` allows (exit 3):
/// the loops ran to their end and the summary is written.
#[derive(Debug)]
pub struct TooManyMisses {
    /// Misses counted.
    pub misses: u64,
    /// The most allowed.
    pub allowed: u64,
}

impl std::fmt::Display for TooManyMisses {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} deadline misses, more than --max-misses {} allows",
            self.misses, self.allowed
        )
    }
}

impl std::error::Error for TooManyMisses {}

/// The child's JSON report, if it wrote one this run.
fn report(dir: &Path, name: &str) -> Option<Value> {
    crate::results::read_json(&dir.join(name)).ok()
}

fn check_inject(flag: &str, spec: &Option<String>) -> Result<()> {
    if let Some(s) = spec {
        s.parse::<flexloop_node::inject::FaultSpec>()
            .map_err(|e| crate::BadInput::wrap(e.context(flag.to_string())))?;
    }
    Ok(())
}

/// `flexloop run`: checks the options (an error is [`crate::BadInput`]),
/// starts the recorder (unless `no_record`), the controller and the plant,
/// watches them to their end and writes and prints the run's summary; an
/// error if either loop failed.
pub fn run(args: &RunOptions) -> Result<()> {
    let (scenario, cfg) = args.run.run_config()?;
    args.run.settings(cfg.period, 0)?;
    if args.run.inject.is_some() {
        return Err(crate::BadInput::wrap(anyhow::anyhow!(
            "`flexloop run` takes --inject-plant or --inject-controller, not --inject"
        )));
    }
    if let Some(addr) = args.live.live
        && !addr.ip().is_loopback()
        && !args.live.live_allow_remote
    {
        return Err(crate::BadInput::wrap(anyhow::anyhow!(
            "--live {addr} is not a loopback address: it would serve the run to the network, unauthenticated; add --live-allow-remote to mean it, or use 127.0.0.1"
        )));
    }
    check_inject("--inject-plant", &args.inject_plant)?;
    check_inject("--inject-controller", &args.inject_controller)?;
    let dir = &args.run.out;
    crate::results::ensure_writable_dir(dir).map_err(crate::BadInput::wrap)?;
    flexloop_ipc::quiet_iceoryx2_logs();
    // The runtime directory must be this user's alone: said once, here,
    // before any process starts.
    flexloop_ipc::iceoryx2_config().map_err(|e| crate::BadInput::wrap(e.into()))?;
    // Leftovers of a killed run.
    crate::process::clean_stale("flexloop");
    // This run replaces an earlier one in `dir` as a whole: nothing it
    // left may pass for this run's, or mix with it.
    if crate::earlier_run::remove_run(dir).map_err(crate::BadInput::wrap)? {
        eprintln!("flexloop: replacing the earlier run in {}", dir.display());
    }
    let start = |role, inject: &Option<String>| {
        let cmd = LoopCommand {
            role,
            run: args.run.clone(),
            no_plots: args.no_plots,
            inject: inject.clone(),
        };
        spawn(&cmd, Stdio::inherit(), Stdio::inherit())
    };
    // Ctrl-C (or SIGTERM) stops both children at a period boundary; they
    // write what they recorded and this prints the summary of that.
    flexloop_rt::install_stop_handler();
    let mcap = dir.join("run.mcap");
    let split = recording_split(scenario.duration_s, args.record_split);
    let mut recorder = match args.no_record {
        true => None,
        false => Some(start_recorder(&RecorderCommand {
            instance: args.run.instance.clone(),
            out: mcap.clone(),
            live: args.live.clone(),
            scene: args.scene.clone(),
            max_bytes: args.record_max_bytes,
            split,
            keep: args.record_keep,
        })?),
    };
    // Read back from the file, or from its pieces' directory.
    let mcap = split.recording_path(&mcap);
    let mut controller = start(LoopRole::Controller, &args.inject_controller)?;
    let mut plant = start(LoopRole::Plant, &args.inject_plant)?;
    let started = Instant::now();
    let mut forwarded = false;
    let tty = std::io::stderr().is_terminal();
    let mut controller_status = None;
    let mut polls = 0u64;
    let mut recorder_died = false;
    let plant_status = loop {
        if flexloop_rt::stop_requested() && !forwarded {
            // A SIGTERM sent to us alone: pass it on (a terminal's Ctrl-C
            // reaches the children directly).
            let children = [
                Some(&plant),
                controller_status.is_none().then_some(&controller),
            ];
            for child in children.into_iter().flatten() {
                sigterm(child);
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
        if let Some(r) = recorder.as_mut()
            && let Some(status) = r.try_wait()?
        {
            eprintln!(
                "flexloop: the recorder ended ({status}) after {:.1} s; the loops run on, unrecorded from here",
                started.elapsed().as_secs_f64()
            );
            recorder = None;
            recorder_died = true;
        }
        if tty && polls.is_multiple_of(10) {
            let of = match scenario.duration_s.is_finite() {
                true => format!("/ {:.1} s", scenario.duration_s),
                false => "s (until Ctrl-C)".into(),
            };
            eprint!(
                "\rrunning {}: {:.1} {of}",
                scenario.name,
                started.elapsed().as_secs_f64(),
            );
        }
        polls += 1;
        // Short: a child that dies is noticed at once.
        std::thread::sleep(Duration::from_millis(10));
    };
    if tty {
        eprintln!();
    }
    let controller_status = match controller_status {
        Some(c) => c,
        None => {
            if !plant_status.success() {
                // The plant died: stop the controller now rather than
                // after its liveness time.
                eprintln!(
                    "flexloop: the plant ended ({plant_status}) after {:.1} s; stopping the controller",
                    started.elapsed().as_secs_f64()
                );
                terminate(&controller);
            }
            // The controller ends after the last period (or on SIGTERM).
            wait_or_kill(&mut controller, args.run.liveness_s + 2.0)?
        }
    };
    let recording = match recorder.as_mut() {
        Some(r) => {
            terminate(r);
            let status = wait_or_kill(r, 10.0)?;
            if !status.success() {
                eprintln!("flexloop: the recorder ended ({status}); reporting what it wrote");
            }
            Some(mcap.as_path())
        }
        None if recorder_died => Some(mcap.as_path()),
        None => None,
    };
    let plant_json = report(dir, "plant.json");
    let controller_json = report(dir, "controller.json");
    // A plant that finished wrote its whole record; one that died wrote
    // nothing: its tables and figures come from the recording.
    let from_recording = recording.filter(|_| plant_json.is_none()).and_then(|path| {
        let out = crate::report::Output {
            dir,
            keep_hgrms: true,
            plots: !args.no_plots,
        };
        let made = flexloop_recorder::Reader::open(path)
            .and_then(|reader| crate::report::analyse(reader, path, &out));
        made.map_err(|e| eprintln!("flexloop: warning: no report from the recording: {e:#}"))
            .ok()
    });
    if plant_json.is_none()
        && let Some(r) = &from_recording
    {
        // The plant wrote nothing (it died): the summary is the
        // recording's, up to the death.
        let mut summary = r.summary.clone();
        summary["exit"] = serde_json::json!({
            "plant": plant_status.to_string(),
            "controller": controller_status.to_string(),
        });
        if let Some(c) = &controller_json {
            summary["counters"]["controller"] = c["counters"].clone();
        }
        return finish(
            args,
            &scenario,
            dir,
            &summary,
            plant_status,
            controller_status,
        );
    }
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
    let mut summary = crate::summary::merge(
        &plant_json,
        &controller_json,
        args.run.lockstep,
        plant_status,
        controller_status,
    );
    if let Some(path) = recording {
        summary["recording"] = crate::report::count(path)
            .unwrap_or_else(|e| serde_json::json!({"error": format!("{e:#}")}));
    }
    finish(
        args,
        &scenario,
        dir,
        &summary,
        plant_status,
        controller_status,
    )
}

/// The split a run of `duration_s` records with when `asked` for
/// `split`: a run with no end, or longer than a piece, records in pieces
/// unless told otherwise, since one file would grow, and its writer's
/// index (about 2 MB every 10 minutes) with it, for as long as the run.
pub fn recording_split(
    duration_s: f64,
    asked: flexloop_recorder::Split,
) -> flexloop_recorder::Split {
    let piece = flexloop_recorder::Split::UNBOUNDED_RUN;
    let long = !(duration_s <= piece.seconds.unwrap_or(f64::INFINITY));
    match asked {
        s if long && s == flexloop_recorder::Split::default() => piece,
        s => s,
    }
}

/// Writes summary.json and the latency chart, prints the summary; an
/// error if either loop failed or the recording came out damaged.
fn finish(
    args: &RunOptions,
    scenario: &crate::scenario::Scenario,
    dir: &Path,
    summary: &Value,
    plant_status: ExitStatus,
    controller_status: ExitStatus,
) -> Result<()> {
    let mut summary = summary.clone();
    // The recorder's memory at its end, as it wrote it in its file.
    let rec = &summary["recording"]["recorder"];
    if rec.is_object() {
        let kb = |k: &str| rec[k].as_u64().map_or(Value::Null, Value::from);
        summary["memory"]["recorder"] = serde_json::json!({
            "rss_kb": kb("rss_kb"),
            "peak_rss_kb": kb("peak_rss_kb"),
            "anon_rss_kb": kb("anon_rss_kb"),
        });
    }
    crate::results::write_json(&dir.join("summary.json"), &summary)?;
    if !args.no_plots {
        let title = format!("{}, {} Hz", scenario.name, scenario.rate_hz);
        crate::summary::latency_chart(&summary, &title, dir)?;
    }
    crate::summary::print(&summary);
    println!("results in {}", dir.display());
    if !plant_status.success() || !controller_status.success() {
        bail!(
            "{}",
            crate::summary::failure(&summary, plant_status, controller_status)
        );
    }
    if let Some(e) = recording_damage(&summary) {
        bail!("{e}");
    }
    let misses = summary["deadline_misses"].as_u64().unwrap_or(0);
    match args.max_misses {
        Some(allowed) if misses > allowed => Err(TooManyMisses { misses, allowed }.into()),
        _ => Ok(()),
    }
}

/// What is wrong with a run's recording that its reader found damaged
/// (as `summary["recording"]` says), in one sentence; `None` if it is not.
/// The run's own results do not depend on it: they come from the plant.
fn recording_damage(summary: &Value) -> Option<String> {
    let r = &summary["recording"];
    let damaged = r["damaged"].as_str()?;
    Some(format!(
        "the recording {} is damaged ({damaged}): it reads up to there; the run's results in summary.json and trajectory.csv are the plant's, whole",
        r["path"].as_str().unwrap_or("run.mcap")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use flexloop_recorder::Split;

    #[test]
    fn a_damaged_recording_fails_the_run_and_an_unfinished_one_does_not() {
        let damaged = serde_json::json!({"recording": {
            "path": "results/x/run.mcap", "finished": true,
            "damaged": "a chunk's CRC is wrong at byte 4096",
        }});
        let e = recording_damage(&damaged).unwrap();
        assert!(
            e.contains("results/x/run.mcap") && e.contains("at byte 4096"),
            "{e}"
        );
        // Cut off by a killed recorder, or not recorded: not damage.
        for fine in [
            serde_json::json!({"recording": {"path": "r", "finished": false, "damaged": null, "cut_off": "x"}}),
            serde_json::json!({}),
        ] {
            assert_eq!(recording_damage(&fine), None);
        }
    }

    #[test]
    fn runs_longer_than_a_piece_or_with_no_end_record_in_pieces_unless_told() {
        let piece = Split::UNBOUNDED_RUN;
        assert_eq!(recording_split(3.0, Split::default()), Split::default());
        assert_eq!(recording_split(600.0, Split::default()), Split::default());
        assert_eq!(recording_split(600.5, Split::default()), piece);
        assert_eq!(recording_split(f64::INFINITY, Split::default()), piece);
        let asked = Split {
            bytes: Some(1 << 20),
            seconds: None,
        };
        assert_eq!(recording_split(f64::INFINITY, asked), asked);
        assert_eq!(recording_split(3.0, asked), asked);
    }
}
