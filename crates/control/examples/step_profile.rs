//! A driver for instruction counting (valgrind --tool=callgrind, see
//! benches/count.sh): builds paper case 3's controller at NE = 2 and calls
//! one of
//!
//! - `stage1`: `Controller::step` in stage I (t in 0.2-0.3 s),
//! - `stage2`: `Controller::step` in stage II (t = 2 s),
//! - `dynamics`: `FlexArm::dynamics_into` (M, h, c) of case 3's model,
//!
//! `COUNT` times on a moving state (joints a little off the reference,
//! link deflections of a few mm, every rate non-zero, all changing from
//! call to call). Run with COUNT = 0 and COUNT = n: the difference of the
//! two instruction totals over n is the cost of one call, without the
//! set-up (`Controller::new` alone is ~15 M instructions).
//!
//! `cargo run --release -p flexloop-control --example step_profile -- stage1 5000`

use flexloop_control::{Controller, Measurement, PaperCase};
use flexloop_model::{Dynamics, FlexArm};
use nalgebra::SVector;
use std::hint::black_box;

const NE: usize = 2;
const D: usize = 19;
const N: usize = 16;

/// A state near the reference at time t, deterministic in `i`.
fn state(ctrl: &Controller<NE, D, N>, t: f64, i: usize) -> Measurement<D> {
    let r = ctrl.trajectory().at(t.min(1.0)).expect("on the path");
    let mut m = Measurement::<D>::zeros();
    let phase = i as f64 * 0.01;
    for j in 0..3 {
        m.q[j] = r.q[j] + 0.01 * (phase + j as f64).sin();
        m.qd[j] = r.qd[j] + 0.1 * (phase + 2.0 * j as f64).cos();
    }
    for k in 3..D {
        let s = (phase + 0.7 * k as f64).sin();
        m.q[k] = 0.004 * s;
        m.qd[k] = 0.2 * (phase + 0.3 * k as f64).cos();
    }
    m.tip = [0.9, 0.01, 0.05];
    m.tip_vel = [0.1, -0.2, 0.05];
    m
}

/// Runs `what` (`stage1`, `stage2` or `dynamics`) `count` times; returns
/// a checksum of the results. `None` for an unknown `what`.
pub fn run(what: &str, count: usize) -> Option<f64> {
    let mut ctrl = Controller::<NE, D, N>::new(PaperCase::MassLowStiffHighRobust.config())
        .expect("case 3 validates");
    // States prepared before the counted loop, so that the loop is the
    // calls alone (plus a copy); the same work whatever `count` is.
    let t0 = if what == "stage2" { 2.0 } else { 0.2 };
    let states: Vec<Measurement<D>> = (0..1000).map(|i| state(&ctrl, t0, i)).collect();
    let mut acc = 0.0;
    match what {
        "stage1" | "stage2" => {
            for i in 0..count {
                let t = t0 + (i % 1000) as f64 * 1e-4;
                let cmd = ctrl.step(black_box(t), black_box(&states[i % 1000]));
                acc += cmd.torque[0];
            }
        }
        "dynamics" => {
            let arm = FlexArm::<NE, D, N>::new(ctrl.config().model).expect("valid model");
            let mut out = Dynamics::<D>::zeros();
            for i in 0..count {
                let s = &states[i % 1000];
                let (q, qd) = (SVector::<f64, D>::from(s.q), SVector::<f64, D>::from(s.qd));
                arm.dynamics_into(black_box(&q), black_box(&qd), &mut out);
                acc += out.mass[(0, 0)] + out.coriolis[0] + out.gravity[1];
            }
        }
        _ => return None,
    }
    Some(acc)
}

#[allow(dead_code)]
fn main() {
    let mut args = std::env::args().skip(1);
    let what = args.next().unwrap_or_else(|| "stage1".into());
    let count: usize = args.next().map_or(1000, |s| s.parse().expect("COUNT"));
    let Some(acc) = run(&what, count) else {
        eprintln!("unknown mode `{what}`: stage1, stage2 or dynamics");
        std::process::exit(2);
    };
    println!("{what} x {count}: checksum {acc:e}");
}
