#![doc = include_str!("../README.md")]
#![no_std]
#![deny(missing_docs)]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]
#![warn(clippy::std_instead_of_core, clippy::alloc_instead_of_core)]

use core::fmt;
use flexloop_model::{ArmParams, Dynamics, FlexArm, Measurement, ParamError};
// libm-backed float functions in no_std (shadowed by std's in unit tests).
#[allow(unused_imports)]
use nalgebra::ComplexField;
use nalgebra::{Cholesky, Const, SVector, Vector3};

mod alpha;

/// Largest h * omega_max of a substep. RK4 is stable up to 2.83; at 1.5 it
/// still damps the stiffest (element) modes by ~6 % per substep but keeps
/// the resolved modes accurate (docs/control.md gives the measured error).
pub const STEP_OMEGA: f64 = 1.5;

/// The integration scheme of [`Plant::step`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Integrator {
    /// Classic explicit RK4 in [`PlantConfig::substeps`] substeps (or the
    /// fewest with h omega_max <= [`STEP_OMEGA`]). Exact to the element
    /// modes, which it must resolve: the cost grows about as NE^4.
    #[default]
    Rk4,
    /// Generalized-α (Chung and Hulbert 1993, in Arnold and Brüls' form:
    /// the equations of motion hold exactly at each step point), implicit,
    /// with a fixed number of Newton iterations per step on the model's
    /// exact residual. Unconditionally stable for the linearised arm; the
    /// element modes it cannot resolve are damped to the spectral radius
    /// `rho_inf` per step. For the joint-rate hub 3 (`Hub3::JointRate`,
    /// the scenarios'): with `Hub3::Coupled`, free motion at NE = 8
    /// diverges (docs/control.md, "The plant's implicit integrator").
    GeneralizedAlpha {
        /// Spectral radius at h omega -> infinity, in [0, 1]: 1 keeps every
        /// mode undamped (the trapezoidal rule), 0 annihilates the
        /// unresolved modes in one step. Lower values also damp the
        /// resolved modes more (docs/control.md gives the numbers).
        rho_inf: f64,
        /// Implicit steps per control period (>= 1).
        steps_per_period: usize,
        /// Newton iterations per step (1..=[`MAX_NEWTON_ITERATIONS`]); 1 is
        /// a linearly implicit scheme.
        newton_iterations: usize,
    },
}

/// Upper bound of `Integrator::GeneralizedAlpha::newton_iterations`.
pub const MAX_NEWTON_ITERATIONS: usize = 16;

/// The longest period a plant steps, s (1 Hz, the slowest rate a run
/// takes).
pub const MAX_PERIOD_S: f64 = 1.0;
/// The shortest, s (1 MHz).
pub const MIN_PERIOD_S: f64 = 1e-6;
/// The most integration steps in one period (RK4 substeps or
/// generalized-alpha steps): more could not be stepped within any period
/// this plant takes, and a period no caller can wait for is refused
/// rather than run.
pub const MAX_SUBSTEPS: usize = 100_000;

impl Integrator {
    /// Generalized-α with the settings docs/control.md chose from
    /// measurement.
    pub const fn generalized_alpha() -> Self {
        Self::GeneralizedAlpha {
            rho_inf: 0.8,
            steps_per_period: 2,
            newton_iterations: 2,
        }
    }

    /// The scheme's name as a scenario spells it: `"rk4"` or
    /// `"generalized-alpha"`.
    pub const fn name(&self) -> &'static str {
        match self {
            Self::Rk4 => "rk4",
            Self::GeneralizedAlpha { .. } => "generalized-alpha",
        }
    }
}

/// How the plant integrates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantConfig {
    /// Control period: one call of [`Plant::step`] advances this much, s.
    pub period: f64,
    /// RK4 substeps per period; `None` picks the fewest with
    /// h omega_max <= [`STEP_OMEGA`].
    pub substeps: Option<usize>,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            period: 1e-3,
            substeps: None,
        }
    }
}

/// Why the plant refused a configuration or a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlantError {
    /// The arm's parameters.
    Param(ParamError),
    /// The period is outside [`MIN_PERIOD_S`, `MAX_PERIOD_S`], the
    /// steps per period outside 1 to [`MAX_SUBSTEPS`], or another setting
    /// of the integrator out of range (named).
    Timing(&'static str),
    /// A torque was NaN or infinite: the plant did not advance.
    NonFiniteTorque,
    /// The state became non-finite or M lost definiteness: the integration
    /// diverged (the plant did not advance).
    Diverged,
    /// The arm has no static equilibrium there (start at rest failed).
    NoEquilibrium,
}

impl fmt::Display for PlantError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Param(e) => write!(f, "plant model: {e}"),
            Self::Timing(n) => write!(f, "plant `{n}` is out of range"),
            Self::NonFiniteTorque => {
                write!(f, "a torque was not finite; the plant did not advance")
            }
            Self::Diverged => write!(f, "the plant integration diverged"),
            Self::NoEquilibrium => write!(f, "no static equilibrium at the start configuration"),
        }
    }
}

impl core::error::Error for PlantError {}

/// The emulated arm: its state, and one fixed-step integration per
/// control period with the torque held (zero-order hold), by RK4 or by
/// generalized-α ([`Integrator`]).
#[derive(Debug, Clone)]
pub struct Plant<const NE: usize, const D: usize, const N: usize> {
    arm: FlexArm<NE, D, N>,
    q: SVector<f64, D>,
    qd: SVector<f64, D>,
    t: f64,
    period: f64,
    substeps: usize,
    omega_max: f64,
    scratch: Dynamics<D>,
    integrator: Integrator,
    /// Generalized-α's constants (unused by RK4).
    coeffs: alpha::Coeffs,
    newton_iterations: usize,
    /// Generalized-α's state beyond (q, q'): q'' and a.
    alpha: alpha::AlphaState<D>,
}

/// The factor of generalized-α's iteration matrix.
type Factor<const D: usize> = Option<Cholesky<f64, Const<D>>>;

impl<const NE: usize, const D: usize, const N: usize> Plant<NE, D, N> {
    /// A plant at q = 0 at rest. The stiffest frequency is estimated over a
    /// grid of configurations (10 % margin) to size the substeps.
    pub fn new(params: ArmParams, cfg: PlantConfig) -> Result<Self, PlantError> {
        Self::with_integrator(params, cfg, Integrator::Rk4)
    }

    /// [`Self::new`] with the integration scheme chosen. For
    /// [`Integrator::GeneralizedAlpha`], `cfg.substeps` is not used (but
    /// `Some(0)` is still refused) and its own `steps_per_period` applies.
    pub fn with_integrator(
        params: ArmParams,
        cfg: PlantConfig,
        integrator: Integrator,
    ) -> Result<Self, PlantError> {
        let arm = FlexArm::<NE, D, N>::new(params).map_err(PlantError::Param)?;
        if !(MIN_PERIOD_S..=MAX_PERIOD_S).contains(&cfg.period) {
            return Err(PlantError::Timing("period"));
        }
        let mut omega_max: f64 = 0.0;
        for q2 in [-1.5, 0.0, 1.0] {
            for q3 in [-2.5, -1.0, 0.0, 1.5] {
                let mut q = SVector::<f64, D>::zeros();
                q[1] = q2;
                q[2] = q3;
                let w = arm.natural_frequencies(&q).ok_or(PlantError::Diverged)?;
                omega_max = omega_max.max(w[N - 1]);
            }
        }
        omega_max *= 1.1;
        let substeps = match cfg.substeps {
            Some(n) if !(1..=MAX_SUBSTEPS).contains(&n) => {
                return Err(PlantError::Timing("substeps"));
            }
            Some(n) => n,
            None => {
                let n = (cfg.period * omega_max / STEP_OMEGA).ceil().max(1.0);
                if !(n <= MAX_SUBSTEPS as f64) {
                    return Err(PlantError::Timing("substeps"));
                }
                n as usize
            }
        };
        let (substeps, coeffs, newton_iterations) = match integrator {
            Integrator::Rk4 => (substeps, alpha::Coeffs::new(1.0, cfg.period, 0.0), 0),
            Integrator::GeneralizedAlpha {
                rho_inf,
                steps_per_period,
                newton_iterations,
            } => {
                if !(0.0..=1.0).contains(&rho_inf) {
                    return Err(PlantError::Timing("rho_inf"));
                }
                if !(1..=MAX_SUBSTEPS).contains(&steps_per_period) {
                    return Err(PlantError::Timing("steps_per_period"));
                }
                if !(1..=MAX_NEWTON_ITERATIONS).contains(&newton_iterations) {
                    return Err(PlantError::Timing("newton_iterations"));
                }
                let h = cfg.period / steps_per_period as f64;
                let coeffs = alpha::Coeffs::new(rho_inf, h, params.damping_beta);
                (steps_per_period, coeffs, newton_iterations)
            }
        };
        Ok(Self {
            arm,
            q: SVector::zeros(),
            qd: SVector::zeros(),
            t: 0.0,
            period: cfg.period,
            substeps,
            omega_max,
            scratch: Dynamics::zeros(),
            integrator,
            coeffs,
            newton_iterations,
            alpha: alpha::AlphaState::unset(),
        })
    }

    /// Puts the arm at rest at joint angles `qr`, with its links at their
    /// static deflection under gravity.
    pub fn rest_at(&mut self, qr: &Vector3<f64>) -> Result<(), PlantError> {
        let qf = self
            .arm
            .static_deflection(qr)
            .ok_or(PlantError::NoEquilibrium)?;
        self.q.fixed_rows_mut::<3>(0).copy_from(qr);
        self.q.fixed_rows_mut::<N>(3).copy_from(&qf);
        self.qd = SVector::zeros();
        self.alpha = alpha::AlphaState::unset();
        Ok(())
    }

    /// Sets the state directly.
    pub fn set_state(&mut self, q: &SVector<f64, D>, qd: &SVector<f64, D>) {
        self.q = *q;
        self.qd = *qd;
        self.alpha = alpha::AlphaState::unset();
    }

    /// The arm model.
    pub fn arm(&self) -> &FlexArm<NE, D, N> {
        &self.arm
    }

    /// Generalized coordinates.
    pub fn q(&self) -> &SVector<f64, D> {
        &self.q
    }

    /// Their rates.
    pub fn qd(&self) -> &SVector<f64, D> {
        &self.qd
    }

    /// Simulated time, s (periods stepped times the period).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Steps per period of the integrator in use: RK4's substeps, or
    /// generalized-α's `steps_per_period`.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// The integration scheme.
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// The stiffest frequency the substeps were sized for, rad/s.
    pub fn omega_max(&self) -> f64 {
        self.omega_max
    }

    /// What the sensors report now.
    pub fn measurement(&self) -> Measurement<D> {
        self.arm.measure(&self.q, &self.qd)
    }

    /// Advances one period with `torque` held. No allocation, constant
    /// work (generalized-α: the first step after [`Self::new`],
    /// [`Self::rest_at`] or [`Self::set_state`] also solves for the
    /// starting accelerations, one more factorisation of M). On error the
    /// state is left as it was.
    pub fn step(&mut self, torque: &[f64; 3]) -> Result<(), PlantError> {
        if torque.iter().any(|t| !t.is_finite()) {
            return Err(PlantError::NonFiniteTorque);
        }
        let tau = Vector3::from(*torque);
        if let Integrator::GeneralizedAlpha { .. } = self.integrator {
            let mut chol: Factor<D> = None;
            let mut p = (self.q, self.qd, self.alpha);
            for _ in 0..self.substeps {
                p = self.alpha_step(&p, &tau, &mut chol)?;
            }
            return self.commit_alpha(p);
        }
        let (arm, scratch) = (&self.arm, &mut self.scratch);
        let next = rk4_period(
            &self.q,
            &self.qd,
            self.period,
            self.substeps,
            0.0,
            &mut |_, q, qd| {
                arm.accelerations_into(q, qd, &tau, scratch)
                    .ok_or(PlantError::Diverged)
            },
        )?;
        self.commit(next);
        Ok(())
    }

    /// Advances one period with the torque re-evaluated by `law` at every
    /// integrator stage: the closed loop as a continuous-time system (how
    /// the paper simulated it), not a sampled one. `t0` is the time at the
    /// period's start; `law` gets the stage's time and measurement.
    ///
    /// Generalized-α has no explicit stages: the law is evaluated at the
    /// start of each implicit step (its time and state) and held over that
    /// step, i.e. a zero-order hold at `steps_per_period` times the control
    /// rate (with one step per period this is [`Self::step`]).
    pub fn step_continuous(
        &mut self,
        t0: f64,
        law: &mut impl FnMut(f64, &Measurement<D>) -> [f64; 3],
    ) -> Result<(), PlantError> {
        if let Integrator::GeneralizedAlpha { .. } = self.integrator {
            let mut chol: Factor<D> = None;
            let mut p = (self.q, self.qd, self.alpha);
            for i in 0..self.substeps {
                let t = t0 + i as f64 * self.step_size();
                let torque = law(t, &self.arm.measure(&p.0, &p.1));
                if torque.iter().any(|v| !v.is_finite()) {
                    return Err(PlantError::NonFiniteTorque);
                }
                p = self.alpha_step(&p, &Vector3::from(torque), &mut chol)?;
            }
            return self.commit_alpha(p);
        }
        let (arm, scratch) = (&self.arm, &mut self.scratch);
        let next = rk4_period(
            &self.q,
            &self.qd,
            self.period,
            self.substeps,
            t0,
            &mut |t, q, qd| {
                let torque = law(t, &arm.measure(q, qd));
                if torque.iter().any(|v| !v.is_finite()) {
                    return Err(PlantError::NonFiniteTorque);
                }
                arm.accelerations_into(q, qd, &Vector3::from(torque), scratch)
                    .ok_or(PlantError::Diverged)
            },
        )?;
        self.commit(next);
        Ok(())
    }

    fn step_size(&self) -> f64 {
        self.period / self.substeps as f64
    }

    /// One generalized-α step from `p` (started first if it is not).
    /// `chol` is the period's factor of the iteration matrix: formed at the
    /// period's first step, reused by the others.
    fn alpha_step(
        &mut self,
        p: &alpha::Point<D>,
        tau: &Vector3<f64>,
        chol: &mut Factor<D>,
    ) -> Result<alpha::Point<D>, PlantError> {
        let st = if p.2.ready {
            p.2
        } else {
            alpha::start(&self.arm, &p.0, &p.1, tau, &mut self.scratch)?
        };
        alpha::step(
            &self.arm,
            &self.coeffs,
            self.newton_iterations,
            (&p.0, &p.1, &st),
            tau,
            chol,
            &mut self.scratch,
        )
    }

    fn commit_alpha(&mut self, (q, qd, st): alpha::Point<D>) -> Result<(), PlantError> {
        let finite = |v: &SVector<f64, D>| v.iter().all(|x| x.is_finite());
        if !(finite(&q) && finite(&qd) && finite(&st.qdd) && finite(&st.acc)) {
            return Err(PlantError::Diverged);
        }
        self.alpha = st;
        self.commit((q, qd));
        Ok(())
    }

    fn commit(&mut self, (q, qd): (SVector<f64, D>, SVector<f64, D>)) {
        self.q = q;
        self.qd = qd;
        self.t += self.period;
    }
}

/// q'' from (t, q, q'), for [`rk4_period`].
type Accel<'a, const D: usize> =
    dyn FnMut(f64, &SVector<f64, D>, &SVector<f64, D>) -> Result<SVector<f64, D>, PlantError> + 'a;

/// The state after one period of classic RK4 in `substeps` steps from
/// (q, q'); an error if any value is not finite (the caller's state is
/// then left as it was).
fn rk4_period<const D: usize>(
    q0: &SVector<f64, D>,
    qd0: &SVector<f64, D>,
    period: f64,
    substeps: usize,
    t0: f64,
    accel: &mut Accel<'_, D>,
) -> Result<(SVector<f64, D>, SVector<f64, D>), PlantError> {
    let h = period / substeps as f64;
    let (mut q, mut qd) = (*q0, *qd0);
    for i in 0..substeps {
        let t = t0 + i as f64 * h;
        let k1 = accel(t, &q, &qd)?;
        let (q2, v2) = (q + qd * (h / 2.0), qd + k1 * (h / 2.0));
        let k2 = accel(t + h / 2.0, &q2, &v2)?;
        let (q3, v3) = (q + v2 * (h / 2.0), qd + k2 * (h / 2.0));
        let k3 = accel(t + h / 2.0, &q3, &v3)?;
        let (q4, v4) = (q + v3 * h, qd + k3 * h);
        let k4 = accel(t + h, &q4, &v4)?;
        q += (qd + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0);
        qd += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    if q.iter().all(|v| v.is_finite()) && qd.iter().all(|v| v.is_finite()) {
        Ok((q, qd))
    } else {
        Err(PlantError::Diverged)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One period with the automatic substeps against a reference with 16x
    /// as many, from a moving, deflected state under a held torque.
    #[test]
    fn period_matches_a_much_finer_reference() {
        let cfg = PlantConfig::default();
        let mut plant = Plant::<2, 19, 16>::new(ArmParams::table1(), cfg).unwrap();
        let mut fine = Plant::<2, 19, 16>::new(
            ArmParams::table1(),
            PlantConfig {
                substeps: Some(plant.substeps() * 16),
                ..cfg
            },
        )
        .unwrap();
        // At rest under gravity, then the joints set moving: the links start
        // from their static deflection, as in every run.
        plant.rest_at(&Vector3::new(0.0, 1.0, -2.1)).unwrap();
        let q = *plant.q();
        let mut qd = SVector::<f64, 19>::zeros();
        qd[0] = 2.0;
        qd[1] = -1.0;
        qd[2] = 3.0;
        plant.set_state(&q, &qd);
        fine.set_state(&q, &qd);
        let tau = [1.0, 6.0, 2.0];
        for _ in 0..20 {
            plant.step(&tau).unwrap();
            fine.step(&tau).unwrap();
        }
        let joint_err = (plant.q().fixed_rows::<3>(0) - fine.q().fixed_rows::<3>(0)).amax();
        let tip_err =
            (plant.arm().tip_position(plant.q()) - fine.arm().tip_position(fine.q())).norm();
        // 20 ms of motion from rest with the joints moving at 1-3 rad/s:
        // measured 1.1e-5 rad and 3.7 um with 10 substeps (docs/control.md).
        assert!(joint_err < 5e-5, "joint error {joint_err:e} rad");
        assert!(tip_err < 1e-5, "tip error {tip_err:e} m");
    }

    #[test]
    fn non_finite_torque_is_refused_and_the_state_kept() {
        let mut plant =
            Plant::<1, 11, 8>::new(ArmParams::table1(), PlantConfig::default()).unwrap();
        plant.rest_at(&Vector3::new(0.0, 0.5, -1.0)).unwrap();
        let before = *plant.q();
        assert_eq!(
            plant.step(&[0.0, f64::NAN, 0.0]),
            Err(PlantError::NonFiniteTorque)
        );
        assert_eq!(*plant.q(), before);
        assert_eq!(plant.time(), 0.0);
    }
}
