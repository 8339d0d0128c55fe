//! Why a controller configuration was refused: [`ConfigError`], and the
//! keys that name the field at fault in its one-line message.

use crate::trajectory::TrajectoryError;
use core::fmt;
use flexloop_model::ParamError;

/// Why a controller configuration was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConfigError {
    /// The computed model's parameters.
    Model(ParamError),
    /// The trajectory.
    Trajectory(TrajectoryError),
    /// A gain is non-finite or not positive.
    Gain(GainKey),
    /// The compensator's constants: the one at fault.
    Robust(RobustKey),
    /// The period, switch time or a torque limit is out of range.
    Timing(TimingKey),
    /// The computed model has no static equilibrium at the end point.
    StaticDeflection,
}

/// Declares a key enum of [`ConfigError`]: its variants and the name
/// each has in messages (the configuration's field).
macro_rules! keys {
    ($(#[$doc:meta])* $ty:ident { $($(#[$vdoc:meta])* $v:ident = $name:literal,)* }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum $ty { $($(#[$vdoc])* $v,)* }

        impl $ty {
            /// Its name in messages: the configuration field's.
            pub const fn name(self) -> &'static str {
                match self { $(Self::$v => $name,)* }
            }
        }
    };
}

keys! {
    /// Which gain [`ConfigError::Gain`] refuses.
    GainKey {
        /// `Gains::gp`.
        Gp = "gp",
        /// `Gains::gv`.
        Gv = "gv",
        /// `Gains::gp_tip`.
        GpTip = "gp_tip",
        /// `Gains::gv_tip`.
        GvTip = "gv_tip",
    }
}

keys! {
    /// Which timing setting [`ConfigError::Timing`] refuses.
    TimingKey {
        /// The control period.
        Period = "period",
        /// A torque limit.
        TorqueLimit = "torque_limit",
        /// The switch to stage II.
        SwitchTime = "switch_time",
    }
}

keys! {
    /// What of the compensator [`ConfigError::Robust`] refuses: a
    /// constant of [`crate::RobustConfig`], or what it gives.
    RobustKey {
        /// `alpha0` (also: at or above 1, Phi of eq. 19 is negative).
        Alpha0 = "alpha0",
        /// `alpha1`.
        Alpha1 = "alpha1",
        /// `alpha2`.
        Alpha2 = "alpha2",
        /// `lambda_l`.
        LambdaL = "lambda_l",
        /// `lambda_u`.
        LambdaU = "lambda_u",
        /// `vf_max`.
        VfMax = "vf_max",
        /// `epsilon`.
        Epsilon = "epsilon",
        /// `q_weight`.
        QWeight = "q_weight",
        /// `speed_bounds`.
        SpeedBounds = "speed_bounds",
        /// `accel_bounds`.
        AccelBounds = "accel_bounds",
        /// The sampled boundary layer's `kappa`.
        Kappa = "kappa",
        /// The computed model's smallest stiffness eigenvalue is not
        /// positive.
        LambdaMinK = "lambda_min(K)",
        /// The Lyapunov equation (eq. 20) has no solution.
        Lyapunov = "Lyapunov equation",
        /// Its solution is not positive definite.
        LyapunovDefinite = "Lyapunov solution not positive definite",
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Model(e) => write!(f, "controller model: {e}"),
            Self::Trajectory(e) => write!(f, "{e}"),
            Self::Gain(n) => write!(f, "gain `{}` must be finite and positive", n.name()),
            Self::Robust(n) => write!(f, "robust compensator: `{}` is out of range", n.name()),
            Self::Timing(n) => write!(f, "`{}` is out of range", n.name()),
            Self::StaticDeflection => {
                write!(
                    f,
                    "the computed model's static deflection at the end point does not converge"
                )
            }
        }
    }
}

impl core::error::Error for ConfigError {}

impl From<ParamError> for ConfigError {
    fn from(e: ParamError) -> Self {
        Self::Model(e)
    }
}

impl From<TrajectoryError> for ConfigError {
    fn from(e: TrajectoryError) -> Self {
        Self::Trajectory(e)
    }
}
