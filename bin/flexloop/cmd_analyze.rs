//! `flexloop analyze`: the paper's section 3.1 made checkable. Along the
//! desired trajectory, the smallest eigenvalue of the closed-loop frequency
//! matrix W - H dW, whose positive definiteness is necessary for a bounded
//! flexible response under the joint inversion law with a computed Ŵ.

use crate::cli::AnalyzeArgs;
use crate::sizes::with_elements;
use anyhow::{Result, anyhow};
use flexloop::scenario::Scenario;
use flexloop_control::Helix;
use flexloop_model::FlexArm;
use nalgebra::{DMatrix, SMatrix, SVector};
use serde_json::json;

pub fn run(args: &AnalyzeArgs) -> Result<()> {
    for (name, v) in [
        ("--mass-scale", args.mass_scale),
        ("--stiffness-scale", args.stiffness_scale),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(flexloop::BadInput::wrap(anyhow!(
                "{name} must be finite and positive, got {v}"
            )));
        }
    }
    if args.samples < 2 {
        return Err(flexloop::BadInput::wrap(anyhow!(
            "--samples must be at least 2"
        )));
    }
    with_elements!(args.elements, analyze(args))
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

fn analyze<const NE: usize, const D: usize, const N: usize>(args: &AnalyzeArgs) -> Result<()> {
    // The arm and trajectory of the built-in cases.
    let base = Scenario::preset("paper-case1")?.to_config()?;
    let plant = FlexArm::<NE, D, N>::new(base.plant)?;
    let model = FlexArm::<NE, D, N>::new(base.plant.scaled(args.mass_scale, args.stiffness_scale))?;
    let helix =
        Helix::new(base.controller.trajectory, *plant.rigid()).map_err(|e| anyhow!("{e}"))?;
    let duration = base.controller.trajectory.duration;
    let mut worst = (f64::INFINITY, 0.0, f64::INFINITY);
    let mut series = Vec::new();
    for i in 0..args.samples {
        let t = duration * i as f64 / (args.samples - 1) as f64;
        let r = helix
            .at(t)
            .ok_or_else(|| anyhow!("trajectory at t = {t}"))?;
        let (lf, lw) = smallest(&plant, &model, &r.q)?;
        series.push(json!({"t_s": t, "lambda_min_closed_loop": lf, "lambda_min_w": lw}));
        if lf < worst.0 {
            worst = (lf, t, lw);
        }
    }
    let stable = worst.0 > 0.0;
    if args.json {
        let out = json!({
            "mass_scale": args.mass_scale,
            "stiffness_scale": args.stiffness_scale,
            "elements_per_link": NE,
            "min_lambda_closed_loop": worst.0,
            "at_t_s": worst.1,
            "lambda_min_w_there": worst.2,
            "positive_definite_along_path": stable,
            "samples": series,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "Closed-loop frequency matrix W - H dW along the helix (paper section 3.1), NE = {NE}, computed model: mass x{}, stiffness x{}",
        args.mass_scale, args.stiffness_scale
    );
    println!(
        "smallest eigenvalue (real part): {:.6e} rad^2/s^2 at t = {:.3} s (lambda_min(W) there: {:.6e}, i.e. {:.3} rad/s)",
        worst.0,
        worst.1,
        worst.2,
        worst.2.max(0.0).sqrt()
    );
    if stable {
        println!(
            "positive along the whole path: the necessary condition for a bounded flexible response holds"
        );
    } else {
        println!(
            "NOT positive: the analysis predicts an unbounded flexible response (instability) without a compensator"
        );
    }
    Ok(())
}
