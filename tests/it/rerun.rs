//! A run into a directory that holds an earlier one replaces it as a
//! whole: none of the earlier run's files is left to mix with this one's
//! (its pieces and figures included), what else is there is kept, a link
//! planted at an output's name is replaced rather than written through,
//! and the earlier recording is removed, not truncated: a reader that had
//! it open still reads it whole. A new report of a recording, and a
//! rerun of `flexloop sim`, replace the earlier results the same way.

use crate::common::{TempDir, flexloop, instance, run};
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

/// Files a run with figures would have left, made by hand (a run with
/// figures costs seconds of drawing), for a rerun without them.
fn plant_earlier_figures(dir: &std::path::Path) {
    for name in [
        "fig2_trajectory.png",
        "latency_over_time.svg",
        "latency_percentiles.png",
        "cycles.csv.partial",
    ] {
        std::fs::write(dir.join(name), b"earlier").unwrap();
    }
}

fn assert_gone(dir: &std::path::Path, names: &[&str]) {
    for name in names {
        assert!(
            dir.join(name).symlink_metadata().is_err(),
            "{name} of the earlier results left"
        );
    }
}

#[test]
fn a_new_report_or_a_sim_rerun_leaves_none_of_the_earlier_results() {
    let dir = TempDir::new("rereport");
    let out = dir.path("run");
    let run_dir = dir.0.join("run");
    let o = run(&instance("rereport"), &out, &FLAGS);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let figures = [
        "fig2_trajectory.png",
        "latency_over_time.svg",
        "latency_percentiles.png",
        "cycles.csv.partial",
    ];
    // A report without figures: the earlier ones go; the recording and the
    // loops' own files stay; the tables are this report's.
    plant_earlier_figures(&run_dir);
    let o = flexloop(&["report", &out, "--no-plots"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("replacing the earlier results in"), "{err}");
    assert_gone(&run_dir, &figures);
    for kept in ["run.mcap", "plant.json", "controller.json"] {
        assert!(run_dir.join(kept).is_file(), "{kept}");
    }
    for made in ["summary.json", "trajectory.csv", "round_trip.hgrm"] {
        assert!(run_dir.join(made).is_file(), "{made}");
    }
    // A sim into the same directory replaces the whole run: its recording
    // and the loops' files too, which a sim does not make.
    plant_earlier_figures(&run_dir);
    let o = flexloop(&["sim", "--case", "paper-case1", "--no-plots", "--out", &out]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("replacing the earlier run in"), "{err}");
    assert_gone(
        &run_dir,
        &[
            &figures[..],
            &[
                "run.mcap",
                "plant.json",
                "controller.json",
                "round_trip.hgrm",
            ],
        ]
        .concat(),
    );
    let summary = std::fs::read_to_string(run_dir.join("summary.json")).unwrap();
    assert!(summary.contains("paper-case1"), "{summary}");
    assert!(run_dir.join("trajectory.csv").is_file());
}
