//! The scalar the per-step computations run in: `f64` (the default of
//! every type here) or `f32`, for a processor whose FPU is single
//! precision (a Cortex-M4F does f64 in software, ~25 times slower;
//! docs/embedding.md).
//!
//! Construction always computes in f64 (shape integrals, the constant
//! part of M, eigenvalues, static deflection) and rounds the results to
//! the scalar once; for `f64` that rounding is the identity, so the f64
//! path is the same arithmetic as before the scalar became a parameter.
//!
//! ```
//! use flexloop_model::{ArmParams, FlexArm, Real};
//!
//! let arm = FlexArm::<1, 11, 8>::new(ArmParams::table1()).unwrap().cast::<f32>();
//! let q = nalgebra::SVector::<f32, 11>::zeros();
//! let m = arm.mass_matrix(&q);
//! assert!(m[(0, 0)] > 0.0);
//! assert_eq!(f32::of(0.1), 0.1f32);
//! ```

use nalgebra::RealField;

/// A real scalar the model and the law compute in: `f64` or `f32`.
pub trait Real: RealField + Copy {
    /// `x` rounded to this type (the identity for `f64`).
    fn of(x: f64) -> Self;
    /// This value as `f64` (exact).
    fn to_f64(self) -> f64;
}

impl Real for f64 {
    #[inline(always)]
    fn of(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    #[inline(always)]
    fn of(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}
