//! The paper's section 3.1 made checkable. Along the desired trajectory,
//! the smallest eigenvalue of the closed-loop frequency matrix W - H dW,
//! whose positive definiteness is necessary for a bounded flexible
//! response under the joint inversion law with a computed Ŵ.

use crate::scenario::Scenario;
use anyhow::{Result, anyhow};
use flexloop_control::Helix;
use flexloop_model::FlexArm;
use flexloop_node::RunConfig;
use nalgebra::{DMatrix, SMatrix, SVector};
use serde::Serialize;

/// One point along the path.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PathPoint {
    /// Time along the helix, s.
    pub t_s: f64,
    /// Smallest real part of the eigenvalues of W - H dW, rad²/s².
    pub lambda_min_closed_loop: f64,
    /// Smallest eigenvalue of W itself there.
    pub lambda_min_w: f64,
}

/// The analysis along the whole path.
#[derive(Debug, Clone, Serialize)]
pub struct Analysis {
    /// Scale of every mass and inertia in the computed model.
    pub mass_scale: f64,
    /// Scale of the stiffness in the computed model.
    pub stiffness_scale: f64,
    /// Elements per link.
    pub elements_per_link: usize,
    /// The smallest closed-loop eigenvalue along the path.
    pub min_lambda_closed_loop: f64,
    /// Where it is, s.
    pub at_t_s: f64,
    /// lambda_min(W) there.
    pub lambda_min_w_there: f64,
    /// W - H dW positive definite along the whole path.
    pub positive_definite_along_path: bool,
    /// Every point.
    pub samples: Vec<PathPoint>,
}

/// Checks the inputs of [`section_3_1`] as a user gave them: scales finite
/// and positive, 1, 2, 4 or 8 elements, at least 2 points along the path.
/// The error is [`BadInput`](crate::BadInput), named by the command-line
/// flag (`flexloop analyze` and the Python package say the same).
pub fn check_inputs(
    mass_scale: f64,
    stiffness_scale: f64,
    elements: usize,
    samples: usize,
) -> Result<()> {
    let bad = |e| Err(crate::BadInput::wrap(e));
    for (name, v) in [
        ("--mass-scale", mass_scale),
        ("--stiffness-scale", stiffness_scale),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return bad(anyhow!("{name} must be finite and positive, got {v}"));
        }
    }
    if ![1, 2, 4, 8].contains(&elements) {
        return bad(anyhow!("--elements must be 1, 2, 4 or 8, got {elements}"));
    }
    if samples < 2 {
        return bad(anyhow!("--samples must be at least 2"));
    }
    Ok(())
}

/// The analysis at `samples` points along the built-in cases' helix, for a
/// computed model with these scales against Table 1's arm.
pub fn section_3_1(
    mass_scale: f64,
    stiffness_scale: f64,
    elements: usize,
    samples: usize,
) -> Result<Analysis> {
    let base = Scenario::preset("paper-case1")?.to_config()?;
    section_3_1_of(&base, mass_scale, stiffness_scale, elements, samples)
}

/// [`section_3_1`] for the arm (`base.plant`) and helix
/// (`base.controller.trajectory`) of any run configuration: what
/// `flexloop sweep` computes for a scenario of its own. The computed model
/// is `base.plant` scaled, as a scenario's `controller` section scales it;
/// `base`'s own computed model is not used.
pub fn section_3_1_of(
    base: &RunConfig,
    mass_scale: f64,
    stiffness_scale: f64,
    elements: usize,
    samples: usize,
) -> Result<Analysis> {
    let (m, s) = (mass_scale, stiffness_scale);
    flexloop_model::with_mesh!(elements, along_path(base, m, s, samples))
}

fn dm<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_column_slice(R, C, m.as_slice())
}

/// Smallest real part among the eigenvalues of W - H dW at (q_r, 0).
fn smallest<const NE: usize, const D: usize, const N: usize>(
    plant: &FlexArm<NE, D, N>,
    model: &FlexArm<NE, D, N>,
    qr: &nalgebra::Vector3<f64>,
) -> Result<(f64, f64)> {
    let mut q = SVector::<f64, D>::zeros();
    q.fixed_rows_mut::<3>(0).copy_from(qr);
    let (m, mh) = (plant.mass_matrix(&q), model.mass_matrix(&q));
    let mff = dm(&m.fixed_view::<N, N>(3, 3).into_owned());
    let mrf = dm(&m.fixed_view::<N, 3>(3, 0).into_owned());
    let mrr = dm(&m.fixed_view::<3, 3>(0, 0).into_owned());
    let k = dm(&plant.stiffness_matrix());
    let kh = dm(&model.stiffness_matrix());
    let mffh = dm(&mh.fixed_view::<N, N>(3, 3).into_owned());
    let inv = |a: &DMatrix<f64>| {
        a.clone()
            .try_inverse()
            .ok_or_else(|| anyhow!("singular mass block"))
    };
    let mff_inv = inv(&mff)?;
    let w = &mff_inv * &k;
    let w_hat = inv(&mffh)? * &kh;
    let m_tilde = &mrr - mrf.transpose() * &mff_inv * &mrf;
    let h = &mff_inv * &mrf * inv(&m_tilde)? * mrf.transpose();
    let f = &w - h * (w_hat - &w);
    let lam_f = f
        .complex_eigenvalues()
        .iter()
        .map(|c| c.re)
        .fold(f64::INFINITY, f64::min);
    let lam_w = w
        .complex_eigenvalues()
        .iter()
        .map(|c| c.re)
        .fold(f64::INFINITY, f64::min);
    Ok((lam_f, lam_w))
}

fn along_path<const NE: usize, const D: usize, const N: usize>(
    base: &RunConfig,
    mass_scale: f64,
    stiffness_scale: f64,
    samples: usize,
) -> Result<Analysis> {
    if samples < 2 {
        return Err(anyhow!("at least 2 points along the path are needed"));
    }
    let plant = FlexArm::<NE, D, N>::new(base.plant)?;
    let model = FlexArm::<NE, D, N>::new(base.plant.scaled(mass_scale, stiffness_scale))?;
    let helix = Helix::new(base.controller.trajectory, *plant.rigid())?;
    let duration = base.controller.trajectory.duration;
    let mut worst = (f64::INFINITY, 0.0, f64::INFINITY);
    let mut series = Vec::with_capacity(samples);
    for i in 0..samples {
        let t = duration * i as f64 / (samples - 1) as f64;
        let r = helix
            .at(t)
            .ok_or_else(|| anyhow!("trajectory at t = {t}"))?;
        let (lf, lw) = smallest(&plant, &model, &r.q)?;
        series.push(PathPoint {
            t_s: t,
            lambda_min_closed_loop: lf,
            lambda_min_w: lw,
        });
        if lf < worst.0 {
            worst = (lf, t, lw);
        }
    }
    Ok(Analysis {
        mass_scale,
        stiffness_scale,
        elements_per_link: NE,
        min_lambda_closed_loop: worst.0,
        at_t_s: worst.1,
        lambda_min_w_there: worst.2,
        positive_definite_along_path: worst.0 > 0.0,
        samples: series,
    })
}
