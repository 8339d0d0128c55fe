//! Runs of any length (issue 22): memory that does not grow with the run,
//! a repeated helix that lockstep runs exactly as the offline simulation
//! does, a run with no end that a signal ends cleanly, and a soak's
//! verdict. Behaviour only: no latency or duration is asserted.

use crate::common;

use common::{TempDir, flexloop, instance, run};
use serde_json::Value;

fn json(path: impl AsRef<std::path::Path>) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Paper case 3 on the helix forth and back, 1 s a way.
const REPEATED: &str = "name = \"repeated\"
elements = 2
rate_hz = 1000.0
duration_s = 4.5
[controller]
mass_scale = 0.75
stiffness_scale = 1.25
[robust]
enabled = true
[trajectory]
repeat = true
";

#[test]
fn a_repeated_helix_in_lockstep_equals_the_offline_simulation_cycle_by_cycle() {
    let dir = TempDir::new("repeated");
    let scenario = dir.path("repeated.toml");
    std::fs::write(&scenario, REPEATED).unwrap();
    let inst = instance("repeated");
    let out = run(
        &inst,
        &dir.path("run"),
        &["--scenario", &scenario, "--lockstep"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let sim = flexloop(&[
        "sim",
        "--scenario",
        &scenario,
        "--out",
        &dir.path("sim"),
        "--no-plots",
    ]);
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    for file in ["trajectory.csv", "cycles.csv"] {
        let a = std::fs::read(dir.0.join("run").join(file)).unwrap();
        let b = std::fs::read(dir.0.join("sim").join(file)).unwrap();
        assert!(a == b, "{file}: lockstep differs from the offline run");
    }
    // Two whole cycles of 2 s and a quarter one; the arm kept moving in
    // stage I (no switch to stage II on a path that never ends).
    let cycles = std::fs::read_to_string(dir.0.join("run/cycles.csv")).unwrap();
    assert_eq!(cycles.lines().count(), 1 + 3, "{cycles}");
    let s = json(dir.0.join("run/summary.json"));
    assert_eq!(s["repeat"]["complete"], 2, "{}", s["repeat"]);
    assert_eq!(s["repeat"]["partial"]["records"], 500);
    let worst = &s["repeat"]["worst"]["tip_pos_m"]["peak"];
    let whole = &s["errors"]["tip_pos_m"]["peak"];
    for i in 0..3 {
        assert!(worst[i].as_f64().unwrap() <= whole[i].as_f64().unwrap());
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("repeated helix: 2 complete cycles of 2 s"),
        "{stdout}"
    );
}

/// Peak resident memory (VmHWM) of each loop's process, kB, from its
/// report.
fn peaks(dir: &std::path::Path) -> [u64; 2] {
    ["plant.json", "controller.json"].map(|f| {
        let j = json(dir.join(f));
        j["memory"]["peak_rss_kb"]
            .as_u64()
            .unwrap_or_else(|| panic!("{f}: no memory figure: {}", j["memory"]))
    })
}

#[test]
fn the_loops_memory_does_not_grow_with_the_run_length() {
    // 1,000 and 10,000 periods: every record used to be kept, 1.3 kB a
    // period (12 MB more for the longer run); now nothing per period is.
    let dir = TempDir::new("memory");
    let mut got = Vec::new();
    for (tag, duration) in [("short", "1"), ("long", "10")] {
        let out_dir = dir.path(tag);
        let out = run(
            &instance(&format!("memory-{tag}")),
            &out_dir,
            &[
                "--case",
                "paper-case1",
                "--lockstep",
                "--duration",
                duration,
                "--no-record",
            ],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        got.push(peaks(std::path::Path::new(&out_dir)));
    }
    let rows = std::fs::read_to_string(dir.0.join("long/trajectory.csv")).unwrap();
    assert_eq!(rows.lines().count(), 1 + 10_000);
    for (side, i) in [("plant", 0), ("controller", 1)] {
        let (short, long) = (got[0][i], got[1][i]);
        assert!(
            long <= short + 1024,
            "{side}: peak RSS {short} kB for 1 s, {long} kB for 10 s"
        );
    }
    // The recorder too (its figures in summary.json, from its file). In
    // real time, so that its chunks (one every 100 ms) hold as many
    // records in both runs: in lockstep they hold what the loops made
    // meanwhile, more the faster the machine (up to 1 MB a chunk), and a
    // recorder behind the loops has touched more of the shared segments'
    // 4,096 slots.
    let mut recorder = Vec::new();
    for (tag, duration) in [("short-rec", "1"), ("long-rec", "10")] {
        let out_dir = dir.path(tag);
        let flags = ["--case", "paper-case1", "--duration", duration];
        let out = run(&instance(&format!("memory-{tag}")), &out_dir, &flags);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let s = json(std::path::Path::new(&out_dir).join("summary.json"));
        let peak = s["memory"]["recorder"]["peak_rss_kb"].as_u64();
        recorder.push(peak.unwrap_or_else(|| panic!("no recorder memory: {}", s["memory"])));
    }
    assert!(
        recorder[1] <= recorder[0] + 1024,
        "recorder: peak RSS {} kB for 1 s, {} kB for 10 s",
        recorder[0],
        recorder[1]
    );
}

#[test]
fn a_soak_over_its_miss_budget_exits_3_with_its_summary() {
    let dir = TempDir::new("max-misses");
    // A controller that drops a tenth of its torques: the plant misses
    // those deadlines (never 20 in a row, so no safe mode).
    let flags = |budget: &'static str| {
        [
            "--case",
            "paper-case1",
            "--duration",
            "1",
            "--no-record",
            "--inject-controller",
            "drop=0.1,seed=3",
            "--max-misses",
            budget,
        ]
    };
    let over = run(&instance("misses-over"), &dir.path("over"), &flags("0"));
    assert_eq!(
        over.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&over.stderr)
    );
    let stderr = String::from_utf8_lossy(&over.stderr);
    assert!(
        stderr.contains("more than --max-misses 0 allows"),
        "{stderr}"
    );
    let s = json(dir.0.join("over/summary.json"));
    assert!(s["deadline_misses"].as_u64().unwrap() > 0);
    let within = run(
        &instance("misses-within"),
        &dir.path("within"),
        &flags("100000"),
    );
    assert!(
        within.status.success(),
        "{}",
        String::from_utf8_lossy(&within.stderr)
    );
}

#[test]
fn lengths_rates_and_times_that_cannot_work_are_refused_before_anything_starts() {
    let dir = TempDir::new("bad-length");
    for (flags, needle) in [
        (&["--duration", "0.0004"][..], "is not one period"),
        (&["--duration", "1e300"][..], "too long to count"),
        (&["--duration", "nan"][..], "`duration_s` must be positive"),
        (&["--duration", "-1"][..], "`duration_s` must be positive"),
        // 1e20 s once overflowed a clock reading plus it, and panicked.
        (
            &["--liveness-s", "1e20"][..],
            "--liveness-s must be in (0, 3600]",
        ),
        (
            &["--liveness-s", "0"][..],
            "--liveness-s must be in (0, 3600]",
        ),
    ] {
        let out = run(&instance("bad-length"), &dir.path("run"), flags);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {stderr}");
        assert!(stderr.contains(needle), "{flags:?}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    }
    // A recording's settings with no recording are refused, not ignored.
    for flag in ["--split-seconds=60", "--keep-pieces=2", "--encoding=json"] {
        let out = run(
            &instance("bad-length"),
            &dir.path("run"),
            &["--no-record", flag],
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag}: {stderr}");
        assert!(stderr.contains("cannot be used with"), "{flag}: {stderr}");
    }
    // An offline run needs an end.
    std::fs::write(dir.0.join("inf.toml"), "name = \"inf\"\nduration_s = inf\n").unwrap();
    let out = flexloop(&[
        "sim",
        "--scenario",
        &dir.path("inf.toml"),
        "--out",
        &dir.path("sim"),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("an offline run needs an end"), "{stderr}");
    assert!(!dir.0.join("sim").exists());
}

/// The default case stopped at each of periods `stops` for 30 periods
/// (the watchdog's 20 ms pass: safe mode, then the controller's takeover,
/// which holds the arm from then on): the largest |rate| of the plant's
/// coordinates (joints and links) over each of `windows`, and the joints
/// at the end of each window.
fn after_takeovers(stops: &[u64], windows: &[(u64, u64)]) -> (Vec<f64>, Vec<[f64; 3]>) {
    use flexloop_msgs::PlantState;
    use flexloop_node::PeriodRecord;
    use flexloop_node::task::{Law, Start, answer_of, controller_task, plant_task};

    let mut scenario = flexloop::scenario::Scenario::preset(flexloop::scenario::DEFAULT_CASE)
        .expect("the default case");
    let end = windows.iter().map(|w| w.1).max().unwrap();
    scenario.duration_s = end as f64 / scenario.rate_hz;
    let cfg = scenario.to_config().unwrap();
    let mut plant = plant_task(&cfg, Start::default()).unwrap();
    let mut ctrl = controller_task(&cfg, Law::F64).unwrap();
    let (mut st, mut rec) = (PlantState::default(), PeriodRecord::default());
    let mut peaks = vec![0.0f64; windows.len()];
    let mut joints = vec![[0.0; 3]; windows.len()];
    let mut transitions = 0;
    for k in 0..end {
        plant.state(k, &mut st);
        let answer = ctrl.step(&st).map(|c| answer_of(&st, &c));
        let missed = stops.iter().any(|s| (*s..s + 30).contains(&k));
        let settled = plant.settle(k, if missed { None } else { answer.as_ref() }, &mut rec);
        transitions += settled.transitions.iter().flatten().count();
        let rate = st.qd[..st.n_coords as usize]
            .iter()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        for (i, w) in windows.iter().enumerate() {
            if (w.0..w.1).contains(&k) {
                peaks[i] = peaks[i].max(rate);
                joints[i] = [st.q[0], st.q[1], st.q[2]];
            }
        }
        plant
            .advance()
            .unwrap_or_else(|e| panic!("period {k}: {e}"));
    }
    assert_eq!(transitions, 3 * stops.len(), "safe mode, resume, resumed");
    assert!(st.flags & flexloop_msgs::PLANT_STOPPED != 0);
    (peaks, joints)
}

#[test]
fn the_takeover_of_a_stopped_default_case_holds_the_arm_with_its_vibration_decaying() {
    // The default case's plant (NE = 8) is finer than the controller's
    // model (NE = 2, 25 % light and stiff). Stage I's joint inversion on a
    // stationary reference, the hold before, made the link rates grow
    // tenfold in some 80 s (measured: from 1e-3 to 1e-2 between 30 and
    // 130 s after the takeover, diverging after 530 s). Stopped at rest
    // 20 s into the run, the hold must make them decay instead. Stopped
    // again at 62 s, the second takeover must hold the arm where the
    // first did: re-holding where the arm had settled let it sink by the
    // hold's static offset at every takeover (0.0072 rad of joint 2 each;
    // 30 takeovers in an hour ended 11 degrees low).
    let windows = [(40_000, 60_000), (100_000, 120_000)];
    let (peaks, joints) = after_takeovers(&[20_000, 62_000], &windows);
    assert!(peaks[0] > 0.0, "{peaks:?}");
    assert!(
        peaks[1] < 0.5 * peaks[0],
        "the vibration does not decay: {peaks:?}"
    );
    for i in 0..3 {
        let moved = (joints[1][i] - joints[0][i]).abs();
        assert!(moved < 1e-4, "joint {i} moved {moved} rad: {joints:?}");
    }
}
