//! A recording in pieces through the real binaries: `flexloop run
//! --split-bytes` writes run.mcap.d/ of whole MCAP files that each read
//! (and report) alone, with sequence numbers that run on; `--keep-pieces`
//! keeps the newest; `flexloop report` and `flexloop top` take the
//! directory, and a report of a recording split equals the report of it
//! unsplit. Behaviour only; short lockstep runs, unique instance names.

use crate::common;

use common::{TempDir, flexloop, instance, run};
use flexloop_recorder::{Channel, Keep, OutMessage, Pieces, Sink, Split, layout};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn json(path: impl AsRef<Path>) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Of one MCAP file, read with the `mcap` crate's own reader: whether it
/// is whole (summary and footer), its messages per topic, and the MCAP
/// sequence numbers of its states.
fn piece(path: &Path) -> (bool, BTreeMap<String, usize>, Vec<u32>) {
    let buf = std::fs::read(path).unwrap();
    let whole = matches!(mcap::Summary::read(&buf), Ok(Some(_)));
    let mut topics = BTreeMap::new();
    let mut seqs = Vec::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        *topics.entry(m.channel.topic.clone()).or_insert(0) += 1;
        if m.channel.topic == "/flexloop/state" {
            seqs.push(m.sequence);
        }
    }
    (whole, topics, seqs)
}

fn pieces(run: &Path) -> Vec<(u64, PathBuf)> {
    layout::pieces(&layout::pieces_dir(&run.join("run.mcap"))).unwrap()
}

#[test]
fn a_split_run_is_whole_pieces_that_report_alone_and_together_as_the_run() {
    let dir = TempDir::new("rec-split");
    let inst = instance("rec-split");
    let out = dir.path("run");
    let flags = ["--case", "paper-case3", "--lockstep", "--duration", "1"];
    let o = run(
        &inst,
        &out,
        &[&flags[..], &["--split-bytes", "250000"]].concat(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run_dir = dir.0.join("run");
    assert!(!run_dir.join("run.mcap").exists(), "split: no run.mcap");
    let ps = pieces(&run_dir);
    assert!(ps.len() >= 3, "{ps:?}");
    let s = json(run_dir.join("summary.json"));
    assert_eq!(s["recording"]["states"], 1000);
    assert_eq!(s["recording"]["pieces"], ps.len());
    assert_eq!(s["recording"]["finished"], true);
    assert_eq!(s["recording"]["sequence_gaps"], 0);
    // Each piece: whole, with both configurations, its states (if any:
    // the first may hold only what came before the loops started)
    // numbered on from the piece before.
    let mut next = 0;
    for (k, p) in &ps {
        let (whole, topics, seqs) = piece(p);
        assert!(whole, "piece {k}");
        assert_eq!(topics["/flexloop/config"], 2, "piece {k}: {topics:?}");
        assert_eq!(seqs, (next..next + seqs.len() as u32).collect::<Vec<_>>());
        next += seqs.len() as u32;
    }
    assert_eq!(next, 1000);
    // A piece from the middle reports alone: a run that begins there.
    let (k, middle, n) = ps
        .iter()
        .skip(1)
        .map(|(k, p)| (k, p, piece(p).2.len()))
        .find(|m| m.2 > 0 && m.2 < 1000)
        .expect("a piece after the first with states");
    let rep = dir.path("rep-piece");
    let r = flexloop(&[
        "report",
        &middle.display().to_string(),
        "--out",
        &rep,
        "--no-plots",
    ]);
    assert!(
        r.status.success(),
        "piece {k}: {}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert_eq!(json(dir.0.join("rep-piece/summary.json"))["cycles"], n);
    // The directory reports as the run did, bit for bit.
    let rep = dir.path("rep");
    let pieces_dir = run_dir.join("run.mcap.d").display().to_string();
    let r = flexloop(&["report", &pieces_dir, "--out", &rep, "--no-plots"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let a = std::fs::read(run_dir.join("trajectory.csv")).unwrap();
    let b = std::fs::read(dir.0.join("rep/trajectory.csv")).unwrap();
    assert!(a == b, "the report's trajectory differs from the run's");
    let rs = json(dir.0.join("rep/summary.json"));
    assert_eq!(rs["cycles"], 1000);
    assert_eq!(rs["errors"], s["errors"]);
    // `flexloop top` of the run's directory follows every piece to the end.
    let t = flexloop(&["top", &out, "--idle-s", "2"]);
    let text = String::from_utf8_lossy(&t.stdout);
    assert!(
        t.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&t.stderr)
    );
    assert!(text.contains("1000 periods"), "{text}");
    assert!(text.contains("the recorder closed"), "{text}");
}

#[test]
fn retention_keeps_the_newest_pieces_and_they_still_report() {
    let dir = TempDir::new("rec-keep");
    let inst = instance("rec-keep");
    let out = dir.path("run");
    let o = run(
        &inst,
        &out,
        &[
            "--case",
            "paper-case3",
            "--lockstep",
            "--duration",
            "1",
            "--split-bytes",
            "100000",
            "--keep-pieces",
            "2",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run_dir = dir.0.join("run");
    let ps = pieces(&run_dir);
    let numbers: Vec<u64> = ps.iter().map(|p| p.0).collect();
    let last = numbers[numbers.len() - 1];
    assert!(last >= 3, "{numbers:?}");
    assert_eq!(numbers, [last - 1, last], "the newest two");
    let s = json(run_dir.join("summary.json"));
    assert_eq!(s["recording"]["recorder"]["pieces_deleted"], last - 1);
    assert_eq!(s["cycles"], 1000, "the loops' own record is whole");
    let kept: usize = ps.iter().map(|p| piece(&p.1).2.len()).sum();
    assert!(kept > 0 && kept < 1000, "{kept}");
    let rep = dir.path("rep");
    let r = flexloop(&["report", &out, "--out", &rep, "--no-plots"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(json(dir.0.join("rep/summary.json"))["cycles"], kept);
}

/// Writes the recording `from` again, every message as it was, split
/// into pieces of about `bytes` at `to`.
fn split_again(from: &Path, to: &Path, bytes: u64) {
    let buf = std::fs::read(from).unwrap();
    let split = Split {
        bytes: Some(bytes),
        seconds: None,
    };
    // The messages as they are: the run's encoding (protobuf, the default).
    let encoding = flexloop_recorder::Encoding::default();
    let mut p =
        Pieces::create_in(to, &BTreeMap::new(), split, Keep::default(), None, encoding).unwrap();
    for (i, m) in mcap::MessageStream::new(&buf).unwrap().enumerate() {
        let m = m.unwrap();
        let channel = Channel::of_topic(&m.channel.topic).unwrap();
        p.message(&OutMessage {
            channel,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
            data: &m.data,
        })
        .unwrap();
        if i % 200 == 199 {
            p.tick().unwrap();
        }
    }
    p.close(&[]).unwrap();
}

#[test]
fn a_report_of_a_recording_split_equals_the_report_of_it_whole() {
    let dir = TempDir::new("rec-same");
    let inst = instance("rec-same");
    let out = dir.path("run");
    let o = run(&inst, &out, &["--case", "paper-case1", "--duration", "0.6"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let whole = dir.0.join("run/run.mcap");
    let split = dir.0.join("split/run.mcap");
    std::fs::create_dir_all(split.parent().unwrap()).unwrap();
    split_again(&whole, &split, 60_000);
    let n = layout::pieces(&layout::pieces_dir(&split)).unwrap().len();
    assert!(n >= 3, "{n} pieces");
    let report = |rec: &Path, to: &str| {
        let to = dir.path(to);
        let r = flexloop(&["report", &rec.display().to_string(), "--out", &to]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        PathBuf::from(to)
    };
    let a = report(&whole, "a");
    let b = report(&layout::pieces_dir(&split), "b");
    let mut names: Vec<String> = std::fs::read_dir(&a)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(names.iter().any(|n| n.ends_with(".png")), "{names:?}");
    assert!(names.iter().any(|n| n.ends_with(".hgrm")), "{names:?}");
    for name in &names {
        let (x, y) = (a.join(name), b.join(name));
        if name == "summary.json" {
            let (mut x, mut y) = (json(&x), json(&y));
            assert_eq!(y["recording"]["pieces"], n);
            x["recording"] = Value::Null;
            y["recording"] = Value::Null;
            assert_eq!(x, y);
        } else {
            let same = std::fs::read(&x).unwrap() == std::fs::read(&y).unwrap();
            assert!(same, "{name} differs");
        }
    }
}
