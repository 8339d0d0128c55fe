//! The integration tests of this package, one linked binary: each file
//! is a module, so the package's tests link once.

mod abi;
mod c_program;
mod header;
