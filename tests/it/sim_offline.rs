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
    // RK4: the law is evaluated at each of its stages (generalized-alpha,
    // the default, has no stages and holds the law over each implicit
    // step, which is not continuous time).
    let s = scenario(
        "duration_s = 0.4\n[controller]\nswitch_time_s = 1e9\n[plant]\ncontrol = \"continuous\"\nintegrator = \"rk4\"\n",
    );
    let out = simulate(&s.to_config().unwrap(), &mut |_| {}).unwrap();
    let e = TrackingErrors::of(&out.samples);
    for i in 0..3 {
        assert!(e.joint_pos_deg.peak[i] < 1e-4, "{:?}", e.joint_pos_deg);
    }
    // The links do bend while the joints track: the tip leaves the helix.
    assert!(e.tip_pos_m.peak.iter().any(|&v| v > 1e-3));
    assert_eq!(out.samples.len(), 400);
    assert_eq!(out.stats.flags, 0);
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

#[test]
fn stage_two_drives_the_tip_velocity_towards_zero() {
    let cfg = Scenario::preset("paper-case1")
        .unwrap()
        .to_config()
        .unwrap();
    let out = simulate(&cfg, &mut |_| {}).unwrap();
    let rms = |a: f64, b: f64| {
        let v: Vec<f64> = out
            .samples
            .iter()
            .filter(|s| s.t >= a && s.t < b)
            .map(|s| {
                (0..3)
                    .map(|i| (s.tip_vel[i] - s.tip_vel_des[i]).powi(2))
                    .sum::<f64>()
            })
            .collect();
        (v.iter().sum::<f64>() / v.len() as f64).sqrt()
    };
    assert!(out.samples.iter().all(|s| (s.stage == 2) == (s.t >= 1.0)));
    let (early, late) = (rms(1.0, 1.5), rms(2.5, 3.0));
    // Measured: 0.045 -> 0.006 m/s.
    assert!(late < 0.2 * early, "tip speed {early} -> {late} m/s");
    let last = out.samples.last().unwrap();
    assert!(
        last.tip_vel.iter().all(|v| v.abs() < 0.01),
        "{:?}",
        last.tip_vel
    );
}
