//! `flexloop export ros2` and `flexloop urdf` through the binary: a run's
//! bag holds every period as trajectory.csv has it, with the URDF that
//! `flexloop urdf` prints; an existing directory, a file that is not a
//! recording, a foreign MCAP and a bad rate are refused in one line and
//! leave nothing; an unfinished recording is exported as far as it goes,
//! a damaged one up to the damage, and both say so. (Tools this project
//! did not write read the bag in python/tests/test_ros2_export.py.)

use crate::common;

use common::{TempDir, flexloop, instance, run};
use flexloop::ros2::msgs::{JointState, StringMsg};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Output;

fn export(recording: &Path, out: &Path, more: &[&str]) -> Output {
    let (r, o) = (recording.to_str().unwrap(), out.to_str().unwrap());
    flexloop(&[&["export", "ros2", r, "--out", o], more].concat())
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The bag's messages per topic, as (log time, CDR bytes).
fn bag(dir: &Path) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let name = dir.file_name().unwrap().to_str().unwrap();
    let buf = std::fs::read(dir.join(format!("{name}_0.mcap"))).unwrap();
    let mut topics: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "cdr");
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert!(m.channel.metadata.contains_key("offered_qos_profiles"));
        topics
            .entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.data.to_vec()));
    }
    topics
}

#[test]
fn a_bag_holds_every_period_and_what_it_cannot_take_is_refused() {
    let tmp = TempDir::new("ros2-export");
    let out = tmp.0.join("run");
    let r = run(
        &instance("ros2-export"),
        out.to_str().unwrap(),
        // 1 s: a few of the recorder's 1 MiB chunks, so a cut keeps some.
        &["--case", "paper-case1", "--lockstep", "--duration", "1"],
    );
    assert!(r.status.success(), "{}", stderr(&r));
    let recording = out.join("run.mcap");
    let bag_dir = tmp.0.join("bag");
    let e = export(&recording, &bag_dir, &[]);
    assert!(e.status.success(), "{}", stderr(&e));
    assert!(
        stderr(&e).is_empty(),
        "a whole recording: no notes: {}",
        stderr(&e)
    );
    let topics = bag(&bag_dir);
    // Every period, with the doubles of trajectory.csv.
    let (head, rows) = common::csv(out.join("trajectory.csv"));
    let states = &topics["/joint_states"];
    assert_eq!(states.len(), rows.len());
    assert_eq!(rows.len(), 1000);
    let q1 = common::column(&head, "q1");
    for ((t, b), row) in states.iter().zip(&rows) {
        let js: JointState = cdr::deserialize(b).unwrap();
        assert_eq!(js.position, row[q1..q1 + 3].to_vec());
        assert_eq!(js.name, ["joint1", "joint2", "joint3"]);
        let stamp = u64::try_from(js.header.stamp.sec).unwrap() * 1_000_000_000
            + u64::from(js.header.stamp.nanosec);
        assert_eq!(stamp, *t);
    }
    // /tf at the default 50 Hz of a 1 kHz run of 1000 periods.
    assert_eq!(topics["/tf"].len(), 50);
    assert_eq!(topics["/tf_static"].len(), 1);
    let described: StringMsg = cdr::deserialize(&topics["/robot_description"][0].1).unwrap();
    let urdf = flexloop(&["urdf", "--case", "paper-case1"]);
    assert!(urdf.status.success());
    assert_eq!(described.data, String::from_utf8(urdf.stdout).unwrap());
    let meta = std::fs::read_to_string(bag_dir.join("metadata.yaml")).unwrap();
    assert!(meta.contains("storage_identifier: mcap") && meta.contains("message_count: 1000"));

    // An existing directory is not written over.
    let before = std::fs::read(bag_dir.join("metadata.yaml")).unwrap();
    let again = export(&recording, &bag_dir, &[]);
    assert_eq!(again.status.code(), Some(2), "{}", stderr(&again));
    assert_eq!(stderr(&again).lines().count(), 1);
    assert!(stderr(&again).contains("exists"), "{}", stderr(&again));
    assert_eq!(
        std::fs::read(bag_dir.join("metadata.yaml")).unwrap(),
        before
    );

    // Not a recording, a foreign MCAP, a bad rate: one line, nothing left.
    let text = tmp.0.join("notes.txt");
    std::fs::write(&text, "not a recording").unwrap();
    let foreign = tmp.0.join("foreign.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&foreign).unwrap(),
        ))
        .unwrap();
        let ch = w
            .add_channel(0, "/chatter", "json", &BTreeMap::new())
            .unwrap();
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        };
        w.write_to_known_channel(&header, b"{}").unwrap();
        w.finish().unwrap();
    }
    for (input, more, says) in [
        (&text, &[][..], "is not an MCAP file"),
        (&foreign, &[][..], "holds no flexloop state messages"),
        (&recording, &["--tf-rate", "0"][..], "--tf-rate"),
    ] {
        let target = tmp.0.join("refused");
        let e = export(input, &target, more);
        assert_eq!(e.status.code(), Some(2), "{says}: {}", stderr(&e));
        assert_eq!(stderr(&e).lines().count(), 1, "{}", stderr(&e));
        assert!(stderr(&e).contains(says), "{}", stderr(&e));
        assert!(!target.exists(), "{says}: left {}", target.display());
    }

    // Without its summary and footer, as a recorder killed after its last
    // chunk leaves it: exported as far as it goes, and said so.
    let whole = std::fs::read(&recording).unwrap();
    let summary_start = mcap::read::footer(&whole).unwrap().summary_start as usize;
    assert!(summary_start > 0 && summary_start < whole.len());
    let cut = tmp.0.join("cut.mcap");
    std::fs::write(&cut, &whole[..summary_start]).unwrap();
    let e = export(&cut, &tmp.0.join("cut-bag"), &[]);
    assert!(e.status.success(), "{}", stderr(&e));
    assert!(stderr(&e).contains("unfinished"), "{}", stderr(&e));
    assert_eq!(bag(&tmp.0.join("cut-bag"))["/joint_states"].len(), 1000);

    // Damaged (a chunk's bytes changed, so its CRC fails) before any
    // state: refused in one line, nothing left.
    let mut damaged = whole.clone();
    let mid = summary_start / 2;
    for b in &mut damaged[mid..mid + 64] {
        *b ^= 0x5a;
    }
    let bad = tmp.0.join("damaged.mcap");
    std::fs::write(&bad, &damaged).unwrap();
    let e = export(&bad, &tmp.0.join("damaged-bag"), &[]);
    assert_eq!(e.status.code(), Some(2), "{}", stderr(&e));
    assert_eq!(stderr(&e).lines().count(), 1, "{}", stderr(&e));
    assert!(stderr(&e).contains("no state before it"), "{}", stderr(&e));
    assert!(!tmp.0.join("damaged-bag").exists());
}

/// A split recording's directory is exported piece after piece; a damaged
/// last piece leaves the bag with the pieces before it, and the command
/// fails (exit 1) saying where the recording stops.
#[test]
fn a_split_recording_exports_whole_and_a_damaged_piece_ends_the_bag() {
    let tmp = TempDir::new("ros2-split");
    let out = tmp.0.join("run");
    let r = run(
        &instance("ros2-split"),
        out.to_str().unwrap(),
        &[
            "--case",
            "paper-case1",
            "--lockstep",
            "--duration",
            "1",
            "--split-bytes",
            "250000",
        ],
    );
    assert!(r.status.success(), "{}", stderr(&r));
    let pieces = out.join("run.mcap.d");
    let e = export(&pieces, &tmp.0.join("bag"), &[]);
    assert!(e.status.success(), "{}", stderr(&e));
    assert_eq!(bag(&tmp.0.join("bag"))["/joint_states"].len(), 1000);
    let mut files: Vec<_> = std::fs::read_dir(&pieces)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    assert!(files.len() >= 3, "{files:?}");
    let last = files.last().unwrap();
    let mut bytes = std::fs::read(last).unwrap();
    let mid = bytes.len() / 2;
    for b in &mut bytes[mid..mid + 64] {
        *b ^= 0x5a;
    }
    std::fs::write(last, &bytes).unwrap();
    let e = export(&pieces, &tmp.0.join("cut"), &[]);
    assert_eq!(e.status.code(), Some(1), "{}", stderr(&e));
    assert!(
        stderr(&e).contains("the bag holds what came before it"),
        "{}",
        stderr(&e)
    );
    let n = bag(&tmp.0.join("cut"))["/joint_states"].len();
    assert!(n > 0 && n < 1000, "{n}");
    assert!(tmp.0.join("cut/metadata.yaml").exists());
}
