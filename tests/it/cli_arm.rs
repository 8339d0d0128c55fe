//! `[arm]` in scenarios through the real binary: Table 1 spelled out
//! changes nothing, bad values are refused by key, and the model tools
//! (`model`, `modes`, `fingerprint`) see the scenario's arm.

use crate::common;

use common::{TempDir, flexloop};
use serde_json::Value;

/// Table 1's arm with every key of `[arm]` spelled out (hub 3 as the
/// presets use it).
const TABLE1_ARM: &str = "\n[arm]\nlink1_mass = 3.66\nrho_a = [0.331, 0.331]\npayload_mass = 0.1\nlengths = [0.12, 1.0, 1.0]\nhub_inertia = [0.4, 3.275, 3.275]\nei = [1165.4916, 1165.4916]\ngravity = 9.81\ndamping_beta = 0.0\nhub3 = \"joint-rate\"\n";

fn preset_text(name: &str) -> String {
    let path = format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(path).unwrap()
}

fn ok(out: &std::process::Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

#[test]
fn a_scenario_with_table1s_arm_reproduces_the_preset_bit_for_bit() {
    let dir = TempDir::new("arm-table1");
    // Case 3: the model scaled, the compensator on; 1 s keeps it short.
    let text = preset_text("paper-case3").replace("duration_s = 3.0", "duration_s = 1.2");
    let plain = dir.0.join("plain.toml");
    let explicit = dir.0.join("explicit.toml");
    std::fs::write(&plain, &text).unwrap();
    std::fs::write(&explicit, format!("{text}{TABLE1_ARM}")).unwrap();
    for (file, out) in [(&plain, "a"), (&explicit, "b")] {
        ok(&flexloop(&[
            "sim",
            "--scenario",
            file.to_str().unwrap(),
            "--no-plots",
            "--out",
            &dir.path(out),
        ]));
    }
    let a = std::fs::read(dir.0.join("a/trajectory.csv")).unwrap();
    let b = std::fs::read(dir.0.join("b/trajectory.csv")).unwrap();
    assert!(a.len() > 1000);
    assert!(a == b, "the trajectories differ");
    // The model tools see the same arm as the preset.
    let q = ["--q", "0.1,0.9,-2.0", "--json"];
    let by_case = ok(&flexloop(
        &[&["model", "--case", "paper-case3"][..], &q].concat(),
    ));
    let by_file = ok(&flexloop(
        &[&["model", "--scenario", explicit.to_str().unwrap()][..], &q].concat(),
    ));
    assert_eq!(by_case, by_file);
}

#[test]
fn the_model_tools_follow_the_scenarios_arm() {
    let dir = TempDir::new("arm-tools");
    let light = dir.0.join("light.toml");
    std::fs::write(
        &light,
        "name = \"light\"\n[arm]\nhub_inertia = [0.0, 0.0, 0.0]\nei = [2000.0, 2000.0]\n",
    )
    .unwrap();
    let light = light.to_str().unwrap();
    let q = ["--q", "0.1,0.9,-2.0", "--json"];
    let m: Value = serde_json::from_str(&ok(&flexloop(
        &[&["model", "--scenario", light][..], &q].concat(),
    )))
    .unwrap();
    let t1: Value = serde_json::from_str(&ok(&flexloop(
        &[&["model", "--case", "paper-case1"][..], &q].concat(),
    )))
    .unwrap();
    // Hub 2's inertia leaves M_22 (hub 3 is a joint-rate rotor in both:
    // only in M_33); K scales with EI.
    let m22 = |v: &Value| v["M"][1][1].as_f64().unwrap();
    assert!(
        (m22(&t1) - m22(&m) - 3.275).abs() < 1e-9,
        "{} {}",
        m22(&t1),
        m22(&m)
    );
    let k00 = |v: &Value| v["K"][0][0].as_f64().unwrap();
    assert!((k00(&m) / k00(&t1) - 2000.0 / 1165.4916).abs() < 1e-12);
    let modes = |args: &[&str]| -> f64 {
        let v: Value = serde_json::from_str(&ok(&flexloop(args))).unwrap();
        v["frequencies_rad_s"][0]["values"][0].as_f64().unwrap()
    };
    let stiff = modes(&["modes", "--scenario", light, "--elements", "2", "--json"]);
    let table1 = modes(&[
        "modes",
        "--case",
        "paper-case1",
        "--elements",
        "2",
        "--json",
    ]);
    assert!(stiff > table1, "{stiff} vs {table1}");
}

#[test]
fn bad_arm_values_are_refused_by_key() {
    let dir = TempDir::new("arm-bad");
    for (text, needle) in [
        (
            "name = \"x\"\n[arm]\nei = [1165.0, 0.0]\n",
            "`arm.ei[1]` must be positive",
        ),
        (
            "name = \"x\"\n[arm]\nhub_inertia = [0.4, -3.0, 3.275]\n",
            "`arm.hub_inertia[1]` must not be negative",
        ),
        (
            "name = \"x\"\n[arm]\nlengths = [0.12, 1.0]\n",
            "arm.lengths",
        ),
        ("name = \"x\"\n[arm]\nstiffness = 1.0\n", "stiffness"),
        (
            "name = \"x\"\n[controller.arm]\nrho_a = [0.331, -1.0]\n",
            "`controller.arm.rho_a[1]`",
        ),
    ] {
        let path = dir.0.join("s.toml");
        std::fs::write(&path, text).unwrap();
        for cmd in ["sim", "model", "fingerprint"] {
            let mut args = vec![cmd, "--scenario", path.to_str().unwrap()];
            if cmd == "model" {
                args.extend(["--q", "0,1,-2"]);
            }
            if cmd == "sim" {
                args.extend(["--no-plots", "--out", "/nonexistent/never-written"]);
            }
            let out = flexloop(&args);
            assert_eq!(out.status.code(), Some(2), "{cmd} {text}");
            let err = String::from_utf8(out.stderr).unwrap();
            assert_eq!(err.trim_end().lines().count(), 1, "{cmd} {text}: {err}");
            assert!(err.contains(needle), "{cmd} {text}: {err}");
        }
    }
}

#[test]
fn fingerprint_json_has_the_papers_keys_and_the_helixs_speeds() {
    let out = ok(&flexloop(&[
        "fingerprint",
        "--case",
        "paper-case1",
        "--samples",
        "40",
        "--json",
    ]));
    let v: Value = serde_json::from_str(&out).unwrap();
    for key in ["v_i_deg_s", "lambda_l", "lambda_u", "lambda_min_k", "rows"] {
        assert!(v.get(key).is_some(), "{key} missing: {out}");
    }
    let v_i: Vec<f64> = v["v_i_deg_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    // The reconstructed helix's peak joint speeds (design notes).
    for (v, want) in v_i.iter().zip([580.39, 102.88, 282.87]) {
        assert!((v - want).abs() < 0.01, "{v} vs {want}");
    }
    assert!(v["lambda_u"].as_f64().unwrap() > v["lambda_l"].as_f64().unwrap());
    let text = ok(&flexloop(&["fingerprint", "--samples", "10"]));
    assert!(
        text.contains("lambda_u") && text.contains("ratio"),
        "{text}"
    );
}

#[test]
fn table2_fit_prints_both_tables_against_the_papers() {
    let dir = TempDir::new("arm-fit");
    let out = ok(&flexloop(&[
        "table2",
        "--fit",
        "--no-plots",
        "--out",
        &dir.path("t"),
    ]));
    for needle in [
        "Table 2 (paper-case1, paper-case2, paper-case3)",
        "Table 2 (paper-fit-case1, paper-fit-case2, paper-fit-case3)",
    ] {
        assert!(out.contains(needle), "{needle} missing: {out}");
    }
    assert_eq!(out.matches("distance from the paper").count(), 2, "{out}");
    for file in [
        "table2.json",
        "table2-fit.json",
        "table2.md",
        "table2-fit.md",
    ] {
        assert!(dir.0.join("t").join(file).exists(), "{file}");
    }
    let fit: Value =
        serde_json::from_slice(&std::fs::read(dir.0.join("t/table2-fit.json")).unwrap()).unwrap();
    let plain: Value =
        serde_json::from_slice(&std::fs::read(dir.0.join("t/table2.json")).unwrap()).unwrap();
    // The fit's case 1 final e2 carries the paper's offset; Table 1's not.
    let e2 = |v: &Value| v["ours"][0]["joint_pos_deg"]["final"][1].as_f64().unwrap();
    assert!(
        e2(&fit) > 0.5 && e2(&plain) < 0.1,
        "{} {}",
        e2(&fit),
        e2(&plain)
    );
    assert!(fit["distance"]["all"].as_f64().unwrap() < plain["distance"]["all"].as_f64().unwrap());
}
