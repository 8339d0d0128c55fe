//! How accurate the f32 law is against the f64 one (docs/embedding.md,
//! "The f32 law"): Table 2's tip errors of the paper's three cases with
//! each law on the same f64 plant, at NE = 1, 2, 4 and 8 (law and plant at
//! the same mesh), and the conditioning that decides where single precision
//! breaks down: cond(M), cond(M_ff), cond(M~) and cond(K), lambda_min(K),
//! and what rounding K to f32 does to lambda_min(K).
//!
//! Run: `cargo run --release --example f32_accuracy`

use flexloop::results::TrackingErrors;
use flexloop::scenario::Scenario;
use flexloop::sim::{Scalar, simulate_as};
use flexloop_control::{Controller, PaperCase};
use flexloop_model::FlexArm;
use nalgebra::{DMatrix, SymmetricEigen};

/// f32's unit roundoff, 2^-24.
const U32: f64 = 5.96e-8;

fn main() {
    if let Err(e) = run() {
        eprintln!("f32_accuracy: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> anyhow::Result<()> {
    println!("Tip position errors (m), f64 law | f32 law | largest |f32 - f64| over the axes");
    println!(
        "| NE | case | peak f64 | peak f32 | final f64 | final f32 | max diff peak | max diff final | joint peak diff (deg) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for ne in [1, 2, 4, 8] {
        for (c, name) in ["paper-case1", "paper-case2", "paper-case3"]
            .iter()
            .enumerate()
        {
            let mut s = Scenario::preset(name)?;
            s.plant.elements = Some(ne);
            s.controller.elements = Some(ne);
            let cfg = s.to_config()?;
            let d = TrackingErrors::of(&simulate_as(&cfg, Scalar::F64, &mut |_| {})?.samples);
            let out = simulate_as(&cfg, Scalar::F32, &mut |_| {})?;
            let f = TrackingErrors::of(&out.samples);
            let max = |v: [f64; 3]| v.iter().fold(0.0f64, |m, x| m.max(*x));
            let diff = |a: [f64; 3], b: [f64; 3]| max([0, 1, 2].map(|i| (a[i] - b[i]).abs()));
            println!(
                "| {ne} | {} | {:.5} | {:.5} | {:.5} | {:.5} | {:.2e} | {:.2e} | {:.2e} |{}",
                c + 1,
                max(d.tip_pos_m.peak),
                max(f.tip_pos_m.peak),
                max(d.tip_pos_m.r#final),
                max(f.tip_pos_m.r#final),
                diff(d.tip_pos_m.peak, f.tip_pos_m.peak),
                diff(d.tip_pos_m.r#final, f.tip_pos_m.r#final),
                diff(d.joint_pos_deg.peak, f.joint_pos_deg.peak),
                if out.stats.flags != 0 { " flags!" } else { "" }
            );
        }
    }
    println!();
    println!(
        "Conditioning along the path (case 3's computed model, t = 0, 0.1, ..., 1 s, links at their static deflection)"
    );
    println!(
        "| NE | cond(M) | cond(M_ff) | cond(M~) | cond(K) | lambda_min(K) | lambda_max(K) | lambda_min(K) of K rounded to f32, rel. change | cond(K) u |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    conditioning::<1, 11, 8>()?;
    conditioning::<2, 19, 16>()?;
    conditioning::<4, 35, 32>()?;
    conditioning::<8, 67, 64>()?;
    Ok(())
}

/// Eigenvalues of a symmetric matrix, ascending.
fn eig(m: &DMatrix<f64>) -> Vec<f64> {
    let mut w: Vec<f64> = SymmetricEigen::new(m.clone())
        .eigenvalues
        .iter()
        .copied()
        .collect();
    w.sort_by(f64::total_cmp);
    w
}

fn cond(m: &DMatrix<f64>) -> f64 {
    let w = eig(m);
    w[w.len() - 1] / w[0]
}

fn conditioning<const NE: usize, const D: usize, const N: usize>() -> anyhow::Result<()> {
    let cfg = PaperCase::MassLowStiffHighRobust.config();
    let ctrl = Controller::<NE, D, N>::new(cfg)?;
    let arm = FlexArm::<NE, D, N>::new(cfg.model)?;
    let (mut cm, mut cff, mut ct) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..=10 {
        let r = ctrl
            .trajectory()
            .at(i as f64 / 10.0)
            .ok_or_else(|| anyhow::anyhow!("no reference"))?;
        let qf = arm
            .static_deflection(&r.q)
            .ok_or_else(|| anyhow::anyhow!("no static deflection"))?;
        let mut q = nalgebra::SVector::<f64, D>::zeros();
        q.fixed_rows_mut::<3>(0).copy_from(&r.q);
        q.fixed_rows_mut::<N>(3).copy_from(&qf);
        let m = arm.mass_matrix(&q);
        let md = DMatrix::from_fn(D, D, |i, j| m[(i, j)]);
        let mff = md.view((3, 3), (N, N)).into_owned();
        let mfr = md.view((3, 0), (N, 3)).into_owned();
        let mrr = md.view((0, 0), (3, 3)).into_owned();
        let inv = mff
            .clone()
            .cholesky()
            .ok_or_else(|| anyhow::anyhow!("M_ff"))?;
        let schur = &mrr - mfr.transpose() * inv.solve(&mfr);
        cm = cm.max(cond(&md));
        cff = cff.max(cond(&mff));
        ct = ct.max(cond(&schur));
    }
    let k = arm.stiffness_matrix();
    let kd = DMatrix::from_fn(N, N, |i, j| k[(i, j)]);
    let k32 = kd.map(|v| f64::from(v as f32));
    let (w, w32) = (eig(&kd), eig(&k32));
    let ck = w[N - 1] / w[0];
    println!(
        "| {NE} | {cm:.3e} | {cff:.3e} | {ct:.3e} | {ck:.3e} | {:.4e} | {:.4e} | {:.2e} | {:.2e} |",
        w[0],
        w[N - 1],
        (w32[0] - w[0]).abs() / w[0],
        ck * U32
    );
    Ok(())
}
