//! The offline simulation through the library: the controller's stage I
//! law on the exact model, and its output files.

use flexloop::results::{TrackingErrors, write_trajectory_csv};
use flexloop::scenario::Scenario;
use flexloop::sim::simulate;

fn scenario(extra: &str) -> Scenario {
    Scenario::from_toml(&format!("name = \"t\"\n{extra}"), "test").unwrap()
}

#[test]
fn exact_inversion_in_continuous_time_tracks_the_joints_exactly() {
    // Eq. (8) with no model error: e'' + Gv e' + Gp e = 0 from e(0) = 0, so
    // the joints follow the helix; only the integration error is left.
    let s = scenario(
        "duration_s = 0.4\n[controller]\nswitch_time_s = 1e9\n[plant]\ncontrol = \"continuous\"\n",
    );
    let out = simulate(&s.to_config().unwrap(), &mut |_| {}).unwrap();
    let e = TrackingErrors::of(&out.samples);
    for i in 0..3 {
        assert!(e.joint_pos_deg.peak[i] < 1e-4, "{:?}", e.joint_pos_deg);
    }
    // The links do bend while the joints track: the tip leaves the helix.
    assert!(e.tip_pos_m.peak.iter().any(|&v| v > 1e-3));
    assert_eq!(out.samples.len(), 400);
    assert_eq!(out.flags, 0);
}

#[test]
fn sampled_runs_are_deterministic_and_write_a_parseable_csv() {
    let s = scenario("duration_s = 0.05\n");
    let cfg = s.to_config().unwrap();
    let a = simulate(&cfg, &mut |_| {}).unwrap();
    let b = simulate(&cfg, &mut |_| {}).unwrap();
    assert_eq!(a.samples, b.samples, "bit for bit");
    let dir = std::env::temp_dir().join(format!("flexloop-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("trajectory.csv");
    write_trajectory_csv(&path, &a.samples).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "t_s");
    assert!(header.contains(&"qf16") && header.contains(&"torque3") && header.contains(&"stage"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 50);
    assert!(rows.iter().all(|r| r.len() == header.len()));
    std::fs::remove_dir_all(&dir).unwrap();
}
