//! Natural frequencies: the generalized symmetric eigenproblem of M and K,
//! solved at any const size without heap or type-level arithmetic, and the
//! clamped-free beam it is checked against.

use crate::beam::{LinkInertia, dof_index};
// libm-backed float functions in no_std (shadowed by std's in unit tests).
#[allow(unused_imports)]
use nalgebra::ComplexField;
use nalgebra::{Cholesky, SMatrix, SVector};

/// sqrt of the eigenvalues of M^-1 K for symmetric M > 0 and K > 0,
/// ascending; `None` if either is not positive definite.
///
/// Solved as the symmetric problem L^-1 M L^-T (K = L L^T), whose
/// eigenvalues are 1/omega^2: the low modes are then the large eigenvalues
/// and keep full relative accuracy even when omega_max/omega_1 is 1e4.
pub fn generalized_frequencies<const N: usize>(
    m: SMatrix<f64, N, N>,
    k: SMatrix<f64, N, N>,
) -> Option<SVector<f64, N>> {
    let inv_sq = symmetric_eigenvalues(&whitened(k, m)?);
    // Ascending omega is descending 1/omega^2.
    let w = SVector::<f64, N>::from_fn(|i, _| {
        let mu = inv_sq[N - 1 - i];
        if mu > 0.0 {
            1.0 / mu.sqrt()
        } else {
            f64::INFINITY
        }
    });
    Some(w)
}

/// L^-1 B L^-T with A = L L^T (Cholesky): symmetric, with the eigenvalues
/// of A^-1 B.
fn whitened<const N: usize>(
    a: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, N>,
) -> Option<SMatrix<f64, N, N>> {
    let l = Cholesky::new(a)?.unpack();
    let x = l.solve_lower_triangular(&b)?;
    let y = l.solve_lower_triangular(&x.transpose())?;
    Some((y + y.transpose()) * 0.5)
}

/// Eigenvalues (ascending) of a symmetric N x N matrix, by cyclic Jacobi
/// rotations at size N.
///
/// Why not nalgebra's `SymmetricEigen`: it needs type-level arithmetic on
/// the size (`DimSub<U1>`), which a const-generic caller cannot name
/// without pushing that bound onto every user. Embedding the matrix in a
/// fixed 64 x 64 one instead (as this crate once did) cost ~350 KB of
/// stack at any N, too much for `Controller::new` on a drive. Jacobi needs
/// one N x N copy, and its stopping rule (an off-diagonal entry is dropped
/// once it is below eps times the geometric mean of its two diagonal
/// entries) keeps the small eigenvalues of a positive definite matrix to
/// full relative accuracy. The tests check it against nalgebra's solver.
/// Not for real-time use: O(N^3) per sweep, a handful of sweeps.
pub fn symmetric_eigenvalues<const N: usize>(a: &SMatrix<f64, N, N>) -> SVector<f64, N> {
    let mut a = *a;
    for _sweep in 0..100 {
        let mut rotated = false;
        for p in 0..N {
            for q in p + 1..N {
                let apq = a[(p, q)];
                let (app, aqq) = (a[(p, p)], a[(q, q)]);
                if apq.abs() <= f64::EPSILON * (app * aqq).abs().sqrt() {
                    if apq != 0.0 {
                        a[(p, q)] = 0.0;
                        a[(q, p)] = 0.0;
                    }
                    continue;
                }
                rotated = true;
                // The rotation that zeroes a_pq (Golub & Van Loan, 8.5.2),
                // the smaller of the two angles for stability.
                let theta = (aqq - app) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + theta.hypot(1.0));
                let c = 1.0 / t.hypot(1.0);
                let s = t * c;
                for k in 0..N {
                    let (akp, akq) = (a[(k, p)], a[(k, q)]);
                    a[(k, p)] = c * akp - s * akq;
                    a[(k, q)] = s * akp + c * akq;
                }
                for k in 0..N {
                    let (apk, aqk) = (a[(p, k)], a[(q, k)]);
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    let mut w = SVector::<f64, N>::from_fn(|i, _| a[(i, i)]);
    w.as_mut_slice().sort_unstable_by(f64::total_cmp);
    w
}

/// Natural frequencies (rad/s, ascending) of one clamped-free uniform beam
/// with `NE` elements and a tip mass, in one bending plane (`NS = 2 NE`).
pub fn cantilever_frequencies<const NE: usize, const NS: usize>(
    rho_a: f64,
    ei: f64,
    length: f64,
    tip_mass: f64,
) -> Option<SVector<f64, NS>> {
    let (m, k) = cantilever_matrices::<NE, NS>(rho_a, ei, length, tip_mass);
    generalized_frequencies(m, k)
}

/// Mass and stiffness matrices of one clamped-free beam in one plane.
fn cantilever_matrices<const NE: usize, const NS: usize>(
    rho_a: f64,
    ei: f64,
    length: f64,
    tip_mass: f64,
) -> (SMatrix<f64, NS, NS>, SMatrix<f64, NS, NS>) {
    const { assert!(NS == 2 * NE) };
    let link = LinkInertia::<NE>::new(rho_a, ei, length, tip_mass);
    let mut m = SMatrix::<f64, NS, NS>::zeros();
    let mut k = SMatrix::<f64, NS, NS>::zeros();
    for e in 0..NE {
        for a in 0..4 {
            for b in 0..4 {
                // Plane-0 indices 4(node-1) + kind map to 2(node-1) + kind.
                if let (Some(i), Some(j)) = (dof_index(e, a, 0), dof_index(e, b, 0)) {
                    let (i, j) = (i / 4 * 2 + i % 4, j / 4 * 2 + j % 4);
                    m[(i, j)] += link.element_mass[e][a][b];
                    k[(i, j)] += link.element_stiffness[a][b];
                }
            }
        }
    }
    (m, k)
}
