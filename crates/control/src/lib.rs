#![doc = include_str!("../README.md")]
#![no_std]
#![deny(missing_docs)]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]
#![warn(clippy::std_instead_of_core, clippy::alloc_instead_of_core)]

mod config_error;
mod controller;
pub mod lyapunov;
mod paper;
pub mod robust;
pub mod trajectory;

pub use controller::{
    Command, ConfigError, Controller, ControllerConfig, GainKey, Gains, RobustKey, Stage,
    StepFlags, TimingKey, TipVelocity,
};
pub use flexloop_model::{Measurement, Real};
pub use paper::PaperCase;
pub use robust::{BoundaryLayer, Compensator, RobustConfig};
pub use trajectory::{Helix, HelixConfig, Reference, TrajectoryError};
