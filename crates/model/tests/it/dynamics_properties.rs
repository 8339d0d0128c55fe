//! Structural checks of M, h, c and K against physics the model did not
//! write: symmetry and definiteness, the kinetic and potential energies
//! computed from material-point positions alone, and Lagrange's equations
//! evaluated by finite differences.

use crate::common;

use common::{
    Rng, gravity_potential_from_positions, kinetic_energy_from_positions, odd_params, random_state,
    rel_err,
};
use flexloop_model::{ArmParams, FlexArm};
use nalgebra::{DMatrix, SVector};

/// M symmetric positive definite, K symmetric positive semidefinite (and
/// in fact definite: clamped beams), over random states with deflections.
fn mass_and_stiffness_definite<const NE: usize, const D: usize, const N: usize>(
    p: ArmParams,
    seed: u64,
) {
    let arm = FlexArm::<NE, D, N>::new(p).unwrap();
    let k = arm.stiffness_matrix();
    assert_eq!(k, k.transpose(), "K symmetric");
    let kmin = DMatrix::from_column_slice(N, N, k.as_slice())
        .symmetric_eigenvalues()
        .min();
    assert!(kmin > 0.0, "K definite, smallest eigenvalue {kmin}");
    let mut rng = Rng::new(seed);
    for _ in 0..50 {
        let (q, _) = random_state::<D>(&mut rng, 0.2, 0.0);
        let m = arm.mass_matrix(&q);
        let asym = (m - m.transpose()).amax();
        assert!(asym <= 1e-13 * m.amax(), "M asymmetric by {asym}");
        let lmin = DMatrix::from_column_slice(D, D, m.as_slice())
            .symmetric_eigenvalues()
            .min();
        assert!(lmin > 0.0, "M not definite at {q}: {lmin}");
    }
}

/// q'^T M q' equals twice the kinetic energy summed over material points,
/// whose velocities come from finite differences of positions.
fn mass_matches_kinetic_energy<const NE: usize, const D: usize, const N: usize>(
    p: ArmParams,
    seed: u64,
) {
    let arm = FlexArm::<NE, D, N>::new(p).unwrap();
    let mut rng = Rng::new(seed);
    for _ in 0..20 {
        let (q, qd) = random_state::<D>(&mut rng, 0.2, 1.0);
        let t_model = 0.5 * qd.dot(&(arm.mass_matrix(&q) * qd));
        let t_points = kinetic_energy_from_positions(&arm, &q, &qd);
        let err = (t_model - t_points).abs() / t_points;
        assert!(
            err < 1e-7,
            "T model {t_model} vs points {t_points}: {err:e}"
        );
    }
}

/// c = dV/dq with V from material-point heights, by central differences.
fn gravity_is_potential_gradient<const NE: usize, const D: usize, const N: usize>(
    p: ArmParams,
    seed: u64,
) {
    let arm = FlexArm::<NE, D, N>::new(p).unwrap();
    let mut rng = Rng::new(seed);
    for _ in 0..10 {
        let (q, _) = random_state::<D>(&mut rng, 0.2, 0.0);
        let c = arm.gravity_vector(&q);
        let eps = 1e-6;
        let mut fd = SVector::<f64, D>::zeros();
        for i in 0..D {
            let mut dq = SVector::<f64, D>::zeros();
            dq[i] = eps;
            fd[i] = (gravity_potential_from_positions(&arm, &(q + dq))
                - gravity_potential_from_positions(&arm, &(q - dq)))
                / (2.0 * eps);
        }
        let err = rel_err(&c, &fd, 1e-3);
        assert!(err < 1e-7, "c vs dV/dq: {err:e}\n{c}\n{fd}");
        // The model's own potential agrees with the point-wise one.
        let v = arm.energy(&q, &SVector::zeros()).gravity;
        let v_pts = gravity_potential_from_positions(&arm, &q);
        assert!((v - v_pts).abs() < 1e-9 * v_pts.abs().max(1.0));
    }
}

/// h is the full Lagrangian velocity term: h = M' q' - (1/2) d(q'^T M q')/dq,
/// with M' = dM/dt along q' and the gradient both by central differences.
/// Its energy-consistent part q'^T M' q' = 2 q'^T h is checked on its own.
fn coriolis_is_lagrangian<const NE: usize, const D: usize, const N: usize>(
    p: ArmParams,
    seed: u64,
) {
    let arm = FlexArm::<NE, D, N>::new(p).unwrap();
    let mut rng = Rng::new(seed);
    for _ in 0..10 {
        let (q, qd) = random_state::<D>(&mut rng, 0.15, 1.0);
        let h = arm.dynamics(&q, &qd).coriolis;
        let eps = 1e-6;
        let mdot =
            (arm.mass_matrix(&(q + qd * eps)) - arm.mass_matrix(&(q - qd * eps))) / (2.0 * eps);
        let power = qd.dot(&(mdot * qd));
        let twice_h = 2.0 * qd.dot(&h);
        assert!(
            (power - twice_h).abs() < 1e-6 * power.abs().max(1e-3),
            "q'M'q' = {power} vs 2 q'h = {twice_h}"
        );
        let mut lagrange = mdot * qd;
        for i in 0..D {
            let mut dq = SVector::<f64, D>::zeros();
            dq[i] = eps;
            let tp = qd.dot(&(arm.mass_matrix(&(q + dq)) * qd));
            let tm = qd.dot(&(arm.mass_matrix(&(q - dq)) * qd));
            lagrange[i] -= 0.25 * (tp - tm) / eps;
        }
        let err = rel_err(&h, &lagrange, 1e-3);
        assert!(err < 1e-6, "h vs Lagrange: {err:e}\n{h}\n{lagrange}");
    }
}

macro_rules! per_size {
    ($name:ident, $check:ident) => {
        #[test]
        fn $name() {
            let joint_rate = ArmParams {
                hub3: flexloop_model::Hub3::JointRate,
                ..odd_params()
            };
            for (p, seed) in [(ArmParams::table1(), 1), (odd_params(), 2), (joint_rate, 3)] {
                $check::<1, 11, 8>(p, seed);
                $check::<2, 19, 16>(p, seed + 10);
                $check::<4, 35, 32>(p, seed + 20);
                $check::<8, 67, 64>(p, seed + 30);
            }
        }
    };
}

per_size!(
    mass_symmetric_definite_and_stiffness_definite,
    mass_and_stiffness_definite
);
per_size!(
    mass_matrix_equals_pointwise_kinetic_energy,
    mass_matches_kinetic_energy
);
per_size!(
    gravity_vector_is_gradient_of_potential,
    gravity_is_potential_gradient
);
per_size!(
    coriolis_vector_satisfies_lagrange_equations,
    coriolis_is_lagrangian
);

/// The tip velocity is the time derivative of the tip position.
fn tip_velocity_is_derivative_of_tip_position<const NE: usize, const D: usize, const N: usize>(
    p: ArmParams,
    seed: u64,
) {
    let arm = FlexArm::<NE, D, N>::new(p).unwrap();
    let mut rng = Rng::new(seed);
    for _ in 0..10 {
        let (q, qd) = random_state::<D>(&mut rng, 0.2, 1.0);
        let eps = 1e-6;
        let fd =
            (arm.tip_position(&(q + qd * eps)) - arm.tip_position(&(q - qd * eps))) / (2.0 * eps);
        let v = arm.tip_velocity(&q, &qd);
        assert!((fd - v).norm() < 1e-7 * v.norm().max(1.0), "{fd} vs {v}");
    }
}

per_size!(
    tip_velocity_matches_tip_position,
    tip_velocity_is_derivative_of_tip_position
);

#[test]
fn damping_adds_beta_k_qdot() {
    let mut p = ArmParams::table1();
    p.damping_beta = 0.002;
    let arm = FlexArm::<2, 19, 16>::new(p).unwrap();
    let mut rng = Rng::new(7);
    let (q, qd) = random_state::<19>(&mut rng, 0.01, 0.5);
    let mut f = SVector::<f64, 19>::zeros();
    arm.add_elastic_forces(&q, &qd, &mut f);
    let k = arm.stiffness_matrix();
    let want = k * (q.fixed_rows::<16>(3) + qd.fixed_rows::<16>(3) * 0.002);
    assert!(f.fixed_rows::<3>(0).amax() == 0.0);
    assert!((f.fixed_rows::<16>(3) - want).amax() < 1e-9 * want.amax());
}
