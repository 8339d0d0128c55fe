//! The paper's three simulation cases (section 5.1) as ready
//! configurations, so that an embedder (Rust or C, through
//! `flexloop-control-ffi`) gets the same controller as `scenarios/*.toml`
//! without a TOML parser. The root package's tests check that the two agree.

use crate::controller::{ControllerConfig, TipVelocity};
use crate::robust::RobustConfig;
use flexloop_model::{ArmParams, Hub3};

/// One of the paper's cases: how the controller's computed model differs
/// from the arm, and whether the robust compensator is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PaperCase {
    /// Case 1: the computed model is exact; no compensator.
    ExactModel,
    /// Case 2: every mass and inertia 25 % low; no compensator.
    MassLow,
    /// Case 3: masses 25 % low, stiffness 25 % high, with the Lyapunov-based
    /// robust compensator (eqs. 12, 19-21).
    MassLowStiffHighRobust,
}

impl PaperCase {
    /// The three cases in the paper's order.
    pub const ALL: [Self; 3] = [
        Self::ExactModel,
        Self::MassLow,
        Self::MassLowStiffHighRobust,
    ];

    /// The paper's case number, 1 to 3.
    pub const fn number(self) -> u32 {
        match self {
            Self::ExactModel => 1,
            Self::MassLow => 2,
            Self::MassLowStiffHighRobust => 3,
        }
    }

    /// The case with the paper's number, if there is one.
    pub const fn from_number(n: u32) -> Option<Self> {
        match n {
            1 => Some(Self::ExactModel),
            2 => Some(Self::MassLow),
            3 => Some(Self::MassLowStiffHighRobust),
            _ => None,
        }
    }

    /// The arm of every case, which the plant emulates: Table 1 with hub 3
    /// spinning at the joint rate (the form the paper's results point to;
    /// docs/model.md, "Hub 3").
    pub const fn arm() -> ArmParams {
        ArmParams {
            hub3: Hub3::JointRate,
            ..ArmParams::table1()
        }
    }

    /// Scales of the computed model's masses and stiffness against the arm.
    pub const fn model_scales(self) -> (f64, f64) {
        match self {
            Self::ExactModel => (1.0, 1.0),
            Self::MassLow => (0.75, 1.0),
            Self::MassLowStiffHighRobust => (0.75, 1.25),
        }
    }

    /// The controller of this case at 1 kHz, with no torque limits: the
    /// paper's gains and compensator constants, except that stage II damps
    /// the collocated estimate J_r q_r' of the end-point velocity with
    /// G^_v = (300, 300, 600) N s/m (docs/control.md says why).
    ///
    /// ```
    /// use flexloop_control::{Controller, PaperCase};
    ///
    /// let cfg = PaperCase::MassLowStiffHighRobust.config();
    /// let ctrl = Controller::<2, 19, 16>::new(cfg).expect("the paper's case validates");
    /// assert!(ctrl.compensator().is_some());
    /// ```
    pub fn config(self) -> ControllerConfig {
        let (mass, stiffness) = self.model_scales();
        let robust = match self {
            Self::MassLowStiffHighRobust => Some(RobustConfig::paper()),
            Self::ExactModel | Self::MassLow => None,
        };
        let mut cfg = ControllerConfig::paper(Self::arm().scaled(mass, stiffness), robust);
        cfg.tip_velocity = TipVelocity::RigidJacobian;
        cfg.gains.gv_tip = [300.0, 300.0, 600.0];
        cfg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_round_trip_and_only_three_exist() {
        for case in PaperCase::ALL {
            assert_eq!(PaperCase::from_number(case.number()), Some(case));
        }
        assert_eq!(PaperCase::from_number(0), None);
        assert_eq!(PaperCase::from_number(4), None);
    }

    #[test]
    fn only_case_three_has_the_compensator_and_every_case_validates() {
        for case in PaperCase::ALL {
            let cfg = case.config();
            assert_eq!(
                cfg.robust.is_some(),
                case == PaperCase::MassLowStiffHighRobust
            );
            assert!(crate::Controller::<1, 11, 8>::new(cfg).is_ok(), "{case:?}");
        }
    }
}
