//! `flexloop model`: the arm model at one state, as a table or as JSON.

use crate::cli::{ArmSource, parse_elements};
use crate::cmd_fingerprint::scenario_of;
use anyhow::{Context, Result, bail};
use clap::Args;
use flexloop_model::with_mesh;
use flexloop_model::{ArmParams, FlexArm};
use nalgebra::{SMatrix, SVector, Vector3};
use serde_json::json;

/// `flexloop model`.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Joint angles q1,q2,q3 in radians.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    pub q: Vec<f64>,
    /// Flexible coordinates (8 NE values, order of docs/model.md); zero if
    /// omitted.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub qf: Option<Vec<f64>>,
    /// Generalized velocities (3 + 8 NE values); zero if omitted.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub qd: Option<Vec<f64>>,
    /// Elements per flexible link.
    #[arg(long, default_value_t = 2, value_parser = parse_elements, allow_negative_numbers = true)]
    pub elements: usize,
    /// Print one JSON object (SI units; the interface of docs/model.md).
    #[arg(long)]
    pub json: bool,
    /// The arm of a case or scenario (default: Table 1, hub 3 coupled).
    #[command(flatten)]
    pub source: ArmSource,
}

pub fn run(args: &ModelArgs) -> Result<()> {
    // The design notes' arm (Table 1, hub 3 coupled) unless a case or
    // scenario names one.
    let (arm, origin) = match scenario_of(&args.source)? {
        Some(s) => (s.arms()?.0, s.name),
        None => (ArmParams::table1(), "Table 1".to_owned()),
    };
    with_mesh!(args.elements, report(args, &arm, &origin))
}

fn rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    (0..R)
        .map(|i| (0..C).map(|j| m[(i, j)]).collect())
        .collect()
}

/// Copies `values` into a vector of length `len`, or says what is wrong.
fn exact<const L: usize>(flag: &str, values: Option<&[f64]>, ne: usize) -> Result<SVector<f64, L>> {
    let Some(values) = values else {
        return Ok(SVector::zeros());
    };
    if values.len() != L {
        bail!(
            "{flag} needs {L} values with --elements {ne}, got {}",
            values.len()
        );
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        bail!("{flag} value {} is not finite", i + 1);
    }
    Ok(SVector::from_column_slice(values))
}

fn report<const NE: usize, const D: usize, const N: usize>(
    args: &ModelArgs,
    params: &ArmParams,
    origin: &str,
) -> Result<()> {
    let arm = FlexArm::<NE, D, N>::new(*params).context("arm parameters")?;
    let qr: Vector3<f64> = exact::<3>("--q", Some(&args.q), NE)?;
    let qf: SVector<f64, N> = exact("--qf", args.qf.as_deref(), NE)?;
    let qd: SVector<f64, D> = exact("--qd", args.qd.as_deref(), NE)?;
    let mut q = SVector::<f64, D>::zeros();
    q.fixed_rows_mut::<3>(0).copy_from(&qr);
    q.fixed_rows_mut::<N>(3).copy_from(&qf);

    let dy = arm.dynamics(&q, &qd);
    let k = arm.stiffness_matrix();
    let tip = arm.tip_position(&q);
    let jac = arm.rigid_jacobian(&qr);
    let freqs = arm
        .natural_frequencies(&q)
        .context("M_ff is not positive definite at this state")?;

    if args.json {
        let out = json!({
            "elements_per_link": NE,
            "n": 3,
            "N": N,
            "q": q.as_slice(),
            "qd": qd.as_slice(),
            "M": rows(&dy.mass),
            "h": dy.coriolis.as_slice(),
            "c": dy.gravity.as_slice(),
            "K": rows(&k),
            "tip_position": tip.as_slice(),
            "tip_velocity": arm.tip_velocity(&q, &qd).as_slice(),
            "rigid_jacobian": rows(&jac),
            "frequencies_rad_s": freqs.as_slice(),
            "units": "SI (m, kg, s, rad)",
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "3R flexible elbow arm of {origin}, hub 3 {}, NE = {NE} elements per link ({D} coordinates)",
        flexloop::arm::Hub3Choice::from(params.hub3)
    );
    println!("q_r = [{:.6}, {:.6}, {:.6}] rad", qr[0], qr[1], qr[2]);
    println!(
        "tip position    = [{:.6}, {:.6}, {:.6}] m",
        tip[0], tip[1], tip[2]
    );
    println!(
        "joint block M_rr diagonal = [{:.6}, {:.6}, {:.6}] kg m^2",
        dy.mass[(0, 0)],
        dy.mass[(1, 1)],
        dy.mass[(2, 2)]
    );
    println!(
        "gravity c_r     = [{:.6}, {:.6}, {:.6}] N m",
        dy.gravity[0], dy.gravity[1], dy.gravity[2]
    );
    println!(
        "Coriolis h_r    = [{:.6}, {:.6}, {:.6}] N m",
        dy.coriolis[0], dy.coriolis[1], dy.coriolis[2]
    );
    let shown = N.min(6);
    let list: Vec<String> = freqs
        .iter()
        .take(shown)
        .map(|w| format!("{w:.3}"))
        .collect();
    println!(
        "lowest {shown} natural frequencies: {} rad/s",
        list.join(", ")
    );
    println!("(--json prints every matrix)");
    Ok(())
}
