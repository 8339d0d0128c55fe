//! The two-process loop through the real binaries: plant emulator and
//! controller over iceoryx2, started by `flexloop run`. No latency is
//! asserted; behaviour only. Unique instance names; each process removes
//! its iceoryx2 resources when it exits.

use crate::common;

use common::{TempDir, bin, column, csv, flexloop, instance};
use serde_json::Value;
use std::process::{Command, Stdio};
use std::time::Duration;

/// `flexloop run --lockstep` of `case` with `extra` flags into `dir`/run;
/// it must succeed.
fn lockstep_run(dir: &TempDir, case: &str, extra: &[&str]) {
    let inst = instance(case);
    let out_dir = dir.path("run");
    let mut args = vec![
        "run",
        "--case",
        case,
        "--lockstep",
        "--instance",
        &inst,
        "--out",
        &out_dir,
        "--no-plots",
    ];
    args.extend_from_slice(extra);
    let out = flexloop(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `flexloop sim` with `sim` (the case or scenario) into `dir`/sim: its
/// trajectory must equal the run's byte for byte; the run's summary.
fn sim_equals_run(dir: &TempDir, sim: &[&str]) -> Value {
    let out_dir = dir.path("sim");
    let mut args = vec!["sim"];
    args.extend_from_slice(sim);
    args.extend(["--out", &out_dir, "--no-plots"]);
    assert!(flexloop(&args).status.success());
    let a = std::fs::read(dir.0.join("run/trajectory.csv")).unwrap();
    let b = std::fs::read(dir.0.join("sim/trajectory.csv")).unwrap();
    assert_eq!(a.len(), b.len());
    assert!(a == b, "lockstep trajectory differs from the offline one");
    serde_json::from_slice(&std::fs::read(dir.0.join("run/summary.json")).unwrap()).unwrap()
}

/// The `rt` object of `dir`/run/`side`.json.
fn rt_report(dir: &TempDir, side: &str) -> serde_json::Map<String, Value> {
    let j: Value =
        serde_json::from_slice(&std::fs::read(dir.0.join(format!("run/{side}.json"))).unwrap())
            .unwrap();
    j["rt"].as_object().cloned().unwrap_or_default()
}

#[test]
fn lockstep_run_equals_the_offline_simulation_bit_for_bit() {
    let dir = TempDir::new("lockstep");
    lockstep_run(&dir, "paper-case3", &[]);
    let s = sim_equals_run(&dir, &["--case", "paper-case3"]);
    assert_eq!(s["mode"], "lockstep");
    assert_eq!(s["deadline_misses"], 0);
    // The default asks for the real-time setup, PM QoS request included;
    // each part is reported as got or refused, and the run went on.
    for side in ["plant", "controller"] {
        let rt = rt_report(&dir, side);
        for part in ["memory_lock", "scheduler", "cpu_latency"] {
            let got = rt[part].as_str().unwrap_or_default();
            assert!(
                got != "not requested" && !got.is_empty(),
                "{side} {part}: {got}"
            );
        }
    }
}

/// Paper case 3 whose actuators cannot give what its controller asks:
/// the plant's guard limits torques, rejects those beyond 1.5 times the
/// limit and, after 20 in a row, enters safe mode (issue 21's scenario).
const GUARDED: &str = "name = \"guarded\"
elements = 2
rate_hz = 1000.0
duration_s = 3.0
[controller]
mass_scale = 0.75
stiffness_scale = 1.25
torque_limit = [2000.0, 2000.0, 2000.0]
[plant]
torque_limit = [60.0, 60.0, 60.0]
reject_factor = 1.5
[robust]
enabled = true
";

#[test]
fn a_lockstep_run_whose_guard_acts_equals_the_offline_simulation_bit_for_bit() {
    let dir = TempDir::new("guarded");
    let scenario = dir.0.join("guarded.toml");
    std::fs::write(&scenario, GUARDED).unwrap();
    let scenario = scenario.to_str().unwrap();
    let inst = instance("guarded");
    let run_dir = dir.path("run");
    let out = flexloop(&[
        "run",
        "--scenario",
        scenario,
        "--lockstep",
        "--instance",
        &inst,
        "--out",
        &run_dir,
        "--no-plots",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = sim_equals_run(&dir, &["--scenario", scenario]);
    // The guard did act, all three ways, in the run ...
    let plant: Value =
        serde_json::from_slice(&std::fs::read(dir.0.join("run/plant.json")).unwrap()).unwrap();
    let c = &plant["counters"];
    assert!(c["rejected_torques"].as_u64().unwrap() > 0, "{c}");
    assert!(c["limited_torques"].as_u64().unwrap() > 0, "{c}");
    assert!(s["safe_mode_entries"].as_u64().unwrap() >= 1, "{s}");
    // ... and the offline run counted the same.
    let sim: Value =
        serde_json::from_slice(&std::fs::read(dir.0.join("sim/summary.json")).unwrap()).unwrap();
    for key in [
        "rejected_torques",
        "limited_torques",
        "safe_mode_entries",
        "resumes",
    ] {
        assert_eq!(sim["guard"][key], c[key], "{key}");
    }
    // Who set the torque shows in the record: safe mode's periods too.
    let (head, rows) = csv(dir.0.join("sim/trajectory.csv"));
    let mode = column(&head, "plant_mode");
    assert!(
        rows.iter().any(|r| r[mode] == 1.0),
        "no period in safe mode"
    );
}

#[test]
fn unequal_meshes_in_lockstep_equal_the_offline_simulation_and_allocate_nothing() {
    // paper-case3-fine (the default case): the plant at NE = 8 publishes 67
    // coordinates, the controller at NE = 2 reads its nodes among them.
    let dir = TempDir::new("fine");
    lockstep_run(&dir, "paper-case3-fine", &["--duration", "1.5"]);
    let scenario = dir.0.join("s.toml");
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-case3-fine.toml"),
    )
    .unwrap()
    .replace("duration_s = 3.0", "duration_s = 1.5");
    std::fs::write(&scenario, text).unwrap();
    let s = sim_equals_run(&dir, &["--scenario", scenario.to_str().unwrap()]);
    assert_eq!(s["case"], "paper-case3-fine");
    assert_eq!(s["cycles"], 1500);
    for who in ["plant", "controller"] {
        assert_eq!(
            s["allocations_in_loop"][who], 0,
            "{who}: {}",
            s["allocations"][who]
        );
    }
    // The record is the plant's state: 64 flexible coordinates per row.
    let (head, _) = csv(dir.0.join("run/trajectory.csv"));
    assert!(
        head.iter().any(|h| h == "qf64") && !head.iter().any(|h| h == "qf65"),
        "{head:?}"
    );
    // Meshes that do not divide are refused before anything starts.
    let bad = dir.0.join("bad.toml");
    std::fs::write(
        &bad,
        "name = \"bad\"\n[plant]\nelements = 2\n[controller]\nelements = 8\n",
    )
    .unwrap();
    let out = flexloop(&["run", "--scenario", bad.to_str().unwrap(), "--lockstep"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("plant.elements") && err.contains("controller.elements"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}

#[test]
fn no_rt_asks_for_nothing() {
    let dir = TempDir::new("nort");
    lockstep_run(&dir, "paper-case1", &["--duration", "0.2", "--no-rt"]);
    for side in ["plant", "controller"] {
        let rt = rt_report(&dir, side);
        assert!(rt.len() >= 5, "{rt:?}");
        for (part, got) in &rt {
            assert_eq!(got, "not requested", "{side} {part}");
        }
    }
    // --no-rt with an RT option is a contradiction: refused in one line.
    let out = flexloop(&["run", "--no-rt", "--priority", "80"]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr)
            .trim_end()
            .lines()
            .count(),
        1
    );
}

#[test]
fn real_time_run_writes_every_output_and_tracks() {
    let dir = TempDir::new("rt");
    let inst = instance("rt");
    let out = flexloop(&[
        "run",
        "--case",
        "paper-case1",
        "--duration",
        "1.5",
        "--instance",
        &inst,
        "--out",
        &dir.path("run"),
        // Five times the default: a busy VM's stalls rarely end the path.
        "--watchdog-misses",
        "100",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("latency (µs)") && text.contains("round_trip"),
        "{text}"
    );
    let s: Value =
        serde_json::from_slice(&std::fs::read(dir.0.join("run/summary.json")).unwrap()).unwrap();
    assert_eq!(s["cycles"], 1500);
    assert_eq!(s["case"], "paper-case1");
    // Counts, not latencies: how many of each must exist follows from the
    // protocol whatever the machine's timing (a busy VM misses hundreds).
    let count = |h: &str| s["latency_us"][h]["count"].as_u64().unwrap();
    let misses = s["deadline_misses"].as_u64().unwrap();
    assert_eq!(count("plant_integration"), 1500);
    assert_eq!(
        count("round_trip") + misses,
        1500,
        "one answer or one miss per period"
    );
    assert!(
        count("plant_wakeup") >= 1499,
        "every period after the handshake"
    );
    for h in [
        "controller_state_latency",
        "control_law",
        "controller_total",
    ] {
        assert!(count(h) > 0, "{h}");
    }
    for h in [
        "plant_wakeup",
        "round_trip",
        "plant_integration",
        "controller_state_latency",
        "control_law",
        "controller_total",
    ] {
        let hgrm = std::fs::read_to_string(dir.0.join(format!("run/{h}.hgrm"))).unwrap();
        assert!(
            hgrm.contains("1/(1-Percentile)") && hgrm.contains("#[Max"),
            "{h}.hgrm"
        );
    }
    let (head, rows) = csv(dir.0.join("run/trajectory.csv"));
    assert_eq!(rows.len(), 1500);
    assert!(dir.0.join("run/fig3_errors.png").exists());
    assert!(dir.0.join("run/latency_percentiles.png").exists());
    assert!(dir.0.join("run/latency_percentiles.svg").exists());
    // Neither loop allocates once the handshake period is over: the
    // counting allocator of both processes says so.
    for who in ["plant", "controller"] {
        assert_eq!(
            s["allocations_in_loop"][who], 0,
            "{who}: {}",
            s["allocations"][who]
        );
    }
    // Tracking as offline: a missed deadline holds one torque for one more
    // period, which moves the tip by far less than the errors themselves.
    // A machine that misses many deadlines holds many torques; the bound
    // widens then instead of failing on a busy VM. A stall longer than the
    // watchdog's periods puts the plant in safe mode, which abandons the
    // path: tracking is judged up to there.
    let stop = s["events"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["kind"] == "safe_mode")
        .map_or(rows.len(), |e| e["cycle"].as_u64().unwrap() as usize);
    let col = |n: &str| column(&head, n);
    let worst = rows[..stop]
        .iter()
        .flat_map(|r| {
            ["x", "y", "z"]
                .map(|a| (r[col(&format!("tip_{a}"))] - r[col(&format!("tip_des_{a}"))]).abs())
        })
        .fold(0.0, f64::max);
    let upper = if misses < 150 { 0.02 } else { 0.1 };
    assert!(
        worst < upper,
        "peak tip error {worst} m up to period {stop} with {misses} misses (offline: 0.0113)"
    );
    if stop == rows.len() {
        // The whole path was tracked: the summary's peak is this one, and
        // it is the offline run's (0.0113 m at t = 0.43 s), not a still arm's.
        let peak = s["errors"]["tip_pos_m"]["peak"].as_array().unwrap();
        let summary = peak.iter().map(|v| v.as_f64().unwrap()).fold(0.0, f64::max);
        assert!((summary - worst).abs() < 1e-9, "{summary} vs {worst}");
        assert!(worst > 0.005, "peak tip error {worst} m");
    }
}

#[test]
fn a_second_plant_on_the_same_instance_is_refused() {
    let dir = TempDir::new("second");
    let inst = instance("second");
    // The first plant waits 8 s for a controller that never comes, then
    // exits by itself (a killed one would leave stale resources behind).
    let first = Command::new(bin("flexloop-plant"))
        .args([
            "--lockstep",
            "--liveness-s",
            "8",
            "--instance",
            &inst,
            "--out",
            &dir.path("a"),
            "--no-plots",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Give the first one time to create its ports, even on a loaded
    // machine (it waits 8 s in all).
    std::thread::sleep(Duration::from_millis(2000));
    let out = Command::new(bin("flexloop-plant"))
        .args([
            "--lockstep",
            "--liveness-s",
            "0.2",
            "--instance",
            &inst,
            "--out",
            &dir.path("b"),
            "--no-plots",
        ])
        .output()
        .unwrap();
    let refused = (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    );
    let first = first.wait_with_output().unwrap();
    // Failures of a run exit with 1 (bad input with 2).
    assert_eq!(
        first.status.code(),
        Some(1),
        "the first plant gives up on its own"
    );
    assert!(String::from_utf8_lossy(&first.stderr).contains("no controller answered"));
    assert_eq!(refused.0, Some(1), "{}", refused.1);
    assert!(refused.1.contains("already"), "{}", refused.1);
    assert_eq!(refused.1.trim_end().lines().count(), 1, "{}", refused.1);
}

#[test]
fn sigterm_stops_both_processes_and_keeps_what_was_recorded() {
    let dir = TempDir::new("sigterm");
    let inst = instance("sigterm");
    let run = dir.path("run");
    let child = Command::new(env!("CARGO_BIN_EXE_flexloop"))
        .args([
            "run",
            // No end: only the signal stops it.
            "--duration",
            "inf",
            "--instance",
            &inst,
            "--out",
            &run,
            "--no-plots",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Long enough for both processes to be in their loops even on a loaded
    // machine.
    std::thread::sleep(Duration::from_millis(3000));
    // SAFETY: SIGTERM to our own child.
    #[allow(unsafe_code)]
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: Value =
        serde_json::from_slice(&std::fs::read(dir.0.join("run/summary.json")).unwrap()).unwrap();
    assert_eq!(s["stopped_early"], true);
    let cycles = s["cycles"].as_u64().unwrap();
    assert!(cycles > 0, "{cycles}");
    let (_, rows) = csv(dir.0.join("run/trajectory.csv"));
    assert_eq!(rows.len() as u64, cycles);
    assert!(dir.0.join("run/controller.json").exists());
    // A run with no end records in pieces by default, readable as one.
    let pieces = dir.0.join("run/run.mcap.d");
    assert!(pieces.join("run-000000.mcap").is_file(), "{pieces:?}");
    assert!(!dir.0.join("run/run.mcap").exists());
    let report = flexloop(&[
        "report",
        &pieces.display().to_string(),
        "--out",
        &dir.path("report"),
        "--no-plots",
    ]);
    assert!(
        report.status.success(),
        "{}",
        String::from_utf8_lossy(&report.stderr)
    );
}
