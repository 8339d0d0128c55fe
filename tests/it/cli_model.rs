//! The model commands through the real binary: the JSON interface of
//! docs/model.md, and clear one-line errors with exit code 2.

use serde_json::Value;
use std::process::Command;

fn flexloop(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_flexloop"))
        .args(args)
        .output()
        .expect("run flexloop")
}

fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

fn vector(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn model_json_has_the_documented_fields_and_shapes() {
    for (ne, d) in [(1usize, 11usize), (2, 19), (4, 35), (8, 67)] {
        let out = flexloop(&[
            "model",
            "--q",
            "0.3,0.5,-1.0",
            "--elements",
            &ne.to_string(),
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j: Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
        assert_eq!(j["elements_per_link"], ne);
        assert_eq!(j["n"], 3);
        assert_eq!(j["N"], 8 * ne);
        let m = matrix(&j["M"]);
        assert_eq!(m.len(), d);
        for i in 0..d {
            assert_eq!(m[i].len(), d);
            for k in 0..d {
                assert!((m[i][k] - m[k][i]).abs() <= 1e-12 * m[i][i].abs().max(1.0));
            }
        }
        let kk = matrix(&j["K"]);
        assert_eq!((kk.len(), kk[0].len()), (8 * ne, 8 * ne));
        assert_eq!(vector(&j["h"]).len(), d);
        assert_eq!(vector(&j["c"]).len(), d);
        assert_eq!(vector(&j["q"])[..3], [0.3, 0.5, -1.0]);
        assert!(vector(&j["qd"]).iter().all(|&x| x == 0.0));
        // With no deflection the tip is the rigid one.
        let (c1, s1) = (0.3f64.cos(), 0.3f64.sin());
        let rho = 0.5f64.cos() + (-0.5f64).cos();
        let want = [c1 * rho, s1 * rho, 0.12 + 0.5f64.sin() + (-0.5f64).sin()];
        for (got, want) in vector(&j["tip_position"]).iter().zip(want) {
            assert!((got - want).abs() < 1e-12);
        }
        assert_eq!(matrix(&j["rigid_jacobian"]).len(), 3);
        let w = vector(&j["frequencies_rad_s"]);
        assert_eq!(w.len(), 8 * ne);
        assert!(w.windows(2).all(|p| p[0] <= p[1]), "ascending");
        assert!(w[0] > 10.0 && w[0] < 25.0, "first mode {} rad/s", w[0]);
    }
}

#[test]
fn model_accepts_deflections_and_rates() {
    let qf = vec!["0.001"; 16].join(",");
    let qd = vec!["0.1"; 19].join(",");
    let out = flexloop(&[
        "model",
        "--q",
        "0,0.2,-0.4",
        "--qf",
        &qf,
        "--qd",
        &qd,
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        vector(&j["h"]).iter().any(|&x| x != 0.0),
        "moving arm has Coriolis terms"
    );
}

#[test]
fn modes_prints_every_mesh_side_by_side() {
    let out = flexloop(&["modes"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for ne in ["NE=1", "NE=2", "NE=4", "NE=8"] {
        assert!(text.contains(ne), "{text}");
    }
    let out = flexloop(&["modes", "--elements", "2,8", "--json"]);
    let j: Value = serde_json::from_slice(&out.stdout).unwrap();
    let cols = j["frequencies_rad_s"].as_array().unwrap();
    assert_eq!(cols.len(), 2);
    let (w2, w8) = (vector(&cols[0]["values"]), vector(&cols[1]["values"]));
    assert!(
        w2.iter().zip(&w8).all(|(a, b)| a >= b),
        "NE = 8 never above NE = 2"
    );
}

#[test]
fn bad_input_gives_one_line_and_exit_code_2() {
    for args in [
        &["model", "--q", "0.3,0.5", "--json"][..],
        &["model", "--q", "0.3,0.5,-1", "--qf", "1,2,3"][..],
        &["model", "--q", "0.3,nan,-1"][..],
        &["modes", "--q", "1,2"][..],
    ] {
        let out = flexloop(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{err}");
    }
    // clap's own refusals also exit 2 and name the flag.
    let out = flexloop(&["model", "--q", "0,0,0", "--elements", "3"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--elements"));
}

/// Number options take values that start with a minus sign (clap would
/// read `-0.3,...` as a flag), and refuse out-of-range ones in one line.
#[test]
fn negative_first_values_are_values_not_flags() {
    let out = flexloop(&["model", "--q", "-0.3,0.5,-1.0", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(vector(&j["q"])[..3], [-0.3, 0.5, -1.0]);
    // A leading minus on --qd too (NE = 1: 11 rates).
    let qd = format!("-0.1{}", ",0".repeat(10));
    let args = [
        "model",
        "--elements",
        "1",
        "--q",
        "-0.3,0,0",
        "--qd",
        &qd,
        "--json",
    ];
    let j: Value = serde_json::from_slice(&flexloop(&args).stdout).unwrap();
    assert_eq!(vector(&j["qd"])[0], -0.1);
    // A negative value where only positive ones make sense is the
    // command's own one-line refusal, not clap's "unexpected argument".
    for args in [
        &["analyze", "--mass-scale", "-1"][..],
        &["run", "--duration", "-1"][..],
        &["modes", "--count", "-1"][..],
        &["bench", "--rate", "-1000"][..],
    ] {
        let out = flexloop(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{err}");
        assert!(!err.contains("unexpected argument"), "{args:?}: {err}");
    }
}

/// Every subcommand's help ends with an example.
#[test]
fn every_subcommand_help_ends_with_an_example() {
    for cmd in ["run", "bench", "model", "modes", "sim", "table2", "analyze"] {
        let out = flexloop(&[cmd, "--help"]);
        assert!(out.status.success(), "{cmd}");
        let help = String::from_utf8(out.stdout).unwrap();
        let tail: Vec<&str> = help.trim_end().lines().rev().take(3).collect();
        assert!(
            tail.iter()
                .any(|l| l.trim_start().starts_with(&format!("flexloop {cmd}"))),
            "{cmd}: {help}"
        );
        assert!(help.contains("Example:"), "{cmd}");
    }
}
