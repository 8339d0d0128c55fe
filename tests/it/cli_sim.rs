//! The offline commands through the real binary: outputs, bad scenarios,
//! and the section 3.1 analysis against simulation.

use crate::common;

use common::{TempDir, flexloop};
use serde_json::Value;

#[test]
fn sim_writes_summary_csv_and_plots() {
    let dir = TempDir::new("sim");
    let out_dir = dir.0.join("case3");
    let out = flexloop(&[
        "sim",
        "--case",
        "paper-case3",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["case"], "paper-case3");
    assert_eq!(summary["cycles"], 3000);
    assert_eq!(summary["rate_hz"], 1000.0);
    for key in [
        "joint_pos_deg",
        "joint_vel_deg_s",
        "tip_pos_m",
        "tip_vel_m_s",
    ] {
        assert_eq!(
            summary["errors"][key]["peak"].as_array().unwrap().len(),
            3,
            "{key}"
        );
        assert_eq!(
            summary["errors"][key]["final"].as_array().unwrap().len(),
            3,
            "{key}"
        );
    }
    assert!(summary["controller"]["phi_max_rad_s2"].as_f64().unwrap() > 1e6);
    let csv = std::fs::read_to_string(out_dir.join("trajectory.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3001);
    for fig in ["fig2_trajectory", "fig3_errors", "fig4_flexible", "torques"] {
        for ext in ["png", "svg"] {
            assert!(out_dir.join(format!("{fig}.{ext}")).exists(), "{fig}.{ext}");
        }
    }
}

#[test]
fn the_default_case_runs_a_fine_plant_under_the_coarse_model() {
    let dir = TempDir::new("default");
    let out_dir = dir.0.join("default");
    let out = flexloop(&["sim", "--no-plots", "--out", out_dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("plant NE = 8, controller NE = 2, plant generalized-alpha"),
        "{text}"
    );
    let summary: Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["case"], "paper-case3-fine");
    assert_eq!(summary["plant_elements"], 8);
    assert_eq!(summary["controller_elements"], 2);
    assert_eq!(summary["plant_integrator"], "generalized-alpha");
    // The record holds the plant's 64 flexible coordinates.
    let csv = std::fs::read_to_string(out_dir.join("trajectory.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert!(head.contains(&"qf64") && !head.contains(&"qf65"));
    assert_eq!(csv.lines().count(), 3001);
    // Case 3's tracking, on the finer plant: the peak tip error stays
    // within a tenth of NE = 2's 1.10 cm.
    let peak = summary["errors"]["tip_pos_m"]["peak"].as_array().unwrap();
    let worst = peak.iter().map(|v| v.as_f64().unwrap()).fold(0.0, f64::max);
    assert!((worst - 0.0110).abs() < 0.0011, "{worst}");
}

#[test]
fn bad_scenarios_are_one_line_errors_naming_the_key() {
    let dir = TempDir::new("bad");
    for (text, needle) in [
        (
            "name = \"x\"\nrate_hz = 1000.0\nduraton_s = 3.0\n",
            "duraton_s",
        ),
        ("name = \"x\"\n[gains]\ngp = [64.0, 64.0]\n", "line 3"),
        (
            "name = \"x\"\n[robust]\nenabled = true\nalpha0 = 1.0\n",
            "alpha0",
        ),
        ("name = \"x\"\n[gains]\ngv = [32.0, -1.0, 32.0]\n", "gv"),
        (
            "name = \"x\"\n[trajectory]\ncentre = [1.9, 0.0, 0.0]\n",
            "workspace",
        ),
        ("name = \"x\"\nrate_hz = 0.0\n", "rate_hz"),
        // The name becomes results/<name>: one entry, never a path.
        ("name = \"../../tmp/x\"\n", "`name`"),
        ("name = \"/tmp/x\"\n", "`name`"),
        ("name = [\n", "line"),
        (
            "name = \"x\"\n[plant]\nelements = 4\n[controller]\nelements = 8\n",
            "controller.elements",
        ),
        ("name = \"x\"\n[plant]\nhub3 = \"coupled\"\n", "plant.hub3"),
        (
            "name = \"x\"\n[plant]\nintegrator = \"euler\"\n",
            "plant.integrator",
        ),
    ] {
        let out = dir.sim(text);
        assert_eq!(out.status.code(), Some(2), "{text}");
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(err.trim_end().lines().count(), 1, "{text}: {err}");
        assert!(err.contains(needle), "{text}: {err}");
    }
    let out = flexloop(&["sim", "--scenario", "/nonexistent/s.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/s.toml"));
}

fn min_lambda(stiffness: &str) -> f64 {
    let out = flexloop(&[
        "analyze",
        "--stiffness-scale",
        stiffness,
        "--samples",
        "21",
        "--json",
    ]);
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    v["min_lambda_closed_loop"].as_f64().unwrap()
}

#[test]
fn section_3_1_analysis_predicts_what_the_simulation_does() {
    // Stiffness over-estimated 4x: W - H dW loses definiteness, and the
    // uncompensated inversion law indeed diverges. Under-estimated: both
    // stay bounded. (The over-estimation by 25 % of case 3 keeps it
    // positive, but lower than the exact model's.)
    let (over, exact, under) = (min_lambda("4.0"), min_lambda("1.0"), min_lambda("0.75"));
    assert!(
        over < 0.0 && under > exact && exact > 0.0,
        "{over} {exact} {under}"
    );
    assert!(min_lambda("1.25") < exact);
    let dir = TempDir::new("analyze");
    for (scale, diverges) in [("4.0", true), ("0.75", false)] {
        let out = dir.sim(&format!(
            // No actuator limit, as in the paper: a limit would bound the
            // divergence the analysis predicts.
            "name = \"k\"\nduration_s = 1.0\n[controller]\nstiffness_scale = {scale}\nswitch_time_s = 1e9\n[plant]\ntorque_limit = [1e12, 1e12, 1e12]\n"
        ));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(!out.status.success(), diverges, "stiffness x{scale}: {err}");
        if diverges {
            assert!(err.contains("diverged"), "{err}");
        }
    }
}
