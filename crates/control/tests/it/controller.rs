//! The controller's contract: validated construction, finite commands on
//! any input, the stage switch, and the laws at known states.

use flexloop_control::{
    ConfigError, Controller, ControllerConfig, GainKey, Measurement, RobustConfig, RobustKey,
    Stage, StepFlags, TimingKey,
};
use flexloop_model::{ArmNe2, ArmParams};
use nalgebra::{SVector, Vector3};

type Ctrl = Controller<2, 19, 16>;

fn at_rest_at_start(ctrl: &Ctrl) -> Measurement<19> {
    let arm = ArmNe2::new(ctrl.config().model).unwrap();
    let start = ctrl.trajectory().at(0.0).unwrap();
    let qf = arm.static_deflection(&start.q).unwrap();
    let mut q = SVector::<f64, 19>::zeros();
    q.fixed_rows_mut::<3>(0).copy_from(&start.q);
    q.fixed_rows_mut::<16>(3).copy_from(&qf);
    arm.measure(&q, &SVector::zeros())
}

#[test]
fn at_rest_at_the_start_stage_one_holds_gravity() {
    // Exact model, zero error, zero desired acceleration at t = 0: the
    // inversion law reduces to the static torque c_r.
    let ctrl_cfg = ControllerConfig::paper(ArmParams::table1(), None);
    let mut ctrl = Ctrl::new(ctrl_cfg).unwrap();
    let m = at_rest_at_start(&ctrl);
    let cmd = ctrl.step(0.0, &m);
    assert_eq!(cmd.stage, Stage::Tracking);
    assert!(cmd.flags.is_clear());
    let arm = ArmNe2::new(ArmParams::table1()).unwrap();
    let c = arm.gravity_vector(&SVector::from(m.q));
    for i in 0..3 {
        assert!(
            (cmd.torque[i] - c[i]).abs() < 1e-9,
            "{:?} vs {c}",
            cmd.torque
        );
    }
}

#[test]
fn stage_two_is_the_impedance_law_after_the_switch() {
    let mut ctrl = Ctrl::new(ControllerConfig::paper(ArmParams::table1(), None)).unwrap();
    let end = *ctrl.trajectory().end();
    assert_eq!(ctrl.stage(0.999), Stage::Tracking);
    assert_eq!(ctrl.stage(1.0), Stage::Impedance);
    // Tip 1 cm above the end point, at rest: a downward force of G^_p,z *
    // 0.01 = 4 N mapped through J^T, on top of the gravity torque.
    let mut m = Measurement::<19>::zeros();
    m.q[..3].copy_from_slice(end.q.as_slice());
    m.tip = (end.tip + Vector3::new(0.0, 0.0, 0.01)).into();
    let up = ctrl.step(1.5, &m);
    m.tip = end.tip.into();
    let level = ctrl.step(1.5, &m);
    let arm = ArmNe2::new(ArmParams::table1()).unwrap();
    let jt = arm.rigid_jacobian(&end.q).transpose();
    let want = jt * Vector3::new(0.0, 0.0, -4.0);
    for i in 0..3 {
        assert!((up.torque[i] - level.torque[i] - want[i]).abs() < 1e-9);
    }
    assert_eq!(up.stage, Stage::Impedance);
}

#[test]
fn non_finite_measurements_hold_the_last_torque_with_a_flag() {
    let mut ctrl = Ctrl::new(ControllerConfig::paper(
        ArmParams::table1(),
        Some(RobustConfig::paper()),
    ))
    .unwrap();
    let m = at_rest_at_start(&ctrl);
    let good = ctrl.step(0.0, &m);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for field in 0..4 {
            let mut b = m;
            match field {
                0 => b.q[7] = bad,
                1 => b.qd[1] = bad,
                2 => b.tip[2] = bad,
                _ => b.tip_vel[0] = bad,
            }
            let cmd = ctrl.step(0.001, &b);
            assert!(cmd.flags.contains(StepFlags::NON_FINITE_INPUT));
            assert_eq!(cmd.torque, good.torque);
        }
    }
    let cmd = ctrl.step(f64::NAN, &m);
    assert!(cmd.flags.contains(StepFlags::NON_FINITE_INPUT));
    assert!(cmd.torque.iter().all(|t| t.is_finite()));
}

#[test]
fn wild_but_finite_states_give_finite_torques() {
    let mut ctrl = Ctrl::new(ControllerConfig::paper(
        ArmParams::table1(),
        Some(RobustConfig::paper()),
    ))
    .unwrap();
    let mut m = at_rest_at_start(&ctrl);
    for (k, scale) in [1e-3, 1.0, 1e3, 1e8].iter().enumerate() {
        for i in 0..19 {
            m.q[i] += scale * ((i + k) as f64).sin();
            m.qd[i] = scale * ((i * 3 + k) as f64).cos();
        }
        let cmd = ctrl.step(0.3, &m);
        assert!(cmd.torque.iter().all(|t| t.is_finite()), "{cmd:?}");
    }
}

#[test]
fn torque_limits_clamp_and_flag() {
    let mut cfg = ControllerConfig::paper(ArmParams::table1(), None);
    cfg.torque_limit = [1.0, 1.0, 1.0];
    let mut ctrl = Ctrl::new(cfg).unwrap();
    let m = at_rest_at_start(&ctrl);
    let cmd = ctrl.step(0.0, &m);
    assert!(cmd.flags.contains(StepFlags::TORQUE_LIMITED));
    assert!(cmd.torque.iter().all(|t| t.abs() <= 1.0));
}

#[test]
fn bad_configurations_are_refused_by_name() {
    let p = ArmParams::table1();
    let mut cfg = ControllerConfig::paper(
        p,
        Some(RobustConfig {
            alpha0: 1.2,
            ..RobustConfig::paper()
        }),
    );
    assert_eq!(
        Ctrl::new(cfg).unwrap_err(),
        ConfigError::Robust(RobustKey::Alpha0)
    );
    cfg = ControllerConfig::paper(p, None);
    cfg.gains.gv[1] = -1.0;
    assert_eq!(Ctrl::new(cfg).unwrap_err(), ConfigError::Gain(GainKey::Gv));
    cfg = ControllerConfig::paper(p, None);
    cfg.period = 0.0;
    assert_eq!(
        Ctrl::new(cfg).unwrap_err(),
        ConfigError::Timing(TimingKey::Period)
    );
    cfg = ControllerConfig::paper(p, None);
    cfg.trajectory.centre[0] = 2.5;
    assert!(matches!(Ctrl::new(cfg), Err(ConfigError::Trajectory(_))));
    let mut bad_model = p;
    bad_model.ei[0] = 0.0;
    assert!(matches!(
        Ctrl::new(ControllerConfig::paper(bad_model, None)),
        Err(ConfigError::Model(_))
    ));
}

#[test]
fn the_papers_phi_is_huge_as_reported() {
    let ctrl = Ctrl::new(ControllerConfig::paper(
        ArmParams::table1().scaled(0.75, 1.25),
        Some(RobustConfig::paper()),
    ))
    .unwrap();
    let c = ctrl.compensator().unwrap();
    let phi = c.phi(&Vector3::zeros(), &Vector3::zeros());
    // lambda_u (alpha0/lambda_l sum v_i^2 + ...) / (1 - alpha0) alone is
    // 2.708e4 * 0.25 / 1.034 * 129.1 / 0.75 = 1.13e6 rad/s^2.
    assert!(phi > 1.1e6, "Phi = {phi:e}");
    // With the literal epsilon = 0.001 the gain inside the layer is
    // Phi/epsilon > 1e9; the sampled layer widens it to ~Phi |P22| T/kappa.
    assert!(c.layer_width(phi) > 10.0);
}

#[test]
fn hold_at_rest_where_the_arm_stands_is_gravity_and_pulls_back_from_elsewhere() {
    // At rest with the end point where the rigid arm puts it at the hold
    // joints (links straight), the hold law is the static torque
    // c_r(q_hold, q_f) alone, with the deflections the links have.
    let ctrl_cfg = ControllerConfig::paper(ArmParams::table1(), Some(RobustConfig::paper()));
    let mut ctrl = Ctrl::new(ctrl_cfg).unwrap();
    let arm = ArmNe2::new(ArmParams::table1()).unwrap();
    let qr = [0.36, 1.11, -2.41];
    let mut q = SVector::<f64, 19>::zeros();
    q.fixed_rows_mut::<3>(0).copy_from(&Vector3::from(qr));
    let m = arm.measure(&q, &SVector::zeros());
    let held = ctrl.hold(&qr, &m);
    assert!(held.flags.is_clear());
    assert_eq!(held.stage, Stage::Impedance);
    let c = arm.gravity_vector(&q);
    for i in 0..3 {
        assert!(
            (held.torque[i] - c[i]).abs() < 1e-9,
            "{:?} vs {c}",
            held.torque
        );
    }
    // Deflected links at the same joints: the static torque follows the
    // deflections, and the end point's pull (it is below the rigid one)
    // adds to it.
    let qf = arm.static_deflection(&Vector3::from(qr)).unwrap();
    q.fixed_rows_mut::<16>(3).copy_from(&qf);
    let bent = arm.measure(&q, &SVector::zeros());
    assert!(
        bent.tip[2] < m.tip[2] - 1e-4,
        "{:?} vs {:?}",
        bent.tip,
        m.tip
    );
    assert!(ctrl.hold(&qr, &bent).torque != held.torque);
    // Hold a point 0.1 rad further on joint 1: the torque pushes toward it.
    let pushed = ctrl.hold(&[0.46, 1.11, -2.41], &m);
    assert!(pushed.torque[0] > c[0] + 1.0, "{:?}", pushed.torque);
    // Moving away from the hold point is damped: a joint-1 rate away from
    // it lowers the torque.
    let mut moving_q = SVector::<f64, 19>::zeros();
    moving_q[0] = 0.1;
    let moving = arm.measure(&q, &moving_q);
    assert!(ctrl.hold(&qr, &moving).torque[0] < ctrl.hold(&qr, &bent).torque[0]);
    // Without the compensator, although it is configured.
    assert_eq!((pushed.phi, pushed.delta_u), (0.0, [0.0; 3]));
    // A non-finite hold point holds the last torque with a flag.
    let _ = ctrl.hold(&[0.46, 1.11, -2.41], &m);
    let bad = ctrl.hold(&[f64::NAN, 1.11, -2.41], &m);
    assert!(!bad.flags.is_clear());
    assert_eq!(bad.torque, pushed.torque);
    let stepped = ctrl.step(0.5, &m);
    assert!(stepped.phi > 0.0, "the compensator is on in step");
}
