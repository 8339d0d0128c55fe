//! The model against beam theory and against conservation of energy.

use crate::common;

use common::{Rng, odd_params};
use flexloop_model::{ArmParams, FlexArm, FlexLink};
use nalgebra::{SVector, Vector3};

/// Tip deflection and slope of a cantilever of length L under a uniform
/// load q, a tip force F and a tip moment Mt (all bending it the same way).
fn cantilever(l: f64, ei: f64, q: f64, f: f64, mt: f64) -> (f64, f64) {
    let d = q * l.powi(4) / (8.0 * ei) + f * l.powi(3) / (3.0 * ei) + mt * l * l / (2.0 * ei);
    let s = q * l.powi(3) / (6.0 * ei) + f * l * l / (2.0 * ei) + mt * l / ei;
    (d, s)
}

fn horizontal_arm_sags_as_beam_theory_says<const NE: usize, const D: usize, const N: usize>(
    p: ArmParams,
) {
    let arm = FlexArm::<NE, D, N>::new(p).unwrap();
    let [_, a2, a3] = p.lengths;
    let g = p.gravity;
    let (q2, q3) = (g * p.rho_a[0], g * p.rho_a[1]);
    let tip_load = g * p.payload_mass;
    // Link 3: cantilever from joint 3 with its own weight and the payload.
    let (d3, s3) = cantilever(a3, p.ei[1], q3, tip_load, 0.0);
    // Link 2 carries link 3 and the payload at its tip: their weight and
    // their moment about joint 3.
    let f3 = g * p.rho_a[1] * a3 + tip_load;
    let m3 = g * p.rho_a[1] * a3 * a3 / 2.0 + tip_load * a3;
    let (d2, s2) = cantilever(a2, p.ei[0], q2, f3, m3);
    // Small-deflection superposition: link 3 also turns rigidly with s2.
    let tip_drop = d2 + s2 * a3 + d3;

    // The joints hold the arm straight and horizontal; q1 must not matter.
    let qr = Vector3::new(0.7, 0.0, 0.0);
    let qf = arm.static_deflection(&qr).unwrap();
    let mut q = SVector::<f64, D>::zeros();
    q.fixed_rows_mut::<3>(0).copy_from(&qr);
    q.fixed_rows_mut::<N>(3).copy_from(&qf);
    let t2 = 3 + 4 * (NE - 1);
    let t3 = t2 + 4 * NE;
    // Hermite elements are exact at the nodes for these loads, so what is
    // left is the geometric nonlinearity of the model (link 3 turned by s2,
    // ~5 mrad): relative terms of order s2^2, far below 1e-3.
    let rel = |got: f64, want: f64| (got - want).abs() / want.abs();
    assert!(rel(-q[t2], d2) < 1e-3, "link 2 tip {} vs {d2}", -q[t2]);
    assert!(
        rel(-q[t2 + 1], s2) < 1e-3,
        "link 2 slope {} vs {s2}",
        -q[t2 + 1]
    );
    assert!(rel(-q[t3], d3) < 1e-3, "link 3 tip {} vs {d3}", -q[t3]);
    assert!(
        rel(-q[t3 + 1], s3) < 1e-3,
        "link 3 slope {} vs {s3}",
        -q[t3 + 1]
    );
    let straight = arm.rigid().tip_position(&qr);
    let drop = straight[2] - arm.tip_position(&q)[2];
    assert!(rel(drop, tip_drop) < 1e-3, "tip drop {drop} vs {tip_drop}");
    // Gravity is in the arm's plane: nothing bends out of it.
    for n in 0..2 * NE {
        assert!(q[3 + 4 * n + 2].abs() < 1e-15 && q[3 + 4 * n + 3].abs() < 1e-15);
    }
    // And the mid-span of link 3 follows the elastic line too:
    // v(x) = q x^2 (6L^2 - 4Lx + x^2)/(24 EI) + F x^2 (3L - x)/(6 EI).
    let x = a3 / 2.0;
    let v_mid = q3 * x * x * (6.0 * a3 * a3 - 4.0 * a3 * x + x * x) / (24.0 * p.ei[1])
        + tip_load * x * x * (3.0 * a3 - x) / (6.0 * p.ei[1]);
    let (o3, r3) = arm.link_frame(&q, FlexLink::Link3);
    let local = r3.transpose() * (arm.point_position(&q, FlexLink::Link3, x) - o3);
    let tol = if NE == 1 { 0.05 } else { 1e-3 }; // between nodes, NE = 1 is a cubic fit
    assert!(
        rel(-local[1], v_mid) < tol,
        "NE {NE}: mid-span {} vs {v_mid}",
        -local[1]
    );
}

#[test]
fn static_deflection_matches_cantilever_theory() {
    for p in [ArmParams::table1(), odd_params()] {
        horizontal_arm_sags_as_beam_theory_says::<1, 11, 8>(p);
        horizontal_arm_sags_as_beam_theory_says::<2, 19, 16>(p);
        horizontal_arm_sags_as_beam_theory_says::<4, 35, 32>(p);
    }
}

/// Classic RK4 on the free (torque-free, undamped) arm; returns the largest
/// deviation of total energy from its start, over `t_end` seconds.
fn energy_drift<const NE: usize, const D: usize, const N: usize>(
    arm: &FlexArm<NE, D, N>,
    q0: SVector<f64, D>,
    qd0: SVector<f64, D>,
    h: f64,
    t_end: f64,
) -> (f64, f64) {
    let f = |q: &SVector<f64, D>, qd: &SVector<f64, D>| {
        (
            *qd,
            arm.accelerations(q, qd, &Vector3::zeros())
                .expect("M stays definite"),
        )
    };
    let (mut q, mut qd) = (q0, qd0);
    let e0 = arm.energy(&q, &qd).total();
    let mut worst: f64 = 0.0;
    let steps = (t_end / h).round() as usize;
    for _ in 0..steps {
        let (k1q, k1v) = f(&q, &qd);
        let (k2q, k2v) = f(&(q + k1q * (h / 2.0)), &(qd + k1v * (h / 2.0)));
        let (k3q, k3v) = f(&(q + k2q * (h / 2.0)), &(qd + k2v * (h / 2.0)));
        let (k4q, k4v) = f(&(q + k3q * h), &(qd + k3v * h));
        q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
        qd += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
        worst = worst.max((arm.energy(&q, &qd).total() - e0).abs());
    }
    (worst, e0)
}

fn free_motion_conserves_energy<const NE: usize, const D: usize, const N: usize>(h: f64) {
    let arm = FlexArm::<NE, D, N>::new(ArmParams::table1()).unwrap();
    let mut rng = Rng::new(11);
    let mut q = SVector::<f64, D>::zeros();
    let mut qd = SVector::<f64, D>::zeros();
    q[1] = 0.5;
    q[2] = -1.0;
    for i in 0..3 {
        qd[i] = rng.uniform(-2.0, 2.0);
    }
    // Deflections of a few mm and mrad, so that every coupling is active.
    for i in 3..D {
        q[i] = rng.uniform(-0.005, 0.005);
        qd[i] = rng.uniform(-0.05, 0.05);
    }
    let scale = {
        let e = arm.energy(&q, &qd);
        e.kinetic + e.elastic + e.gravity.abs()
    };
    let t_end = 0.3;
    let (coarse, _) = energy_drift(&arm, q, qd, h, t_end);
    let (fine, _) = energy_drift(&arm, q, qd, h / 2.0, t_end);
    // Energy is conserved up to the integrator's error, which for RK4 falls
    // at least as h^4 (h^5 is seen here: ratio 32): halving h must cut the
    // drift by well over 10. A wrong or missing term in h(q, q') or c(q)
    // would leave a drift that does not shrink with h. The absolute bound,
    // 1e-5 of the energy scale at the fine step, is 10x above what RK4
    // leaves (1.1e-6 at NE = 2, 1.4e-8 at NE = 1).
    let ratio = coarse / fine;
    eprintln!("NE {NE}: h {h:e}: drift {coarse:e} -> {fine:e} of {scale:e} J, ratio {ratio:.1}");
    assert!(
        ratio > 12.0,
        "NE {NE}: drift {coarse:e} -> {fine:e}, ratio {ratio}"
    );
    assert!(
        fine < 1e-5 * scale,
        "NE {NE}: drift {fine:e} of {scale:e} J"
    );
}

#[test]
fn free_motion_conserves_energy_with_fourth_order_convergence() {
    // Steps well inside RK4's stability limit h omega_max <= 2.83 and small
    // enough that the stiff element modes are integrated accurately.
    free_motion_conserves_energy::<1, 11, 8>(4e-5);
    free_motion_conserves_energy::<2, 19, 16>(1e-5);
}

/// A cross section's frame sits on the deflected centreline; at link 2's
/// root it is link 2's frame, at its tip the frame link 3 hangs from
/// (link 3's frame turned back by q3), and it stays a rotation.
#[test]
fn the_cross_section_frames_chain_link_2_into_link_3() {
    let arm = FlexArm::<2, 19, 16>::new(odd_params()).unwrap();
    let mut rng = Rng::new(11);
    let l2 = arm.params().lengths[1];
    for _ in 0..20 {
        let q: SVector<f64, 19> = common::random_state(&mut rng, 0.05, 0.0).0;
        let (o2, r2) = arm.link_frame(&q, FlexLink::Link2);
        let (p0, f0) = arm.point_frame(&q, FlexLink::Link2, 0.0);
        assert!((p0 - o2).norm() < 1e-14 && (f0 - r2).norm() < 1e-14);
        let (o3, r3) = arm.link_frame(&q, FlexLink::Link3);
        let (p, f) = arm.point_frame(&q, FlexLink::Link2, l2);
        let (s3, c3) = q[2].sin_cos();
        let rz3 = nalgebra::Matrix3::new(c3, -s3, 0.0, s3, c3, 0.0, 0.0, 0.0, 1.0);
        assert!((p - o3).norm() < 1e-13, "{p} {o3}");
        assert!((f * rz3 - r3).norm() < 1e-13);
        for x in [0.1, 0.37, 0.9] {
            let (p, f) = arm.point_frame(&q, FlexLink::Link3, x);
            assert!((p - arm.point_position(&q, FlexLink::Link3, x)).norm() < 1e-15);
            assert!((f.transpose() * f - nalgebra::Matrix3::identity()).norm() < 1e-13);
            assert!((f.determinant() - 1.0).abs() < 1e-13);
        }
    }
}
