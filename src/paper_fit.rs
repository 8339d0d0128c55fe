//! Which arm did the paper simulate? The paper's three cases on a grid of
//! arms (hub inertias from Table 1's down to zero, both hub-3 forms, NE =
//! 1, 2, 4, the law continuous or sampled at 1 kHz), each with its
//! fingerprint and its distance from the paper's Table 2
//! ([`Distance`]). `examples/paper_fit.rs` runs the grid and writes the
//! tables of docs/results.md and docs/paper-fit.md.
//!
//! ```
//! use flexloop::paper_fit::Variant;
//! use flexloop_model::Hub3;
//! let v = Variant {
//!     hub_scale: 1e-4,
//!     hub3: Hub3::JointRate,
//!     elements: 2,
//!     continuous: true,
//!     paper_gains: true,
//! };
//! let s = v.scenario("paper-case1").unwrap();
//! assert_eq!(s.arm.hub_inertia, Some([0.4e-4, 3.275e-4, 3.275e-4]));
//! assert_eq!(s.plant.control.name(), "continuous");
//! assert_eq!(s.gains.gv_tip, [40.0, 40.0, 80.0]);
//! ```

use crate::arm::Hub3Choice;
use crate::fingerprint::Fingerprint;
use crate::results::TrackingErrors;
use crate::scenario::{ControlChoice, GainsSection, IntegratorChoice, Scenario};
use crate::sim::{Start, simulate_from};
use crate::table2::{CASES, Distance};
use anyhow::{Result, anyhow};
use flexloop_control::Helix;
use flexloop_model::{ArmParams, Hub3, RigidArm};
use serde::Serialize;
use std::time::Instant;

/// One arm and way of running it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Variant {
    /// The hub inertias as a multiple of Table 1's (0 allowed).
    pub hub_scale: f64,
    /// Hub 3's form.
    #[serde(serialize_with = "hub3_str")]
    pub hub3: Hub3,
    /// Elements per link, plant and computed model alike.
    pub elements: usize,
    /// The law at every RK4 stage (as the paper's continuous-time
    /// integration) rather than sampled at 1 kHz and held.
    pub continuous: bool,
    /// Stage II's Ĝ_v as the paper prints it, (40, 40, 80) N s/m, instead
    /// of the presets' (300, 300, 600), tuned for Table 1's hubs.
    pub paper_gains: bool,
}

fn hub3_str<S: serde::Serializer>(h: &Hub3, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(Hub3Choice::from(*h).name())
}

/// The grid of docs/results.md: hub scales 1 (Table 1), 0.1, 0.01, 1e-3,
/// 1e-4 (kg cm² read as kg m²) and 0 (at NE = 4 without 0.1 and 1e-3),
/// both hub-3 forms, NE = 1, 2, 4, continuous and sampled; stage II's Ĝ_v the paper's or the
/// presets'.
pub fn grid(paper_gains: bool) -> Vec<Variant> {
    let mut v = Vec::new();
    for elements in [1, 2, 4] {
        for hub3 in [Hub3::JointRate, Hub3::Coupled] {
            for hub_scale in [1.0, 0.1, 0.01, 1e-3, 1e-4, 0.0] {
                // NE = 4 costs 10x NE = 2: the steps between are left to
                // NE = 1 and 2.
                if elements == 4 && [0.1, 1e-3].contains(&hub_scale) {
                    continue;
                }
                for continuous in [true, false] {
                    v.push(Variant {
                        hub_scale,
                        hub3,
                        elements,
                        continuous,
                        paper_gains,
                    });
                }
            }
        }
    }
    v
}

/// A probe of what the best arm leaves unexplained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Probe {
    /// The variant as it is.
    None,
    /// The plant starts with straight links instead of their static
    /// deflection.
    Undeformed,
    /// The computed model has no gravity (`[controller.arm] gravity = 0`):
    /// no gravity compensation in stage I (eq. 12's c) nor in stage II.
    NoGravityCompensation,
    /// No gravity at all, plant and model.
    NoGravity,
    /// RK4 with 4x the substeps (is a divergence the integrator's?).
    FinerIntegration,
}

impl Variant {
    /// The arm's hub inertias.
    pub fn hub_inertia(&self) -> [f64; 3] {
        ArmParams::table1().hub_inertia.map(|h| h * self.hub_scale)
    }

    /// Short label: "hubs x0.0001, joint-rate, NE = 2, continuous, paper
    /// G^_v".
    pub fn label(&self) -> String {
        format!(
            "hubs x{}, {}, NE = {}, {}, {} G^_v",
            self.hub_scale,
            Hub3Choice::from(self.hub3),
            self.elements,
            if self.continuous {
                "continuous"
            } else {
                "sampled"
            },
            if self.paper_gains {
                "paper"
            } else {
                "presets'"
            }
        )
    }

    /// The built-in `case` (a paper case) on this arm, integrated by RK4
    /// (the coupled hub 3 needs it; the same for both forms keeps them
    /// comparable).
    pub fn scenario(&self, case: &str) -> Result<Scenario> {
        let mut s = Scenario::preset(case)?;
        s.elements = self.elements;
        s.plant.elements = None;
        s.controller.elements = None;
        s.plant.integrator = IntegratorChoice::Rk4;
        s.plant.control = if self.continuous {
            ControlChoice::Continuous
        } else {
            ControlChoice::Sampled
        };
        s.arm.hub_inertia = Some(self.hub_inertia());
        s.arm.hub3 = Some(self.hub3.into());
        if self.paper_gains {
            s.gains.gv_tip = GainsSection::default().gv_tip;
        }
        Ok(s)
    }

    /// The fingerprint of this arm at its mesh.
    pub fn fingerprint(&self, samples: usize) -> Result<Fingerprint> {
        let s = self.scenario(CASES[0])?;
        let (arm, _) = s.arms()?;
        let cfg = s.to_config()?;
        let helix = Helix::new(cfg.controller.trajectory, RigidArm::from_params(&arm))?;
        Fingerprint::of(&arm, &helix, self.elements, samples)
    }
}

/// What one case's run gave.
#[derive(Debug, Clone, Serialize)]
pub enum Outcome {
    /// It ran the whole 3 s.
    Ran(TrackingErrors),
    /// The plant's integration failed (the message says when).
    Diverged(String),
}

/// One variant's three cases.
#[derive(Debug, Clone, Serialize)]
pub struct VariantResult {
    /// The arm and mode.
    pub variant: Variant,
    /// The probe applied.
    pub probe: Probe,
    /// Its fingerprint (at its NE).
    pub fingerprint: Fingerprint,
    /// Cases 1, 2, 3.
    pub cases: [Outcome; 3],
    /// Distance from the paper's Table 2, if all three ran.
    pub distance: Option<Distance>,
    /// Wall time of the three runs, s.
    pub wall_s: f64,
}

impl VariantResult {
    /// The three cases' errors, if all ran.
    pub fn errors(&self) -> Option<[TrackingErrors; 3]> {
        match &self.cases {
            [Outcome::Ran(a), Outcome::Ran(b), Outcome::Ran(c)] => Some([*a, *b, *c]),
            _ => None,
        }
    }
}

/// Runs the paper's three cases on `v` with `probe` applied.
pub fn run(v: &Variant, probe: Probe) -> Result<VariantResult> {
    let fingerprint = v.fingerprint(100)?;
    let started = Instant::now();
    let cases = CASES.map(|case| run_case(v, probe, case));
    let mut cases_out = Vec::new();
    for c in cases {
        cases_out.push(c?);
    }
    let cases: [Outcome; 3] = cases_out
        .try_into()
        .map_err(|_| anyhow!("three cases expected"))?;
    let mut r = VariantResult {
        variant: *v,
        probe,
        fingerprint,
        cases,
        distance: None,
        wall_s: started.elapsed().as_secs_f64(),
    };
    r.distance = r.errors().map(|e| Distance::of(&e));
    Ok(r)
}

fn run_case(v: &Variant, probe: Probe, case: &str) -> Result<Outcome> {
    let mut s = v.scenario(case)?;
    match probe {
        Probe::NoGravityCompensation => s.controller.arm.gravity = Some(0.0),
        Probe::NoGravity => s.arm.gravity = Some(0.0),
        _ => {}
    }
    let mut cfg = s.to_config()?;
    if probe == Probe::FinerIntegration {
        // The substeps the plant would choose, times 4.
        let base = crate::sim::simulate_from(
            &crate::scenario::Scenario {
                duration_s: 0.001,
                ..s.clone()
            }
            .to_config()?,
            Start::StaticDeflection,
            &mut |_| {},
        )?
        .stats
        .substeps;
        cfg.substeps = Some(4 * base);
    }
    let start = if probe == Probe::Undeformed {
        Start::Undeformed
    } else {
        Start::StaticDeflection
    };
    Ok(match simulate_from(&cfg, start, &mut |_| {}) {
        Ok(out) => Outcome::Ran(TrackingErrors::of(&out.samples)),
        Err(e) => Outcome::Diverged(format!("{e:#}")),
    })
}
