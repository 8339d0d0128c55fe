//! The Lyapunov-based robust compensator Delta u (paper eqs. 17-21).

use crate::controller::RobustKey;
use crate::lyapunov::{error_dynamics, solve_lyapunov};
// libm-backed float functions in no_std (shadowed by std's in unit tests).
use flexloop_model::Real;
#[allow(unused_imports)]
use nalgebra::ComplexField;
use nalgebra::{Matrix3, SMatrix, Vector3};

/// How the boundary layer of eq. 21 is sized.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum BoundaryLayer {
    /// The paper's literal epsilon. With the paper's Phi (~1e6 rad/s^2)
    /// the gain inside the layer is Phi/epsilon ~ 1e9: at a 1 kHz sample
    /// rate the sampled loop is unstable and chatters at +-Phi.
    Paper,
    /// A layer wide enough that the linear gain inside it moves the joint
    /// velocity error by at most `kappa` of itself per sample:
    /// epsilon_eff = max(epsilon, Phi |P22| T / kappa). Inside the layer
    /// the compensator then adds (kappa / T) (P22^-1 P21 e + e') to the
    /// acceleration command: a high-gain, sample-rate-limited version of
    /// the same law. Outside it the paper's unit-vector law holds.
    Sampled {
        /// Fraction of the velocity error corrected per sample (0 < kappa <= 1).
        kappa: f64,
    },
}

/// The bounds and constants of eq. 19 and the boundary layer of eq. 21.
/// Units are SI: the paper's v_i in deg/s are converted to rad/s.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RobustConfig {
    /// Bound on the relative error of the computed mass matrix (0 <= alpha0 < 1).
    pub alpha0: f64,
    /// Bound related to the Coriolis/centripetal estimate (the paper gives none).
    pub alpha1: f64,
    /// Bound related to the stiffness estimate.
    pub alpha2: f64,
    /// Smallest eigenvalue of M^-1 over the workspace (the paper's lambda_l).
    pub lambda_l: f64,
    /// Largest eigenvalue of M^-1 (the paper's lambda_u).
    pub lambda_u: f64,
    /// Bounds v_i on |q_r^d'|, rad/s.
    pub speed_bounds: [f64; 3],
    /// Bounds a_i on |q_r^d''|, rad/s^2; `None` takes the trajectory's peaks.
    pub accel_bounds: Option<[f64; 3]>,
    /// Bound V_f,max on the elastic energy, J (the paper gives none).
    pub vf_max: f64,
    /// The paper's epsilon.
    pub epsilon: f64,
    /// Diagonal weight of Q = q I in eq. 20.
    pub q_weight: f64,
    /// Boundary-layer sizing.
    pub layer: BoundaryLayer,
}

impl RobustConfig {
    /// The paper's constants (section 5.1), v_i converted to rad/s, with our
    /// choices where the paper is silent: alpha1 = 0, V_f,max = 0.05 J,
    /// Q = I, a_i from the trajectory, and the sampled boundary layer with
    /// kappa = 0.5 (docs/control.md says why).
    pub fn paper() -> Self {
        let deg = core::f64::consts::PI / 180.0;
        Self {
            alpha0: 0.25,
            alpha1: 0.0,
            alpha2: 1.0045e5,
            lambda_l: 0.1034e1,
            lambda_u: 0.2708e5,
            speed_bounds: [580.23 * deg, 102.89 * deg, 281.92 * deg],
            accel_bounds: None,
            vf_max: 0.05,
            epsilon: 0.001,
            q_weight: 1.0,
            layer: BoundaryLayer::Sampled { kappa: 0.5 },
        }
    }

    /// The paper's law with its literal epsilon (`BoundaryLayer::Paper`).
    pub fn paper_literal() -> Self {
        Self {
            layer: BoundaryLayer::Paper,
            ..Self::paper()
        }
    }

    pub(crate) fn validate(&self) -> Result<(), RobustKey> {
        let fields = [
            (RobustKey::Alpha0, self.alpha0),
            (RobustKey::Alpha1, self.alpha1),
            (RobustKey::Alpha2, self.alpha2),
            (RobustKey::LambdaL, self.lambda_l),
            (RobustKey::LambdaU, self.lambda_u),
            (RobustKey::VfMax, self.vf_max),
            (RobustKey::Epsilon, self.epsilon),
            (RobustKey::QWeight, self.q_weight),
            (RobustKey::SpeedBounds, self.speed_bounds[0]),
            (RobustKey::SpeedBounds, self.speed_bounds[1]),
            (RobustKey::SpeedBounds, self.speed_bounds[2]),
        ];
        for (name, v) in fields {
            if !v.is_finite() || v < 0.0 {
                return Err(name);
            }
        }
        if self.alpha0 >= 1.0 {
            // Phi = (...) / (1 - alpha0) would be negative (paper, after eq. 19).
            return Err(RobustKey::Alpha0);
        }
        if self.lambda_l <= 0.0 {
            return Err(RobustKey::LambdaL);
        }
        if self.epsilon <= 0.0 {
            return Err(RobustKey::Epsilon);
        }
        if self.q_weight <= 0.0 {
            return Err(RobustKey::QWeight);
        }
        if let Some(a) = self.accel_bounds
            && a.iter().any(|v| !v.is_finite() || *v < 0.0)
        {
            return Err(RobustKey::AccelBounds);
        }
        if let BoundaryLayer::Sampled { kappa } = self.layer
            && !(kappa > 0.0 && kappa <= 1.0)
        {
            return Err(RobustKey::Kappa);
        }
        Ok(())
    }
}

/// The compensator, with P and the constant part of Phi precomputed.
///
/// Everything constant, P and the part of Phi that holds lambda_min(K)
/// among them, is computed in f64 at construction; `T` is the scalar of
/// the per-step law (f64 by default, f32 for a single-precision FPU), to
/// which the constants are rounded once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compensator<T: Real = f64> {
    cfg: RobustConfig,
    p: SMatrix<T, 6, 6>,
    phi_const: T,
    accel_norm: T,
    gp_norm: T,
    gv_norm: T,
    /// |P22| T / kappa for the sampled layer (0 for the paper's).
    layer_scale: T,
    alpha0: T,
    epsilon: T,
}

impl Compensator {
    /// Solves eq. 20 for the gains and precomputes the state-independent
    /// part of Phi. `lambda_min_k` is the smallest eigenvalue of the
    /// computed K; `accel` the trajectory's peak joint accelerations.
    pub(crate) fn new(
        cfg: RobustConfig,
        gp: &[f64; 3],
        gv: &[f64; 3],
        lambda_min_k: f64,
        accel: [f64; 3],
        period: f64,
    ) -> Result<Self, RobustKey> {
        cfg.validate()?;
        if !(lambda_min_k > 0.0) {
            return Err(RobustKey::LambdaMinK);
        }
        let q = SMatrix::<f64, 6, 6>::identity() * cfg.q_weight;
        let p = solve_lyapunov(&error_dynamics(gp, gv), &q).ok_or(RobustKey::Lyapunov)?;
        if p.cholesky().is_none() {
            return Err(RobustKey::LyapunovDefinite);
        }
        let v2: f64 = cfg.speed_bounds.iter().map(|v| v * v).sum();
        let phi_const = cfg.lambda_u
            * (cfg.alpha0 / cfg.lambda_l * v2
                + cfg.alpha1
                + cfg.alpha2 * (2.0 * cfg.vf_max / lambda_min_k).sqrt());
        let a = cfg.accel_bounds.unwrap_or(accel);
        let accel_norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let p22: Matrix3<f64> = p.fixed_view::<3, 3>(3, 3).into_owned();
        let layer_scale = match cfg.layer {
            BoundaryLayer::Paper => 0.0,
            // Spectral norm of the symmetric positive definite P22 is its
            // largest eigenvalue; bounded above by its largest row sum.
            BoundaryLayer::Sampled { kappa } => {
                let norm = (0..3)
                    .map(|i| (0..3).map(|j| p22[(i, j)].abs()).sum::<f64>())
                    .fold(0.0, f64::max);
                norm * period / kappa
            }
        };
        let max = |g: &[f64; 3]| g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        Ok(Self {
            cfg,
            p,
            phi_const,
            accel_norm,
            gp_norm: max(gp),
            gv_norm: max(gv),
            layer_scale,
            alpha0: cfg.alpha0,
            epsilon: cfg.epsilon,
        })
    }

    /// The same compensator with its constants rounded to `T` (a copy for
    /// f64).
    pub(crate) fn cast<T: Real>(&self) -> Compensator<T> {
        Compensator {
            cfg: self.cfg,
            p: self.p.map(T::of),
            phi_const: T::of(self.phi_const),
            accel_norm: T::of(self.accel_norm),
            gp_norm: T::of(self.gp_norm),
            gv_norm: T::of(self.gv_norm),
            layer_scale: T::of(self.layer_scale),
            alpha0: T::of(self.alpha0),
            epsilon: T::of(self.epsilon),
        }
    }
}

impl<T: Real> Compensator<T> {
    /// The constants it was built from.
    pub fn config(&self) -> &RobustConfig {
        &self.cfg
    }

    /// The Lyapunov solution P.
    pub fn lyapunov_p(&self) -> &SMatrix<T, 6, 6> {
        &self.p
    }

    /// The state-independent part of Phi (eq. 19), the term that holds
    /// lambda_min(K), rad/s^2.
    pub fn phi_constant(&self) -> T {
        self.phi_const
    }

    /// The bound Phi(x, t) of eq. 19 at joint errors (e, e').
    pub fn phi(&self, e: &Vector3<T>, ed: &Vector3<T>) -> T {
        let u_bound = self.accel_norm + self.gv_norm * ed.norm() + self.gp_norm * e.norm();
        (self.alpha0 * u_bound + self.phi_const) / (T::one() - self.alpha0)
    }

    /// The boundary-layer width in use for a given Phi.
    pub fn layer_width(&self, phi: T) -> T {
        self.epsilon.max(phi * self.layer_scale)
    }

    /// Delta u of eq. 21 and the Phi it used.
    pub fn delta_u(&self, e: &Vector3<T>, ed: &Vector3<T>) -> (Vector3<T>, T) {
        let sigma: Vector3<T> =
            self.p.fixed_view::<3, 3>(3, 0) * e + self.p.fixed_view::<3, 3>(3, 3) * ed;
        let phi = self.phi(e, ed);
        let eps = self.layer_width(phi);
        let s = sigma.norm();
        let du = if s >= eps {
            sigma * (-phi / s)
        } else {
            sigma * (-phi / eps)
        };
        (du, phi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn comp(layer: BoundaryLayer) -> Compensator {
        let cfg = RobustConfig {
            layer,
            ..RobustConfig::paper()
        };
        Compensator::new(cfg, &[64.0; 3], &[32.0; 3], 150.0, [50.0, 20.0, 40.0], 1e-3).unwrap()
    }

    #[test]
    fn outside_the_layer_the_law_is_the_unit_vector_times_phi() {
        let c = comp(BoundaryLayer::Paper);
        let (e, ed) = (Vector3::new(0.1, -0.2, 0.05), Vector3::new(0.5, 0.1, -0.3));
        let (du, phi) = c.delta_u(&e, &ed);
        assert!((du.norm() - phi).abs() < 1e-9 * phi);
        let p = c.lyapunov_p();
        let sigma: Vector3<f64> = p.fixed_view::<3, 3>(3, 0) * e + p.fixed_view::<3, 3>(3, 3) * ed;
        assert!(
            (du.normalize() + sigma.normalize()).norm() < 1e-12,
            "opposes B^T P x"
        );
    }

    #[test]
    fn inside_the_layer_it_is_linear_and_continuous_at_the_edge() {
        let c = comp(BoundaryLayer::Paper);
        let e = Vector3::zeros();
        let dir = Vector3::new(1.0, 2.0, -1.0).normalize();
        // sigma = P22 e' with P22 = p22 I for equal gains.
        let p22 = c.lyapunov_p()[(3, 3)];
        let phi = c.phi(&e, &Vector3::zeros());
        // Just inside and just outside ||sigma|| = epsilon.
        let at = |s: f64| {
            let ed = dir * (s / p22);
            c.delta_u(&e, &ed).0
        };
        let (inside, outside) = (at(0.001 * (1.0 - 1e-9)), at(0.001 * (1.0 + 1e-9)));
        assert!((inside - outside).norm() < 1e-6 * phi);
        // Inside: Delta u = -(Phi / epsilon) sigma, Phi evaluated at the state.
        let ed = dir * (0.0004 / p22);
        let (du, phi) = c.delta_u(&e, &ed);
        let sigma = ed * p22;
        assert!((du + sigma * (phi / 0.001)).norm() < 1e-9 * du.norm());
    }

    #[test]
    fn sampled_layer_limits_the_gain_per_sample() {
        let c = comp(BoundaryLayer::Sampled { kappa: 0.5 });
        let (e, ed) = (Vector3::zeros(), Vector3::new(0.01, 0.0, 0.0));
        let (du, phi) = c.delta_u(&e, &ed);
        assert!(phi > 1e5, "the paper's Phi is huge: {phi}");
        // Effective velocity gain kappa / T = 500 1/s.
        assert!((du[0] / ed[0] + 500.0).abs() < 1e-6, "{}", du[0] / ed[0]);
    }

    #[test]
    fn alpha0_of_one_or_more_is_refused() {
        let cfg = RobustConfig {
            alpha0: 1.0,
            ..RobustConfig::paper()
        };
        assert_eq!(cfg.validate(), Err(RobustKey::Alpha0));
    }
}
