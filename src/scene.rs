//! The arm's geometry for the recorder's 3D scene ([`flexloop_recorder::scene`]),
//! made from what the plant announced at its start: its whole scenario,
//! from which come its arm, its mesh and the desired helix. The links are
//! drawn with the plant's own kinematics ([`FlexArm::point_position`]), so
//! the drawn tip is the plant's tip.
//!
//! ```
//! let scenario = flexloop::scenario::Scenario::preset("paper-case1")?;
//! let config = serde_json::json!({ "scenario": scenario });
//! let geometry = flexloop::scene::geometry(&config)?;
//! let helix = geometry.desired_path();
//! assert_eq!(helix.len(), flexloop::scene::DESIRED_POINTS + 1);
//! # Ok::<(), anyhow::Error>(())
//! ```

use crate::scenario::Scenario;
use anyhow::{Context, Result, anyhow};
use flexloop_control::Helix;
use flexloop_model::{FlexArm, FlexLink};
use flexloop_msgs::PeriodRecord;
use flexloop_recorder::{ArmGeometry, ArmShape};
use nalgebra::SVector;

/// Segments each flexible link is drawn with.
pub const LINK_SEGMENTS: usize = 12;

/// Segments of the drawn desired path (the helix, start to end).
pub const DESIRED_POINTS: usize = 400;

/// How many times the exaggerated line magnifies the links' deflection:
/// millimetres on metre-long links become visible.
pub const EXAGGERATION: f64 = 20.0;

/// The [`ArmGeometry`] of the plant whose configuration (the JSON it
/// announces, with its `scenario`) is `config`: the
/// [`flexloop_recorder::GeometryFactory`] `flexloop run`'s recorder uses.
///
/// # Errors
/// The configuration has no scenario, or one that does not build (an
/// announcement from another version).
pub fn geometry(config: &serde_json::Value) -> Result<Box<dyn ArmGeometry>> {
    let scenario = config
        .get("scenario")
        .ok_or_else(|| anyhow!("the plant did not announce its scenario"))?;
    let scenario: Scenario = serde_json::from_value(scenario.clone())
        .context("the plant's announced scenario does not read")?;
    let cfg = scenario.to_config()?;
    let path = cfg.controller.trajectory;
    flexloop_model::with_mesh!(cfg.plant_elements, built(cfg.plant, path))
}

fn built<const NE: usize, const D: usize, const N: usize>(
    params: flexloop_model::ArmParams,
    path: flexloop_control::HelixConfig,
) -> Result<Box<dyn ArmGeometry>> {
    let arm = FlexArm::<NE, D, N>::new(params).context("the plant's arm")?;
    let helix = Helix::new(path, *arm.rigid()).context("the desired helix")?;
    Ok(Box::new(Geometry { arm, helix }))
}

/// A plant's arm and its desired helix.
struct Geometry<const NE: usize, const D: usize, const N: usize> {
    arm: FlexArm<NE, D, N>,
    helix: Helix,
}

impl<const NE: usize, const D: usize, const N: usize> Geometry<NE, D, N> {
    /// The generalized coordinates of a record: joints, then the flexible
    /// coordinates (a record of another mesh draws the arm undeformed).
    fn coordinates(r: &PeriodRecord) -> SVector<f64, D> {
        let mut q = SVector::<f64, D>::zeros();
        q.fixed_rows_mut::<3>(0).copy_from_slice(&r.q);
        if r.n_flex as usize == N && N <= r.qf.len() {
            q.fixed_rows_mut::<N>(3).copy_from_slice(&r.qf[..N]);
        }
        q
    }
}

impl<const NE: usize, const D: usize, const N: usize> ArmGeometry for Geometry<NE, D, N> {
    fn shape(&self, r: &PeriodRecord) -> ArmShape {
        let q = Self::coordinates(r);
        let mut rigid = q;
        rigid.fixed_rows_mut::<N>(3).fill(0.0);
        let lengths = self.arm.params().lengths;
        let base = [0.0; 3];
        let shoulder = [0.0, 0.0, lengths[0]];
        let mut centreline = vec![base, shoulder];
        let mut exaggerated = vec![base, shoulder];
        for (link, length) in [(FlexLink::Link2, lengths[1]), (FlexLink::Link3, lengths[2])] {
            for i in 0..=LINK_SEGMENTS {
                let x = length * i as f64 / LINK_SEGMENTS as f64;
                let p = self.arm.point_position(&q, link, x);
                let p0 = self.arm.point_position(&rigid, link, x);
                centreline.push(p.into());
                exaggerated.push((p0 + (p - p0) * EXAGGERATION).into());
            }
        }
        let elbow = self.arm.link_frame(&q, FlexLink::Link3).0;
        ArmShape {
            tip: self.arm.tip_position(&q).into(),
            centreline,
            exaggerated,
            exaggeration: EXAGGERATION,
            joints: [base, shoulder, elbow.into()],
        }
    }

    fn desired_path(&self) -> Vec<[f64; 3]> {
        let duration = self.helix.config().duration;
        (0..=DESIRED_POINTS)
            .filter_map(|i| {
                let t = duration * i as f64 / DESIRED_POINTS as f64;
                self.helix.at(t).map(|r| r.tip.into())
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::PRESETS;

    #[test]
    fn every_preset_reads_back_from_its_announcement() {
        for (name, ..) in PRESETS {
            let s = Scenario::preset(name).unwrap();
            let json = serde_json::to_value(&s).unwrap();
            let back: Scenario = serde_json::from_value(json).unwrap();
            assert_eq!(back, s, "{name}");
            assert!(
                geometry(&serde_json::json!({ "scenario": s })).is_ok(),
                "{name}"
            );
        }
    }

    /// Undeformed, the arm is the rigid arm: both lines are one, and the
    /// tip is where the rigid kinematics put it. Deformed, the exaggerated
    /// line is the deflection times [`EXAGGERATION`] away from the rigid
    /// arm.
    #[test]
    fn the_drawn_arm_is_the_rigid_arm_undeformed_and_magnified_when_bent() {
        let s = Scenario::preset("paper-case1").unwrap();
        let g = geometry(&serde_json::json!({ "scenario": s })).unwrap();
        let q = [0.3, -0.4, 1.1];
        let mut r = PeriodRecord {
            q,
            n_flex: 16,
            ..PeriodRecord::default()
        };
        let straight = g.shape(&r);
        assert_eq!(straight.exaggerated, straight.centreline);
        let arm = FlexArm::<2, 19, 16>::new(s.to_config().unwrap().plant).unwrap();
        let rigid_tip = arm.rigid().tip_position(&nalgebra::Vector3::from(q));
        let tip = nalgebra::Vector3::from(straight.tip);
        assert!(
            (tip - rigid_tip).norm() < 1e-12,
            "{tip} against {rigid_tip}"
        );
        // A bent arm: link 2's tip node deflected by 1 mm (v).
        r.qf[4] = 1e-3;
        let bent = g.shape(&r);
        let end2 = 2 + LINK_SEGMENTS;
        let off = |line: &[[f64; 3]]| {
            nalgebra::Vector3::from(line[end2]) - nalgebra::Vector3::from(straight.centreline[end2])
        };
        let true_off = off(&bent.centreline);
        assert!(
            (true_off.norm() - 1e-3).abs() < 1e-12,
            "{}",
            true_off.norm()
        );
        assert!((off(&bent.exaggerated) - true_off * EXAGGERATION).norm() < 1e-12);
        assert_eq!(
            bent.joints[2], bent.centreline[end2],
            "link 3 hangs from link 2's tip"
        );
    }

    #[test]
    fn an_announcement_without_a_scenario_is_refused_with_a_reason() {
        let e = geometry(&serde_json::json!({"case": "x"})).err().unwrap();
        assert_eq!(e.to_string(), "the plant did not announce its scenario");
    }
}
