//! The controller's judge of a state, for callgrind (docs/performance.md,
//! issue 23): judges and books N consecutive states of an NE = 2 plant
//! (19 coordinates), so that the difference of two counts over the
//! difference of N is one state's judgement and making it, the set-up
//! cancelled; with `build` after N, only making the states (subtract it).
//!
//! ```sh
//! cargo build --release -p flexloop-node --example count_judge
//! for n in 0 10000; do
//!   valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!     target/release/examples/count_judge $n 2>&1 | grep Collected
//!   valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!     target/release/examples/count_judge $n build 2>&1 | grep Collected
//! done
//! ```

use flexloop_msgs::PlantState;
use flexloop_node::judge::{StateJudge, Verdict};

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .expect("usage: count_judge STATES [build]");
    let judging = std::env::args().nth(2).is_none();
    const COORDS: usize = 19;
    const PERIOD_NS: u64 = 1_000_000;
    let mut judge = StateJudge::new(1e-3, COORDS);
    let epoch = 1_000;
    let mut served = 0u64;
    for seq in 0..n {
        let publish = epoch + 1 + seq * PERIOD_NS;
        let st = PlantState {
            seq,
            epoch,
            publish_ns: publish,
            t: seq as f64 * 1e-3,
            n_coords: COORDS as u32,
            ..PlantState::default()
        };
        let st = std::hint::black_box(st);
        if !judging {
            served += 1;
            continue;
        }
        let v = judge.judge(&st, publish + 10_000, false);
        if matches!(v, Verdict::Same { .. } | Verdict::NewPlant) {
            judge.book(&st, publish + 10_000);
            served += 1;
        }
    }
    assert_eq!(served, n, "every state served");
}
