//! `flexloop analyze`: the paper's section 3.1 (`flexloop::analysis`) at
//! one pair of model scales, as text or JSON.

use crate::cli::AnalyzeArgs;
use anyhow::Result;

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
