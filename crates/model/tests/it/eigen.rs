//! The size-N Jacobi eigen-solver (`symmetric_eigenvalues`) against
//! nalgebra's own symmetric solver on dynamic matrices, and the arm's
//! frequencies against the same problem solved entirely by nalgebra.

use flexloop_model::{ArmParams, FlexArm, symmetric_eigenvalues};
use nalgebra::{DMatrix, SMatrix, SVector, SymmetricEigen};

/// nalgebra's eigenvalues of `a`, ascending.
fn reference(a: DMatrix<f64>) -> Vec<f64> {
    let mut w: Vec<f64> = SymmetricEigen::new(a).eigenvalues.iter().copied().collect();
    w.sort_by(f64::total_cmp);
    w
}

/// A seeded pseudo-random symmetric matrix with entries in [-1, 1] and a
/// diagonal shifted by `shift`.
fn random_symmetric<const N: usize>(seed: u64, shift: f64) -> SMatrix<f64, N, N> {
    let mut x = seed;
    let mut next = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut a = SMatrix::<f64, N, N>::zeros();
    for i in 0..N {
        for j in i..N {
            let v = next();
            a[(i, j)] = v;
            a[(j, i)] = v;
        }
        a[(i, i)] += shift;
    }
    a
}

fn check<const N: usize>(a: SMatrix<f64, N, N>) {
    let got = symmetric_eigenvalues(&a);
    let want = reference(DMatrix::from_iterator(N, N, a.iter().copied()));
    let scale = a.amax() * N as f64;
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).abs() <= 1e-12 * scale, "{g} vs {w} (N = {N})");
    }
}

#[test]
fn jacobi_matches_nalgebra_on_random_symmetric_matrices() {
    for seed in 1..6 {
        // Indefinite, and positive definite.
        check(random_symmetric::<3>(seed, 0.0));
        check(random_symmetric::<8>(seed, 0.0));
        check(random_symmetric::<16>(seed, 5.0));
        check(random_symmetric::<64>(seed, 0.0));
    }
    // Already diagonal, with repeated eigenvalues.
    check(SMatrix::<f64, 4, 4>::from_diagonal(
        &nalgebra::Vector4::new(2.0, -1.0, 2.0, 0.0),
    ));
}

/// The arm's frequencies against the same generalized problem solved by
/// nalgebra alone: Cholesky of K, L^-1 M L^-T, its eigenvalues 1/omega^2.
fn arm_matches<const NE: usize, const D: usize, const N: usize>() {
    let arm = FlexArm::<NE, D, N>::new(ArmParams::default()).unwrap();
    let q = SVector::<f64, D>::from_fn(|i, _| match i {
        1 => 1.0,
        2 => -2.17,
        _ => 0.0,
    });
    let got = arm.natural_frequencies(&q).unwrap();
    let m = arm.mass_matrix(&q);
    let mff = DMatrix::from_fn(N, N, |i, j| m[(3 + i, 3 + j)]);
    let k = DMatrix::from_iterator(N, N, arm.stiffness_matrix().iter().copied());
    let l = k.cholesky().unwrap().unpack();
    let x = l.solve_lower_triangular(&mff).unwrap();
    let y = l.solve_lower_triangular(&x.transpose()).unwrap();
    let inv_sq = reference((&y + y.transpose()) * 0.5);
    for i in 0..N {
        let want = 1.0 / inv_sq[N - 1 - i].sqrt();
        // Low modes to full precision; the stiffest to what the 1e8
        // spread of 1/omega^2 leaves.
        let rel = if i < 8 { 1e-10 } else { 1e-6 };
        assert!(
            (got[i] - want).abs() <= rel * want,
            "NE = {NE}, mode {}: {} vs {want}",
            i + 1,
            got[i]
        );
    }
}

#[test]
fn arm_frequencies_match_nalgebra_alone() {
    arm_matches::<1, 11, 8>();
    arm_matches::<2, 19, 16>();
    arm_matches::<4, 35, 32>();
    arm_matches::<8, 67, 64>();
}
