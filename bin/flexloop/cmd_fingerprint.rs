//! `flexloop fingerprint`: the paper's section 5.1 numbers for an arm.

use crate::cli::{ArmSource, parse_elements};
use anyhow::Result;
use clap::Args;
use flexloop::fingerprint::Fingerprint;
use flexloop::scenario::Scenario;

/// `flexloop fingerprint`.
#[derive(Debug, Args)]
pub struct FingerprintArgs {
    /// The arm and helix (default: the default case).
    #[command(flatten)]
    pub source: ArmSource,
    /// Elements per link (default: the scenario's computed model's).
    #[arg(long, value_parser = parse_elements)]
    pub elements: Option<usize>,
    /// Intervals of the path at which M(q) is evaluated.
    #[arg(long, default_value_t = 200)]
    pub samples: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The scenario a model tool names, or none (the tool's own default).
pub fn scenario_of(source: &ArmSource) -> Result<Option<Scenario>> {
    match (&source.case, &source.scenario) {
        (None, None) => Ok(None),
        (case, file) => Scenario::choose(case.as_deref(), file.as_deref()).map(Some),
    }
}

pub fn run(args: &FingerprintArgs) -> Result<()> {
    let s = Scenario::choose(args.source.case.as_deref(), args.source.scenario.as_deref())
        .map_err(flexloop::BadInput::wrap)?;
    if args.samples == 0 {
        return Err(flexloop::BadInput::wrap(anyhow::anyhow!(
            "--samples must be at least 1"
        )));
    }
    let f = Fingerprint::of_scenario(&s, args.elements, args.samples)
        .map_err(flexloop::BadInput::wrap)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&f)?);
        return Ok(());
    }
    println!("{}: {}", s.name, s.description);
    print!("{}", f.to_text());
    Ok(())
}
