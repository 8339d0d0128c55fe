//! The desired trajectory: a right-circular helix traversed on a cycloidal
//! ("sine") profile, mapped to the joints through the rigid inverse
//! kinematics with analytic first and second derivatives.

use core::f64::consts::PI;
use core::fmt;
use flexloop_model::{ElbowBranch, Real, RigidArm};
// libm-backed float functions in no_std (shadowed by std's in unit tests).
#[allow(unused_imports)]
use nalgebra::ComplexField;
use nalgebra::{Matrix3, Vector3};

/// Where and how fast the helix is traversed.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct HelixConfig {
    /// The point of the helix axis (parallel to z0) at the start height, m.
    pub centre: [f64; 3],
    /// Radius, m.
    pub radius: f64,
    /// Rise per full turn, m (may be negative: descending).
    pub pitch: f64,
    /// Turns about the axis (the paper's 3 pi radians is 1.5).
    pub turns: f64,
    /// Angle about the axis of the start point, rad (0: +x0 side).
    pub start_angle: f64,
    /// Time to traverse it, s.
    pub duration: f64,
    /// Elbow branch of the inverse kinematics.
    pub branch: ElbowBranch,
    /// Run the helix forth and back for ever (a cycle of `2 duration`)
    /// instead of holding its end point after `duration`: what keeps a
    /// long run's arm moving. Back is forth in reverse, so the reference
    /// stays continuous in position, rate and acceleration at both turns.
    pub repeat: bool,
}

impl HelixConfig {
    /// The reconstructed placement of the paper's helix (design notes):
    /// radius 0.25 m, pitch 0.025 m, 3 pi rad in 1 s, elbow up, axis through
    /// (0.68315, 0, z), starting at (0.93315, 0, 0.04453) m.
    pub const fn paper() -> Self {
        Self {
            centre: [0.68315, 0.0, 0.04453],
            radius: 0.25,
            pitch: 0.025,
            turns: 1.5,
            start_angle: 0.0,
            duration: 1.0,
            branch: ElbowBranch::Up,
            repeat: false,
        }
    }

    /// Where on the path time t falls: the path's own time in [0, T] and
    /// the direction of travel (+1 forth, -1 back). Without repeat the
    /// path is held before 0 and after T.
    fn phase(&self, t: f64) -> (f64, f64) {
        if !self.repeat || t <= 0.0 {
            return (t, 1.0);
        }
        let m = t % (2.0 * self.duration);
        if m <= self.duration {
            (m, 1.0)
        } else {
            (2.0 * self.duration - m, -1.0)
        }
    }
}

impl Default for HelixConfig {
    fn default() -> Self {
        Self::paper()
    }
}

/// Why a trajectory was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrajectoryError {
    /// A field is non-finite or out of its range; names the field.
    Invalid(&'static str),
    /// The path leaves the workspace at time `t` (s) at `point` (m).
    Unreachable {
        /// Time along the path, s.
        t: f64,
        /// The unreachable point.
        point: [f64; 3],
    },
    /// The path comes within `margin` of a kinematic singularity at time `t`
    /// (|det J| relative to its scale below the margin).
    Singular {
        /// Time along the path, s.
        t: f64,
    },
}

impl fmt::Display for TrajectoryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Invalid(n) => write!(f, "trajectory `{n}` is out of range or not finite"),
            Self::Unreachable { t, point } => write!(
                f,
                "trajectory leaves the workspace at t = {t:.3} s, point ({:.4}, {:.4}, {:.4}) m",
                point[0], point[1], point[2]
            ),
            Self::Singular { t } => {
                write!(
                    f,
                    "trajectory passes too close to a kinematic singularity at t = {t:.3} s"
                )
            }
        }
    }
}

impl core::error::Error for TrajectoryError {}

/// Desired joint and tip motion at one instant, in the scalar `T` (f64 by
/// default; [`Helix::at_in`] evaluates it in f32 too).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference<T: Real = f64> {
    /// q_r^d.
    pub q: Vector3<T>,
    /// q_r^d'.
    pub qd: Vector3<T>,
    /// q_r^d''.
    pub qdd: Vector3<T>,
    /// Desired tip position z_n^d.
    pub tip: Vector3<T>,
    /// Desired tip velocity.
    pub tip_vel: Vector3<T>,
}

impl<T: Real> Reference<T> {
    /// Standing still at joint angles `q`: zero rates and accelerations,
    /// the tip where the rigid arm puts it.
    pub fn stationary(arm: &RigidArm, q: &Vector3<T>) -> Self {
        Self {
            q: *q,
            qd: Vector3::zeros(),
            qdd: Vector3::zeros(),
            tip: arm.tip_position(q),
            tip_vel: Vector3::zeros(),
        }
    }
}

/// A validated helix trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Helix {
    cfg: HelixConfig,
    arm: RigidArm,
    peak_qd: [f64; 3],
    peak_qdd: [f64; 3],
    end: Reference,
}

/// Samples per second of trajectory used to validate it at construction.
const CHECK_SAMPLES: usize = 4000;
/// Smallest |det J| / (a2 a3 (a2 + a3)) accepted along the path.
const SINGULAR_MARGIN: f64 = 1e-3;

impl Helix {
    /// Validates `cfg` for `arm`: every point reachable on the chosen
    /// branch, no singularity along the way (checked on a fine grid).
    pub fn new(cfg: HelixConfig, arm: RigidArm) -> Result<Self, TrajectoryError> {
        let finite = [
            ("centre", cfg.centre[0]),
            ("centre", cfg.centre[1]),
            ("centre", cfg.centre[2]),
            ("radius", cfg.radius),
            ("pitch", cfg.pitch),
            ("turns", cfg.turns),
            ("start_angle", cfg.start_angle),
            ("duration", cfg.duration),
        ];
        for (name, v) in finite {
            if !v.is_finite() {
                return Err(TrajectoryError::Invalid(name));
            }
        }
        if cfg.radius < 0.0 {
            return Err(TrajectoryError::Invalid("radius"));
        }
        if cfg.duration <= 0.0 {
            return Err(TrajectoryError::Invalid("duration"));
        }
        let mut helix = Self {
            cfg,
            arm,
            peak_qd: [0.0; 3],
            peak_qdd: [0.0; 3],
            end: Reference {
                q: Vector3::zeros(),
                qd: Vector3::zeros(),
                qdd: Vector3::zeros(),
                tip: Vector3::zeros(),
                tip_vel: Vector3::zeros(),
            },
        };
        let scale = arm.a2 * arm.a3 * (arm.a2 + arm.a3);
        let n = ((CHECK_SAMPLES as f64 * cfg.duration).ceil() as usize).max(100);
        for i in 0..=n {
            let t = cfg.duration * i as f64 / n as f64;
            let (p, _, _) = helix.cartesian::<f64>(t);
            let q = arm.inverse_kinematics(&p, cfg.branch).map_err(|_| {
                TrajectoryError::Unreachable {
                    t,
                    point: [p[0], p[1], p[2]],
                }
            })?;
            if arm.jacobian(&q).determinant().abs() < SINGULAR_MARGIN * scale {
                return Err(TrajectoryError::Singular { t });
            }
            let r = helix.at(t).ok_or(TrajectoryError::Singular { t })?;
            for j in 0..3 {
                helix.peak_qd[j] = helix.peak_qd[j].max(r.qd[j].abs());
                helix.peak_qdd[j] = helix.peak_qdd[j].max(r.qdd[j].abs());
            }
        }
        helix.end = helix
            .at(cfg.duration)
            .ok_or(TrajectoryError::Singular { t: cfg.duration })?;
        Ok(helix)
    }

    /// The configuration it was built from.
    pub fn config(&self) -> &HelixConfig {
        &self.cfg
    }

    /// Largest |q_r^d'| per joint along the path (sampled), rad/s.
    pub fn peak_joint_speed(&self) -> [f64; 3] {
        self.peak_qd
    }

    /// Largest |q_r^d''| per joint along the path (sampled), rad/s^2.
    pub fn peak_joint_acceleration(&self) -> [f64; 3] {
        self.peak_qdd
    }

    /// The reference at the end of the path (where it stays after T).
    pub fn end(&self) -> &Reference {
        &self.end
    }

    /// The rigid arm the path is solved for.
    pub fn arm(&self) -> &RigidArm {
        &self.arm
    }

    /// Tip position, velocity and acceleration at time t (held after T,
    /// and before 0; with `repeat`, forth and back). The time and the path's phase u = t / T are f64 (an
    /// f32 time would lose resolution on a long run); the rest is in `T`,
    /// each constant rounded once from its f64 value.
    fn cartesian<T: Real>(&self, t: f64) -> (Vector3<T>, Vector3<T>, Vector3<T>) {
        let c = &self.cfg;
        let of = T::of;
        let sweep = of(2.0 * PI * c.turns);
        // Back is forth in reverse: the same point, the rate negated, the
        // acceleration (the rate's rate, both reversed) the same.
        let (t, direction) = c.phase(t);
        let u = (t / c.duration).clamp(0.0, 1.0);
        let moving = t > 0.0 && t < c.duration;
        // Cycloidal profile s(u) = u - sin(2 pi u) / (2 pi): zero rate and
        // acceleration at both ends.
        let (sn, cs) = of(2.0 * PI * u).sin_cos();
        let theta = sweep * (of(u) - sn / of(2.0 * PI));
        let (theta_d, theta_dd) = if moving {
            (
                of(direction) * sweep * (T::one() - cs) / of(c.duration),
                sweep * of(2.0) * of(PI) * sn / of(c.duration * c.duration),
            )
        } else {
            (T::zero(), T::zero())
        };
        let (sp, cp) = (of(c.start_angle) + theta).sin_cos();
        let rise = of(c.pitch / (2.0 * PI));
        let radius = of(c.radius);
        let p = Vector3::new(
            of(c.centre[0]) + radius * cp,
            of(c.centre[1]) + radius * sp,
            of(c.centre[2]) + rise * theta,
        );
        let dp = Vector3::new(-radius * sp, radius * cp, rise);
        let ddp = Vector3::new(-radius * cp, -radius * sp, T::zero());
        (p, dp * theta_d, ddp * (theta_d * theta_d) + dp * theta_dd)
    }

    /// The reference at time t; `None` only if the inverse kinematics fails,
    /// which construction has ruled out along the path.
    pub fn at(&self, t: f64) -> Option<Reference> {
        self.at_in::<f64>(t)
    }

    /// [`Self::at`] evaluated in the scalar `T` (f32 for a single-precision
    /// FPU; `at_in::<f64>` is `at`).
    pub fn at_in<T: Real>(&self, t: f64) -> Option<Reference<T>> {
        let (p, v, a) = self.cartesian::<T>(t);
        let q = self.arm.inverse_kinematics(&p, self.cfg.branch).ok()?;
        let jinv: Matrix3<T> = self.arm.jacobian(&q).try_inverse()?;
        let qd = jinv * v;
        let qdd = jinv * (a - self.arm.tip_bias_acceleration(&q, &qd));
        Some(Reference {
            q,
            qd,
            qdd,
            tip: p,
            tip_vel: v,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ARM: RigidArm = RigidArm {
        a1: flexloop_model::ArmParams::table1().lengths[0],
        a2: flexloop_model::ArmParams::table1().lengths[1],
        a3: flexloop_model::ArmParams::table1().lengths[2],
    };

    #[test]
    fn paper_helix_reproduces_the_papers_joint_speed_bounds() {
        let h = Helix::new(HelixConfig::paper(), ARM).unwrap();
        let v = h.peak_joint_speed().map(f64::to_degrees);
        // Design notes: 580.39, 102.88, 282.87 deg/s (the paper: 580.23,
        // 102.89, 281.92).
        for (got, want) in v.iter().zip([580.39, 102.88, 282.87]) {
            assert!((got - want).abs() < 5e-4 * want, "{v:?}");
        }
        let r0 = h.at(0.0).unwrap();
        assert!((r0.q[1].to_degrees() - 57.46).abs() < 0.01);
        assert!((r0.q[2].to_degrees() + 124.18).abs() < 0.01);
        assert_eq!(r0.qd, Vector3::zeros());
    }

    #[test]
    fn derivatives_match_finite_differences_of_the_reference() {
        let h = Helix::new(HelixConfig::paper(), ARM).unwrap();
        let dt = 1e-6;
        for t in [0.1, 0.37, 0.5, 0.81] {
            let (a, b, c) = (
                h.at(t - dt).unwrap(),
                h.at(t).unwrap(),
                h.at(t + dt).unwrap(),
            );
            let qd_fd = (c.q - a.q) / (2.0 * dt);
            let qdd_fd = (c.qd - a.qd) / (2.0 * dt);
            assert!((qd_fd - b.qd).norm() < 1e-6 * b.qd.norm().max(1.0));
            assert!((qdd_fd - b.qdd).norm() < 1e-5 * b.qdd.norm().max(1.0));
            assert!((ARM.tip_position(&b.q) - b.tip).norm() < 1e-12);
        }
    }

    #[test]
    fn reference_holds_the_end_point_after_the_path() {
        let h = Helix::new(HelixConfig::paper(), ARM).unwrap();
        let (e, later) = (h.at(1.0).unwrap(), h.at(2.5).unwrap());
        assert_eq!(e.q, later.q);
        assert_eq!(later.qd, Vector3::zeros());
        assert_eq!(later.qdd, Vector3::zeros());
        assert!((e.tip[2] - (0.04453 + 0.025 * 1.5)).abs() < 1e-12);
    }

    #[test]
    fn a_repeated_helix_goes_back_the_way_it_came_and_is_smooth_at_the_turns() {
        let h = Helix::new(
            HelixConfig {
                repeat: true,
                ..HelixConfig::paper()
            },
            ARM,
        )
        .unwrap();
        let once = Helix::new(HelixConfig::paper(), ARM).unwrap();
        for t in [0.2, 0.55, 0.9] {
            let (forth, back, again) = (
                h.at(t).unwrap(),
                h.at(2.0 - t).unwrap(),
                h.at(2.0 + t).unwrap(),
            );
            assert_eq!(forth, once.at(t).unwrap());
            assert!((forth.q - back.q).norm() < 1e-12);
            assert!((forth.qd + back.qd).norm() < 1e-9);
            assert!((forth.qdd - back.qdd).norm() < 1e-6);
            assert!((forth.q - again.q).norm() < 1e-9);
        }
        // At the turns the rate is 0 and the acceleration continuous.
        let dt = 1e-7;
        for turn in [1.0, 2.0, 3.0] {
            let (a, b) = (h.at(turn - dt).unwrap(), h.at(turn + dt).unwrap());
            assert!(a.qd.norm() < 1e-4 && b.qd.norm() < 1e-4, "{turn}");
            assert!(
                (a.qdd - b.qdd).norm() < 1e-3 * a.qdd.norm().max(1.0),
                "{turn}"
            );
        }
        // Halfway back is the point halfway forth.
        assert!((h.at(1.5).unwrap().tip - once.at(0.5).unwrap().tip).norm() < 1e-12);
    }

    #[test]
    fn unreachable_and_singular_paths_are_refused() {
        let mut far = HelixConfig::paper();
        far.centre[0] = 1.9;
        assert!(matches!(
            Helix::new(far, ARM),
            Err(TrajectoryError::Unreachable { .. })
        ));
        let mut axis = HelixConfig::paper();
        axis.centre = [0.0, 0.0, 0.5];
        axis.radius = 0.0;
        assert!(Helix::new(axis, ARM).is_err());
        let mut bad = HelixConfig::paper();
        bad.duration = 0.0;
        assert_eq!(
            Helix::new(bad, ARM),
            Err(TrajectoryError::Invalid("duration"))
        );
    }
}
