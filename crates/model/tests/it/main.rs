//! The integration tests of this package, one linked binary: each file
//! is a module, so the package's tests link once.

mod common;
mod dynamics_properties;
mod eigen;
mod frequencies;
mod rigid_limit;
mod static_and_energy;
