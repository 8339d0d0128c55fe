//! The integration tests of this package, one linked binary: each file
//! is a module. tests/kill_cleanup.rs stays a binary of its own: it
//! counts the stale nodes it cleans up, which a neighbour's process could
//! clean first.

mod common;
mod no_alloc;
mod ports;
mod quiet_start;
mod timed_wait;
