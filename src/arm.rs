//! `[arm]` and `[controller.arm]` in scenarios: the arm's physical
//! parameters, with the keys named as [`ArmParams`]' fields. A key left
//! out keeps the value below it: `[arm]` falls back to the paper's Table 1
//! (with `plant.hub3` and `plant.damping_beta`), `[controller.arm]` to the
//! plant's `[arm]`; the controller's mass and stiffness scales then apply
//! to its arm.
//!
//! ```
//! use flexloop::scenario::Scenario;
//! let s = Scenario::from_toml(
//!     "name = \"light\"\n[arm]\nhub_inertia = [0.4e-4, 3.275e-4, 3.275e-4]\n",
//!     "example",
//! )
//! .unwrap();
//! let (plant, model) = s.arms().unwrap();
//! assert_eq!(plant.hub_inertia[1], 3.275e-4);
//! assert_eq!(model, plant); // mass and stiffness scales 1
//! ```

use crate::scenario::{PlantSection, Scenario, choice};
use anyhow::{Result, bail};
use flexloop_model::{ArmParams, Hub3, ParamError};
use serde::{Deserialize, Serialize};

/// `[arm]` (the plant's arm) or `[controller.arm]` (the computed model's,
/// before its scales). Every key is optional.
///
/// Hub inertias may be zero: the mass matrix stays positive definite
/// (the links' rho A is positive) except with `hub_inertia[0] = 0` where
/// every mass point lies on the z0 axis (the arm straight up or folded
/// onto it), which the helix's inverse kinematics refuses anyway (its
/// Jacobian is singular there).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmSection {
    /// Mass of the rigid link 1, kg (>= 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link1_mass: Option<f64>,
    /// rho A of links 2 and 3, kg/m (> 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rho_a: Option<[f64; 2]>,
    /// Payload at link 3's tip, kg (>= 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub payload_mass: Option<f64>,
    /// a1, a2, a3, m (> 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lengths: Option<[f64; 3]>,
    /// I_h1, I_h2, I_h3, kg m^2 (>= 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hub_inertia: Option<[f64; 3]>,
    /// EI of links 2 and 3, N m^2 (> 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ei: Option<[f64; 2]>,
    /// g along -z0, m/s^2 (>= 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gravity: Option<f64>,
    /// Stiffness-proportional damping, s (>= 0); `plant.damping_beta` is
    /// the older spelling of `arm.damping_beta`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping_beta: Option<f64>,
    /// "joint-rate" or "coupled"; `plant.hub3` is the older spelling of
    /// `arm.hub3`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hub3: Option<Hub3Choice>,
}

choice! {
    /// `arm.hub3`, `controller.arm.hub3` and `plant.hub3`: how hub 3's
    /// inertia moves ([`Hub3`]), as scenarios spell it. docs/model.md,
    /// "Hub 3".
    pub enum Hub3Choice {
        /// [`Hub3::JointRate`]: the hub spins with the joint rate alone
        /// (the default; the form the paper's results point to).
        #[default]
        JointRate = "joint-rate",
        /// [`Hub3::Coupled`]: the hub turns with link 3's body frame (the
        /// design notes' convention).
        Coupled = "coupled",
    }
}

impl From<Hub3Choice> for Hub3 {
    fn from(c: Hub3Choice) -> Self {
        match c {
            Hub3Choice::JointRate => Self::JointRate,
            Hub3Choice::Coupled => Self::Coupled,
        }
    }
}

impl From<Hub3> for Hub3Choice {
    fn from(h: Hub3) -> Self {
        match h {
            Hub3::JointRate => Self::JointRate,
            Hub3::Coupled => Self::Coupled,
        }
    }
}

impl ArmSection {
    /// Every key of Table 1's arm (hub 3 as `hub3`), spelled out: the
    /// section that changes nothing.
    pub fn of(p: &ArmParams) -> Self {
        Self {
            link1_mass: Some(p.link1_mass),
            rho_a: Some(p.rho_a),
            payload_mass: Some(p.payload_mass),
            lengths: Some(p.lengths),
            hub_inertia: Some(p.hub_inertia),
            ei: Some(p.ei),
            gravity: Some(p.gravity),
            damping_beta: Some(p.damping_beta),
            hub3: Some(p.hub3.into()),
        }
    }

    /// `base` with the keys this section gives, validated; `table` ("arm"
    /// or "controller.arm") names the keys in errors.
    pub fn resolve(&self, table: &str, base: &ArmParams) -> Result<ArmParams> {
        let mut p = *base;
        if let Some(v) = self.link1_mass {
            p.link1_mass = v;
        }
        if let Some(v) = self.rho_a {
            p.rho_a = v;
        }
        if let Some(v) = self.payload_mass {
            p.payload_mass = v;
        }
        if let Some(v) = self.lengths {
            p.lengths = v;
        }
        if let Some(v) = self.hub_inertia {
            p.hub_inertia = v;
        }
        if let Some(v) = self.ei {
            p.ei = v;
        }
        if let Some(v) = self.gravity {
            p.gravity = v;
        }
        if let Some(v) = self.damping_beta {
            p.damping_beta = v;
        }
        if let Some(h) = self.hub3 {
            p.hub3 = h.into();
        }
        p.validate().map_err(|e| param_message(table, &e, &p))?;
        Ok(p)
    }
}

/// A refused parameter as a scenario key: "`arm.ei[1]` must be positive,
/// got 0".
fn param_message(table: &str, e: &ParamError, p: &ArmParams) -> anyhow::Error {
    let (name, what) = match *e {
        ParamError::NotFinite(n) => (n, "must be finite"),
        ParamError::NotPositive(n) => (n, "must be positive"),
        ParamError::Negative(n) => (n, "must not be negative"),
    };
    anyhow::anyhow!(
        "`{table}.{name}` {what}, got {}",
        field(p, name).map_or("?".into(), |v| v.to_string())
    )
}

/// The value of a field named as [`ParamError`] names it ("ei[1]").
fn field(p: &ArmParams, name: &str) -> Option<f64> {
    let (key, index) = match name.split_once('[') {
        Some((k, i)) => (k, i.trim_end_matches(']').parse::<usize>().ok()?),
        None => (name, 0),
    };
    let values: &[f64] = match key {
        "link1_mass" => core::slice::from_ref(&p.link1_mass),
        "rho_a" => &p.rho_a,
        "payload_mass" => core::slice::from_ref(&p.payload_mass),
        "lengths" => &p.lengths,
        "hub_inertia" => &p.hub_inertia,
        "ei" => &p.ei,
        "gravity" => core::slice::from_ref(&p.gravity),
        "damping_beta" => core::slice::from_ref(&p.damping_beta),
        _ => return None,
    };
    values.get(index).copied()
}

impl Scenario {
    /// The plant's arm and the controller's computed model: `[arm]` over
    /// Table 1 (with `plant.hub3` and `plant.damping_beta`), then
    /// `[controller.arm]` over that, times the controller's scales.
    pub fn arms(&self) -> Result<(ArmParams, ArmParams)> {
        let plant_defaults = PlantSection::default();
        let p = &self.plant;
        // `plant.hub3` and `plant.damping_beta` are older spellings of the
        // `[arm]` keys: both set, and different, is refused.
        if let Some(h) = self.arm.hub3
            && p.hub3 != plant_defaults.hub3
            && h != p.hub3
        {
            bail!(
                "`arm.hub3` = \"{h}\" and `plant.hub3` = \"{}\" disagree: set one",
                p.hub3
            );
        }
        if let Some(b) = self.arm.damping_beta
            && p.damping_beta != plant_defaults.damping_beta
            && b != p.damping_beta
        {
            bail!(
                "`arm.damping_beta` = {b} and `plant.damping_beta` = {} disagree: set one",
                p.damping_beta
            );
        }
        let mut base = ArmParams::table1();
        base.hub3 = p.hub3.into();
        base.damping_beta = p.damping_beta;
        let plant = self.arm.resolve("arm", &base)?;
        let c = &self.controller;
        for (name, v) in [
            ("controller.mass_scale", c.mass_scale),
            ("controller.stiffness_scale", c.stiffness_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                bail!("`{name}` must be finite and positive, got {v}");
            }
        }
        let model = c
            .arm
            .resolve("controller.arm", &plant)?
            .scaled(c.mass_scale, c.stiffness_scale);
        Ok((plant, model))
    }

    /// The hub-3 form of the plant's arm.
    pub fn hub3(&self) -> Result<Hub3Choice> {
        Ok(self.arms()?.0.hub3.into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{DEFAULT_CASE, PRESETS};
    use flexloop_control::Gains;
    use flexloop_node::RunConfig;
    use flexloop_plant::Integrator;

    /// Table 1's arm as an `[arm]` table, every key spelled out.
    const TABLE1_ARM: &str = "[arm]\nlink1_mass = 3.66\nrho_a = [0.331, 0.331]\npayload_mass = 0.1\nlengths = [0.12, 1.0, 1.0]\nhub_inertia = [0.4, 3.275, 3.275]\nei = [1165.4916, 1165.4916]\ngravity = 9.81\ndamping_beta = 0.0\nhub3 = \"joint-rate\"\n";

    fn preset_config(name: &str) -> RunConfig {
        Scenario::preset(name).unwrap().to_config().unwrap()
    }

    #[test]
    fn the_paper_fit_presets_are_the_best_arm_of_the_grid() {
        for c in 1..=3 {
            let fit = preset_config(&format!("paper-fit-case{c}"));
            let table1 = preset_config(&format!("paper-case{c}"));
            assert_eq!(fit.plant, table1.plant, "case {c}");
            let model = ArmParams {
                gravity: 0.0,
                ..table1.controller.model
            };
            assert_eq!(fit.controller.model, model, "case {c}");
            assert_eq!(fit.controller.robust, table1.controller.robust, "case {c}");
            // The paper's stage II damping, the law continuous, RK4.
            assert_eq!(fit.controller.gains, Gains::paper(), "case {c}");
            assert!(fit.continuous && fit.integrator == Integrator::Rk4);
            assert_eq!((fit.plant_elements, fit.controller_elements), (2, 2));
        }
        // The default stays Table 1's case 3 on the fine plant.
        assert_eq!(DEFAULT_CASE, "paper-case3-fine");
    }

    #[test]
    fn an_explicit_table1_arm_changes_nothing() {
        for name in ["paper-case1", "paper-case2", "paper-case3"] {
            let text = PRESETS.iter().find(|(n, _)| *n == name).unwrap().1;
            let explicit = Scenario::from_toml(&format!("{text}\n{TABLE1_ARM}"), name)
                .unwrap()
                .to_config()
                .unwrap();
            let preset = preset_config(name);
            assert_eq!(explicit.plant, preset.plant, "{name}");
            assert_eq!(explicit.controller, preset.controller, "{name}");
        }
    }

    #[test]
    fn arm_keys_reach_plant_and_model_and_bad_ones_are_named() {
        let cfg =
            |extra: &str| Scenario::from_toml(&format!("name = \"x\"\n{extra}"), "t")?.to_config();
        let c = cfg(
            "[arm]\nhub_inertia = [0.0, 0.0, 0.0]\ngravity = 0.0\n[controller]\nmass_scale = 0.5\n",
        )
        .unwrap();
        assert_eq!((c.plant.hub_inertia, c.plant.gravity), ([0.0; 3], 0.0));
        assert_eq!(c.controller.model.rho_a[0], 0.331 * 0.5);
        assert_eq!(c.controller.model.gravity, 0.0);
        // [controller.arm] changes the model alone, then the scales apply.
        let c = cfg("[controller]\nstiffness_scale = 2.0\n[controller.arm]\nei = [100.0, 200.0]\ngravity = 0.0\n").unwrap();
        assert_eq!(c.plant, preset_config("paper-case1").plant);
        assert_eq!(
            (c.controller.model.ei, c.controller.model.gravity),
            ([200.0, 400.0], 0.0)
        );
        let c = cfg("[arm]\nhub3 = \"coupled\"\n[plant]\nintegrator = \"rk4\"\n").unwrap();
        assert_eq!(
            (c.plant.hub3, c.controller.model.hub3),
            (Hub3::Coupled, Hub3::Coupled)
        );
        let err = |extra: &str| format!("{:#}", cfg(extra).unwrap_err());
        for (bad, says) in [
            (
                "[arm]\nei = [1.0, -1.0]\n",
                "`arm.ei[1]` must be positive, got -1",
            ),
            (
                "[arm]\nlengths = [0.12, 0.0, 1.0]\n",
                "`arm.lengths[1]` must be positive, got 0",
            ),
            (
                "[arm]\nhub_inertia = [-0.4, 3.275, 3.275]\n",
                "`arm.hub_inertia[0]` must not be negative, got -0.4",
            ),
            (
                "[arm]\npayload_mass = -0.1\n",
                "`arm.payload_mass` must not be negative, got -0.1",
            ),
            (
                "[arm]\nrho_a = [0.0, 0.331]\n",
                "`arm.rho_a[0]` must be positive, got 0",
            ),
            (
                "[arm]\ngravity = -9.81\n",
                "`arm.gravity` must not be negative",
            ),
            (
                "[arm]\ndamping_beta = -1.0\n",
                "`arm.damping_beta` must not be negative",
            ),
            (
                "[arm]\nlink1_mass = -1.0\n",
                "`arm.link1_mass` must not be negative",
            ),
            (
                "[controller.arm]\nei = [0.0, 1.0]\n",
                "`controller.arm.ei[0]` must be positive",
            ),
            (
                "[arm]\nhub3 = \"joint-rate\"\n[plant]\nhub3 = \"coupled\"\nintegrator = \"rk4\"\n",
                "`plant.hub3`",
            ),
            (
                "[arm]\ndamping_beta = 0.1\n[plant]\ndamping_beta = 0.2\n",
                "`plant.damping_beta`",
            ),
        ] {
            let e = err(bad);
            assert!(e.contains(says), "{bad}: {e}");
            assert_eq!(e.lines().count(), 1, "{e}");
        }
        let e = format!(
            "{:#}",
            Scenario::from_toml("name = \"x\"\n[arm]\nei = 5.0\n", "t").unwrap_err()
        );
        assert!(e.contains("arm.ei") && e.contains("line 3"), "{e}");
        let e = format!(
            "{:#}",
            Scenario::from_toml("name = \"x\"\n[arm]\nmass = 5.0\n", "t").unwrap_err()
        );
        assert!(e.contains("mass"), "{e}");
        // A bad hub-3 form is refused as the text is read, with its key.
        let e = format!(
            "{:#}",
            Scenario::from_toml("name = \"x\"\n[arm]\nhub3 = \"floppy\"\n", "t").unwrap_err()
        );
        assert!(e.contains("`arm.hub3`: unknown variant `floppy`"), "{e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }

    #[test]
    fn keys_fall_back_to_the_base_and_bad_values_are_named() {
        let base = ArmParams::table1();
        assert_eq!(ArmSection::default().resolve("arm", &base).unwrap(), base);
        assert_eq!(ArmSection::of(&base).resolve("arm", &base).unwrap(), base);
        let s = ArmSection {
            gravity: Some(0.0),
            hub_inertia: Some([0.0; 3]),
            ..Default::default()
        };
        let p = s.resolve("arm", &base).unwrap();
        assert_eq!((p.gravity, p.hub_inertia, p.ei), (0.0, [0.0; 3], base.ei));
        let err = |s: ArmSection| format!("{:#}", s.resolve("controller.arm", &base).unwrap_err());
        let e = err(ArmSection {
            ei: Some([1.0, 0.0]),
            ..Default::default()
        });
        assert_eq!(e, "`controller.arm.ei[1]` must be positive, got 0");
        let e = err(ArmSection {
            hub_inertia: Some([0.4, -1.0, 0.0]),
            ..Default::default()
        });
        assert_eq!(
            e,
            "`controller.arm.hub_inertia[1]` must not be negative, got -1"
        );
        let e = err(ArmSection {
            gravity: Some(f64::NAN),
            ..Default::default()
        });
        assert!(
            e.starts_with("`controller.arm.gravity` must be finite"),
            "{e}"
        );
        let e = format!(
            "{:#}",
            Scenario::from_toml("name = \"x\"\n[controller.arm]\nhub3 = \"loose\"\n", "t")
                .unwrap_err()
        );
        assert!(e.contains("`controller.arm.hub3`"), "{e}");
        // Every form resolves to the model's.
        for h in Hub3Choice::ALL {
            let s = ArmSection {
                hub3: Some(*h),
                ..Default::default()
            };
            let p = s.resolve("controller.arm", &base).unwrap();
            assert_eq!(Hub3Choice::from(p.hub3), *h);
        }
    }
}
