//! What the binaries in `bin/` share (they were once included into each
//! with `#[path]`): the command line parsed the same way by all
//! ([`parse`]), the loop processes' arguments ([`loop_args`]) and the
//! bodies of the plant, controller ([`process_main`]) and recorder
//! ([`recorder_main`]) processes, which both their own binaries and
//! `flexloop plant|controller|recorder` run.

pub mod loop_args;
pub mod parse;
pub mod process_main;
pub mod recorder_main;
