//! The integration tests of this package, one linked binary: each file
//! is a module, so the package's tests link once.

mod controller;
mod single_precision;
