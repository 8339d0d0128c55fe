//! Steps the plant a given number of 1 ms periods, for counting
//! instructions with callgrind:
//!
//! ```text
//! cargo build -p flexloop-plant --release --example periods
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!     target/release/examples/periods <rk4|generalized-alpha> <NE> <periods>
//! ```
//!
//! Instructions per period = the difference of two counts with different
//! period counts divided by the difference of the counts (construction,
//! which sizes RK4's substeps from the eigenvalues, cancels). The arm and
//! state are the criterion bench's (benches/plant.rs): the scenarios' arm
//! at the helix's start, joints moving, the static gravity torque held.

use flexloop_plant::Integrator;
use std::hint::black_box;
use std::process::ExitCode;

#[path = "../benches/support/started.rs"]
mod started;
use started::started;

fn run<const NE: usize, const D: usize, const N: usize>(integrator: Integrator, periods: usize) {
    // The first step starts generalized-α; it is counted in both runs.
    let (mut plant, tau) = started::<NE, D, N>(integrator);
    for _ in 0..periods {
        plant.step(black_box(&tau)).unwrap();
    }
    println!(
        "{} NE = {NE}: {} steps per period, q1 = {:.6} after {} periods",
        integrator.name(),
        plant.substeps(),
        plant.q()[0],
        periods + 1
    );
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let parsed = (
        args.get(1).map(String::as_str),
        args.get(2).and_then(|s| s.parse::<usize>().ok()),
        args.get(3).and_then(|s| s.parse::<usize>().ok()),
    );
    let (integrator, ne, periods) = match parsed {
        (Some("rk4"), Some(ne), Some(n)) => (Integrator::Rk4, ne, n),
        (Some("generalized-alpha"), Some(ne), Some(n)) => (Integrator::generalized_alpha(), ne, n),
        _ => {
            eprintln!("usage: periods <rk4|generalized-alpha> <1|2|4|8> <periods>");
            return ExitCode::FAILURE;
        }
    };
    match ne {
        1 => run::<1, 11, 8>(integrator, periods),
        2 => run::<2, 19, 16>(integrator, periods),
        4 => run::<4, 35, 32>(integrator, periods),
        8 => run::<8, 67, 64>(integrator, periods),
        _ => {
            eprintln!("NE must be 1, 2, 4 or 8");
            return ExitCode::FAILURE;
        }
    }
    ExitCode::SUCCESS
}
