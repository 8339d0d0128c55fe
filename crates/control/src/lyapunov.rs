//! The continuous Lyapunov equation A^T P + P A + Q = 0 (paper eq. 20).

use nalgebra::{SMatrix, SVector};

/// Solves A^T P + P A + Q = 0 for P (6 x 6) by the Kronecker form
/// (I (x) A^T + A^T (x) I) vec(P) = -vec(Q), a 36 x 36 LU solve.
/// General: A need not be block-structured. `None` if the system is
/// singular (A has eigenvalues lambda_i + lambda_j = 0) or non-finite.
/// Run at construction, not per step.
pub fn solve_lyapunov(
    a: &SMatrix<f64, 6, 6>,
    q: &SMatrix<f64, 6, 6>,
) -> Option<SMatrix<f64, 6, 6>> {
    let mut big = SMatrix::<f64, 36, 36>::zeros();
    let at = a.transpose();
    // Column-major vec: vec(A^T P) = (I (x) A^T) vec(P), vec(P A) = (A^T (x) I) vec(P).
    for j in 0..6 {
        for i in 0..6 {
            let row = j * 6 + i;
            for k in 0..6 {
                big[(row, j * 6 + k)] += at[(i, k)];
                big[(row, k * 6 + i)] += a[(k, j)];
            }
        }
    }
    let rhs = SVector::<f64, 36>::from_fn(|r, _| -q[(r % 6, r / 6)]);
    let x = big.lu().solve(&rhs)?;
    let p = SMatrix::<f64, 6, 6>::from_fn(|i, j| x[j * 6 + i]);
    if !p.iter().all(|v| v.is_finite()) {
        return None;
    }
    // Symmetric in exact arithmetic; remove the rounding asymmetry.
    Some((p + p.transpose()) * 0.5)
}

/// The closed-loop matrix of eq. 16, A = [0 I; -Gp -Gv], for diagonal gains.
pub fn error_dynamics(gp: &[f64; 3], gv: &[f64; 3]) -> SMatrix<f64, 6, 6> {
    let mut a = SMatrix::<f64, 6, 6>::zeros();
    for i in 0..3 {
        a[(i, i + 3)] = 1.0;
        a[(i + 3, i)] = -gp[i];
        a[(i + 3, i + 3)] = -gv[i];
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_closed_form_for_diagonal_gains() {
        // Design notes: kp = 64, kv = 32, Q = I gives p11 = 1.265625,
        // p12 = 0.0078125, p22 = 0.015869140625 per joint.
        let a = error_dynamics(&[64.0; 3], &[32.0; 3]);
        let p = solve_lyapunov(&a, &SMatrix::identity()).unwrap();
        for i in 0..3 {
            assert!((p[(i, i)] - 1.265625).abs() < 1e-12);
            assert!((p[(i, i + 3)] - 0.0078125).abs() < 1e-14);
            assert!((p[(i + 3, i + 3)] - 0.015869140625).abs() < 1e-14);
        }
        // General formula check with unequal gains.
        let (kp, kv) = ([10.0, 64.0, 300.0], [3.0, 32.0, 40.0]);
        let p = solve_lyapunov(&error_dynamics(&kp, &kv), &SMatrix::identity()).unwrap();
        for i in 0..3 {
            let p11 = (1.0 + kp[i]) / (2.0 * kv[i]) + kv[i] / (2.0 * kp[i]);
            let p12 = 1.0 / (2.0 * kp[i]);
            let p22 = (1.0 + kp[i]) / (2.0 * kp[i] * kv[i]);
            assert!((p[(i, i)] - p11).abs() < 1e-12 * p11);
            assert!((p[(i, i + 3)] - p12).abs() < 1e-12);
            assert!((p[(i + 3, i + 3)] - p22).abs() < 1e-12);
        }
    }

    #[test]
    fn residual_vanishes_and_p_is_definite_for_a_coupled_matrix() {
        let mut a = error_dynamics(&[20.0, 64.0, 9.0], &[5.0, 32.0, 7.0]);
        a[(3, 4)] = 3.0; // couple the joints: the solver must not assume structure
        a[(5, 3)] = -1.5;
        let q = SMatrix::<f64, 6, 6>::from_fn(|i, j| if i == j { 2.0 + i as f64 } else { 0.1 });
        let p = solve_lyapunov(&a, &q).unwrap();
        let residual = a.transpose() * p + p * a + q;
        assert!(residual.amax() < 1e-10, "{residual}");
        assert!(p.cholesky().is_some(), "P positive definite");
    }
}
