//! `flexloop sweep` through the real binary: the paper's cases on a 3 x 3
//! grid against `flexloop sim`, bit for bit; resuming; bad input.

use crate::common;

use common::{TempDir, column, csv as read_csv, flexloop};
use flexloop::sweep::{POINTS_FILE, PointResult};
use std::path::Path;

fn points(dir: &Path) -> Vec<PointResult> {
    csv::Reader::from_path(dir.join(POINTS_FILE))
        .unwrap()
        .deserialize()
        .map(Result::unwrap)
        .collect()
}

fn ok(out: &std::process::Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// max and last of |tip - tip_des| over a trajectory.csv, computed as the
/// sweep computes it.
fn tip_errors(path: &Path) -> (f64, f64) {
    let (head, rows) = read_csv(path);
    let c = |n: &str| column(&head, n);
    let cols = [
        ("tip_x", "tip_des_x"),
        ("tip_y", "tip_des_y"),
        ("tip_z", "tip_des_z"),
    ]
    .map(|(a, b)| (c(a), c(b)));
    let err = |r: &Vec<f64>| {
        let d = cols.map(|(a, b)| r[a] - r[b]);
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    };
    let peak = rows.iter().map(err).fold(0.0, f64::max);
    (peak, err(rows.last().unwrap()))
}

#[test]
fn a_3x3_sweep_holds_the_paper_cases_bit_for_bit() {
    let dir = TempDir::new("sweep3x3");
    let out_dir = dir.0.join("sweep");
    let out = flexloop(&[
        "sweep",
        "--mass",
        "0.5:1.0:3",
        "--stiffness",
        "0.75:1.25:3",
        "--compensator",
        "both",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let stdout = ok(&out);
    assert!(stdout.contains("18 points"), "{stdout}");
    // The progress bar is not drawn when stderr is not a terminal.
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = points(&out_dir);
    assert_eq!(rows.len(), 18);
    for stem in ["map-compensator-off", "map-compensator-on"] {
        for ext in ["png", "svg"] {
            let p = out_dir.join(format!("{stem}.{ext}"));
            assert!(
                std::fs::metadata(&p).unwrap().len() > 1000,
                "{}",
                p.display()
            );
        }
    }
    let md = std::fs::read_to_string(out_dir.join("disagreements.md")).unwrap();
    assert!(
        md.contains("| off | 9 |") && md.contains("| on | 9 |"),
        "{md}"
    );
    let table = std::fs::read_to_string(out_dir.join("disagreements.csv")).unwrap();
    let disagreeing = rows
        .iter()
        .filter(|r| r.analysis_positive == r.diverged)
        .count();
    assert_eq!(table.lines().count(), 1 + disagreeing, "{table}");
    for (case, m, s, comp) in [
        ("paper-case1", 1.0, 1.0, false),
        ("paper-case2", 0.75, 1.0, false),
        ("paper-case3", 0.75, 1.25, true),
    ] {
        let sim_dir = dir.0.join(case);
        ok(&flexloop(&[
            "sim",
            "--case",
            case,
            "--no-plots",
            "--out",
            sim_dir.to_str().unwrap(),
        ]));
        let r = rows
            .iter()
            .find(|r| (r.mass_scale, r.stiffness_scale, r.compensator) == (m, s, comp))
            .unwrap_or_else(|| panic!("{case} is not on the grid"));
        let (peak, last) = tip_errors(&sim_dir.join("trajectory.csv"));
        assert_eq!(r.peak_tip_error_m.to_bits(), peak.to_bits(), "{case}");
        assert_eq!(r.final_tip_error_m.to_bits(), last.to_bits(), "{case}");
        assert!(!r.diverged && r.simulated_s == 3.0, "{case}: {r:?}");
        // The analysis column is `flexloop analyze`'s.
        let a = flexloop(&[
            "analyze",
            "--mass-scale",
            &m.to_string(),
            "--stiffness-scale",
            &s.to_string(),
            "--json",
        ]);
        let a: serde_json::Value = serde_json::from_str(&ok(&a)).unwrap();
        let lambda = a["min_lambda_closed_loop"].as_f64().unwrap();
        assert!(
            (r.analysis_min_eigenvalue - lambda).abs() <= 1e-12 * lambda.abs(),
            "{case}: {} vs {lambda}",
            r.analysis_min_eigenvalue
        );
        assert_eq!(
            r.analysis_positive,
            a["positive_definite_along_path"].as_bool().unwrap()
        );
    }
}

/// A short base, so that the runs take little time.
const SHORT: &str = "name = \"short\"\nduration_s = 0.2\n";

#[test]
fn an_interrupted_sweep_resumes_and_another_grid_is_refused() {
    let dir = TempDir::new("sweep-resume");
    let base = dir.0.join("short.toml");
    std::fs::write(&base, SHORT).unwrap();
    let out_dir = dir.path("out");
    let sweep = |mass: &str| {
        flexloop(&[
            "sweep",
            "--scenario",
            base.to_str().unwrap(),
            "--mass",
            mass,
            "--stiffness",
            "0.8:1.2:2",
            "--compensator",
            "off",
            "--jobs",
            "2",
            "--out",
            &out_dir,
        ])
    };
    ok(&sweep("0.6:1:3"));
    let csv_path = dir.0.join("out").join(POINTS_FILE);
    let full = std::fs::read_to_string(&csv_path).unwrap();
    assert_eq!(full.lines().count(), 7);
    // Interrupted after 3 points, in the middle of writing the 4th.
    let kept: Vec<&str> = full.lines().take(4).collect();
    let cut = format!(
        "{}\n{}",
        kept.join("\n"),
        &full.lines().nth(4).unwrap()[..9]
    );
    std::fs::write(&csv_path, cut).unwrap();
    let stdout = ok(&sweep("0.6:1:3"));
    assert!(stdout.contains("6 points, 3 already in"), "{stdout}");
    let text = std::fs::read_to_string(&csv_path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 7, "{text}");
    assert_eq!(lines[..4], kept[..], "the rows kept are not rewritten");
    // The same results as the uninterrupted sweep, row for row.
    let mut a: Vec<&str> = full.lines().collect();
    let mut b = lines.clone();
    a.sort_unstable();
    b.sort_unstable();
    assert_eq!(a, b);
    // A finished sweep again: nothing to run.
    let stdout = ok(&sweep("0.6:1:3"));
    assert!(
        stdout.contains("6 already in") && stdout.contains("0 points run"),
        "{stdout}"
    );
    // Another grid into the same directory: refused, nothing touched.
    let out = sweep("0.6:1:4");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("different grid"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv_path).unwrap(), text);
}

#[test]
fn bad_input_is_one_line_exit_2_and_writes_nothing() {
    let dir = TempDir::new("sweep-bad");
    let broken = dir.0.join("broken.toml");
    std::fs::write(&broken, "name = \"broken\"\nelements = 3\n").unwrap();
    let out_dir = dir.path("out");
    let cases: [(&[&str], &str); 8] = [
        (&["--mass", "0.5:1.5:0"], "empty"),
        (&["--mass", "1:1:4"], "empty"),
        (&["--stiffness", "1.5:0.5:3"], "inverted"),
        (&["--mass", "0:1:3"], "positive"),
        (&["--stiffness", "-0.5"], "positive"),
        (&["--compensator", "sometimes"], "on, off or both"),
        (&["--scenario", broken.to_str().unwrap()], "elements"),
        (&["--case", "paper-case9"], "unknown case"),
    ];
    for (args, what) in cases {
        let mut all = vec!["sweep", "--out", &out_dir];
        all.extend_from_slice(args);
        let out = flexloop(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(what), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}");
        assert!(!dir.0.join("out").exists(), "{args:?} wrote {out_dir}");
    }
}
