#![doc = include_str!("../README.md")]
#![no_std]
#![deny(missing_docs)]
#![warn(clippy::std_instead_of_core, clippy::alloc_instead_of_core)]

mod arm;
pub mod beam;
mod measurement;
pub mod mesh;
mod modes;
mod params;
mod real;
pub mod rigid;

pub use arm::{ArmNe1, ArmNe2, ArmNe4, ArmNe8, Dynamics, Energy, FlexArm, FlexLink, MAX_FLEX};
pub use measurement::Measurement;
pub use mesh::{MeshError, MeshMap};
pub use modes::{cantilever_frequencies, generalized_frequencies, symmetric_eigenvalues};
pub use params::{ArmParams, Hub3, ParamError};
pub use real::Real;
pub use rigid::{ElbowBranch, IkError, RigidArm};
