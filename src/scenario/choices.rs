//! The scenario's named choices (`plant.integrator = "rk4"` and the like)
//! as types: serde reads and writes them in the scenario's spelling, so a
//! bad value fails in [`Scenario::from_toml`](super::Scenario::from_toml)
//! with its key and line, and the rest of the code matches on variants,
//! never on strings. `name()`, `Display` and `FromStr` use the same
//! spelling (for the CLI, tables and file names). Hub 3's form,
//! [`Hub3Choice`](crate::arm::Hub3Choice), lives with `[arm]`.

use flexloop_control::{BoundaryLayer, TipVelocity};
use flexloop_model::ElbowBranch;
use flexloop_plant::Integrator;

/// Defines a scenario choice: a unit enum, `Default` from its `#[default]`
/// variant, that serde reads and writes in kebab-case, each variant's
/// spelling also given here for `name()`, `Display` and `FromStr` (the
/// tests check that the two agree).
macro_rules! choice {
    (
        $(#[$meta:meta])*
        pub enum $name:ident {
            $( $(#[$vmeta:meta])* $variant:ident = $spelling:literal, )+
        }
    ) => {
        $(#[$meta])*
        #[derive(
            Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize,
        )]
        #[serde(rename_all = "kebab-case")]
        pub enum $name {
            $( $(#[$vmeta])* $variant, )+
        }

        impl $name {
            /// Every variant, in the order of the definition.
            pub const ALL: &[Self] = &[$(Self::$variant),+];

            /// The name as scenarios spell it.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $spelling,)+
                }
            }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.pad(self.name())
            }
        }

        /// Parses the scenario's spelling; the error is serde's ("unknown
        /// variant `x`, expected `a` or `b`").
        impl core::str::FromStr for $name {
            type Err = serde::de::value::Error;

            fn from_str(s: &str) -> core::result::Result<Self, Self::Err> {
                use serde::Deserialize as _;
                use serde::de::IntoDeserializer as _;
                Self::deserialize(s.into_deserializer())
            }
        }
    };
}
pub(crate) use choice;

choice! {
    /// `controller.tip_velocity`: stage II's damped velocity.
    pub enum TipVelocityChoice {
        /// J_r q_r', collocated (the default).
        #[default]
        RigidJacobian = "rigid-jacobian",
        /// The measured tip velocity, eq. 5 as written (destabilises this
        /// arm; docs/control.md).
        Measured = "measured",
    }
}

impl From<TipVelocityChoice> for TipVelocity {
    fn from(c: TipVelocityChoice) -> Self {
        match c {
            TipVelocityChoice::RigidJacobian => Self::RigidJacobian,
            TipVelocityChoice::Measured => Self::Measured,
        }
    }
}

choice! {
    /// `trajectory.branch`: the inverse kinematics' elbow.
    pub enum BranchChoice {
        /// q3 < 0, the paper's (the default).
        #[default]
        Up = "up",
        /// q3 > 0.
        Down = "down",
    }
}

impl From<BranchChoice> for ElbowBranch {
    fn from(c: BranchChoice) -> Self {
        match c {
            BranchChoice::Up => Self::Up,
            BranchChoice::Down => Self::Down,
        }
    }
}

choice! {
    /// `robust.layer`: how the compensator's boundary layer is sized.
    pub enum LayerChoice {
        /// From the sampled velocity error, `robust.kappa` of it per
        /// sample (the default).
        #[default]
        Sampled = "sampled",
        /// The paper's eq. 21.
        Paper = "paper",
    }
}

impl LayerChoice {
    /// The boundary layer, `kappa` for the sampled one.
    pub fn layer(self, kappa: f64) -> BoundaryLayer {
        match self {
            Self::Sampled => BoundaryLayer::Sampled { kappa },
            Self::Paper => BoundaryLayer::Paper,
        }
    }
}

choice! {
    /// `plant.integrator`: the plant's scheme (its settings are keys of
    /// their own).
    pub enum IntegratorChoice {
        /// Generalized-alpha, implicit, for the joint-rate hub 3 (the
        /// default).
        #[default]
        GeneralizedAlpha = "generalized-alpha",
        /// RK4, explicit, as fine as the stiffest mode needs.
        Rk4 = "rk4",
    }
}

impl From<Integrator> for IntegratorChoice {
    fn from(i: Integrator) -> Self {
        match i {
            Integrator::Rk4 => Self::Rk4,
            Integrator::GeneralizedAlpha { .. } => Self::GeneralizedAlpha,
        }
    }
}

choice! {
    /// `plant.control`: when the plant evaluates the law.
    pub enum ControlChoice {
        /// Once per period, the torque held (the default).
        #[default]
        Sampled = "sampled",
        /// At every integrator stage (RK4; with generalized-alpha at the
        /// start of each implicit step, held over it).
        Continuous = "continuous",
    }
}

impl ControlChoice {
    /// Whether the law runs at every stage ([`flexloop_node::RunConfig`]'s
    /// `continuous`).
    pub const fn is_continuous(self) -> bool {
        matches!(self, Self::Continuous)
    }
}
