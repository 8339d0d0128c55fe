//! The integration tests of this package, one linked binary: each file
//! is a module (one binary links once; fourteen linked the whole
//! application fourteen times). Two stay binaries of their own:
//! tests/no_alloc.rs, whose counting allocator counts every thread, and
//! tests/faults.rs, whose fault tests run one at a time with nothing else
//! beside them (they count the stale iceoryx2 nodes a new process cleans
//! up, which any other process starting would clean first, and on two
//! cores a neighbour turns them into tests of missed deadlines).

mod common;
// The live view's own test client (crates/live's tests).
mod bench;
mod cli_arm;
mod cli_model;
mod cli_sim;
mod cli_sweep;
mod cli_top;
#[path = "../../crates/live/tests/it/client/mod.rs"]
mod client;
mod live_view;
mod long_runs;
mod recording;
mod recording_scene;
mod recording_split;
mod rerun;
mod ros2_export;
mod runtime_dir;
mod sim_offline;
mod table2;
mod two_process;
