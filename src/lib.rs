//! The `flexloop` application library: scenarios, the offline simulation,
//! records, result files and plots. The binaries in `bin/` parse arguments
//! and print; everything they run lives here.

pub mod bench;
pub mod plots;
pub mod process;
pub mod record;
pub mod results;
pub mod scenario;
pub mod sim;
pub mod table2;
