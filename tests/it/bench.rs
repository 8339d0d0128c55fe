//! `flexloop bench` through the real binary: behaviour only, no latency or
//! duration asserted. Every run gets unique iceoryx2 service and socket
//! names from its process id; each peer removes its resources on exit.

use crate::common;

use common::{TempDir, flexloop};
use serde_json::Value;

#[test]
fn a_short_bench_gives_json_with_every_section_and_consistent_counts() {
    let dir = TempDir::new("bench");
    let out_dir = dir.path("b");
    let mut args = SHORT.to_vec();
    args.extend(["--json", "--out", &out_dir]);
    let out = flexloop(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    let cycles = v["settings"]["cycles"].as_u64().unwrap();
    assert_eq!(cycles, 300);
    let all = v["sections"].as_array().unwrap();
    // cyclictest's row is there when it is installed (its own tests below).
    let sections: Vec<&Value> = all.iter().filter(|s| s["kind"] != "cyclictest").collect();
    let kinds: Vec<&str> = sections
        .iter()
        .map(|s| s["kind"].as_str().unwrap())
        .collect();
    assert_eq!(
        kinds,
        [
            "timer-floor",
            "iceoryx2",
            "uds",
            "flexloop",
            "flexloop-null-law"
        ],
        "{v}"
    );
    let timer = sections[0];
    // Five interleaved slices by default, each kind's merged.
    let rounds = v["settings"]["rounds"].as_u64().unwrap();
    assert_eq!(rounds, 5);
    // The timer has no handshake period (one per slice); corrected records
    // can only add.
    assert_eq!(timer["cycles"].as_u64(), Some(cycles - rounds));
    assert!(timer["latency_us"]["wakeup"]["count"].as_u64().unwrap() >= cycles - rounds);
    // The spread over the slices: lowest and highest per-slice p50 and p99.
    for &s in &sections {
        let key = if s["kind"] == "timer-floor" {
            "wakeup"
        } else {
            "round_trip"
        };
        let sp = &s["spread"][key];
        assert_eq!(sp["slices"].as_u64(), Some(rounds), "{s}");
        for q in ["p50", "p99"] {
            let (lo, hi) = (sp[q][0].as_f64().unwrap(), sp[q][1].as_f64().unwrap());
            assert!(lo <= hi, "{q}: {sp}");
        }
    }
    for &s in &sections[1..] {
        assert_eq!(s["wake"], "event");
        assert_eq!(s["cycles"].as_u64(), Some(cycles), "{s}");
        // Every period is answered in time (a round trip) or missed.
        let answered = s["latency_us"]["round_trip"]["count"].as_u64().unwrap();
        let misses = s["deadline_misses"].as_u64().unwrap();
        assert_eq!(answered + misses, cycles, "{s}");
        for k in ["p50", "p90", "p99", "p99.9", "p99.99", "max"] {
            assert!(s["latency_us"]["round_trip"][k].is_number(), "{k}: {s}");
        }
        // The merged histogram, and its mergeable counts.
        let merged = dir.0.join("b").join(s["dir"].as_str().unwrap());
        for f in ["round_trip.hgrm", "round_trip.counts.json"] {
            assert!(merged.join(f).exists(), "{}", merged.join(f).display());
        }
    }
    assert!(sections[3]["latency_us"]["control_law"].is_object());
    // Ratios: flexloop, null law and Unix socket against iceoryx2, plant
    // wake-up against the timer; four targets, and with cyclictest the
    // misses over the rounds the hypervisor left alone, if any was.
    assert_eq!(v["ratios"].as_array().unwrap().len(), 4, "{}", v["ratios"]);
    let targets = v["targets"].as_array().unwrap();
    let (quiet, every_round): (Vec<_>, Vec<_>) = targets.iter().partition(|t| {
        t["target"]
            .as_str()
            .is_some_and(|t| t.contains("rounds the hypervisor stole"))
    });
    assert_eq!(every_round.len(), 4, "{targets:?}");
    assert!(
        quiet.len() <= usize::from(cyclictest().is_some()),
        "{quiet:?}"
    );
    assert!(targets.iter().all(|t| t["met"].is_boolean()));
    // What the hypervisor stole while each row ran, ms.
    assert!(
        sections
            .iter()
            .all(|s| s["steal_ms"].as_f64().is_some_and(|ms| ms >= 0.0)),
        "{sections:?}"
    );
    for f in [
        "bench.json",
        "latency_percentiles.png",
        "latency_percentiles.svg",
    ] {
        assert!(dir.0.join("b").join(f).exists(), "{f}");
    }
}

/// cyclictest on this machine's PATH, if any.
fn cyclictest() -> Option<std::path::PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join("cyclictest"))
        .find(|p| p.is_file())
}

const SHORT: [&str; 7] = [
    "bench",
    "--duration",
    "0.3",
    "--wake",
    "event",
    "--priority",
    "0",
];

#[test]
fn a_bench_without_cyclictest_says_so_in_one_line_and_completes() {
    // A PATH without cyclictest; flexloop is started by its absolute path
    // and starts its loops from its own executable.
    let empty = TempDir::new("bench-no-cyclictest");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_flexloop"))
        .args(SHORT)
        .env("PATH", &empty.0)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let said: Vec<&str> = stdout
        .lines()
        .filter(|l| l.contains("cyclictest"))
        .collect();
    assert_eq!(said.len(), 1, "{stdout}");
    assert!(said[0].contains("not found on PATH"), "{stdout}");
    // The bench went on: the floors, the loops and the targets.
    for row in [
        "OS timer floor [event] wake-up",
        "flexloop [event] round trip",
        "wake-up floor [event]: OS timer floor",
        "targets",
    ] {
        assert!(stdout.contains(row), "`{row}` not in {stdout}");
    }
}

#[test]
fn a_failing_cyclictest_is_one_line_and_the_bench_completes() {
    // A `cyclictest` on PATH that refuses, as one without permission would.
    use std::os::unix::fs::PermissionsExt;
    let fake = TempDir::new("bench-bad-cyclictest");
    let exe = fake.0.join("cyclictest");
    std::fs::write(
        &exe,
        "#!/bin/sh\nprintf 'unable to set priority\\n' >&2\nexit 1\n",
    )
    .unwrap();
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_flexloop"))
        .args(SHORT)
        .args(["--json"])
        .env("PATH", &fake.0)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let said: Vec<&str> = err.lines().filter(|l| l.contains("cyclictest")).collect();
    assert_eq!(said.len(), 1, "{err}");
    assert!(said[0].contains("unable to set priority"), "{err}");
    let v: Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    let sections = v["sections"].as_array().unwrap();
    assert!(sections.iter().all(|s| s["kind"] != "cyclictest"), "{v}");
    assert_eq!(v["wake_up_floors"][0]["floor"], "timer-floor", "{v}");
    assert_eq!(v["targets"].as_array().unwrap().len(), 4);
}

#[test]
fn a_bench_with_cyclictest_shows_its_row_and_takes_the_lower_floor() {
    if cyclictest().is_none() {
        println!("skipped: cyclictest is not installed (Debian package rt-tests)");
        return;
    }
    let dir = TempDir::new("bench-cyclictest");
    let b = dir.path("b");
    let mut args = SHORT.to_vec();
    args.extend(["--out", b.as_str()]);
    let out = flexloop(&args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("cyclictest [event] wake-up"), "{stdout}");
    assert!(stdout.contains("1 µs buckets"), "{stdout}");
    assert!(!stdout.contains("not found on PATH"), "{stdout}");
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.0.join("b/bench.json")).unwrap())
            .unwrap();
    let sections = v["sections"].as_array().unwrap();
    let ct = sections
        .iter()
        .find(|s| s["kind"] == "cyclictest")
        .expect("a cyclictest section");
    let timer = sections
        .iter()
        .find(|s| s["kind"] == "timer-floor")
        .unwrap();
    // As many wake-ups as asked for, in the same percentile form.
    assert_eq!(ct["cycles"].as_u64(), Some(300), "{ct}");
    assert_eq!(ct["latency_us"]["wakeup"]["count"].as_u64(), Some(300));
    // In five slices of 60 periods, as every other loop.
    assert!(
        ct["rt"]["command"].as_str().unwrap().contains("-l60"),
        "{ct}"
    );
    assert_eq!(ct["spread"]["wakeup"]["slices"].as_u64(), Some(5), "{ct}");
    // The floor the wake-ups are compared with is the lower by p99.
    let p99 = |s: &Value| s["latency_us"]["wakeup"]["p99"].as_f64().unwrap();
    let lower = if p99(ct) < p99(timer) {
        "cyclictest"
    } else {
        "timer-floor"
    };
    let floors = v["wake_up_floors"].as_array().unwrap();
    assert_eq!(floors.len(), 1, "{floors:?}");
    assert_eq!(floors[0]["floor"], lower, "{floors:?}");
    assert!(stdout.contains("wake-up floor [event]: "), "{stdout}");
}

#[test]
fn bad_bench_options_give_a_one_line_error() {
    for (args, needle) in [
        (&["bench", "--wake", "sleep"][..], "--wake"),
        (&["bench", "--cpus", "0"][..], "--cpus"),
        (&["bench", "--deadline-us", "5000"][..], "--deadline-us"),
        (&["bench", "--rate", "0"][..], "--rate"),
        (&["bench", "--payload", "4"][..], "--payload"),
        (&["bench", "--priority", "100"][..], "--priority"),
        (&["bench", "--rounds", "0"][..], "--rounds"),
        (
            &["bench", "--duration", "0.03", "--rounds", "5"][..],
            "--rounds",
        ),
    ] {
        let out = flexloop(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
}
