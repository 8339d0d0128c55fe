//! `flexloop analyze`: the paper's section 3.1 (`flexloop::analysis`) at
//! one pair of model scales, as text or JSON.

use crate::cli::parse_elements;
use anyhow::Result;
use clap::Args;

/// `flexloop analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// Scale of every mass and inertia in the computed model.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub mass_scale: f64,
    /// Scale of the stiffness in the computed model (> 1: over-estimated,
    /// as finite elements do).
    #[arg(long, default_value_t = 1.25, allow_negative_numbers = true)]
    pub stiffness_scale: f64,
    /// Elements per flexible link.
    #[arg(long, default_value_t = 2, value_parser = parse_elements, allow_negative_numbers = true)]
    pub elements: usize,
    /// Points along the trajectory.
    #[arg(long, default_value_t = 201, allow_negative_numbers = true)]
    pub samples: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &AnalyzeArgs) -> Result<()> {
    flexloop::analysis::check_inputs(
        args.mass_scale,
        args.stiffness_scale,
        args.elements,
        args.samples,
    )?;
    let a = flexloop::analysis::section_3_1(
        args.mass_scale,
        args.stiffness_scale,
        args.elements,
        args.samples,
    )?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&a)?);
        return Ok(());
    }
    println!(
        "Closed-loop frequency matrix W - H dW along the helix (paper section 3.1), NE = {}, computed model: mass x{}, stiffness x{}",
        a.elements_per_link, args.mass_scale, args.stiffness_scale
    );
    println!(
        "smallest eigenvalue (real part): {:.6e} rad^2/s^2 at t = {:.3} s (lambda_min(W) there: {:.6e}, i.e. {:.3} rad/s)",
        a.min_lambda_closed_loop,
        a.at_t_s,
        a.lambda_min_w_there,
        a.lambda_min_w_there.max(0.0).sqrt()
    );
    if a.positive_definite_along_path {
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
