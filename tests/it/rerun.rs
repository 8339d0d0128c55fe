//! A run into a directory that holds an earlier one replaces it as a
//! whole: none of the earlier run's files is left to mix with this one's
//! (its pieces and figures included), what else is there is kept, a link
//! planted at an output's name is replaced rather than written through,
//! and the earlier recording is removed, not truncated: a reader that had
//! it open still reads it whole.

use crate::common::{TempDir, instance, run};
use std::io::Read;

const FLAGS: [&str; 5] = ["--lockstep", "--case", "paper-case1", "--duration", "0.3"];

#[test]
fn a_rerun_replaces_the_earlier_run_as_a_whole_and_writes_through_no_link() {
    let dir = TempDir::new("rerun");
    let out = dir.path("run");
    let inst = instance("rerun");
    // The earlier run: its recording in pieces.
    let o = run(
        &inst,
        &out,
        &[&FLAGS[..], &["--split-bytes", "100000"]].concat(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run_dir = dir.0.join("run");
    assert!(run_dir.join("run.mcap.d").is_dir());
    // What an earlier run of another kind left (figures, cycles, a killed
    // recorder's file), the user's own file, and links planted at two
    // output names, to a file that must stay as it is.
    for name in ["fig2_trajectory.png", "cycles.csv", "run.mcap.partial"] {
        std::fs::write(run_dir.join(name), b"earlier").unwrap();
    }
    std::fs::write(run_dir.join("notes.txt"), b"mine").unwrap();
    let victim = dir.0.join("victim");
    std::fs::write(&victim, b"precious").unwrap();
    for name in ["summary.json", "trajectory.csv"] {
        std::fs::remove_file(run_dir.join(name)).unwrap();
        std::os::unix::fs::symlink(&victim, run_dir.join(name)).unwrap();
    }
    // The earlier recording's first piece, held open by a reader.
    let first = run_dir.join("run.mcap.d/run-000000.mcap");
    let before = std::fs::read(&first).unwrap();
    let mut reader = std::fs::File::open(&first).unwrap();

    let o = run(&inst, &out, &FLAGS);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("replacing the earlier run in"), "{err}");
    let mut names: Vec<String> = std::fs::read_dir(&run_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    for gone in [
        "run.mcap.d",
        "fig2_trajectory.png",
        "cycles.csv",
        "run.mcap.partial",
    ] {
        assert!(!names.iter().any(|n| n == gone), "{gone} left: {names:?}");
    }
    assert!(names.iter().any(|n| n == "run.mcap"), "{names:?}");
    assert_eq!(std::fs::read(run_dir.join("notes.txt")).unwrap(), b"mine");
    assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
    for name in ["summary.json", "trajectory.csv"] {
        let m = std::fs::symlink_metadata(run_dir.join(name)).unwrap();
        assert!(m.is_file(), "{name} is this run's own file");
    }
    let mut held = Vec::new();
    reader.read_to_end(&mut held).unwrap();
    assert_eq!(held, before, "the earlier recording, whole");
}
