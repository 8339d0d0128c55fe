//! `flexloop bench` through the real binary: behaviour only, no latency or
//! duration asserted. Every run gets unique iceoryx2 service and socket
//! names from its process id; each peer removes its resources on exit.

mod common;

use common::{TempDir, flexloop};
use serde_json::Value;

#[test]
fn a_short_bench_gives_json_with_every_section_and_consistent_counts() {
    let dir = TempDir::new("bench");
    let out = flexloop(&[
        "bench",
        "--duration",
        "0.3",
        "--wake",
        "event",
        "--priority",
        "0",
        "--json",
        "--out",
        &dir.path("b"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    let cycles = v["settings"]["cycles"].as_u64().unwrap();
    assert_eq!(cycles, 300);
    let sections = v["sections"].as_array().unwrap();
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
    let timer = &sections[0];
    // The timer has no handshake period; corrected records can only add.
    assert_eq!(timer["cycles"].as_u64(), Some(cycles - 1));
    assert!(timer["latency_us"]["wakeup"]["count"].as_u64().unwrap() >= cycles - 1);
    for s in &sections[1..] {
        assert_eq!(s["wake"], "event");
        assert_eq!(s["cycles"].as_u64(), Some(cycles), "{s}");
        // Every period is answered in time (a round trip) or missed.
        let answered = s["latency_us"]["round_trip"]["count"].as_u64().unwrap();
        let misses = s["deadline_misses"].as_u64().unwrap();
        assert_eq!(answered + misses, cycles, "{s}");
        for k in ["p50", "p90", "p99", "p99.9", "p99.99", "max"] {
            assert!(s["latency_us"]["round_trip"][k].is_number(), "{k}: {s}");
        }
        let hgrm = dir
            .0
            .join("b")
            .join(s["dir"].as_str().unwrap())
            .join("round_trip.hgrm");
        assert!(hgrm.exists(), "{}", hgrm.display());
    }
    assert!(sections[3]["latency_us"]["control_law"].is_object());
    // Ratios: flexloop, null law and Unix socket against iceoryx2, plant
    // wake-up against the timer; four targets.
    assert_eq!(v["ratios"].as_array().unwrap().len(), 4, "{}", v["ratios"]);
    let targets = v["targets"].as_array().unwrap();
    assert_eq!(targets.len(), 4);
    assert!(targets.iter().all(|t| t["met"].is_boolean()));
    for f in [
        "bench.json",
        "latency_percentiles.png",
        "latency_percentiles.svg",
    ] {
        assert!(dir.0.join("b").join(f).exists(), "{f}");
    }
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
    ] {
        let out = flexloop(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
}
