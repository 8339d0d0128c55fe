//! The integration tests of this package, one linked binary: each file
//! is a module, so the package's tests link once.

mod client;
mod clients;
mod errors;
mod slow_client;
mod websocket;
