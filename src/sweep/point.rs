//! One point of a sweep: the base scenario with the computed model's mass
//! and stiffness scaled and the compensator switched, simulated offline
//! (the code of `flexloop sim`) and analysed (paper section 3.1, the code
//! of `flexloop analyze`).

use crate::analysis::section_3_1_of;
use crate::scenario::Scenario;
use crate::sim::{Stop, StopCause, simulate_watched};
use anyhow::{Context, Result};
use flexloop_node::PeriodRecord;
use serde::{Deserialize, Serialize};

/// A run ends, diverged, when any flexible displacement (v or w at any
/// node, m) exceeds this: half a link length (Table 1's links are 1 m),
/// far past where the linear beam model means anything.
pub const DEFLECTION_LIMIT_M: f64 = 0.5;

/// Points along the helix for the section 3.1 analysis (`flexloop
/// analyze`'s default).
pub const ANALYSIS_SAMPLES: usize = 201;

/// Where in the grid: the computed model's scales (relative to the true
/// arm, as `controller.mass_scale` and `controller.stiffness_scale` of a
/// scenario) and the compensator switch (`robust.enabled`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Scale of every mass and inertia in the computed model.
    pub mass_scale: f64,
    /// Scale of both EI in the computed model.
    pub stiffness_scale: f64,
    /// Whether the robust compensator is on.
    pub compensator: bool,
}

/// What one point gave: one row of `points.csv`, one column per field in
/// this order, and one key per field in a Python dict.
///
/// Errors are measured minus desired. "Diverged" means the run was ended
/// early: a state that is not finite, a flexible displacement beyond
/// [`DEFLECTION_LIMIT_M`], or a plant step refused (its integration
/// diverged, or a torque was not finite). A run that did not diverge is
/// *bounded* (over its duration).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// The point's mass scale.
    pub mass_scale: f64,
    /// The point's stiffness scale.
    pub stiffness_scale: f64,
    /// The point's compensator switch.
    pub compensator: bool,
    /// Largest tip position error |z_n - z_n^d| (Euclidean, m) over the
    /// run (of a diverged run: over the samples before the divergence).
    pub peak_tip_error_m: f64,
    /// That error at the run's last sample (before the divergence), m.
    pub final_tip_error_m: f64,
    /// Largest joint position error |q_i - q_i^d| over joints and samples
    /// (before the divergence), deg.
    pub peak_joint_error_deg: f64,
    /// Largest flexible displacement |v| or |w| over nodes and samples
    /// (before the divergence), m.
    pub peak_deflection_m: f64,
    /// The run was ended early (see above).
    pub diverged: bool,
    /// Time of the last sample of a diverged run, s (empty in the CSV,
    /// `None` in Python, when it did not diverge).
    pub diverged_at_s: Option<f64>,
    /// Time simulated: the last sample's time plus one period, s.
    pub simulated_s: f64,
    /// Largest Phi (eq. 19) the compensator used, rad/s^2 (0 without).
    pub phi_max_rad_s2: f64,
    /// Smallest real part of the eigenvalues of W - H dW along the helix
    /// (section 3.1), rad^2/s^2.
    pub analysis_min_eigenvalue: f64,
    /// Where along the helix it is, s.
    pub analysis_at_s: f64,
    /// W - H dW positive definite along the whole path: the analysis'
    /// necessary condition for a bounded flexible response (without a
    /// compensator) holds.
    pub analysis_positive: bool,
}

/// The CSV columns of [`PointResult`], in order.
pub const COLUMNS: [&str; 14] = [
    "mass_scale",
    "stiffness_scale",
    "compensator",
    "peak_tip_error_m",
    "final_tip_error_m",
    "peak_joint_error_deg",
    "peak_deflection_m",
    "diverged",
    "diverged_at_s",
    "simulated_s",
    "phi_max_rad_s2",
    "analysis_min_eigenvalue",
    "analysis_at_s",
    "analysis_positive",
];

impl Point {
    /// `base` with this point's scales and compensator switch; everything
    /// else (mesh, rate, duration, gains, the compensator's constants) is
    /// the base's.
    pub fn scenario(&self, base: &Scenario) -> Scenario {
        let mut s = base.clone();
        s.controller.mass_scale = self.mass_scale;
        s.controller.stiffness_scale = self.stiffness_scale;
        s.robust.enabled = self.compensator;
        s
    }
}

impl PointResult {
    /// The point this is the result of.
    pub fn point(&self) -> Point {
        Point {
            mass_scale: self.mass_scale,
            stiffness_scale: self.stiffness_scale,
            compensator: self.compensator,
        }
    }
}

/// |tip - tip_des| of one sample (Euclidean, m): the tip error of
/// [`PointResult`], computed the same way from a trajectory.csv row.
pub fn tip_error_m(s: &PeriodRecord) -> f64 {
    let d = [
        s.tip[0] - s.tip_des[0],
        s.tip[1] - s.tip_des[1],
        s.tip[2] - s.tip_des[2],
    ];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// Largest |v| or |w| over the nodes of one sample (the flexible
/// coordinates come four per node: v, v', w, w').
fn deflection_m(s: &PeriodRecord) -> f64 {
    s.qf[..s.n_flex()]
        .chunks(4)
        .flat_map(|node| [node[0].abs(), node[2].abs()])
        .fold(0.0, f64::max)
}

fn finite(s: &PeriodRecord) -> bool {
    let all = |v: &[f64]| v.iter().all(|x| x.is_finite());
    all(&s.q)
        && all(&s.qd)
        && all(&s.tip)
        && all(&s.tip_vel)
        && all(&s.torque)
        && all(&s.qf[..s.n_flex()])
        && all(&s.qfd[..s.n_flex()])
}

/// Runs one point: `base` at the point's scales and switch, simulated
/// offline to its end or to divergence, and the section 3.1 analysis of
/// the same computed model on the controller's mesh (along the base's
/// helix, for the base's arm).
///
/// A run that is not diverged is `flexloop sim`'s run of
/// [`Point::scenario`], bit for bit.
///
/// ```no_run
/// # fn main() -> anyhow::Result<()> {
/// use flexloop::scenario::Scenario;
/// use flexloop::sweep::{Point, run_point};
/// let base = Scenario::preset("paper-case3")?;
/// let p = Point { mass_scale: 0.3, stiffness_scale: 1.0, compensator: false };
/// let r = run_point(&base, &p)?;
/// println!("peak tip error {} m, diverged: {}, analysis positive: {}",
///     r.peak_tip_error_m, r.diverged, r.analysis_positive);
/// # Ok(())
/// # }
/// ```
///
/// # Errors
/// If the point's scenario does not build (a scale that is not finite and
/// positive, a model the controller refuses) or the analysis fails;
/// divergence is a result, not an error.
pub fn run_point(base: &Scenario, point: &Point) -> Result<PointResult> {
    let cfg = point.scenario(base).to_config().with_context(|| {
        format!(
            "the scenario at mass x{}, stiffness x{}",
            point.mass_scale, point.stiffness_scale
        )
    })?;
    let (out, stop) = simulate_watched(&cfg, &mut |_| {}, &mut |s| {
        !finite(s) || deflection_m(s) > DEFLECTION_LIMIT_M
    })?;
    // Every early end is a divergence: the watcher's (non-finite,
    // deflection) and the plant's (integration failed, torque not finite).
    let stopped_at = stop.map(|Stop { t_s, cause: _ }: Stop| t_s);
    // The errors are those before divergence: a sample the watcher
    // stopped at (non-finite, or past the deflection limit, often by
    // orders of magnitude within one period) is left out.
    let samples = match stop {
        Some(Stop {
            cause: StopCause::Watcher,
            ..
        }) => &out.samples[..out.samples.len() - 1],
        _ => &out.samples[..],
    };
    let peak_tip = samples.iter().map(tip_error_m).fold(0.0, f64::max);
    let final_tip = samples.last().map_or(0.0, tip_error_m);
    let peak_joint = samples
        .iter()
        .flat_map(|s| (0..3).map(|i| (s.q[i] - s.q_des[i]).abs()))
        .fold(0.0, f64::max)
        .to_degrees();
    let peak_deflection = samples.iter().map(deflection_m).fold(0.0, f64::max);
    let simulated_s = out.samples.last().map_or(0.0, |s| s.t + cfg.period);
    let a = section_3_1_of(
        &cfg,
        point.mass_scale,
        point.stiffness_scale,
        cfg.controller_elements,
        ANALYSIS_SAMPLES,
    )?;
    Ok(PointResult {
        mass_scale: point.mass_scale,
        stiffness_scale: point.stiffness_scale,
        compensator: point.compensator,
        peak_tip_error_m: peak_tip,
        final_tip_error_m: final_tip,
        peak_joint_error_deg: peak_joint,
        peak_deflection_m: peak_deflection,
        diverged: stopped_at.is_some(),
        diverged_at_s: stopped_at,
        simulated_s,
        phi_max_rad_s2: out.stats.phi_max,
        analysis_min_eigenvalue: a.min_lambda_closed_loop,
        analysis_at_s: a.at_t_s,
        analysis_positive: a.positive_definite_along_path,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::simulate;

    fn short(name: &str) -> Scenario {
        let mut s = Scenario::preset(name).unwrap();
        s.duration_s = 0.3;
        s
    }

    #[test]
    fn a_bounded_point_is_the_simulation_of_its_scenario() {
        let base = short("paper-case3");
        let p = Point {
            mass_scale: 0.75,
            stiffness_scale: 1.0,
            compensator: false,
        };
        let r = run_point(&base, &p).unwrap();
        // The point is paper case 2 on the base's settings.
        let mut case2 = short("paper-case2");
        case2.name = base.name.clone();
        case2.description = base.description.clone();
        assert_eq!(p.scenario(&base), case2);
        let out = simulate(&case2.to_config().unwrap(), &mut |_| {}).unwrap();
        let peak = out.samples.iter().map(tip_error_m).fold(0.0, f64::max);
        assert_eq!(r.peak_tip_error_m.to_bits(), peak.to_bits());
        assert!(!r.diverged && r.diverged_at_s.is_none());
        assert!((r.simulated_s - 0.3).abs() < 1e-12, "{}", r.simulated_s);
        let a = crate::analysis::section_3_1(0.75, 1.0, 2, ANALYSIS_SAMPLES).unwrap();
        assert_eq!(r.analysis_min_eigenvalue, a.min_lambda_closed_loop);
        assert_eq!(r.analysis_positive, a.positive_definite_along_path);
        assert_eq!(r.phi_max_rad_s2, 0.0);
        assert!(r.peak_tip_error_m > 0.0 && r.peak_deflection_m > 0.0);
    }

    #[test]
    fn divergence_ends_the_run_and_is_a_result() {
        // Stage II's measured tip velocity destabilises this arm
        // (docs/control.md): switched on from the start, it diverges.
        let mut base = short("paper-case1");
        base.duration_s = 3.0;
        base.controller.switch_time_s = Some(0.0);
        base.controller.tip_velocity = crate::scenario::TipVelocityChoice::Measured;
        let p = Point {
            mass_scale: 1.0,
            stiffness_scale: 1.0,
            compensator: false,
        };
        let r = run_point(&base, &p).unwrap();
        assert!(r.diverged, "{r:?}");
        let at = r.diverged_at_s.unwrap();
        assert!(at < 3.0 && r.simulated_s < 3.0, "{r:?}");
        // The errors are those before the divergence.
        assert!(r.peak_tip_error_m.is_finite() && r.final_tip_error_m.is_finite());
        assert!(r.peak_deflection_m <= DEFLECTION_LIMIT_M, "{r:?}");
    }

    #[test]
    fn a_point_whose_model_does_not_build_is_an_error() {
        let p = Point {
            mass_scale: -1.0,
            stiffness_scale: 1.0,
            compensator: true,
        };
        let e = run_point(&short("paper-case3"), &p).unwrap_err();
        assert!(format!("{e:#}").contains("mass_scale"), "{e:#}");
    }

    #[test]
    fn columns_are_the_fields_in_order() {
        let r = PointResult {
            mass_scale: 1.0,
            stiffness_scale: 1.0,
            compensator: false,
            peak_tip_error_m: 0.0,
            final_tip_error_m: 0.0,
            peak_joint_error_deg: 0.0,
            peak_deflection_m: 0.0,
            diverged: false,
            diverged_at_s: None,
            simulated_s: 0.0,
            phi_max_rad_s2: 0.0,
            analysis_min_eigenvalue: 0.0,
            analysis_at_s: 0.0,
            analysis_positive: true,
        };
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(r).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), COLUMNS.join(","));
    }
}
