//! The whole scenario checked before any process starts: the tasks built
//! once, and what they refuse said with the scenario's own TOML key.

use anyhow::{Result, anyhow};
use flexloop_control::{ConfigError, ControllerConfig, RobustKey, TimingKey, TrajectoryError};
use flexloop_node::RunConfig;
use flexloop_node::task::{Law, Lockstep, Start};

/// Builds the controller and the plant of `cfg` once, so that everything
/// they refuse (gains, the compensator's constants, an unreachable or
/// singular trajectory, arm parameters) is refused here, before any
/// process starts, with the scenario key that holds it.
pub fn check(cfg: &RunConfig) -> Result<()> {
    // Both tasks, as every run builds them.
    let built = Lockstep::new(cfg, Start::default(), Law::F64).map(drop);
    built.map_err(|e| match e.downcast_ref::<ConfigError>() {
        Some(c) => anyhow!(scenario_key_message(c, &cfg.controller)),
        None => e,
    })
}

/// A controller configuration error in the scenario's own words: the
/// TOML key and what is wrong with it.
fn scenario_key_message(e: &ConfigError, c: &ControllerConfig) -> String {
    match *e {
        ConfigError::Gain(n) => format!("`gains.{}` must be finite and positive", n.name()),
        ConfigError::Robust(RobustKey::Alpha0) => format!(
            "`robust.alpha0` must be in [0, 1): at {} the bound Phi (eq. 19) is negative or infinite",
            c.robust.map_or(f64::NAN, |r| r.alpha0)
        ),
        ConfigError::Robust(RobustKey::SpeedBounds) => {
            "`robust.speed_bounds_deg_s` must be finite and not negative".into()
        }
        ConfigError::Robust(n) => format!("`robust.{}` is out of range", n.name()),
        ConfigError::Trajectory(TrajectoryError::Invalid(n)) => {
            let key = if n == "duration" { "duration_s" } else { n };
            format!("`trajectory.{key}` is out of range or not finite")
        }
        ConfigError::Trajectory(t) => format!("`trajectory`: {t}"),
        ConfigError::Timing(TimingKey::Period) => "`rate_hz` is out of range".into(),
        ConfigError::Timing(TimingKey::TorqueLimit) => {
            "`controller.torque_limit` must be positive".into()
        }
        ConfigError::Timing(TimingKey::SwitchTime) => {
            "`controller.switch_time_s` must not be negative".into()
        }
        ConfigError::Model(m) => format!(
            "{m} (`[controller.arm]`, `controller.mass_scale` or `controller.stiffness_scale`)"
        ),
        ConfigError::StaticDeflection => "`controller.stiffness_scale`: the computed model has no static equilibrium at the end point".into(),
    }
}
