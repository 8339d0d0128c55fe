//! Instruction counts of one control step and one M, h, c evaluation
//! (paper case 3, NE = 2), from valgrind's callgrind: the same count on
//! every run of the same binary, where times on a shared VM drift by tens
//! of per cent (issue 15).
//!
//! Run: `cargo bench --bench count` (needs `valgrind` on the PATH; without
//! it, says so and exits 0). The bench re-runs itself under
//! `valgrind --tool=callgrind` with 0 and with COUNT calls of each workload
//! (`crates/control/examples/step_profile.rs`, included here) and prints
//! the difference over COUNT: the set-up (`Controller::new`, ~15 M) cancels.
//! Not a criterion bench and not run by `cargo test`. `benches/count.sh`
//! does the same on the example, building only flexloop-control.

#[path = "../crates/control/examples/step_profile.rs"]
mod step_profile;

use std::process::Command;

const COUNT: usize = 5000;
const ENV: &str = "FLEXLOOP_COUNT_WORKLOAD";

/// Total instructions of this binary running `what` `count` times under
/// callgrind, or `None` if valgrind did not run.
fn instructions(what: &str, count: usize) -> Option<u64> {
    let exe = std::env::current_exe().ok()?;
    let out = Command::new("valgrind")
        .args(["--tool=callgrind", "--callgrind-out-file=/dev/null"])
        .arg(exe)
        .env(ENV, format!("{what} {count}"))
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    // "==pid== Collected : N" on stderr.
    String::from_utf8_lossy(&out.stderr).lines().find_map(|l| {
        let (_, n) = l.split_once("Collected :")?;
        n.trim().parse().ok()
    })
}

fn main() {
    if let Ok(w) = std::env::var(ENV) {
        let (what, count) = w.split_once(' ').expect("workload and count");
        let acc = step_profile::run(what, count.parse().expect("count")).expect("workload");
        std::hint::black_box(acc);
        return;
    }
    // `cargo bench` passes --bench; anything else (a test harness run) is
    // not a measurement.
    if !std::env::args().any(|a| a == "--bench") {
        println!("instruction counts: run `cargo bench --bench count`");
        return;
    }
    let workloads = [
        ("stage1", "Controller::step, case 3, stage I, NE = 2"),
        ("stage2", "Controller::step, case 3, stage II, NE = 2"),
        ("dynamics", "FlexArm::dynamics_into (M, h, c), NE = 2"),
    ];
    println!("instructions per call (callgrind, {COUNT} calls minus 0 calls):");
    for (what, label) in workloads {
        match (instructions(what, 0), instructions(what, COUNT)) {
            (Some(base), Some(total)) => {
                let per = (total as f64 - base as f64) / COUNT as f64;
                println!("{label:<48} {per:>9.0}");
            }
            _ => {
                println!("valgrind --tool=callgrind did not run: no counts (install valgrind)");
                return;
            }
        }
    }
}
