//! Generalized-α (Chung and Hulbert 1993) for M(q) q'' + f(q, q') = B τ, in
//! the form of Arnold and Brüls (2007): the equations of motion hold
//! exactly at every step point, and the method carries an
//! acceleration-like variable `a` beside q''.
//!
//! One step from (q_n, v_n, q''_n, a_n) with the torque held:
//!
//! ```text
//! q_{n+1} = q_n + h v_n + h² (1/2 − β) a_n + h² β a_{n+1}
//! v_{n+1} = v_n + h (1 − γ) a_n + h γ a_{n+1}
//! (1 − α_m) a_{n+1} + α_m a_n = (1 − α_f) q''_{n+1} + α_f q''_n
//! M(q_{n+1}) q''_{n+1} + h(q_{n+1}, v_{n+1}) + c(q_{n+1})
//!     + [0; K q_f + β_d K q_f'] = [τ; 0]
//! ```
//!
//! with α_m = (2ρ∞ − 1)/(ρ∞ + 1), α_f = ρ∞/(ρ∞ + 1), γ = 1/2 − α_m + α_f,
//! β = (γ + 1/2)²/4: second order, unconditionally stable for linear
//! systems, spectral radius ρ∞ at h ω → ∞ and minimal low-frequency
//! dissipation for that ρ∞.
//!
//! The unknown is q''_{n+1}; q_{n+1} = q̂ + β' h² q'', v_{n+1} = v̂ + γ' h q''
//! with β' = β (1 − α_f)/(1 − α_m), γ' = γ (1 − α_f)/(1 − α_m). Newton's
//! iteration matrix is S = M(q_n) + (β' h² + γ' h β_d) [0 0; 0 K]: the
//! mass at the start of the period (formed once, reused by the period's
//! steps) and the exact constant elastic and damping stiffness; the
//! derivatives of M(q) q'', h and c with respect to q and q' are left out
//! of S (small against it for the joint-rate hub 3; not for the coupled
//! one, docs/control.md). The residual is the model's exact dynamics, so
//! the iterate converges to the scheme's solution where the iteration
//! contracts; a fixed number of iterations is done, never a
//! data-dependent count.
//!
//! The held torque jumps at a period's start, and with it q''. Each step
//! first shifts q''_n and a_n by S^-1 [Δτ; 0], the Newton correction of the
//! residual's jump (zero when τ did not change): without it the method is
//! only first order under a zero-order hold.

use crate::PlantError;
use flexloop_model::{Dynamics, FlexArm, beam::dof_index};
use nalgebra::{Cholesky, Const, SMatrix, SVector, Vector3};

/// The scheme's constants for one step size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Coeffs {
    /// Step, s.
    h: f64,
    alpha_m: f64,
    alpha_f: f64,
    gamma: f64,
    beta: f64,
    /// β' h²: d q_{n+1} / d q''_{n+1}.
    dq: f64,
    /// γ' h: d v_{n+1} / d q''_{n+1}.
    dv: f64,
    /// The factor of K in S: β' h² + γ' h β_d.
    ck: f64,
}

impl Coeffs {
    pub(crate) fn new(rho_inf: f64, h: f64, damping_beta: f64) -> Self {
        let alpha_m = (2.0 * rho_inf - 1.0) / (rho_inf + 1.0);
        let alpha_f = rho_inf / (rho_inf + 1.0);
        let gamma = 0.5 - alpha_m + alpha_f;
        let beta = 0.25 * (gamma + 0.5) * (gamma + 0.5);
        let r = (1.0 - alpha_f) / (1.0 - alpha_m);
        let dq = beta * r * h * h;
        let dv = gamma * r * h;
        Self {
            h,
            alpha_m,
            alpha_f,
            gamma,
            beta,
            dq,
            dv,
            ck: dq + dv * damping_beta,
        }
    }
}

/// The integrator's state beyond (q, q').
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct AlphaState<const D: usize> {
    /// q'' at the current point (the last iterate of the last step).
    pub(crate) qdd: SVector<f64, D>,
    /// The acceleration-like variable a.
    pub(crate) acc: SVector<f64, D>,
    /// False after the state was set from outside: the next step starts
    /// the method (a = q'' = the exact accelerations under its torque).
    pub(crate) ready: bool,
    /// The torque of the last step.
    pub(crate) tau: Vector3<f64>,
}

impl<const D: usize> AlphaState<D> {
    pub(crate) fn unset() -> Self {
        Self {
            qdd: SVector::zeros(),
            acc: SVector::zeros(),
            ready: false,
            tau: Vector3::zeros(),
        }
    }
}

/// Everything one step changes.
pub(crate) type Point<const D: usize> = (SVector<f64, D>, SVector<f64, D>, AlphaState<D>);

/// M(q) q'' + h + c + K q_f + β_d K q_f' − [τ; 0]; leaves M(q) in
/// `scratch.mass`.
fn residual<const NE: usize, const D: usize, const N: usize>(
    arm: &FlexArm<NE, D, N>,
    q: &SVector<f64, D>,
    v: &SVector<f64, D>,
    qdd: &SVector<f64, D>,
    tau: &Vector3<f64>,
    scratch: &mut Dynamics<D>,
) -> SVector<f64, D> {
    arm.dynamics_into(q, v, scratch);
    let mut r = scratch.coriolis + scratch.gravity;
    r.gemv(1.0, &scratch.mass, qdd, 1.0);
    arm.add_elastic_forces(q, v, &mut r);
    for i in 0..3 {
        r[i] -= tau[i];
    }
    r
}

/// Adds `scale` K (the flexible block's stiffness) into the D x D `s`.
fn add_stiffness<const NE: usize, const D: usize, const N: usize>(
    arm: &FlexArm<NE, D, N>,
    scale: f64,
    s: &mut SMatrix<f64, D, D>,
) {
    for (j, link) in arm.link_inertia().iter().enumerate() {
        let off = 3 + 4 * NE * j;
        let ke = &link.element_stiffness;
        for e in 0..NE {
            for plane in 0..2 {
                for a in 0..4 {
                    let Some(i) = dof_index(e, a, plane) else {
                        continue;
                    };
                    for b in 0..4 {
                        if let Some(l) = dof_index(e, b, plane) {
                            s[(off + i, off + l)] += scale * ke[a][b];
                        }
                    }
                }
            }
        }
    }
}

/// The factor of S at M = `mass`.
pub(crate) fn factor<const NE: usize, const D: usize, const N: usize>(
    arm: &FlexArm<NE, D, N>,
    c: &Coeffs,
    mass: &SMatrix<f64, D, D>,
) -> Result<Cholesky<f64, Const<D>>, PlantError> {
    let mut s = *mass;
    add_stiffness(arm, c.ck, &mut s);
    Cholesky::new(s).ok_or(PlantError::Diverged)
}

/// Starts the method at (q, v) under `tau`: q'' exact, a = q''.
pub(crate) fn start<const NE: usize, const D: usize, const N: usize>(
    arm: &FlexArm<NE, D, N>,
    q: &SVector<f64, D>,
    v: &SVector<f64, D>,
    tau: &Vector3<f64>,
    scratch: &mut Dynamics<D>,
) -> Result<AlphaState<D>, PlantError> {
    let qdd = arm
        .accelerations_into(q, v, tau, scratch)
        .ok_or(PlantError::Diverged)?;
    Ok(AlphaState {
        qdd,
        acc: qdd,
        ready: true,
        tau: *tau,
    })
}

/// One step of size `c.h` with `iterations` Newton iterations. `chol`:
/// the factor of S to use, or `None` to form it here from M at the step's
/// start (it is then stored for the caller to reuse).
#[allow(clippy::too_many_arguments)]
pub(crate) fn step<const NE: usize, const D: usize, const N: usize>(
    arm: &FlexArm<NE, D, N>,
    c: &Coeffs,
    iterations: usize,
    (q0, v0, st): (&SVector<f64, D>, &SVector<f64, D>, &AlphaState<D>),
    tau: &Vector3<f64>,
    chol: &mut Option<Cholesky<f64, Const<D>>>,
    scratch: &mut Dynamics<D>,
) -> Result<Point<D>, PlantError> {
    let h = c.h;
    if chol.is_none() {
        arm.dynamics_into(q0, v0, scratch);
        *chol = Some(factor(arm, c, &scratch.mass)?);
    }
    let Some(ch) = chol.as_ref() else {
        return Err(PlantError::Diverged);
    };
    // The torque's jump at the step's start (zero-order hold): shift q''_n
    // and a_n by the Newton correction of the residual's jump, S^-1 B Δτ.
    // Without it the held torque's steps cost the method its second order
    // (docs/control.md). Always done, so the work does not depend on τ.
    let mut b = SVector::<f64, D>::zeros();
    for i in 0..3 {
        b[i] = tau[i] - st.tau[i];
    }
    let jump = ch.solve(&b);
    let (qdd_n, acc_n) = (st.qdd + jump, st.acc + jump);
    // The parts of q_{n+1}, v_{n+1} known at the step's start.
    let known = (qdd_n * c.alpha_f - acc_n * c.alpha_m) / (1.0 - c.alpha_m);
    let q_hat = q0 + v0 * h + acc_n * (h * h * (0.5 - c.beta)) + known * (h * h * c.beta);
    let v_hat = v0 + acc_n * (h * (1.0 - c.gamma)) + known * (h * c.gamma);
    // Predictor: the (corrected) acceleration stays.
    let mut qdd = qdd_n;
    for _ in 0..iterations {
        let q = q_hat + qdd * c.dq;
        let v = v_hat + qdd * c.dv;
        let r = residual(arm, &q, &v, &qdd, tau, scratch);
        qdd -= ch.solve(&r);
    }
    let q = q_hat + qdd * c.dq;
    let v = v_hat + qdd * c.dv;
    let acc = known + qdd * ((1.0 - c.alpha_f) / (1.0 - c.alpha_m));
    Ok((
        q,
        v,
        AlphaState {
            qdd,
            acc,
            ready: true,
            tau: *tau,
        },
    ))
}
