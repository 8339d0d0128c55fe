//! `flexloop modes`: natural frequencies per mesh size, side by side.

use crate::cli::{ArmSource, parse_elements};
use crate::cmd_fingerprint::scenario_of;
use anyhow::{Context, Result, bail};
use clap::Args;
use core::f64::consts::PI;
use flexloop_control::{Helix, HelixConfig};
use flexloop_model::with_mesh;
use flexloop_model::{ArmParams, FlexArm, RigidArm};
use nalgebra::{SVector, Vector3};
use serde_json::json;

/// The start of a helix (the paper's by default), elbow up.
fn helix_start(arm: &ArmParams, cfg: HelixConfig) -> Result<Vector3<f64>> {
    let rigid = RigidArm::from_params(arm);
    let helix = Helix::new(cfg, rigid)?;
    helix
        .at(0.0)
        .map(|r| r.q)
        .context("the helix start has no inverse kinematics")
}

fn frequencies<const NE: usize, const D: usize, const N: usize>(
    params: &ArmParams,
    qr: &Vector3<f64>,
) -> Result<Vec<f64>> {
    let arm = FlexArm::<NE, D, N>::new(*params)?;
    let mut q = SVector::<f64, D>::zeros();
    q.fixed_rows_mut::<3>(0).copy_from(qr);
    let w = arm
        .natural_frequencies(&q)
        .context("M_ff is not positive definite")?;
    Ok(w.iter().copied().collect())
}

/// `flexloop modes`.
#[derive(Debug, Args)]
pub struct ModesArgs {
    /// Joint angles q1,q2,q3 in radians (default: the start of the paper's
    /// helix, elbow up).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub q: Option<Vec<f64>>,
    /// Mesh sizes to compare (each one of 1, 2, 4, 8).
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,8", value_parser = parse_elements, allow_hyphen_values = true)]
    pub elements: Vec<usize>,
    /// How many of the lowest modes to list.
    #[arg(long, default_value_t = 8, allow_negative_numbers = true)]
    pub count: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// The arm (and helix start) of a case or scenario (default: Table 1,
    /// hub 3 coupled, the paper's helix).
    #[command(flatten)]
    pub source: ArmSource,
}

pub fn run(args: &ModesArgs) -> Result<()> {
    // The design notes' arm and the paper's helix unless a case or
    // scenario names them.
    let (arm, helix) = match scenario_of(&args.source)? {
        Some(s) => (s.arms()?.0, s.to_config()?.controller.trajectory),
        None => (ArmParams::table1(), HelixConfig::paper()),
    };
    let qr = match &args.q {
        None => helix_start(&arm, helix)?,
        Some(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => {
            Vector3::new(v[0], v[1], v[2])
        }
        Some(v) => bail!(
            "--q needs 3 finite joint angles in radians, got {}",
            v.len()
        ),
    };
    if args.count == 0 {
        bail!("--count must be at least 1");
    }
    let mut columns = Vec::new();
    for &ne in &args.elements {
        columns.push((ne, with_mesh!(ne, frequencies(&arm, &qr))?));
    }
    if args.json {
        let out = json!({
            "q": qr.as_slice(),
            "frequencies_rad_s": columns
                .iter()
                .map(|(ne, w)| json!({"elements_per_link": ne, "values": w}))
                .collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "Natural frequencies of the arm with joints held (hub 3 {}), q_r = [{:.4}, {:.4}, {:.4}] rad",
        flexloop::arm::Hub3Choice::from(arm.hub3),
        qr[0],
        qr[1],
        qr[2]
    );
    println!(
        "(eigenvalues of M_ff^-1 K, paper eq. 10; FE values fall towards the exact ones as NE grows)"
    );
    let mut header = format!("{:>5}", "mode");
    for (ne, _) in &columns {
        header += &format!(" | {:>10} {:>9}", format!("NE={ne} rad/s"), "Hz");
    }
    println!("{header}");
    println!("{}", "-".repeat(header.len()));
    for i in 0..args.count {
        let mut line = format!("{:>5}", i + 1);
        let mut any = false;
        for (_, w) in &columns {
            match w.get(i) {
                Some(w) => {
                    any = true;
                    line += &format!(" | {:>12.3} {:>9.3}", w, w / (2.0 * PI));
                }
                None => line += &format!(" | {:>12} {:>9}", "-", "-"),
            }
        }
        if !any {
            break;
        }
        println!("{line}");
    }
    Ok(())
}
