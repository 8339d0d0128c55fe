//! `flexloop fingerprint`: the paper's section 5.1 numbers for an arm.

use crate::cli::{ArmSource, FingerprintArgs};
use anyhow::Result;
use flexloop::fingerprint::Fingerprint;
use flexloop::scenario::Scenario;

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
