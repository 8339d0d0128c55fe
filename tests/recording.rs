//! The recorder through the real binaries: `flexloop run` records run.mcap
//! as the run goes, `flexloop report` makes tables from it alone, and a
//! kill of the plant or of the recorder loses what docs/recording.md says
//! and no more. Behaviour only; short runs, unique instance names.

mod common;

use common::{TempDir, flexloop, instance};
use serde_json::Value;
use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Messages per topic, and the `seq` of each state, of an MCAP file read
/// with the `mcap` crate's own reader: a finished file through
/// `MessageStream`, an unfinished one as far as it goes.
fn read_mcap(path: &std::path::Path) -> (BTreeMap<String, usize>, Vec<u64>, bool) {
    let buf = std::fs::read(path).unwrap();
    let finished = matches!(mcap::Summary::read(&buf), Ok(Some(_)));
    let mut topics = BTreeMap::new();
    let mut seqs = Vec::new();
    let stream =
        mcap::MessageStream::new_with_options(&buf, mcap::read::Options::IgnoreEndMagic.into())
            .unwrap();
    for m in stream {
        let Ok(m) = m else { break };
        *topics.entry(m.channel.topic.clone()).or_insert(0) += 1;
        assert_eq!(m.channel.message_encoding, "json");
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        if m.channel.topic == "/flexloop/state" {
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            seqs.push(v["seq"].as_u64().unwrap());
        }
    }
    (topics, seqs, finished)
}

/// State messages in closed chunks of a file being written (0 while it
/// does not exist or has no chunk yet).
fn states_so_far(path: &std::path::Path) -> usize {
    let Ok(buf) = std::fs::read(path) else {
        return 0;
    };
    let opts = mcap::read::Options::IgnoreEndMagic.into();
    let Ok(stream) = mcap::MessageStream::new_with_options(&buf, opts) else {
        return 0;
    };
    stream
        .map_while(Result::ok)
        .filter(|m| m.channel.topic == "/flexloop/state")
        .count()
}

fn json(path: impl AsRef<std::path::Path>) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn a_run_records_one_state_and_one_torque_per_period_and_report_remakes_its_tables() {
    let dir = TempDir::new("rec-normal");
    let inst = instance("rec-normal");
    let out = dir.path("run");
    let o = flexloop(&[
        "run",
        "--case",
        "paper-case3",
        "--lockstep",
        "--duration",
        "0.5",
        "--no-rt",
        "--instance",
        &inst,
        "--out",
        &out,
        "--no-plots",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (topics, seqs, finished) = read_mcap(&dir.0.join("run/run.mcap"));
    assert!(finished, "the recorder closes its file: summary and footer");
    assert_eq!(topics["/flexloop/state"], 500, "{topics:?}");
    assert_eq!(topics["/flexloop/torque"], 500, "{topics:?}");
    assert_eq!(topics["/flexloop/latency"], 500, "{topics:?}");
    assert_eq!(seqs, (0..500).collect::<Vec<u64>>());
    // The configuration of both processes, and the loops' start and end.
    assert_eq!(topics["/flexloop/config"], 2, "{topics:?}");
    assert!(topics["/flexloop/events"] >= 4, "{topics:?}");
    let s = json(dir.0.join("run/summary.json"));
    assert_eq!(s["recording"]["finished"], true);
    assert_eq!(s["recording"]["recorder"]["records_lost"], 0);
    for who in ["plant", "controller"] {
        assert_eq!(
            s["allocations_in_loop"][who], 0,
            "{}",
            s["allocations"][who]
        );
    }
    // From the recording alone: the same trajectory, bit for bit.
    let rep = dir.path("rep");
    let r = flexloop(&[
        "report",
        &dir.path("run/run.mcap"),
        "--out",
        &rep,
        "--no-plots",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let a = std::fs::read(dir.0.join("run/trajectory.csv")).unwrap();
    let b = std::fs::read(dir.0.join("rep/trajectory.csv")).unwrap();
    assert!(a == b, "the report's trajectory differs from the run's");
    let rs = json(dir.0.join("rep/summary.json"));
    assert_eq!(rs["cycles"], 500);
    assert_eq!(rs["errors"], s["errors"]);
    assert!(dir.0.join("rep/round_trip.hgrm").exists());
}

#[test]
fn a_killed_plant_leaves_every_state_up_to_its_death_and_a_report() {
    let dir = TempDir::new("rec-plant");
    let inst = instance("rec-plant");
    let out = dir.path("run");
    let started = Instant::now();
    let o = flexloop(&[
        "run",
        "--case",
        "paper-case1",
        "--duration",
        "3",
        "--no-rt",
        "--instance",
        &inst,
        "--out",
        &out,
        "--no-plots",
        "--inject-plant",
        "exit=400",
        "--liveness-s",
        "5",
    ]);
    // The launcher noticed the death at once, not after the 5 s liveness.
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "{:?}",
        started.elapsed()
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("the plant ended"), "{err}");
    assert!(
        !dir.0.join("run/plant.json").exists(),
        "the plant wrote nothing"
    );
    let (topics, seqs, finished) = read_mcap(&dir.0.join("run/run.mcap"));
    assert!(
        finished,
        "the recorder outlives the plant and closes its file"
    );
    // Every period the plant finished before its death (it dies in 400).
    assert_eq!(seqs, (0..400).collect::<Vec<u64>>(), "{topics:?}");
    let s = json(dir.0.join("run/summary.json"));
    assert_eq!(s["cycles"], 400);
    assert!(s["errors"]["joint_pos_deg"]["peak"][0].as_f64().unwrap() > 0.0);
    let (head, rows) = common::csv(dir.0.join("run/trajectory.csv"));
    assert_eq!(rows.len(), 400, "{head:?}");
}

/// The recorder's pid, found through /proc by its command line (the
/// instance is unique to this test).
fn recorder_pid(inst: &str) -> Option<i32> {
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let cmd = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if cmd.contains(" recorder ") && cmd.contains(inst) {
            return Some(pid);
        }
    }
    None
}

#[test]
fn a_killed_recorder_changes_nothing_in_the_loops_and_leaves_a_readable_file() {
    let dir = TempDir::new("rec-kill");
    let inst = instance("rec-kill");
    let out = dir.path("run");
    let run = Command::new(env!("CARGO_BIN_EXE_flexloop"))
        .args([
            "run",
            "--case",
            "paper-case1",
            "--duration",
            "1",
            "--no-rt",
            "--instance",
            &inst,
            "--out",
            &out,
            "--no-plots",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Kill the recorder once the plant is recording (state messages in a
    // closed chunk), well before the 1 s run ends.
    let mcap = dir.0.join("run/run.mcap");
    let deadline = Instant::now() + Duration::from_secs(20);
    let pid = loop {
        assert!(Instant::now() < deadline, "no recording appeared");
        if let Some(pid) = recorder_pid(&inst)
            && states_so_far(&mcap) >= 50
        {
            break pid;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    // SAFETY-free: a signal to a process this test's launcher started.
    assert!(
        Command::new("kill")
            .args(["-9", &pid.to_string()])
            .status()
            .unwrap()
            .success()
    );
    let o = run.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("the recorder ended"), "{err}");
    // The loops: every period run, to the end, nothing allocated (misses
    // are not asserted: a busy machine makes them with or without it).
    let s = json(dir.0.join("run/summary.json"));
    assert_eq!(s["cycles"], 1000);
    assert_eq!(s["stopped_early"], false);
    let (_, rows) = common::csv(dir.0.join("run/trajectory.csv"));
    assert_eq!(rows.len(), 1000, "the plant's own record, whole");
    for who in ["plant", "controller"] {
        assert_eq!(
            s["allocations_in_loop"][who], 0,
            "{}",
            s["allocations"][who]
        );
    }
    // The file: unfinished, readable front to back, the states in order
    // from period 0 up to the last closed chunk.
    let (_, seqs, finished) = read_mcap(&mcap);
    assert!(!finished);
    assert!(seqs.len() >= 50 && seqs.len() < 1000, "{}", seqs.len());
    assert_eq!(seqs, (0..seqs.len() as u64).collect::<Vec<u64>>());
    let rep = dir.path("rep");
    let r = flexloop(&[
        "report",
        &mcap.display().to_string(),
        "--out",
        &rep,
        "--no-plots",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stderr).contains("unfinished"));
    assert_eq!(
        json(dir.0.join("rep/summary.json"))["recording"]["finished"],
        false
    );
}

#[test]
fn an_output_path_that_cannot_be_written_is_refused_before_anything_starts() {
    let dir = TempDir::new("rec-bad");
    let file = dir.0.join("a-file");
    std::fs::write(&file, "not a directory").unwrap();
    let out = file.join("run").display().to_string();
    let inst = instance("rec-bad");
    let o = flexloop(&[
        "run",
        "--duration",
        "0.2",
        "--no-rt",
        "--instance",
        &inst,
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("cannot write to the output directory"),
        "{err}"
    );
    assert!(
        !err.contains("flexloop-plant") && !err.contains("recorder"),
        "{err}"
    );
    // `flexloop report` of something that is not a recording: also 2.
    let r = flexloop(&["report", &file.display().to_string()]);
    assert_eq!(r.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&r.stderr)
            .trim_end()
            .lines()
            .count(),
        1
    );
}

#[test]
fn a_full_disk_is_reported_by_the_recorder_and_the_loops_go_on() {
    let dir = TempDir::new("rec-full");
    let inst = instance("rec-full");
    let out = dir.path("run");
    // The file may not grow past 60 kB: from then on every write fails
    // with ENOSPC, as on a full disk.
    let o = flexloop(&[
        "run",
        "--case",
        "paper-case1",
        "--duration",
        "1",
        "--no-rt",
        "--instance",
        &inst,
        "--out",
        &out,
        "--no-plots",
        "--record-max-bytes",
        "60000",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("flexloop-recorder: error:") && err.contains("No space left"),
        "{err}"
    );
    // What was lost is counted.
    let line = err
        .lines()
        .find(|l| l.contains("messages not written"))
        .unwrap();
    let lost: u64 = line
        .split(", ")
        .find(|p| p.ends_with("messages not written"))
        .and_then(|p| p.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!(lost > 0, "{line}");
    let s = json(dir.0.join("run/summary.json"));
    assert_eq!(s["cycles"], 1000);
    for who in ["plant", "controller"] {
        assert_eq!(
            s["allocations_in_loop"][who], 0,
            "{}",
            s["allocations"][who]
        );
    }
    // The chunks written before the disk filled read back, in order.
    let (_, seqs, finished) = read_mcap(&dir.0.join("run/run.mcap"));
    assert!(!finished);
    assert!(seqs.len() < 1000);
    assert_eq!(seqs, (0..seqs.len() as u64).collect::<Vec<u64>>());
}
