//! Kinematics of the rigid arm (all deflections zero): forward kinematics,
//! the rigid Jacobian of paper section 2.2, and inverse kinematics with
//! both elbow branches.

use core::fmt;
// The float functions come from nalgebra's libm-backed traits in no_std;
// in this crate's own unit tests std's inherent methods shadow them.
use crate::real::Real;
#[allow(unused_imports)]
use nalgebra::{ComplexField, RealField};
use nalgebra::{Matrix3, Vector3};

/// Which of the two inverse-kinematics solutions to take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ElbowBranch {
    /// q3 < 0: the elbow above the line from shoulder to tip (the paper's
    /// trajectory, q = (0, 57.46, -124.18) deg at the helix start).
    #[default]
    Up,
    /// q3 > 0: the elbow below it.
    Down,
}

/// Why a point has no inverse-kinematics solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IkError {
    /// The point is farther from joint 2 than a2 + a3 or nearer than
    /// |a2 - a3|; the distance and the reachable annulus are given, m.
    Unreachable {
        /// Distance from joint 2 to the point.
        distance: f64,
        /// Smallest reachable distance |a2 - a3|.
        min_reach: f64,
        /// Largest reachable distance a2 + a3.
        max_reach: f64,
    },
    /// The point lies on the z0 axis (q1 undefined) or on the boundary of
    /// the workspace (arm fully stretched or folded): the Jacobian is
    /// singular there.
    Singular,
    /// A coordinate is NaN or infinite.
    NotFinite,
}

impl fmt::Display for IkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Unreachable {
                distance,
                min_reach,
                max_reach,
            } => write!(
                f,
                "point is {distance:.4} m from the shoulder, outside the reachable {min_reach:.4}..{max_reach:.4} m"
            ),
            Self::Singular => write!(
                f,
                "point is at a kinematic singularity (on the base axis or at the workspace boundary)"
            ),
            Self::NotFinite => write!(f, "point has a non-finite coordinate"),
        }
    }
}

impl core::error::Error for IkError {}

/// Lengths a1, a2, a3 of the rigid arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidArm {
    /// Height of joint 2 above the base.
    pub a1: f64,
    /// Length of link 2.
    pub a2: f64,
    /// Length of link 3.
    pub a3: f64,
}

/// How close to a singularity (in sin q3, or in horizontal distance relative
/// to the reach) inverse kinematics refuses to go.
const SINGULAR_TOL: f64 = 1e-9;

impl RigidArm {
    /// The rigid arm with the lengths of `p`.
    pub fn from_params(p: &crate::ArmParams) -> Self {
        Self {
            a1: p.lengths[0],
            a2: p.lengths[1],
            a3: p.lengths[2],
        }
    }

    /// The lengths in the scalar `T` (the identity for f64).
    fn lengths<T: Real>(&self) -> (T, T, T) {
        (T::of(self.a1), T::of(self.a2), T::of(self.a3))
    }

    /// Tip position of the rigid arm, paper/DH convention:
    /// x = c1 (a2 c2 + a3 c23), y = s1 (...), z = a1 + a2 s2 + a3 s23.
    /// In f64 or f32 ([`Real`]), as every method here.
    pub fn tip_position<T: Real>(&self, q: &Vector3<T>) -> Vector3<T> {
        let (a1, a2, a3) = self.lengths::<T>();
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s23, c23) = (q[1] + q[2]).sin_cos();
        let rho = a2 * c2 + a3 * c23;
        Vector3::new(c1 * rho, s1 * rho, a1 + a2 * s2 + a3 * s23)
    }

    /// The rigid Jacobian d(tip)/dq_r.
    pub fn jacobian<T: Real>(&self, q: &Vector3<T>) -> Matrix3<T> {
        let (_, a2, a3) = self.lengths::<T>();
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s23, c23) = (q[1] + q[2]).sin_cos();
        let rho = a2 * c2 + a3 * c23;
        let drho2 = -a2 * s2 - a3 * s23;
        let drho3 = -a3 * s23;
        Matrix3::new(
            -s1 * rho,
            c1 * drho2,
            c1 * drho3,
            c1 * rho,
            s1 * drho2,
            s1 * drho3,
            T::zero(),
            a2 * c2 + a3 * c23,
            a3 * c23,
        )
    }

    /// The tip acceleration's velocity-product part, J'(q, q') q' (the tip
    /// acceleration when q'' = 0), in closed form.
    pub fn tip_bias_acceleration<T: Real>(&self, q: &Vector3<T>, qd: &Vector3<T>) -> Vector3<T> {
        let (_, a2, a3) = self.lengths::<T>();
        let two = T::of(2.0);
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s23, c23) = (q[1] + q[2]).sin_cos();
        let (w1, w2, w23) = (qd[0], qd[1], qd[1] + qd[2]);
        let rho = a2 * c2 + a3 * c23;
        let rho_d = -a2 * s2 * w2 - a3 * s23 * w23;
        let rho_dd = -a2 * c2 * w2 * w2 - a3 * c23 * w23 * w23;
        Vector3::new(
            -c1 * rho * w1 * w1 - two * s1 * w1 * rho_d + c1 * rho_dd,
            -s1 * rho * w1 * w1 + two * c1 * w1 * rho_d + s1 * rho_dd,
            -a2 * s2 * w2 * w2 - a3 * s23 * w23 * w23,
        )
    }

    /// Joint angles that put the rigid tip at `p`, on the given elbow
    /// branch, with q1 = atan2(y, x) (the shoulder faces the point).
    pub fn inverse_kinematics<T: Real>(
        &self,
        p: &Vector3<T>,
        branch: ElbowBranch,
    ) -> Result<Vector3<T>, IkError> {
        if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
            return Err(IkError::NotFinite);
        }
        let (a1, a2, a3) = self.lengths::<T>();
        let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
        let h = p[2] - a1;
        let dist = (r * r + h * h).sqrt();
        let (min_reach, max_reach) = ((a2 - a3).abs(), a2 + a3);
        if dist > max_reach || dist < min_reach {
            return Err(IkError::Unreachable {
                distance: dist.to_f64(),
                min_reach: min_reach.to_f64(),
                max_reach: max_reach.to_f64(),
            });
        }
        let cos3 = (dist * dist - a2 * a2 - a3 * a3) / (T::of(2.0) * a2 * a3);
        let sin3_abs = (T::one() - cos3 * cos3).max(T::zero()).sqrt();
        let tol = T::of(SINGULAR_TOL);
        if r < tol * max_reach || sin3_abs < tol {
            return Err(IkError::Singular);
        }
        let sin3 = match branch {
            ElbowBranch::Up => -sin3_abs,
            ElbowBranch::Down => sin3_abs,
        };
        let q3 = sin3.atan2(cos3);
        let q2 = h.atan2(r) - (a3 * sin3).atan2(a2 + a3 * cos3);
        let q1 = p[1].atan2(p[0]);
        Ok(Vector3::new(q1, q2, q3))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ARM: RigidArm = RigidArm {
        a1: 0.12,
        a2: 1.0,
        a3: 1.0,
    };

    #[test]
    fn helix_start_matches_the_design_note() {
        let q = ARM
            .inverse_kinematics(&Vector3::<f64>::new(0.93315, 0.0, 0.04453), ElbowBranch::Up)
            .unwrap();
        assert!((q[1].to_degrees() - 57.46).abs() < 0.01, "{q}");
        assert!((q[2].to_degrees() + 124.18).abs() < 0.01, "{q}");
    }

    #[test]
    fn inverse_kinematics_round_trips_on_both_branches() {
        for &p in &[
            Vector3::new(0.9, 0.3, 0.2),
            Vector3::new(-0.4, 0.7, -0.5),
            Vector3::new(0.1, -1.2, 0.9),
        ] {
            for branch in [ElbowBranch::Up, ElbowBranch::Down] {
                let q = ARM.inverse_kinematics(&p, branch).unwrap();
                assert!((ARM.tip_position(&q) - p).norm() < 1e-12);
                assert_eq!(q[2] < 0.0, branch == ElbowBranch::Up);
            }
        }
    }

    #[test]
    fn unreachable_and_singular_points_are_errors() {
        let far = ARM.inverse_kinematics(&Vector3::new(2.5, 0.0, 0.12), ElbowBranch::Up);
        assert!(matches!(far, Err(IkError::Unreachable { .. })));
        let axis = ARM.inverse_kinematics(&Vector3::new(0.0, 0.0, 1.0), ElbowBranch::Up);
        assert_eq!(axis, Err(IkError::Singular));
        let nan = ARM.inverse_kinematics(&Vector3::new(f64::NAN, 0.0, 1.0), ElbowBranch::Up);
        assert_eq!(nan, Err(IkError::NotFinite));
    }

    #[test]
    fn bias_acceleration_is_the_second_derivative_along_a_straight_joint_path() {
        // Along q(t) = q0 + qd t (q'' = 0) the tip accelerates by J' q'.
        let (q0, qd) = (Vector3::new(0.3, 0.5, -1.0), Vector3::new(0.7, -1.1, 1.9));
        let h = 1e-4;
        let p = |t: f64| ARM.tip_position(&(q0 + qd * t));
        let fd = (p(h) - p(0.0) * 2.0 + p(-h)) / (h * h);
        assert!((fd - ARM.tip_bias_acceleration(&q0, &qd)).norm() < 1e-6);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let q = Vector3::new(0.3, 0.5, -1.0);
        let j = ARM.jacobian(&q);
        let eps = 1e-6;
        for k in 0..3 {
            let mut dq = Vector3::zeros();
            dq[k] = eps;
            let fd = (ARM.tip_position(&(q + dq)) - ARM.tip_position(&(q - dq))) / (2.0 * eps);
            assert!((fd - j.column(k)).norm() < 1e-9);
        }
    }
}
