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
use flexloop_node::{RunConfig, build_controller, build_plant, reference_helix};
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
/// counts and rate) for about `budget` each, on the calling thread, on the
/// inputs of the criterion benches (benches/control.rs): the paper's start
/// state, moving.
pub fn measure_costs(cfg: &RunConfig, budget: Duration) -> Result<StepCosts> {
    let (plant_period, substeps, start) =
        flexloop_model::with_mesh!(cfg.plant_elements, plant_cost(cfg, budget))?;
    let control_step =
        flexloop_model::with_mesh!(cfg.controller_elements, control_cost(cfg, budget, &start))?;
    Ok(StepCosts {
        elements: cfg.plant_elements,
        control_step,
        plant_period,
        substeps,
    })
}

/// What the plant senses at its start, in its own coordinates.
struct Sensed {
    q: Vec<f64>,
    qd: Vec<f64>,
    tip: [f64; 3],
    tip_vel: [f64; 3],
}

/// Percentiles of `f`'s time: at least 5 samples, at most 20 000, within
/// `budget`.
fn timed(budget: Duration, f: &mut dyn FnMut()) -> Percentiles {
    let mut h = LatencyHistogram::new("cost");
    let start = Instant::now();
    let mut n = 0u32;
    while n < 5 || (n < 20_000 && start.elapsed() < budget) {
        let t0 = flexloop_rt::monotonic_ns();
        f();
        h.record(flexloop_rt::monotonic_ns() - t0);
        n += 1;
    }
    h.percentiles()
}

/// One period of the plant (`NE` = `cfg.plant_elements`) from its start
/// under gravity-holding torque, repeated from the same state; its
/// substeps, and its start as the controller senses it.
fn plant_cost<const NE: usize, const D: usize, const N: usize>(
    cfg: &RunConfig,
    budget: Duration,
) -> Result<(Percentiles, usize, Sensed)> {
    let mut plant = build_plant::<NE, D, N>(cfg, &reference_helix(cfg)?)?;
    let pm = plant.measurement();
    let start = Sensed {
        q: pm.q.to_vec(),
        qd: pm.qd.to_vec(),
        tip: pm.tip,
        tip_vel: pm.tip_vel,
    };
    let hold = plant.arm().gravity_vector(plant.q());
    let tau = [hold[0], hold[1], hold[2]];
    let (q0, qd0) = (*plant.q(), *plant.qd());
    let mut failed = None;
    let period = timed(budget, &mut || {
        plant.set_state(&q0, &qd0);
        if let Err(e) = plant.step(black_box(&tau)) {
            failed = Some(e);
        }
    });
    if let Some(e) = failed {
        return Err(anyhow!("the plant step failed: {e}"));
    }
    Ok((period, plant.substeps(), start))
}

/// One stage-I step of the controller (`NE` = `cfg.controller_elements`)
/// on the plant's start, mapped to its mesh, with the first joint moving.
fn control_cost<const NE: usize, const D: usize, const N: usize>(
    cfg: &RunConfig,
    budget: Duration,
    start: &Sensed,
) -> Result<Percentiles> {
    let (mut ctrl, map) = build_controller::<NE, D, N>(cfg)?;
    let mut m = flexloop_model::Measurement::<D>::zeros();
    map.measurement(&start.q, &start.qd, start.tip, start.tip_vel, &mut m)?;
    m.qd[0] = 1.0;
    Ok(timed(budget, &mut || {
        black_box(ctrl.step(black_box(0.3), black_box(&m)));
    }))
}
