//! `flexloop top` through the real binary: it follows a recording while
//! `flexloop run` writes it, ends when the recorder closes the file, and
//! its counts are the run's; a recording that stops growing unfinished,
//! or bad input, ends it with one line. Behaviour only: no latency is
//! asserted.

use crate::common;

use common::{TempDir, bin, flexloop, instance, run};
use serde_json::Value;
use std::process::{Command, Stdio};

#[test]
fn top_follows_a_running_loop_and_ends_with_its_counts() {
    let dir = TempDir::new("top-live");
    let inst = instance("top-live");
    let out = dir.path("run");
    // Started first: it waits for the recording to appear.
    let top = Command::new(bin("flexloop"))
        .args(["top", &out, "--interval-s", "0.2", "--idle-s", "30"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let ran = run(&inst, &out, &["--case", "paper-case1", "--duration", "2"]);
    assert!(
        ran.status.success(),
        "{}",
        String::from_utf8_lossy(&ran.stderr)
    );
    let o = top.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // Not a terminal: one line per interval while the run goes.
    let progress: Vec<u64> = text
        .lines()
        .filter(|l| l.contains(" periods, t = "))
        .map(|l| l.split(' ').next().unwrap().parse().unwrap())
        .collect();
    assert!(progress.len() >= 3, "{text}");
    assert!(progress.windows(2).all(|w| w[1] >= w[0]), "{progress:?}");
    assert!(
        progress.first() < progress.last(),
        "it saw the run grow: {progress:?}"
    );
    // The end: the run's own counts.
    let s: Value =
        serde_json::from_slice(&std::fs::read(dir.0.join("run/summary.json")).unwrap()).unwrap();
    let last = text
        .lines()
        .rev()
        .find(|l| l.contains(" periods, t = "))
        .unwrap();
    let misses = s["deadline_misses"].as_u64().unwrap();
    assert!(last.starts_with("2000 periods"), "{last}");
    assert!(
        last.contains(&format!(", {misses} deadline misses")),
        "{last} / {misses}"
    );
    assert!(text.contains("the recorder closed"), "{text}");
    assert!(text.contains("plant ended"), "the newest events: {text}");
}

#[test]
fn a_recording_that_stops_growing_unfinished_ends_top_with_one_line() {
    let dir = TempDir::new("top-cut");
    let inst = instance("top-cut");
    let out = dir.path("run");
    let ran = run(
        &inst,
        &out,
        &["--case", "paper-case1", "--lockstep", "--duration", "0.3"],
    );
    assert!(
        ran.status.success(),
        "{}",
        String::from_utf8_lossy(&ran.stderr)
    );
    // As a killed recorder leaves it: cut in the middle of a chunk.
    let whole = std::fs::read(dir.0.join("run/run.mcap")).unwrap();
    let cut = dir.0.join("cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    let o = flexloop(&["top", &cut.display().to_string(), "--idle-s", "0.5"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("is unfinished"), "{err}");
    assert!(String::from_utf8_lossy(&o.stdout).contains(" periods, t = "));
}

#[test]
fn bad_input_is_one_line_and_exit_2() {
    let dir = TempDir::new("top-bad");
    let not_mcap = dir.0.join("x.mcap");
    std::fs::write(&not_mcap, "not an mcap file").unwrap();
    let missing = dir.0.join("never.mcap");
    for (args, says) in [
        (vec![not_mcap.display().to_string()], "is not an MCAP file"),
        (
            vec![
                missing.display().to_string(),
                "--idle-s".into(),
                "0.2".into(),
            ],
            "no recording at",
        ),
        (vec!["--interval-s".into(), "0".into()], "--interval-s"),
    ] {
        let mut a = vec!["top".to_string()];
        a.extend(args);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let o = flexloop(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(says), "{err}");
    }
}
