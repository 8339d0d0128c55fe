//! The `flexloop` application library: scenarios, the offline simulation,
//! result files, reports and plots, the bench. The real-time loops live in
//! `flexloop-node`; the binaries in `bin/` parse arguments and print;
//! everything else they run lives here: what they share
//! ([`cli_common`]), the supervision of child processes
//! ([`supervise`]: `flexloop run`'s and the bench's).

pub mod analysis;
pub mod arm;
pub mod bench;
pub mod cli_common;
pub mod earlier_run;
pub mod fingerprint;
pub mod offline_files;
pub mod paper_fit;
pub mod plots;
pub mod process;
pub mod provenance;
pub mod record_stream;
pub mod record_writer;
pub mod report;
pub mod results;
pub mod ros2;
pub mod scenario;
pub mod scene;
pub mod sim;
pub mod summary;
pub mod supervise;
pub mod sweep;
pub mod table2;
pub mod top;

/// An error in what the user gave (a scenario, a command-line value), as
/// opposed to a failure while running: the binaries exit with code 2 for
/// it and 1 for the others ([`exit_code`]).
#[derive(Debug)]
pub struct BadInput(pub anyhow::Error);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#}", self.0)
    }
}

impl std::error::Error for BadInput {}

impl BadInput {
    /// Marks `e` as bad input.
    pub fn wrap(e: anyhow::Error) -> anyhow::Error {
        anyhow::Error::new(BadInput(e))
    }
}

/// The process exit code for an error: 2 for [`BadInput`], 3 for a soak
/// over its `--max-misses` ([`supervise::run::TooManyMisses`]), 1 otherwise.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    if e.chain().any(|c| c.is::<BadInput>()) {
        2
    } else if e.chain().any(|c| c.is::<supervise::run::TooManyMisses>()) {
        3
    } else {
        1
    }
}
