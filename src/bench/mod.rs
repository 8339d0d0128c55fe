//! `flexloop bench`: flexloop's loop measured against the floors under it
//! in the same run, on the same CPUs: the OS timer, the bare transport
//! (a raw iceoryx2 ping-pong), a plain alternative (the same ping-pong over
//! a Unix socket). The loops live in [`pingpong`]; [`report`] turns what
//! they recorded into the tables, ratios and targets; [`measure_costs`]
//! times the control step and the plant period for the scaling study;
//! [`run_load`] is the CPU and memory load `--load` runs beside them.

pub mod cyclictest;
mod interleave;
pub mod peer;
pub mod pingpong;
mod plan;
pub mod report;
mod runner;
mod scaling;
mod session;

pub use plan::{BenchOptions, Plan};
pub use session::run;

/// Seconds each loop runs by default, all its slices together: 18 loops
/// with `--wake all` (with cyclictest), in 5 slices each, took 60 s with
/// start-up on the 2-core VM, `--wake event` 17 s (docs/performance.md).
pub const DEFAULT_DURATION_S: f64 = 2.5;
/// Seconds a peer waits for its partner.
const LIVENESS_S: f64 = 5.0;

use anyhow::{Result, anyhow};
use flexloop_node::{RunConfig, build};
use flexloop_rt::{LatencyHistogram, Percentiles};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Burns one CPU and streams through `mb` MiB of memory (a cache line per
/// access, so that caches and the memory bus are shared with the loops)
/// until SIGINT or SIGTERM. Returns the passes made.
pub fn run_load(mb: usize) -> u64 {
    flexloop_rt::install_stop_handler();
    let words = mb.max(1) * (1 << 20) / 8;
    let mut mem = vec![1u64; words];
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let mut passes = 0u64;
    while !flexloop_rt::stop_requested() {
        for i in (0..words).step_by(8) {
            // An LCG step per cache line: arithmetic and a load-store.
            x = x
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(mem[i]);
            mem[i] = x;
        }
        passes += 1;
    }
    black_box(&mem);
    passes
}

/// Cost of one control step and one plant period of a model size.
#[derive(Debug, Clone, Copy)]
pub struct StepCosts {
    /// Elements per link.
    pub elements: usize,
    /// `Controller::step` in stage I (the model evaluated), µs.
    pub control_step: Percentiles,
    /// `Plant::step` over one period of the configured rate, µs.
    pub plant_period: Percentiles,
    /// RK4 substeps of that period.
    pub substeps: usize,
}

/// Times the control step and the plant period of `cfg` (its element
/// count and rate) for about `budget` each, on the calling thread, on the
/// inputs of the criterion benches (benches/control.rs): the paper's start
/// state, moving.
pub fn measure_costs(cfg: &RunConfig, budget: Duration) -> Result<StepCosts> {
    flexloop_node::with_meshes!(
        cfg.controller_elements,
        cfg.plant_elements,
        costs_sized(cfg, budget)
    )
}

fn costs_sized<
    const CNE: usize,
    const CD: usize,
    const CN: usize,
    const PNE: usize,
    const PD: usize,
    const PN: usize,
>(
    cfg: &RunConfig,
    budget: Duration,
) -> Result<StepCosts> {
    let (mut ctrl, map, mut plant) = build::<CNE, CD, CN, PNE, PD, PN>(cfg)?;
    let pm = plant.measurement();
    let mut m = flexloop_model::Measurement::<CD>::zeros();
    map.measurement(&pm.q, &pm.qd, pm.tip, pm.tip_vel, &mut m)?;
    m.qd[0] = 1.0;
    let timed = |f: &mut dyn FnMut()| {
        let mut h = LatencyHistogram::new("cost");
        let start = Instant::now();
        let mut n = 0u32;
        // At least 5 samples, at most 20 000, within the budget.
        while n < 5 || (n < 20_000 && start.elapsed() < budget) {
            let t0 = flexloop_rt::monotonic_ns();
            f();
            h.record(flexloop_rt::monotonic_ns() - t0);
            n += 1;
        }
        h.percentiles()
    };
    let control_step = timed(&mut || {
        black_box(ctrl.step(black_box(0.3), black_box(&m)));
    });
    let hold = plant.arm().gravity_vector(plant.q());
    let tau = [hold[0], hold[1], hold[2]];
    let (q0, qd0) = (*plant.q(), *plant.qd());
    let mut failed = None;
    let plant_period = timed(&mut || {
        plant.set_state(&q0, &qd0);
        if let Err(e) = plant.step(black_box(&tau)) {
            failed = Some(e);
        }
    });
    if let Some(e) = failed {
        return Err(anyhow!("the plant step failed: {e}"));
    }
    Ok(StepCosts {
        elements: PNE,
        control_step,
        plant_period,
        substeps: plant.substeps(),
    })
}
