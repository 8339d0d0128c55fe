//! Faults and bad input through the real binaries (docs/reliability.md):
//! each test injects the fault, then checks the reaction and that the
//! outputs were written. No test asserts a latency; where a process must
//! be in its loop first, the test waits for the line that says so.

#[path = "it/common/mod.rs"]
mod common;

use common::{TempDir, bin, column, csv, flexloop, instance};
use iceoryx2::prelude::ZeroCopySend;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

/// A child whose stderr lines are collected as they come.
struct Watched {
    child: Child,
    lines: Receiver<String>,
    seen: Vec<String>,
}

impl Watched {
    fn spawn(cmd: &mut Command) -> Self {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn");
        let (tx, lines) = channel();
        let err = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        Self {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// Waits (at most `limit`, a guard against hangs) for a stderr line
    /// containing `text`.
    fn wait_for(&mut self, text: &str, limit: Duration) -> bool {
        let end = Instant::now() + limit;
        if self.seen.iter().any(|l| l.contains(text)) {
            return true;
        }
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    let hit = l.contains(text);
                    self.seen.push(l);
                    if hit {
                        return true;
                    }
                }
                Err(_) => return false,
            }
        }
        false
    }

    /// Waits for the exit; returns the code and all of stderr.
    fn finish(mut self) -> (Option<i32>, String) {
        let status = self.child.wait().unwrap();
        // The reader thread ends with the pipe.
        while let Ok(l) = self.lines.recv_timeout(Duration::from_secs(2)) {
            self.seen.push(l);
        }
        (status.code(), self.seen.join("\n"))
    }
}

fn json(path: std::path::PathBuf) -> Value {
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

const GUARD: Duration = Duration::from_secs(60);

/// One fault test at a time: each runs two or three processes, and on two
/// cores their running side by side would turn every test into a test of
/// missed deadlines.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

fn run_cmd(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_flexloop"));
    c.arg("run").args(args).arg("--no-plots");
    c
}

fn controller_cmd(args: &[&str]) -> Command {
    let mut c = Command::new(bin("flexloop-controller"));
    c.args(args).arg("--no-plots");
    c
}

/// How many dead processes' resources a start says it cleaned up: the one
/// this test killed, and any that another test run (in another process)
/// killed and nobody cleaned yet. (Two copies of this binary run at once
/// can race for a cleanup, and the loser reports 0; cargo runs test
/// binaries one after another, and the tests here one at a time.)
fn cleaned(stderr: &str) -> u64 {
    let key = "cleaned up the resources of ";
    stderr
        .lines()
        .find_map(|l| l.split_once(key))
        .and_then(|(_, rest)| rest.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

fn pid_of(pattern: &str) -> i32 {
    let out = Command::new("pgrep")
        .args(["-f", pattern])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    text.lines()
        .next()
        .and_then(|l| l.trim().parse().ok())
        .unwrap_or_else(|| panic!("no process matches {pattern}"))
}

fn sigterm(pid: i32) {
    // SAFETY: SIGTERM to a process this test started.
    #[allow(unsafe_code)]
    unsafe {
        libc::kill(pid, libc::SIGTERM);
    }
}

#[test]
fn a_killed_controller_leaves_the_plant_in_safe_mode_and_a_new_one_resumes() {
    let _one = serial();
    let dir = TempDir::new("takeover");
    let inst = instance("takeover");
    let out = dir.path("run");
    // The controller kills itself (SIGKILL, as kill -9) at period 300.
    let mut run = Watched::spawn(&mut run_cmd(&[
        "--duration",
        "6",
        "--instance",
        &inst,
        "--out",
        &out,
        "--inject-controller",
        "exit=300",
    ]));
    assert!(
        run.wait_for("the controller ended", GUARD),
        "{:?}, launcher: {:?}",
        run.seen,
        run.child.try_wait()
    );
    // Let the safe hold bring the coasting arm to rest first (20 periods
    // to trip, ~0.3 s to settle at 10 rad/s), so that the hold point the
    // new controller takes is a point of rest.
    std::thread::sleep(Duration::from_millis(1500));
    // A new controller on the same instance: it cleans up after the dead
    // one and takes over.
    let new = controller_cmd(&[
        "--duration",
        "6",
        "--instance",
        &inst,
        "--out",
        &dir.path("new"),
    ])
    .output()
    .unwrap();
    let new_err = String::from_utf8_lossy(&new.stderr);
    assert!(new.status.success(), "{new_err}");
    assert!(cleaned(&new_err) >= 1, "{new_err}");
    let (code, err) = run.finish();
    assert_eq!(
        code,
        Some(1),
        "the launcher reports the dead controller: {err}"
    );
    assert!(
        err.contains("SIGKILL") && err.contains("safe mode"),
        "{err}"
    );

    let s = json(dir.0.join("run/summary.json"));
    let events: Vec<(u64, String)> = s["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["cycle"].as_u64().unwrap(),
                e["kind"].as_str().unwrap().to_owned(),
            )
        })
        .collect();
    // The kill's safe mode is entered within the watchdog's 20 periods of
    // the last answer (299): the last entry up to period 319. A busy VM
    // may also have stalled the controller for 20 ms before the kill (an
    // entry and a resume of its own) or after the takeover; those are the
    // watchdog doing its job and are allowed around this sequence.
    let kill = events
        .iter()
        .rposition(|e| e.1 == "safe_mode" && e.0 <= 299 + 20)
        .unwrap_or_else(|| panic!("no safe mode within 20 periods of the kill: {events:?}"));
    let kinds: Vec<&str> = events[kill..].iter().map(|e| e.1.as_str()).collect();
    assert!(
        kinds.starts_with(&["safe_mode", "resume", "resumed"]),
        "{events:?}"
    );
    let events = &events[kill..];
    let entered = events[0].0;
    // The safe hold lasted until the new controller came (1.5 s later).
    assert!(events[1].0 > 1000, "{events:?}");
    assert!(s["counters"]["plant"]["resumes"].as_u64().unwrap() >= 1);
    // Every period was recorded, and the record says who held the arm.
    let (head, rows) = csv(dir.0.join("run/trajectory.csv"));
    assert_eq!(rows.len(), 6000);
    let mode = column(&head, "plant_mode");
    assert_eq!(rows[entered as usize][mode], 1.0);
    // Resuming from the takeover until the torques meet (in the same
    // period if the new controller's first torque is within a slew step).
    let resuming = if events[2].0 == events[1].0 { 0.0 } else { 2.0 };
    assert_eq!(rows[events[1].0 as usize][mode], resuming, "{events:?}");
    // At the end the record is in the mode the last event left it in:
    // normally back under the controller.
    let last = match events.last().map(|e| e.1.as_str()) {
        Some("safe_mode") => 1.0,
        Some("resume") => 2.0,
        _ => 0.0,
    };
    assert_eq!(rows[5999][mode], last, "{events:?}");
    // No torque jump on the way back beyond the resume rate (2000 N m/s,
    // 2 N m per period).
    let tq: Vec<usize> = (1..=3)
        .map(|i| column(&head, &format!("torque{i}")))
        .collect();
    for k in events[1].0 as usize..=events[2].0 as usize {
        for &c in &tq {
            let jump = (rows[k][c] - rows[k - 1][c]).abs();
            assert!(jump <= 2.0 + 1e-9, "period {k}: torque jumps by {jump} N m");
        }
    }
    // The new controller holds the arm where it found it (it does not run
    // on along the abandoned path): the arm, which may still coast when
    // it takes over, stays near that point.
    let q: Vec<usize> = (1..=3).map(|i| column(&head, &format!("q{i}"))).collect();
    let resume = events[1].0 as usize;
    for k in resume..6000 {
        for &c in &q {
            let moved = (rows[k][c] - rows[resume][c]).abs();
            assert!(
                moved < 0.15,
                "period {k}: a joint moved {moved} rad from the hold (taken at {resume})"
            );
        }
    }
}

#[test]
fn a_dead_plant_is_noticed_at_once_and_its_record_comes_from_the_recording() {
    let _one = serial();
    let dir = TempDir::new("plantgone");
    let inst = instance("plantgone");
    let (code, err) = Watched::spawn(&mut run_cmd(&[
        "--duration",
        "3",
        "--liveness-s",
        "1",
        "--instance",
        &inst,
        "--out",
        &dir.path("run"),
        "--inject-plant",
        "exit=400",
    ]))
    .finish();
    assert_eq!(code, Some(1), "{err}");
    // The launcher saw the death and stopped the controller, which wrote
    // what it had.
    assert!(err.contains("the plant ended"), "{err}");
    assert!(err.contains("stopping the controller"), "{err}");
    let c = json(dir.0.join("run/controller.json"));
    assert_eq!(c["ended"], "stopped");
    let last = c["counters"]["last_state"].as_array().unwrap();
    assert_eq!(last[1].as_u64(), Some(399), "{c}");
    assert!(dir.0.join("run/controller_total.hgrm").exists());
    // The plant wrote nothing; the summary is the recording's.
    let s = json(dir.0.join("run/summary.json"));
    assert_eq!(s["cycles"], 400);
    // The last period whose torque came in time: 399 unless the busy
    // machine made the last periods miss (each miss is counted).
    let accepted = s["counters"]["plant"]["last_accepted_cycle"]
        .as_u64()
        .unwrap();
    let misses = s["deadline_misses"].as_u64().unwrap();
    assert!(accepted <= 399 && accepted + misses >= 399, "{s}");
    assert!(dir.0.join("run/round_trip.hgrm").exists());
}

#[test]
fn a_waiting_controller_picks_up_a_restarted_plant() {
    let _one = serial();
    let dir = TempDir::new("newplant");
    let inst = instance("newplant");
    let ctrl = Watched::spawn(&mut controller_cmd(&[
        "--duration",
        "1",
        "--liveness-s",
        "0.5",
        "--wait-for-plant",
        "--instance",
        &inst,
        "--out",
        &dir.path("c"),
    ]));
    let plant = |out: &str, inject: Option<&str>| {
        let mut c = Command::new(bin("flexloop-plant"));
        c.args([
            "--duration",
            "1",
            "--instance",
            &inst,
            "--out",
            &dir.path(out),
            "--no-plots",
        ]);
        if let Some(i) = inject {
            c.args(["--inject", i]);
        }
        c.output().unwrap()
    };
    let first = plant("p1", Some("exit=200"));
    assert_eq!(first.status.code(), None, "killed by its own SIGKILL");
    let second = plant("p2", None);
    let second_err = String::from_utf8_lossy(&second.stderr);
    assert!(second.status.success(), "{second_err}");
    assert!(cleaned(&second_err) >= 1, "{second_err}");
    let (code, err) = ctrl.finish();
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("a new plant run"), "{err}");
    let c = json(dir.0.join("c/controller.json"));
    assert_eq!(c["counters"]["plants_seen"], 2);
    assert_eq!(c["ended"], "finished");
    let p = json(dir.0.join("p2/plant.json"));
    assert_eq!(p["cycles"], 1000);
}

#[test]
fn corrupt_torques_and_states_are_rejected_and_counted() {
    let _one = serial();
    let dir = TempDir::new("corrupt");
    let inst = instance("corrupt");
    let (code, err) = Watched::spawn(&mut run_cmd(&[
        "--duration",
        "1",
        "--instance",
        &inst,
        "--out",
        &dir.path("run"),
        "--inject-controller",
        "nan=0.05,seed=3",
        "--inject-plant",
        "nan=0.03,drop=0.03,seed=4",
    ]))
    .finish();
    assert_eq!(code, Some(0), "{err}");
    let s = json(dir.0.join("run/summary.json"));
    let (pc, cc) = (&s["counters"]["plant"], &s["counters"]["controller"]);
    let u = |v: &Value| v.as_u64().unwrap();
    // NaN torques: each one that arrived in time was rejected; none was
    // applied (the record holds finite torques only).
    assert!(u(&pc["rejected_torques"]) > 0, "{pc}");
    assert!(
        u(&pc["rejected_torques"]) <= u(&cc["injected"][2]),
        "{pc} {cc}"
    );
    // NaN states: rejected by the controller, exactly those the plant
    // sent and the controller saw.
    assert!(u(&cc["rejected_states"]) > 0, "{cc}");
    assert!(
        u(&cc["rejected_states"]) <= u(&pc["injected"][2]),
        "{pc} {cc}"
    );
    // Dropped states show as gaps in the controller's sequence.
    assert!(u(&cc["gaps"]) >= u(&pc["injected"][0]), "{pc} {cc}");
    let (head, rows) = csv(dir.0.join("run/trajectory.csv"));
    let tq: Vec<usize> = (1..=3)
        .map(|i| column(&head, &format!("torque{i}")))
        .collect();
    assert_eq!(rows.len(), 1000);
    assert!(rows.iter().all(|r| tq.iter().all(|&c| r[c].is_finite())));
}

#[test]
fn late_torques_are_counted_and_a_stall_trips_the_watchdog_and_recovers() {
    let _one = serial();
    let dir = TempDir::new("stall");
    let inst = instance("stall");
    let (code, err) = Watched::spawn(&mut run_cmd(&[
        "--duration",
        "2",
        "--instance",
        &inst,
        "--out",
        &dir.path("run"),
        "--inject-controller",
        "delay=0.02:3ms,stall=0.5s:200ms",
    ]))
    .finish();
    assert_eq!(code, Some(0), "{err}");
    let s = json(dir.0.join("run/summary.json"));
    let pc = &s["counters"]["plant"];
    let cc = &s["counters"]["controller"];
    // A torque 3 ms late misses its 0.5 ms deadline: at least one miss
    // each. It then arrives while the plant waits for a later one and is
    // discarded as stale, or, on a busy machine, is overwritten by the
    // next torque before the plant looks (latest-value QoS), so the stale
    // count depends on timing here; crates/ipc/tests/it/ports.rs checks the
    // classification itself deterministically.
    assert!(pc["deadline_misses"].as_u64() >= cc["injected"][1].as_u64());
    assert!(cc["injected"][1].as_u64().unwrap() > 0, "{cc}");
    // The 200 ms stall: safe mode, then the same controller takes over.
    let kinds: Vec<&str> = s["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["kind"].as_str().unwrap())
        .collect();
    assert!(
        kinds.windows(2).any(|w| w == ["safe_mode", "resume"]),
        "{kinds:?}"
    );
    assert!(err.contains("safe mode"), "{err}");
}

#[test]
fn torques_are_limited_to_the_actuator_limits() {
    let _one = serial();
    let dir = TempDir::new("limits");
    let inst = instance("limits");
    let scenario = dir.0.join("s.toml");
    // Plant limits below what the controller (with limits of its own far
    // above) asks for at the start; the reject factor high enough that
    // everything is clamped, not rejected.
    std::fs::write(
        &scenario,
        "name = \"limited\"\nduration_s = 0.5\n[controller]\ntorque_limit = [1e4, 1e4, 1e4]\n[plant]\ntorque_limit = [40.0, 60.0, 150.0]\nreject_factor = 100.0\n",
    )
    .unwrap();
    let (code, err) = Watched::spawn(&mut run_cmd(&[
        "--scenario",
        scenario.to_str().unwrap(),
        "--instance",
        &inst,
        "--out",
        &dir.path("run"),
    ]))
    .finish();
    assert_eq!(code, Some(0), "{err}");
    let s = json(dir.0.join("run/summary.json"));
    assert!(s["counters"]["plant"]["limited_torques"].as_u64().unwrap() > 0);
    let (head, rows) = csv(dir.0.join("run/trajectory.csv"));
    for (i, lim) in [40.0, 60.0, 150.0].into_iter().enumerate() {
        let c = column(&head, &format!("torque{}", i + 1));
        assert!(rows.iter().all(|r| r[c].abs() <= lim), "joint {}", i + 1);
        assert!(
            rows.iter().any(|r| r[c].abs() == lim),
            "joint {} never at its limit",
            i + 1
        );
    }
}

#[test]
fn sigterm_to_one_process_stops_it_cleanly_and_the_other_carries_on() {
    let _one = serial();
    let dir = TempDir::new("term1");
    let inst = instance("term1");
    // SIGTERM to the controller alone: it writes its results and exits 0;
    // the plant holds the arm to the end and writes everything.
    let mut run = Watched::spawn(&mut run_cmd(&[
        "--duration",
        "3",
        "--instance",
        &inst,
        "--out",
        &dir.path("run"),
    ]));
    assert!(
        run.wait_for("the controller answered", GUARD),
        "{:?}",
        run.seen
    );
    sigterm(pid_of(&format!("controller .*--instance {inst}")));
    let (code, err) = run.finish();
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("flexloop-controller: stopped by a signal"),
        "{err}"
    );
    let s = json(dir.0.join("run/summary.json"));
    assert_eq!(s["cycles"], 3000);
    // The plant holds the arm from the controller's stop to the end (and
    // a busy VM may have tripped the watchdog before, too).
    assert!(s["safe_mode_entries"].as_u64().unwrap() >= 1, "{s}");
    let last = s["events"].as_array().and_then(|e| e.last()).unwrap();
    assert_eq!(last["kind"], "safe_mode", "{s}");
    let c = json(dir.0.join("run/controller.json"));
    assert_eq!(c["ended"], "stopped");

    // SIGTERM to the plant alone: it stops at a period boundary, writes
    // what it recorded and says goodbye; the controller ends with it.
    let inst2 = instance("term2");
    let mut run = Watched::spawn(&mut run_cmd(&[
        "--duration",
        "20",
        "--liveness-s",
        "1",
        "--instance",
        &inst2,
        "--out",
        &dir.path("run2"),
    ]));
    assert!(
        run.wait_for("the controller answered", GUARD),
        "{:?}",
        run.seen
    );
    sigterm(pid_of(&format!("plant .*--instance {inst2}")));
    let (code, err) = run.finish();
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("stopped by a signal after"), "{err}");
    assert!(!err.contains("the plant is gone"), "{err}");
    let s = json(dir.0.join("run2/summary.json"));
    assert_eq!(s["stopped_early"], true);
    let cycles = s["cycles"].as_u64().unwrap();
    let (_, rows) = csv(dir.0.join("run2/trajectory.csv"));
    assert_eq!(rows.len() as u64, cycles);
    let c = json(dir.0.join("run2/controller.json"));
    assert_eq!(c["ended"], "finished");
}

#[test]
fn bad_configuration_is_refused_before_anything_starts() {
    let _one = serial();
    let dir = TempDir::new("badcfg");
    let inst = instance("badcfg");
    let cases: &[(&str, &str)] = &[
        ("name = \"x\"\nrate_hz = [", "line"),
        ("name = \"x\"\nspeed = 3\n", "speed"),
        ("name = \"x\"\nrate_hz = \"fast\"\n", "rate_hz"),
        ("name = \"x\"\n[gains]\ngp = [0.0, 1.0, 1.0]\n", "gains.gp"),
        (
            "name = \"x\"\n[gains]\ngv_tip = [nan, 1.0, 1.0]\n",
            "gains.gv_tip",
        ),
        (
            "name = \"x\"\n[robust]\nenabled = true\nalpha0 = 1.0\n",
            "robust.alpha0",
        ),
        ("name = \"x\"\n[trajectory]\nradius = 3.0\n", "trajectory"),
        ("name = \"x\"\nrate_hz = 0.0\n", "rate_hz"),
        (
            "name = \"x\"\n[plant]\ntorque_limit = [1.0, -1.0, 1.0]\n",
            "plant.torque_limit",
        ),
        ("name = \"x\"\n[plant]\nwatchdog_misses = 0\n", "watchdog"),
        (
            "name = \"x\"\n[plant]\nwatchdog_ms = 0.0\n",
            "plant.watchdog_ms",
        ),
        (
            "name = \"x\"\n[plant]\nwatchdog_ms = 5.0\nwatchdog_misses = 5\n",
            "not both",
        ),
    ];
    let path = dir.0.join("bad.toml");
    let out_dir = dir.0.join("never");
    let check = |args: &[&str], what: &str, word: &str| {
        let mut all = vec![
            "run",
            "--instance",
            &inst,
            "--out",
            out_dir.to_str().unwrap(),
        ];
        all.extend_from_slice(args);
        let out = flexloop(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{what}: {err}");
        assert!(err.contains(word), "{what}: `{word}` not in {err}");
        assert!(!out_dir.exists(), "{what}: something started");
    };
    for (text, word) in cases {
        std::fs::write(&path, text).unwrap();
        check(&["--scenario", path.to_str().unwrap()], text, word);
    }
    check(
        &["--scenario", "/nonexistent/s.toml"],
        "unreadable",
        "cannot read",
    );
    check(&["--deadline-us", "5000"], "deadline", "--deadline-us");
    check(&["--rate", "1e7"], "rate", "rate_hz");
    check(&["--inject-plant", "boom=1"], "inject", "boom");
    check(&["--watchdog-misses", "0"], "watchdog", "watchdog");
    check(&["--watchdog-ms", "-1"], "watchdog time", "watchdog");
}

/// A state sample of an older layout, as a plant built from an older
/// flexloop-msgs would publish.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("flexloop::PlantState::v1")]
struct OldPlantState {
    seq: u64,
    q: [f64; 8],
}

#[test]
fn a_peer_with_another_layout_version_is_refused_naming_both() {
    let _one = serial();
    flexloop_ipc::quiet_iceoryx2_logs();
    let inst = instance("layout");
    let dir = TempDir::new("layout");
    // The "old plant" holds the state service with its own type.
    let node = iceoryx2::prelude::NodeBuilder::new()
        .config(flexloop_ipc::iceoryx2_config().unwrap())
        .create::<flexloop_ipc::PooledIpc>()
        .unwrap();
    let name = format!("flexloop/{inst}/state");
    let _old = node
        .service_builder(&name.as_str().try_into().unwrap())
        .publish_subscribe::<OldPlantState>()
        .max_publishers(1)
        .max_subscribers(1)
        .history_size(0)
        .subscriber_max_buffer_size(1)
        .enable_safe_overflow(true)
        .create()
        .unwrap();
    let out = controller_cmd(&["--instance", &inst, "--out", &dir.path("c")])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("flexloop::PlantState::v1") && err.contains("flexloop::PlantState::v3"),
        "{err}"
    );
}
