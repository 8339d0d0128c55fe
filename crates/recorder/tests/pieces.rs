//! A recording split into pieces, written through the [`Pieces`] sink and
//! read back: each piece a whole MCAP file that reads alone (its
//! configuration included), the sequence numbers running on across
//! pieces (a wrap past 2^32 no gap), retention keeping the newest.

use flexloop_recorder::{Channel, Keep, OutMessage, Pieces, Reader, Sink, Split, layout};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

struct Dir(PathBuf);

impl Dir {
    fn new(tag: &str) -> Self {
        let d = std::env::temp_dir().join(format!("flexloop-pieces-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Self(d)
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Writes two configurations, then `n` state messages 1 ms apart whose
/// MCAP sequence numbers start at `first`, and closes the recording.
fn write(out: &Path, split: Split, keep: Keep, n: u32, first: u32) {
    let meta = BTreeMap::from([("instance".to_owned(), "test".to_owned())]);
    let mut p = Pieces::create(out, &meta, split, keep, None).unwrap();
    let t0 = 1_700_000_000_000_000_000u64;
    for (seq, source) in [(0, "controller"), (1, "plant")] {
        let data = format!(r#"{{"source":"{source}","config":{{"case":"c-{source}"}}}}"#);
        p.message(&OutMessage {
            channel: Channel::Config,
            sequence: seq,
            log_time: t0,
            publish_time: t0,
            data: data.as_bytes(),
        })
        .unwrap();
    }
    // Padding that does not compress, so pieces fill.
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    for k in 0..n {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let data = format!(
            r#"{{"seq":{k},"noise":"{x:016x}{:016x}"}}"#,
            x.rotate_left(29)
        );
        let t = t0 + u64::from(k) * 1_000_000;
        p.message(&OutMessage {
            channel: Channel::State,
            sequence: first.wrapping_add(k),
            log_time: t,
            publish_time: t,
            data: data.as_bytes(),
        })
        .unwrap();
        if k % 100 == 99 {
            p.tick().unwrap();
        }
    }
    p.close(&[("records", n.to_string())]).unwrap();
}

/// (config messages, state sequence numbers, state `seq`s) of a reader.
fn read(path: &Path) -> (Vec<String>, Vec<u32>, Vec<u64>, flexloop_recorder::Info) {
    let mut r = Reader::open(path).unwrap();
    let (mut configs, mut seqs, mut ks) = (Vec::new(), Vec::new(), Vec::new());
    for m in &mut r {
        let m = m.unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel {
            Channel::Config => configs.push(v["source"].as_str().unwrap().to_owned()),
            Channel::State => {
                seqs.push(m.sequence);
                ks.push(v["seq"].as_u64().unwrap());
            }
            _ => {}
        }
    }
    (configs, seqs, ks, r.info().clone())
}

#[test]
fn a_split_recording_is_pieces_each_whole_whose_numbers_run_on() {
    let d = Dir::new("split");
    let out = d.0.join("run.mcap");
    let split = Split {
        bytes: Some(20_000),
        seconds: None,
    };
    write(&out, split, Keep::default(), 3000, 0);
    assert!(!out.exists(), "split: no run.mcap");
    let pieces = layout::pieces(&layout::pieces_dir(&out)).unwrap();
    assert!(pieces.len() >= 4, "{pieces:?}");
    let numbers: Vec<u64> = pieces.iter().map(|p| p.0).collect();
    assert_eq!(numbers, (0..pieces.len() as u64).collect::<Vec<_>>());
    assert_eq!(
        pieces[1].1.file_name().unwrap().to_str().unwrap(),
        "run-000001.mcap"
    );
    // Each piece alone: whole (summary and footer), with both
    // configurations, its states' sequence numbers following the last
    // piece's.
    let mut next = 0u32;
    for (k, path) in &pieces {
        let (configs, seqs, ks, info) = read(path);
        assert!(info.finished, "piece {k} is closed");
        assert_eq!(info.first_piece, Some(*k));
        assert_eq!(configs, ["controller", "plant"], "piece {k}");
        assert!(!seqs.is_empty(), "piece {k}");
        assert_eq!(seqs[0], next, "piece {k} continues");
        assert_eq!(ks[0], u64::from(next));
        next = seqs.last().unwrap() + 1;
        let bytes = std::fs::metadata(path).unwrap().len();
        assert!(bytes < 3 * 20_000, "piece {k}: {bytes} B");
        // Only the last one has the recorder's closing counts.
        assert_eq!(info.recorder.is_some(), *k == pieces.len() as u64 - 1);
    }
    assert_eq!(next, 3000);
    // The directory: every message once, in order, no gap.
    let (configs, seqs, _, info) = read(&layout::pieces_dir(&out));
    assert_eq!(configs, ["controller", "plant"], "repeats are not messages");
    assert_eq!(seqs, (0..3000).collect::<Vec<u32>>());
    assert_eq!((info.sequence_gaps, info.pieces), (0, pieces.len()));
    assert!(info.finished);
    assert_eq!(info.recorder.as_ref().unwrap()["records"], 3000);
    assert_eq!(info.recorder.as_ref().unwrap()["pieces"], pieces.len());
    // A run's output directory means its pieces.
    assert_eq!(read(&d.0).1.len(), 3000);
}

#[test]
fn split_by_log_time_and_unsplit() {
    let d = Dir::new("time");
    let out = d.0.join("run.mcap");
    let split = Split {
        bytes: None,
        seconds: Some(0.5),
    };
    // 2.1 s of log time: pieces of 0.5 s, the last one short.
    write(&out, split, Keep::default(), 2100, 0);
    let pieces = layout::pieces(&layout::pieces_dir(&out)).unwrap();
    assert_eq!(pieces.len(), 5, "{pieces:?}");
    assert_eq!(read(&pieces[0].1).1.len(), 500);
    assert_eq!(read(&pieces[4].1).1.len(), 100);
    // Written again unsplit, at the same path: one file, the pieces gone.
    write(&out, Split::default(), Keep::default(), 100, 0);
    assert!(out.is_file() && !layout::pieces_dir(&out).exists());
    let (_, seqs, _, info) = read(&out);
    assert_eq!((seqs.len(), info.pieces, info.first_piece), (100, 1, None));
}

#[test]
fn retention_keeps_the_newest_pieces_only() {
    let d = Dir::new("keep");
    let out = d.0.join("run.mcap");
    let split = Split {
        bytes: None,
        seconds: Some(0.2),
    };
    let keep = Keep {
        pieces: Some(3),
        bytes: None,
    };
    write(&out, split, keep, 2000, 0);
    let pieces = layout::pieces(&layout::pieces_dir(&out)).unwrap();
    let numbers: Vec<u64> = pieces.iter().map(|p| p.0).collect();
    assert_eq!(numbers, [7, 8, 9], "10 made, the newest 3 kept");
    // What is left reads as a recording that begins mid-run.
    let (configs, seqs, _, info) = read(&layout::pieces_dir(&out));
    assert_eq!(configs, ["controller", "plant"]);
    assert_eq!(seqs, (1400..2000).collect::<Vec<u32>>());
    assert_eq!((info.first_piece, info.sequence_gaps), (Some(7), 0));
    assert_eq!(info.recorder.as_ref().unwrap()["pieces_deleted"], 7);
    // By bytes: the closed ones kept total at most the limit.
    let keep = Keep {
        pieces: None,
        bytes: Some(60_000),
    };
    write(&out, split, keep, 2000, 0);
    let pieces = layout::pieces(&layout::pieces_dir(&out)).unwrap();
    let closed: u64 = pieces[..pieces.len() - 1]
        .iter()
        .map(|p| std::fs::metadata(&p.1).unwrap().len())
        .sum();
    assert!(
        closed <= 60_000 && pieces.len() < 10,
        "{closed} B, {pieces:?}"
    );
    assert_eq!(pieces.last().unwrap().0, 9);
}

#[test]
fn sequence_numbers_wrap_at_2_32_without_a_gap_across_pieces() {
    let d = Dir::new("wrap");
    let out = d.0.join("run.mcap");
    let split = Split {
        bytes: None,
        seconds: Some(0.3),
    };
    let first = u32::MAX - 400;
    write(&out, split, Keep::default(), 1000, first);
    let (_, seqs, ks, info) = read(&layout::pieces_dir(&out));
    assert_eq!(ks, (0..1000).collect::<Vec<u64>>(), "every message, once");
    assert_eq!(seqs[400..402], [u32::MAX, 0]);
    assert_eq!(info.sequence_gaps, 0);
}

#[test]
fn a_hostile_file_is_a_cut_or_damage_not_an_allocation_or_a_panic() {
    let d = Dir::new("hostile");
    let path = d.0.join("big.mcap");
    // The magic, then a record of `len` bytes in a file of 82, closed
    // (the end magic after it) or not: (cut off, damaged).
    let read = |len: u64, closed: bool| {
        let mut bytes = mcap::MAGIC.to_vec();
        bytes.push(0x01);
        bytes.extend_from_slice(&len.to_le_bytes());
        bytes.extend_from_slice(&[0; 65]);
        if closed {
            bytes[74..].copy_from_slice(mcap::MAGIC);
        }
        std::fs::write(&path, &bytes).unwrap();
        let mut r = Reader::open(&path).unwrap();
        assert!(r.next().is_none());
        let info = r.info().clone();
        assert!(!info.finished);
        (info.cut_off, info.damaged)
    };
    // Past the end of an unclosed file: a cut, as a kill leaves, known
    // without reading to its end.
    let (cut, damage) = read(1000, false);
    assert!(cut.unwrap().contains("past the file's end") && damage.is_none());
    // Past the end of a closed one, or longer than any record of a file
    // this size: damage, and where.
    for (len, closed) in [(1000, true), (1 << 40, false), (u64::MAX, true)] {
        let (cut, damage) = read(len, closed);
        let damage = damage.unwrap();
        assert!(cut.is_none());
        assert_eq!(damage.file_bytes, 82);
        assert!(damage.at_byte <= 17, "{damage}");
        let e = damage.to_string();
        assert!(e.contains("damaged at byte"), "{e}");
        assert_eq!(e.lines().count(), 1);
    }
    // Not MCAP at all; nothing there.
    std::fs::write(&path, b"not a recording").unwrap();
    let e = Reader::open(&path).unwrap_err().to_string();
    assert!(e.contains("is not an MCAP file"), "{e}");
    assert!(Reader::open(&d.0.join("none")).is_err());
    // Cut anywhere: what comes before the cut, then its end.
    let out = d.0.join("run.mcap");
    write(&out, Split::default(), Keep::default(), 500, 0);
    let whole = std::fs::read(&out).unwrap();
    for cut in [9, 100, whole.len() / 3, whole.len() / 2, whole.len() - 3] {
        std::fs::write(&out, &whole[..cut]).unwrap();
        let r = Reader::open(&out).unwrap();
        let n = r.map_while(Result::ok).count();
        assert!(n <= 502, "cut at {cut}: {n}");
    }
}
