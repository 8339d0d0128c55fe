//! The two-stage controller (paper eqs. 3-7, 12): model-based joint
//! inversion while tracking, impedance control with end-point sensing
//! after the switch.

pub use crate::config_error::{ConfigError, GainKey, RobustKey, TimingKey};
use crate::robust::{Compensator, RobustConfig};
use crate::trajectory::{Helix, HelixConfig, Reference};
use flexloop_model::{ArmParams, Dynamics, FlexArm, Measurement, Real, generalized_frequencies};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Gains: stage I joint gains (eq. 4) and stage II tip gains (eq. 5).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Gains {
    /// G_p, 1/s^2.
    pub gp: [f64; 3],
    /// G_v, 1/s.
    pub gv: [f64; 3],
    /// G-hat_p, N/m.
    pub gp_tip: [f64; 3],
    /// G-hat_v, N s/m.
    pub gv_tip: [f64; 3],
}

impl Gains {
    /// The paper's gains (section 5.1).
    pub const fn paper() -> Self {
        Self {
            gp: [64.0; 3],
            gv: [32.0; 3],
            gp_tip: [100.0, 100.0, 400.0],
            gv_tip: [40.0, 40.0, 80.0],
        }
    }
}

/// Everything the controller needs, validated by [`Controller::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ControllerConfig {
    /// The controller's computed model of the arm (eq. 7): it may differ
    /// from the plant's.
    pub model: ArmParams,
    /// Gains.
    pub gains: Gains,
    /// The desired trajectory.
    pub trajectory: HelixConfig,
    /// The robust compensator of eq. 12, or none (eq. 3/7).
    pub robust: Option<RobustConfig>,
    /// Time of the switch S: 0 -> I of eq. 6, s; `None`: the trajectory's
    /// end. Infinity keeps stage I throughout.
    pub switch_time: Option<f64>,
    /// Control period T, s (sizes the compensator's sampled boundary layer).
    pub period: f64,
    /// Actuator limits |Gamma_i| <= limit_i, N m (infinity: none).
    pub torque_limit: [f64; 3],
    /// Which end-point velocity stage II damps.
    pub tip_velocity: TipVelocity,
}

/// The end-point velocity in the damping term of eq. 5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum TipVelocity {
    /// The measured z_n' (eq. 5 as written). Non-collocated: on this arm
    /// it destabilises a mode (docs/control.md).
    #[default]
    Measured,
    /// The rigid-Jacobian estimate J_r(q_r^d) q_r': collocated, so the
    /// damping is passive; the stiffness term still uses the measured z_n.
    RigidJacobian,
}

impl ControllerConfig {
    /// The paper's controller for the given computed model (a plant model
    /// scaled or not), with or without the compensator, at 1 kHz.
    pub fn paper(model: ArmParams, robust: Option<RobustConfig>) -> Self {
        Self {
            model,
            gains: Gains::paper(),
            trajectory: HelixConfig::paper(),
            robust,
            switch_time: None,
            period: 1e-3,
            torque_limit: [f64::INFINITY; 3],
            tip_velocity: TipVelocity::Measured,
        }
    }
}

/// Which law produced a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Stage {
    /// Stage I: model-based joint inversion (eq. 3, 7 or 12).
    Tracking = 1,
    /// Stage II: impedance control with end-point sensing (eq. 5).
    Impedance = 2,
}

/// Bit flags on a command: what the step had to reject or clamp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepFlags(pub u32);

impl StepFlags {
    /// A measurement (or t) was NaN or infinite: the last good torque was held.
    pub const NON_FINITE_INPUT: u32 = 1;
    /// M_ff of the computed model was not positive definite at this state,
    /// or the law produced a non-finite torque: the last good torque was held.
    pub const MODEL_FAILED: u32 = 2;
    /// A torque was clamped to its actuator limit.
    pub const TORQUE_LIMITED: u32 = 4;
    /// The reference could not be evaluated (cannot happen on a validated
    /// path): the last good torque was held.
    pub const REFERENCE_FAILED: u32 = 8;

    /// True if no flag is set.
    pub fn is_clear(&self) -> bool {
        self.0 == 0
    }

    /// True if `flag` is set.
    pub fn contains(&self, flag: u32) -> bool {
        self.0 & flag != 0
    }
}

/// What one step returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Joint torques Gamma, N m; always finite.
    pub torque: [f64; 3],
    /// The stage in force.
    pub stage: Stage,
    /// What was rejected or clamped.
    pub flags: StepFlags,
    /// The compensator's Phi (eq. 19) this step, rad/s^2 (0 without one).
    pub phi: f64,
    /// The compensator's Delta u, rad/s^2.
    pub delta_u: [f64; 3],
}

/// The two-stage controller on a computed model with NE elements per link.
///
/// `T` is the scalar each step computes in: `f64` (the default) or `f32`
/// for a processor whose FPU is single precision (docs/embedding.md: on a
/// Cortex-M4F stage I costs ~14 times less in f32). Construction is f64's
/// ([`Controller::new`]: validation, the path check, lambda_min(K), the
/// Lyapunov solution, the static deflection at the end point);
/// [`Controller::cast`] rounds its constants to `T` once. The interface is
/// f64 for both (time, measurement and torque), so a
/// `Controller<NE, D, N, f32>` drops in for a `Controller<NE, D, N>`.
///
/// ```
/// use flexloop_control::{Controller, PaperCase};
/// use flexloop_model::Measurement;
///
/// let cfg = PaperCase::MassLowStiffHighRobust.config();
/// let mut double = Controller::<1, 11, 8>::new(cfg).unwrap();
/// let mut single = double.cast::<f32>();
/// let mut m = Measurement::<11>::zeros();
/// m.q[..3].copy_from_slice(double.trajectory().at(0.0).unwrap().q.as_slice());
/// let (a, b) = (single.step(0.0, &m), double.step(0.0, &m));
/// for i in 0..3 {
///     assert!((a.torque[i] - b.torque[i]).abs() <= 1e-4 * b.torque[i].abs().max(1.0));
/// }
/// ```
#[derive(Debug, Clone)]
pub struct Controller<const NE: usize, const D: usize, const N: usize, T: Real = f64> {
    cfg: ControllerConfig,
    model: FlexArm<NE, D, N, T>,
    helix: Helix,
    compensator: Option<Compensator<T>>,
    switch_time: f64,
    /// J_r^T at the final desired joint configuration.
    jt_final: Matrix3<T>,
    /// c_r(q_r^d, q_f^d) at the end point.
    gravity_final: Vector3<T>,
    tip_final: Vector3<T>,
    last_torque: [f64; 3],
    scratch: Dynamics<D, T>,
}

fn check_positive(name: GainKey, v: &[f64; 3]) -> Result<(), ConfigError> {
    if v.iter().all(|g| g.is_finite() && *g > 0.0) {
        Ok(())
    } else {
        Err(ConfigError::Gain(name))
    }
}

impl<const NE: usize, const D: usize, const N: usize> Controller<NE, D, N> {
    /// Validates `cfg` and precomputes everything constant: the trajectory
    /// check, the Lyapunov solution, the final Jacobian and gravity torque.
    pub fn new(cfg: ControllerConfig) -> Result<Self, ConfigError> {
        let model = FlexArm::<NE, D, N>::new(cfg.model)?;
        let g = &cfg.gains;
        check_positive(GainKey::Gp, &g.gp)?;
        check_positive(GainKey::Gv, &g.gv)?;
        check_positive(GainKey::GpTip, &g.gp_tip)?;
        check_positive(GainKey::GvTip, &g.gv_tip)?;
        if !(cfg.period.is_finite() && cfg.period > 0.0) {
            return Err(ConfigError::Timing(TimingKey::Period));
        }
        if cfg.torque_limit.iter().any(|l| !(*l > 0.0)) {
            return Err(ConfigError::Timing(TimingKey::TorqueLimit));
        }
        let helix = Helix::new(cfg.trajectory, *model.rigid())?;
        // A repeated helix never ends: stage I throughout, unless the
        // configuration says when to switch.
        let path_end = match cfg.trajectory.repeat {
            true => f64::INFINITY,
            false => cfg.trajectory.duration,
        };
        let switch_time = cfg.switch_time.unwrap_or(path_end);
        if switch_time.is_nan() || switch_time < 0.0 {
            return Err(ConfigError::Timing(TimingKey::SwitchTime));
        }
        let compensator = match cfg.robust {
            None => None,
            Some(r) => {
                let k = model.stiffness_matrix();
                let lambda_min_k = generalized_frequencies(SMatrix::<f64, N, N>::identity(), k)
                    .map(|w| w[0] * w[0])
                    .ok_or(ConfigError::Robust(RobustKey::LambdaMinK))?;
                let c = Compensator::new(
                    r,
                    &g.gp,
                    &g.gv,
                    lambda_min_k,
                    helix.peak_joint_acceleration(),
                    cfg.period,
                )
                .map_err(ConfigError::Robust)?;
                Some(c)
            }
        };
        let end = *helix.end();
        let qf_static = model
            .static_deflection(&end.q)
            .ok_or(ConfigError::StaticDeflection)?;
        let mut q = SVector::<f64, D>::zeros();
        q.fixed_rows_mut::<3>(0).copy_from(&end.q);
        q.fixed_rows_mut::<N>(3).copy_from(&qf_static);
        let gravity = model.gravity_vector(&q);
        Ok(Self {
            cfg,
            jt_final: model.rigid_jacobian(&end.q).transpose(),
            gravity_final: gravity.fixed_rows::<3>(0).into_owned(),
            tip_final: end.tip,
            model,
            helix,
            compensator,
            switch_time,
            last_torque: [0.0; 3],
            scratch: Dynamics::zeros(),
        })
    }

    /// The same controller with its per-step law in the scalar `U`
    /// (`cast::<f32>()` for a single-precision FPU): the f64 construction
    /// kept, its constants rounded once. The held torque is kept.
    ///
    /// Why construction stays f64, and once: it validates the path on
    /// 4000 points, solves eigenvalue and Lyapunov problems and iterates
    /// the static deflection, where f32's 6e-8 would cost accuracy
    /// (lambda_min(K) among them); at start-up its cost does not matter.
    pub fn cast<U: Real>(&self) -> Controller<NE, D, N, U> {
        Controller {
            cfg: self.cfg,
            model: self.model.cast(),
            helix: self.helix,
            compensator: self.compensator.map(|c| c.cast()),
            switch_time: self.switch_time,
            jt_final: self.jt_final.map(U::of),
            gravity_final: self.gravity_final.map(U::of),
            tip_final: self.tip_final.map(U::of),
            last_torque: self.last_torque,
            scratch: Dynamics::zeros(),
        }
    }
}

impl<const NE: usize, const D: usize, const N: usize, T: Real> Controller<NE, D, N, T> {
    /// The configuration it was built from.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The validated trajectory.
    pub fn trajectory(&self) -> &Helix {
        &self.helix
    }

    /// The robust compensator, if configured.
    pub fn compensator(&self) -> Option<&Compensator<T>> {
        self.compensator.as_ref()
    }

    /// The stage in force at time t.
    pub fn stage(&self, t: f64) -> Stage {
        if t >= self.switch_time {
            Stage::Impedance
        } else {
            Stage::Tracking
        }
    }

    /// Forgets the held torque (the only state between steps).
    pub fn reset(&mut self) {
        self.last_torque = [0.0; 3];
    }

    /// One control step at time t (s since the trajectory's start). No
    /// allocation, constant work, never panics: a non-finite input or a
    /// failed model evaluation holds the last good torque and sets a flag.
    pub fn step(&mut self, t: f64, m: &Measurement<D>) -> Command {
        let stage = self.stage(t);
        let mut cmd = Command {
            torque: self.last_torque,
            stage,
            flags: StepFlags::default(),
            phi: 0.0,
            delta_u: [0.0; 3],
        };
        if !t.is_finite() || !m.is_finite() {
            cmd.flags.0 |= StepFlags::NON_FINITE_INPUT;
            return cmd;
        }
        let torque = match stage {
            Stage::Impedance => Some(self.impedance(m)),
            Stage::Tracking => match self.helix.at_in::<T>(t) {
                None => {
                    cmd.flags.0 |= StepFlags::REFERENCE_FAILED;
                    return cmd;
                }
                Some(r) => self.inversion(m, &r, true, &mut cmd),
            },
        };
        self.finish(torque, cmd)
    }

    /// One control step that holds the arm at the joints `q_hold` (rad)
    /// instead of following the trajectory: what a controller runs when it
    /// takes over an arm that was stopped (the plant's safe mode in
    /// flexloop; docs/reliability.md). The same guarantees as
    /// [`Self::step`]; the command reports stage II.
    ///
    /// It is stage II's law (eq. 5) with the end point the rigid arm has
    /// at the measured joints,
    /// `J_r^T(q_hold) (-G^_p (z_r(q) - z_r(q_hold)) - G^_v J_r(q_hold) q_r') + c_r(q_hold, q_f)`,
    /// the static torque taken with the sensed deflections, no
    /// compensator. So the feedback is the
    /// joints' own (collocated, through the rigid kinematics), and the arm
    /// stays where it was stopped, up to the model error's static offset.
    ///
    /// Why neither stage I on a stationary reference (unstable at rest on
    /// a plant finer than its model) nor the sensed end point (the arm
    /// sinks by its links' deflection at every takeover): docs/control.md,
    /// "Hold", with what was measured.
    pub fn hold(&mut self, q_hold: &[f64; 3], m: &Measurement<D>) -> Command {
        let mut cmd = Command {
            torque: self.last_torque,
            stage: Stage::Impedance,
            flags: StepFlags::default(),
            phi: 0.0,
            delta_u: [0.0; 3],
        };
        if !q_hold.iter().all(|v| v.is_finite()) || !m.is_finite() {
            cmd.flags.0 |= StepFlags::NON_FINITE_INPUT;
            return cmd;
        }
        let of = T::of;
        let arm = self.helix.arm();
        let g = &self.cfg.gains;
        let qh = Vector3::from(q_hold.map(of));
        let qr = Vector3::new(of(m.q[0]), of(m.q[1]), of(m.q[2]));
        let jt = arm.jacobian(&qh).transpose();
        let dz = arm.tip_position(&qr) - arm.tip_position(&qh);
        let vel = jt.transpose() * Vector3::new(of(m.qd[0]), of(m.qd[1]), of(m.qd[2]));
        let mut f = Vector3::zeros();
        for i in 0..3 {
            f[i] = -of(g.gp_tip[i]) * dz[i] - of(g.gv_tip[i]) * vel[i];
        }
        // c_r at the hold joints and the deflections the links have.
        let mut q = SVector::<T, D>::from(m.q.map(of));
        q.fixed_rows_mut::<3>(0).copy_from(&qh);
        let gravity = self.model.gravity_vector(&q);
        let torque = jt * f + gravity.fixed_rows::<3>(0);
        self.finish(Some(torque), cmd)
    }

    /// Checks and limits a computed torque into `cmd`.
    fn finish(&mut self, torque: Option<Vector3<T>>, mut cmd: Command) -> Command {
        let torque = torque.map(|g| g.map(T::to_f64));
        let Some(torque) = torque.filter(|g| g.iter().all(|v| v.is_finite())) else {
            cmd.flags.0 |= StepFlags::MODEL_FAILED;
            return cmd;
        };
        for i in 0..3 {
            let lim = self.cfg.torque_limit[i];
            cmd.torque[i] = torque[i].clamp(-lim, lim);
            if cmd.torque[i] != torque[i] {
                cmd.flags.0 |= StepFlags::TORQUE_LIMITED;
            }
        }
        self.last_torque = cmd.torque;
        cmd
    }

    /// Stage I: Gamma = M~ u + eta~ on the computed model (eq. 7), with
    /// u = q'' ^d - Gp e - Gv e' (+ Delta u, eq. 12).
    fn inversion(
        &mut self,
        m: &Measurement<D>,
        r: &Reference<T>,
        robust: bool,
        cmd: &mut Command,
    ) -> Option<Vector3<T>> {
        let q = SVector::<T, D>::from(m.q.map(T::of));
        let qd = SVector::<T, D>::from(m.qd.map(T::of));
        self.model.dynamics_into(&q, &qd, &mut self.scratch);
        let dy = &mut self.scratch;
        // b = h + c + [0; K q_f + beta K q_f']
        let mut b = dy.coriolis + dy.gravity;
        self.model.add_elastic_forces(&q, &qd, &mut b);
        // The scratch M is consumed by the elimination.
        let (m_tilde, eta) = condense(&mut dy.mass.data.0, &mut b.data.0[0])?;
        let g = &self.cfg.gains;
        let e = Vector3::new(q[0], q[1], q[2]) - r.q;
        let ed = Vector3::new(qd[0], qd[1], qd[2]) - r.qd;
        let mut u = r.qdd;
        for i in 0..3 {
            u[i] -= T::of(g.gp[i]) * e[i] + T::of(g.gv[i]) * ed[i];
        }
        if let (true, Some(c)) = (robust, &self.compensator) {
            let (du, phi) = c.delta_u(&e, &ed);
            u += du;
            cmd.phi = phi.to_f64();
            cmd.delta_u = du.map(T::to_f64).into();
        }
        Some(m_tilde * u + eta)
    }

    /// Stage II (eq. 5): J_r^T(q_r^d) (-G^_p dz - G^_v z') + c_r(q_r^d, q_f^d).
    fn impedance(&self, m: &Measurement<D>) -> Vector3<T> {
        let g = &self.cfg.gains;
        let of = T::of;
        let vel = match self.cfg.tip_velocity {
            TipVelocity::Measured => Vector3::from(m.tip_vel.map(of)),
            TipVelocity::RigidJacobian => {
                self.jt_final.transpose() * Vector3::new(of(m.qd[0]), of(m.qd[1]), of(m.qd[2]))
            }
        };
        let mut f = Vector3::zeros();
        for i in 0..3 {
            f[i] = -of(g.gp_tip[i]) * (of(m.tip[i]) - self.tip_final[i]) - of(g.gv_tip[i]) * vel[i];
        }
        self.jt_final * f + self.gravity_final
    }
}

/// The joint-space model of eq. 7 from M and b = h + c + [0; K q_f + ...]:
/// M~ = M_rr - M_fr^T M_ff^-1 M_fr and eta = b_r - M_fr^T M_ff^-1 b_f, the
/// Schur complement of M_ff and the same reduction of b.
///
/// One symmetric (LDL^T, right-looking) elimination of the N flexible
/// pivots of M, in place, with b carried along as an extra column: after
/// the last flexible pivot the joint block of `m` is M~ and the joint part
/// of `b` is eta. Nothing is solved backwards and M_ff^-1 is never formed;
/// only the lower triangle (flexible pivots first, joints last) is updated,
/// ~N^3/6 + 3 N^2 multiply-adds (~1300 at N = 16), where a Cholesky
/// factorisation of M_ff plus four forward and back substitutions did
/// about twice as many.
///
/// `m` is column-major (`m[column][row]`, nalgebra's storage), `D = 3 + N`;
/// it is overwritten. `None` if a pivot is not positive (M_ff not positive
/// definite, or NaN).
fn condense<T: Real, const D: usize>(
    m: &mut [[T; D]; D],
    b: &mut [T; D],
) -> Option<(Matrix3<T>, Vector3<T>)> {
    for k in 3..D {
        let (head, tail) = m.split_at_mut(k);
        let Some((col_k, rest)) = tail.split_first_mut() else {
            break;
        };
        let pivot = col_k[k];
        if !(pivot > T::zero()) {
            return None;
        }
        let inv = T::one() / pivot;
        // Flexible columns j > k: rows j..D, then the joint rows 0..3.
        for (dj, col_j) in rest.iter_mut().enumerate() {
            let j = k + 1 + dj;
            // M is sparse in its flexible block: link 2's inner nodes do
            // not couple to link 3, nor the v and w planes through the
            // element mass matrices. A zero multiplier leaves column j as
            // it is.
            if col_k[j] == T::zero() {
                continue;
            }
            let f = col_k[j] * inv;
            for i in j..D {
                col_j[i] -= f * col_k[i];
            }
            for i in 0..3 {
                col_j[i] -= f * col_k[i];
            }
        }
        // Joint columns: the joint rows i >= j.
        for (j, col_j) in head[..3].iter_mut().enumerate() {
            let f = col_k[j] * inv;
            for i in j..3 {
                col_j[i] -= f * col_k[i];
            }
        }
        let f = b[k] * inv;
        for i in k + 1..D {
            b[i] -= f * col_k[i];
        }
        for i in 0..3 {
            b[i] -= f * col_k[i];
        }
    }
    let lower = |i: usize, j: usize| m[i.min(j)][i.max(j)];
    Some((Matrix3::from_fn(lower), Vector3::new(b[0], b[1], b[2])))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Cholesky;

    /// The elimination against the explicit formula with nalgebra's
    /// Cholesky solve, on a symmetric positive definite M with coupling.
    #[test]
    fn condense_is_the_schur_complement() {
        const D: usize = 11;
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let a = SMatrix::<f64, D, D>::from_fn(|_, _| next());
        let m = a * a.transpose() + SMatrix::<f64, D, D>::identity() * 0.5;
        let b = SVector::<f64, D>::from_fn(|_, _| next());
        let mff: SMatrix<f64, 8, 8> = m.fixed_view::<8, 8>(3, 3).into_owned();
        let mrf: SMatrix<f64, 8, 3> = m.fixed_view::<8, 3>(3, 0).into_owned();
        let bf: SVector<f64, 8> = b.fixed_rows::<8>(3).into_owned();
        let chol = Cholesky::new(mff).unwrap();
        let want_m = m.fixed_view::<3, 3>(0, 0) - mrf.transpose() * chol.solve(&mrf);
        let want_eta = b.fixed_rows::<3>(0) - mrf.transpose() * chol.solve(&bf);
        let (mut mm, mut bb) = (m, b);
        let (got_m, got_eta) = condense(&mut mm.data.0, &mut bb.data.0[0]).unwrap();
        assert!(
            (got_m - want_m).amax() < 1e-12 * want_m.amax(),
            "{got_m} {want_m}"
        );
        assert!((got_eta - want_eta).amax() < 1e-12 * want_eta.amax());
        assert_eq!(got_m, got_m.transpose());
        // A flexible block that is not positive definite is refused.
        let mut bad = m;
        bad[(5, 5)] = -1.0;
        let mut bb = b;
        assert!(condense(&mut bad.data.0.clone(), &mut bb.data.0[0]).is_none());
        bad[(5, 5)] = f64::NAN;
        assert!(condense(&mut bad.data.0, &mut bb.data.0[0]).is_none());
    }
}
