//! One offline period's instructions, for callgrind: runs paper case 3
//! (NE = 2, 1 kHz) offline for the number of periods given, so that the
//! difference of two counts over the difference of the periods is the
//! cost of a period (plant integration, guard, record, control law), the
//! set-up cancelled. The loops run the same tasks.
//!
//! ```sh
//! cargo build --release --example count_period
//! for n in 200 700; do
//!   valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!     target/release/examples/count_period $n 2>&1 | grep Collected
//! done
//! ```
//! (periods 200 to 700 are stage I; 2200 to 2700 stage II.)

use flexloop::scenario::Scenario;

fn main() -> anyhow::Result<()> {
    let periods: usize = std::env::args()
        .nth(1)
        .ok_or_else(|| anyhow::anyhow!("usage: count_period PERIODS"))?
        .parse()?;
    let mut cfg = Scenario::preset("paper-case3")?.to_config()?;
    cfg.cycles = periods;
    let out = flexloop::sim::simulate(&cfg, &mut |_| {})?;
    std::hint::black_box(out.samples.len());
    Ok(())
}
