//! The f32 law (`Controller<NE, D, N, f32>`) against the f64 one at the
//! same inputs: the model, the reference and the torques agree to what
//! single precision (unit roundoff u = 6e-8) allows, and the f32 law keeps
//! the f64 law's contract (flags, stages, no failure on finite input).
//! Closed-loop accuracy (Table 2 with the f32 law) is tests/it/table2.rs at
//! the workspace root; docs/embedding.md has the figures.

use flexloop_control::{Controller, Measurement, PaperCase, Stage, StepFlags};
use flexloop_model::{ArmNe2, Dynamics};
use nalgebra::SVector;

type Ctrl = Controller<2, 19, 16>;

/// A state near the path at time t as the closed loop visits it: joint
/// errors of 1e-3 rad and rates 1 % off the reference's, the links bent
/// 1.5 times their static deflection there (a vibrating link overshoots
/// it) and moving at 20 rad/s times that shape.
fn state(ctrl: &Ctrl, t: f64) -> Measurement<19> {
    let arm = ArmNe2::new(ctrl.config().model).unwrap();
    let r = ctrl.trajectory().at(t).unwrap();
    let qf = arm.static_deflection(&r.q).unwrap();
    let mut q = SVector::<f64, 19>::zeros();
    let mut qd = SVector::<f64, 19>::zeros();
    for i in 0..3 {
        q[i] = r.q[i] + 1e-3 * (i as f64 - 1.0);
        qd[i] = r.qd[i] * 1.01;
    }
    for i in 0..16 {
        q[3 + i] = 1.5 * qf[i];
        qd[3 + i] = 20.0 * qf[i];
    }
    arm.measure(&q, &qd)
}

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale
}

#[test]
fn the_f32_model_is_the_f64_model_to_single_precision() {
    let ctrl = Ctrl::new(PaperCase::MassLowStiffHighRobust.config()).unwrap();
    let arm = ArmNe2::new(ctrl.config().model).unwrap();
    let single = arm.cast::<f32>();
    let (mut d64, mut d32) = (Dynamics::<19>::zeros(), Dynamics::<19, f32>::zeros());
    let mut worst = [0.0f64; 3];
    for k in 0..=20 {
        let m = state(&ctrl, k as f64 * 0.05);
        let (q, qd) = (SVector::from(m.q), SVector::from(m.qd));
        arm.dynamics_into(&q, &qd, &mut d64);
        single.dynamics_into(&q.map(|v| v as f32), &qd.map(|v| v as f32), &mut d32);
        let mut b64 = d64.coriolis + d64.gravity;
        arm.add_elastic_forces(&q, &qd, &mut b64);
        let mut b32 = d32.coriolis + d32.gravity;
        single.add_elastic_forces(&q.map(|v| v as f32), &qd.map(|v| v as f32), &mut b32);
        let (ms, bs) = (d64.mass.amax(), b64.amax());
        for i in 0..19 {
            for j in 0..19 {
                let e = rel(f64::from(d32.mass[(i, j)]), d64.mass[(i, j)], ms);
                worst[0] = worst[0].max(e);
            }
            worst[1] = worst[1].max(rel(f64::from(b32[i]), b64[i], bs));
        }
        let r64 = ctrl.trajectory().at(k as f64 * 0.05).unwrap();
        let r32 = ctrl.trajectory().at_in::<f32>(k as f64 * 0.05).unwrap();
        let qdd = r64.qdd.amax().max(1.0);
        for i in 0..3 {
            worst[2] = worst[2].max(rel(f64::from(r32.q[i]), r64.q[i], 1.0));
            worst[2] = worst[2].max(rel(f64::from(r32.qdd[i]), r64.qdd[i], qdd));
        }
    }
    // M: one unit of u = 6e-8 relative to its largest entry (measured
    // 5.9e-8); bound 1e-6. b = h + c + K q_f + beta K q_f': near the static
    // deflection K q_f cancels most of c_f, so b is small against its
    // terms and its rounding error, relative to b, is larger (measured
    // 4.8e-6); bound 2e-5. The reference (joint angles in rad through the
    // inverse kinematics, and q'' relative to its largest entry) measured
    // 1.1e-6: bound 5e-6.
    assert!(worst[0] < 1e-6 && worst[1] < 2e-5, "M, b: {worst:?}");
    assert!(worst[2] < 5e-6, "reference: {worst:?}");
}

#[test]
fn the_f32_law_commands_the_f64_torques_within_rounding() {
    for case in PaperCase::ALL {
        let mut double = Ctrl::new(case.config()).unwrap();
        let mut single = double.cast::<f32>();
        let mut worst = 0.0f64;
        for k in 0..=24 {
            // Stage I through the path, then stage II after the switch.
            let t = k as f64 * 0.05;
            let m = state(&double, t.min(1.0));
            let (a, b) = (single.step(t, &m), double.step(t, &m));
            assert!(a.flags.is_clear() && b.flags.is_clear(), "{case:?} t = {t}");
            assert_eq!(a.stage, b.stage);
            let scale = b.torque.iter().fold(1.0f64, |s, v| s.max(v.abs()));
            for i in 0..3 {
                worst = worst.max(rel(a.torque[i], b.torque[i], scale));
            }
            assert_eq!(a.phi > 0.0, b.phi > 0.0);
        }
        // The torque is M~ u + eta. Measured, relative to the largest
        // torque: 5.8e-6 in case 1; 4.7e-5 in case 3, where the
        // compensator's sampled layer multiplies the joint errors' rounding
        // (the f32 reference's angles are good to ~1e-6 rad) by
        // kappa / (|P22| T) ~ 3e4 1/s^2. Bound 2e-4 (docs/embedding.md).
        assert!(worst < 2e-4, "{case:?}: {worst:e}");
    }
}

#[test]
fn the_f32_law_keeps_the_contract() {
    let double = Ctrl::new(PaperCase::MassLowStiffHighRobust.config()).unwrap();
    let mut single = double.cast::<f32>();
    assert_eq!(single.stage(0.5), Stage::Tracking);
    assert_eq!(single.stage(1.0), Stage::Impedance);
    assert!(single.compensator().is_some());
    let mut m = state(&double, 0.2);
    let good = single.step(0.2, &m);
    assert!(good.flags.is_clear());
    m.q[5] = f64::NAN;
    let bad = single.step(0.2, &m);
    assert!(bad.flags.contains(StepFlags::NON_FINITE_INPUT));
    assert_eq!(bad.torque, good.torque, "holds the last good torque");
    // Finite but absurd: a state f32 cannot hold (1e60) is refused with a
    // flag, not a panic or a non-finite torque.
    m.q[5] = 1e60;
    let huge = single.step(0.2, &m);
    assert!(huge.torque.iter().all(|v| v.is_finite()));
    assert!(!huge.flags.is_clear());
    let held = single.hold(&[0.1, 0.9, -1.8], &state(&double, 0.0));
    assert!(held.flags.is_clear() && held.stage == Stage::Impedance);
}
