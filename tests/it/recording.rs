//! The recorder through the real binaries: `flexloop run` records run.mcap
//! as the run goes, `flexloop report` makes tables from it alone, and a
//! kill of the plant or of the recorder loses what docs/recording.md says
//! and no more, and a killed or stopped recorder changes nothing in the
//! loops (lockstep runs, compared with the same run without it). Behaviour
//! only; short runs, unique instance names.

use crate::common;

use common::{TempDir, flexloop, instance, run, run_command};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

/// The recording told to write `path`: `path` once closed whole, else
/// `path.partial` (being written, or left by a killed or broken recorder).
fn written(path: &Path) -> std::path::PathBuf {
    match path.exists() {
        true => path.to_owned(),
        false => flexloop_files::partial_path(path),
    }
}

/// Messages per topic, and the `seq` of each state, of an MCAP file read
/// with the `mcap` crate's own reader: a finished file through
/// `MessageStream`, an unfinished one as far as it goes. The per-period
/// channels are protobuf with the file's own descriptors (decoded with
/// them), the 3D scene's (`/flexloop/scene/...`) protobuf, every other
/// channel JSON with a JSON Schema.
fn read_mcap(path: &Path) -> (BTreeMap<String, usize>, Vec<u64>, bool) {
    let buf = std::fs::read(written(path)).unwrap();
    let finished = matches!(mcap::Summary::read(&buf), Ok(Some(_)));
    let mut topics = BTreeMap::new();
    let mut seqs = Vec::new();
    let stream =
        mcap::MessageStream::new_with_options(&buf, mcap::read::Options::IgnoreEndMagic.into())
            .unwrap();
    for m in stream {
        let Ok(m) = m else { break };
        *topics.entry(m.channel.topic.clone()).or_insert(0) += 1;
        let schema = m.channel.schema.as_ref().unwrap();
        let per_period = ["/flexloop/state", "/flexloop/torque", "/flexloop/latency"];
        let protobuf = per_period.contains(&m.channel.topic.as_str())
            || m.channel.topic.starts_with("/flexloop/scene/");
        let (encoding, schema_encoding) = match protobuf {
            true => ("protobuf", "protobuf"),
            false => ("json", "jsonschema"),
        };
        assert_eq!(m.channel.message_encoding, encoding, "{}", m.channel.topic);
        assert_eq!(schema.encoding, schema_encoding, "{}", m.channel.topic);
        if m.channel.topic == "/flexloop/state" {
            seqs.push(common::message_json(&m)["seq"].as_u64().unwrap());
        }
    }
    (topics, seqs, finished)
}

/// State messages in closed chunks of a file being written (0 while it
/// does not exist or has no chunk yet).
fn states_so_far(path: &Path) -> usize {
    let Ok(buf) = std::fs::read(written(path)) else {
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

fn json(path: impl AsRef<Path>) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// `flexloop report` of `dir`/run/run.mcap into `dir`/rep: its
/// trajectory.csv is the run's, byte for byte.
fn report_of_run_equals_its_trajectory(dir: &TempDir) {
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
}

#[test]
fn a_run_records_one_state_and_one_torque_per_period_and_report_remakes_its_tables() {
    let dir = TempDir::new("rec-normal");
    let inst = instance("rec-normal");
    let out = dir.path("run");
    let o = run(
        &inst,
        &out,
        &["--case", "paper-case3", "--lockstep", "--duration", "0.5"],
    );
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
    report_of_run_equals_its_trajectory(&dir);
    let rs = json(dir.0.join("rep/summary.json"));
    assert_eq!(rs["cycles"], 500);
    assert_eq!(rs["errors"], s["errors"]);
    assert!(dir.0.join("rep/round_trip.hgrm").exists());
    // The recording's latency windows (here one, cut short, written at
    // the close) are the plant's, row for row.
    assert_eq!(topics["/flexloop/latency_windows"], 1, "{topics:?}");
    let a = std::fs::read(dir.0.join("run/latency_windows.csv")).unwrap();
    let b = std::fs::read(dir.0.join("rep/latency_windows.csv")).unwrap();
    assert_eq!(
        String::from_utf8_lossy(&a),
        String::from_utf8_lossy(&b),
        "the recording's windows differ from the plant's"
    );
    assert_eq!(rs["latency_windows"], s["latency_windows"]);
}

#[test]
fn a_run_recorded_in_json_as_recordings_were_before_reports_the_same() {
    // `--encoding json`: the per-period channels as JSON with JSON
    // Schemas, as every recording before issue 22 has them; report reads
    // either.
    let dir = TempDir::new("rec-json");
    let inst = instance("rec-json");
    let flags = ["--case", "paper-case1", "--lockstep", "--duration", "0.3"];
    let o = run(
        &inst,
        &dir.path("run"),
        &[&flags[..], &["--encoding", "json"]].concat(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let buf = std::fs::read(dir.0.join("run/run.mcap")).unwrap();
    let state = mcap::MessageStream::new(&buf)
        .unwrap()
        .map(Result::unwrap)
        .find(|m| m.channel.topic == "/flexloop/state")
        .unwrap();
    assert_eq!(state.channel.message_encoding, "json");
    report_of_run_equals_its_trajectory(&dir);
    let bad = flexloop(&["run", "--encoding", "xml", "--lockstep"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("protobuf or json"));
}

#[test]
fn a_killed_plant_leaves_every_state_up_to_its_death_and_a_report() {
    let dir = TempDir::new("rec-plant");
    let inst = instance("rec-plant");
    let out = dir.path("run");
    let started = Instant::now();
    let o = run(
        &inst,
        &out,
        &[
            "--case",
            "paper-case1",
            "--duration",
            "3",
            "--inject-plant",
            "exit=400",
            "--liveness-s",
            "5",
        ],
    );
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
    // The report's, from the recording; the dead plant's own file keeps
    // the name that says it was cut short.
    assert!(dir.0.join("run/trajectory.csv.partial").exists());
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

/// Sends `sig` to `pid` (the recorder of this test's own run).
fn signal(pid: i32, sig: libc::c_int) {
    // SAFETY: kill with a pid and a signal number.
    #[allow(unsafe_code)]
    let r = unsafe { libc::kill(pid, sig) };
    assert_eq!(
        r,
        0,
        "kill {pid} {sig}: {}",
        std::io::Error::last_os_error()
    );
}

/// Waits until `pid` is stopped (state `T` in /proc/PID/stat): its
/// SIGSTOP has taken effect.
fn wait_until_stopped(pid: i32) {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
        // "PID (COMM) STATE ...": the state follows the last ')'.
        let state = stat
            .rsplit_once(')')
            .and_then(|(_, r)| r.trim().chars().next());
        if state == Some('T') {
            return;
        }
        assert!(Instant::now() < deadline, "{pid} does not stop: {stat}");
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Starts [`run_command`] with `flags` on `inst` into `dir`/run and, once
/// the recorder has at least 50 states in closed chunks of its file (the
/// loops are running and recorded), calls `at` with the recorder's pid;
/// the loops must still be running after it. The run's output.
fn run_and_at_recording(dir: &TempDir, inst: &str, flags: &[&str], at: impl FnOnce(i32)) -> Output {
    let run = run_command(inst, &dir.path("run"), flags)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mcap = dir.0.join("run/run.mcap");
    let deadline = Instant::now() + Duration::from_secs(20);
    let pid = loop {
        assert!(Instant::now() < deadline, "no recording appeared");
        if let Some(pid) = recorder_pid(inst)
            && states_so_far(&mcap) >= 50
        {
            break pid;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    at(pid);
    // The plant writes plant.json at its end.
    assert!(
        !dir.0.join("run/plant.json").exists(),
        "the loops ended before the recorder was signalled"
    );
    run.wait_with_output().unwrap()
}

/// What a run's loops did, from its output directory: trajectory.csv, and
/// summary.json, plant.json and controller.json without what the
/// machine's timing decides (the latency percentiles: their counts stay;
/// the plant's epoch, a clock reading, in the controller's last state;
/// the controller's repeats of the handshake's state, CPU use, how the
/// waits went) and without the recording's part.
fn loops(dir: &Path) -> (Vec<u8>, [Value; 3]) {
    let reports = ["summary.json", "plant.json", "controller.json"].map(|name| {
        let mut v = json(dir.join(name));
        let o = v.as_object_mut().unwrap();
        o.remove("recording");
        // What each process measured of its own memory, and the latency
        // by window: the machine's, not the loops' behaviour.
        o.remove("memory");
        o.remove("latency_windows");
        // Their CPU, and how their waits caught each sample (a timed
        // wait's margin and counts): the machine's timing too.
        o.remove("cpu");
        o.remove("wait");
        if let Some(Value::Object(latency)) = o.get_mut("latency_us") {
            for h in latency.values_mut() {
                *h = h["count"].clone();
            }
        }
        // Also the controller's repeats of state 0: the plant publishes
        // it again every 10 ms until the controller answers, so how many
        // it saw depends on how fast it started (0 or 1 on a busy
        // machine, with or without the recorder).
        for timed in [
            "/counters/last_state/0",
            "/counters/controller/last_state/0",
            "/counters/controller/repeated_samples",
        ] {
            if let Some(e) = v.pointer_mut(timed) {
                *e = Value::Null;
            }
        }
        if name == "controller.json"
            && let Some(e) = v.pointer_mut("/counters/repeated_samples")
        {
            *e = Value::Null;
        }
        v
    });
    (std::fs::read(dir.join("trajectory.csv")).unwrap(), reports)
}

/// Runs `flags` again without the recorder into `dir`/base and asserts
/// that the loops of `dir`/run did what they do without it: the same
/// trajectory, byte for byte, and the same counts (periods, misses, safe
/// mode, takeovers, rejected states, gaps, allocations, events, ...).
fn assert_loops_as_without_recorder(dir: &TempDir, inst: &str, flags: &[&str]) {
    let mut without = flags.to_vec();
    without.push("--no-record");
    let o = run(&format!("{inst}-base"), &dir.path("base"), &without);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (trajectory, reports) = loops(&dir.0.join("run"));
    let (base_trajectory, base_reports) = loops(&dir.0.join("base"));
    assert!(
        trajectory == base_trajectory,
        "the trajectory differs from the run without the recorder"
    );
    for (name, (a, b)) in ["summary.json", "plant.json", "controller.json"]
        .iter()
        .zip(reports.iter().zip(&base_reports))
    {
        assert_eq!(a, b, "{name} differs from the run without the recorder");
    }
}

/// A sorted run of numbers as its stretches of consecutive ones, each as
/// (first, one past the last).
fn stretches(seqs: &[u64]) -> Vec<(u64, u64)> {
    let mut out: Vec<(u64, u64)> = Vec::new();
    for &s in seqs {
        match out.last_mut() {
            Some((_, end)) if *end == s => *end += 1,
            _ => out.push((s, s + 1)),
        }
    }
    out
}

/// The deterministic run the recorder-fault tests compare with the same
/// run without the recorder: lockstep (the plant waits for every torque;
/// no deadlines), 1000 periods, fewer than the recorder's buffers hold.
/// Every torque is published 2 ms late (an injected delay: the plant waits
/// for it, so the trajectory is lockstep's), so the run takes over two
/// seconds and the recorder, signalled after its first chunk with states
/// (at most [`flexloop_recorder::FLUSH_EVERY_MS`] after them), is signalled
/// while the loops still run.
const PACED_LOCKSTEP: [&str; 7] = [
    "--lockstep",
    "--case",
    "paper-case1",
    "--duration",
    "1",
    "--inject-controller",
    "delay=1:2ms",
];

#[test]
fn a_killed_recorder_changes_nothing_in_the_loops_and_leaves_a_readable_file() {
    let dir = TempDir::new("rec-kill");
    let inst = instance("rec-kill");
    let o = run_and_at_recording(&dir, &inst, &PACED_LOCKSTEP, |pid| {
        signal(pid, libc::SIGKILL)
    });
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("the recorder ended"), "{err}");
    assert_loops_as_without_recorder(&dir, &inst, &PACED_LOCKSTEP);
    let s = json(dir.0.join("run/summary.json"));
    assert_eq!(s["cycles"], 1000);
    assert_eq!(s["recording"]["finished"], false);
    // The file: unfinished, readable front to back, the states in order
    // from period 0 up to the last closed chunk before the kill.
    let mcap = dir.0.join("run/run.mcap");
    assert!(
        !mcap.exists(),
        "a file not closed whole keeps its .partial name"
    );
    let (_, seqs, finished) = read_mcap(&mcap);
    assert!(!finished);
    assert!(seqs.len() >= 50 && seqs.len() < 1000, "{}", seqs.len());
    assert_eq!(stretches(&seqs), [(0, seqs.len() as u64)]);
}

#[test]
fn a_recorder_killed_in_a_real_time_run_leaves_every_period_run_and_a_readable_file() {
    let dir = TempDir::new("rec-kill-rt");
    let inst = instance("rec-kill-rt");
    // 2 s: the recorder's first chunk with states closes up to
    // FLUSH_EVERY_MS after the loops start, and the kill must come before
    // they end.
    let flags = ["--case", "paper-case1", "--duration", "2"];
    let o = run_and_at_recording(&dir, &inst, &flags, |pid| signal(pid, libc::SIGKILL));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("the recorder ended"), "{err}");
    // The loops: every period run, to the end, nothing allocated (misses
    // are not asserted: a busy machine makes them with or without it; the
    // lockstep test above compares the loops with a run without it).
    let s = json(dir.0.join("run/summary.json"));
    assert_eq!(s["cycles"], 2000);
    assert_eq!(s["stopped_early"], false);
    let (_, rows) = common::csv(dir.0.join("run/trajectory.csv"));
    assert_eq!(rows.len(), 2000, "the plant's own record, whole");
    for who in ["plant", "controller"] {
        assert_eq!(
            s["allocations_in_loop"][who], 0,
            "{}",
            s["allocations"][who]
        );
    }
    // The file: unfinished, readable front to back, the states in order
    // from period 0 up to the last closed chunk.
    let mcap = dir.0.join("run/run.mcap");
    let (_, seqs, finished) = read_mcap(&mcap);
    assert!(!finished);
    assert!(seqs.len() >= 50 && seqs.len() < 2000, "{}", seqs.len());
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
fn a_stopped_recorder_changes_nothing_in_the_loops_and_once_continued_loses_nothing() {
    let dir = TempDir::new("rec-stop");
    let inst = instance("rec-stop");
    let o = run_and_at_recording(&dir, &inst, &PACED_LOCKSTEP, |pid| {
        signal(pid, libc::SIGSTOP);
        wait_until_stopped(pid);
        // The loops go on meanwhile, some 100 periods. However long this
        // pause, the run's 1000 periods fit in the recorder's buffers.
        std::thread::sleep(Duration::from_millis(200));
        signal(pid, libc::SIGCONT);
    });
    const { assert!(1000 < flexloop_ipc::RECORDER_BUFFER) };
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("the recorder ended"), "{err}");
    assert_loops_as_without_recorder(&dir, &inst, &PACED_LOCKSTEP);
    // Continued, the recorder caught up: every period, nothing lost, the
    // file closed.
    let s = json(dir.0.join("run/summary.json"));
    assert_eq!(s["cycles"], 1000);
    assert_eq!(s["recording"]["finished"], true);
    let c = &s["recording"]["recorder"];
    assert_eq!(c["records"], 1000, "{c}");
    assert_eq!(c["records_lost"], 0, "{c}");
    assert_eq!(c["torques"], 1000, "{c}");
    assert_eq!(c["torque_gaps"], 0, "{c}");
    assert_eq!(c["torques_lost"], 0, "{c}");
    assert_eq!(c["events_lost"], 0, "{c}");
    let (topics, seqs, finished) = read_mcap(&dir.0.join("run/run.mcap"));
    assert!(finished);
    assert_eq!(stretches(&seqs), [(0, 1000)]);
    assert_eq!(topics["/flexloop/state"], 1000, "{topics:?}");
    assert_eq!(topics["/flexloop/torque"], 1000, "{topics:?}");
}

#[test]
fn a_recorder_stopped_for_longer_than_its_buffer_counts_exactly_what_it_lost() {
    let dir = TempDir::new("rec-behind");
    let inst = instance("rec-behind");
    // 8000 periods, paced at 200 µs or more each (as PACED_LOCKSTEP): the
    // recorder, stopped within the first 600 ms or so, misses more than
    // its 4096-deep buffers hold.
    let flags = [
        "--lockstep",
        "--case",
        "paper-case1",
        "--duration",
        "8",
        "--inject-controller",
        "delay=1:200us",
    ];
    // Stopped from then to the run's end: the launcher, ending it,
    // continues it.
    let o = run_and_at_recording(&dir, &inst, &flags, |pid| {
        signal(pid, libc::SIGSTOP);
        wait_until_stopped(pid);
    });
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("the recorder ended"), "{err}");
    assert_loops_as_without_recorder(&dir, &inst, &flags);
    let n: u64 = 8000;
    let buffer = flexloop_ipc::RECORDER_BUFFER as u64;
    let s = json(dir.0.join("run/summary.json"));
    assert_eq!(s["cycles"], n);
    // Continued by the launcher's SIGTERM, the recorder wrote what it
    // had and closed the file.
    assert_eq!(s["recording"]["finished"], true);
    // What it lost, counted exactly.
    let c = &s["recording"]["recorder"];
    let count = |k: &str| c[k].as_u64().unwrap();
    assert!(count("records_lost") > 0, "{c}");
    assert_eq!(count("records") + count("records_lost"), n, "{c}");
    assert_eq!(count("torques") + count("torque_gaps"), n, "{c}");
    // In lockstep the controller answers every state, so every torque gap
    // is a torque the recorder lost: counted as lost where it read the
    // period's record, unknown where it lost that too.
    let lost = count("torques_lost");
    assert!(lost <= count("torque_gaps"), "{c}");
    assert!(count("torque_gaps") <= lost + count("records_lost"), "{c}");
    assert_eq!(count("events_lost"), 0, "{c}");
    // The file: the states up to the stop, then the newest the buffer
    // held; the lost ones between.
    let (_, seqs, finished) = read_mcap(&dir.0.join("run/run.mcap"));
    assert!(finished);
    assert_eq!(seqs.len() as u64, count("records"));
    let before = count("records") - buffer;
    assert_eq!(stretches(&seqs), [(0, before), (n - buffer, n)], "{c}");
}

#[test]
fn an_output_path_that_cannot_be_written_is_refused_before_anything_starts() {
    let dir = TempDir::new("rec-bad");
    let file = dir.0.join("a-file");
    std::fs::write(&file, "not a directory").unwrap();
    let out = file.join("run").display().to_string();
    let inst = instance("rec-bad");
    let o = run(&inst, &out, &["--duration", "0.2"]);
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
    let o = run(
        &inst,
        &out,
        &[
            "--case",
            "paper-case1",
            "--duration",
            "1",
            "--record-max-bytes",
            "60000",
        ],
    );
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
